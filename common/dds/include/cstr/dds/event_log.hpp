#pragma once
// Every service raises alarms and audit events through this: one Event writer per service,
// a per-source sequence number (so the historian can see gaps), and a log line for each.
#include <spdlog/spdlog.h>

#include <cstdint>
#include <mutex>
#include <string>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/topics.hpp"

namespace cstr::dds {

class EventLog {
 public:
  EventLog(Participant& p, std::string source)
      : source_(std::move(source)), writer_(p, topic::kEvent, "event_writer") {}

  void raise(const std::string& loop_id, cstr::msg::Severity severity, const std::string& code, const std::string& text,
             double value = 0.0, uint64_t sample = 0, double model_time = -1.0) {
    std::lock_guard<std::mutex> lock(mutex_);
    cstr::msg::Event e;
    e.loop_id(loop_id);
    e.source(source_);
    e.seq(++seq_);
    e.wall_time_ns(wallNowNs());
    e.model_time(model_time);
    e.sample(sample);
    e.severity(severity);
    e.code(code);
    e.text(text);
    e.value(value);
    writer_.write(e);
    const auto level = severity == cstr::msg::SEVERITY_INFO      ? spdlog::level::info
                       : severity == cstr::msg::SEVERITY_WARNING ? spdlog::level::warn
                                                                 : spdlog::level::err;
    spdlog::log(level, "[{}] {}: {}", loop_id, code, text);
  }
  [[nodiscard]] uint64_t count() const noexcept { return seq_; }
  bool flush(std::chrono::milliseconds timeout) const { return writer_.flush(timeout); }

 private:
  std::string source_;
  Writer<cstr::msg::Event> writer_;
  std::mutex mutex_;
  uint64_t seq_ = 0;
};

}  // namespace cstr::dds
