#pragma once
// A DDS participant inside the test process that records what the services publish, on a
// thread of its own, so tests can wait on conditions ("a measurement under hybrid arrived").
#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/topics.hpp"
#include "harness.hpp"

namespace cstr::test {

class Probe {
 public:
  explicit Probe(int domain, const std::string& name = "probe")
      : Probe(dds::ParticipantOptions{domain, name, "", ""}) {}
  /// With security: options naming an identity allowed to read every topic (the historian's).
  explicit Probe(const dds::ParticipantOptions& options)
      : participant_(options),
        // KEEP_ALL: a recorder drops nothing while its thread is late (under TSan, a lock-step
        // plant outran the profile's 32 samples).
        measurements_(participant_, dds::topic::kMeasurement, "measurement_reader", &wake_,
                      dds::EndpointQos{.deadline_s = dds::EndpointQos::kForever, .keep_all = true}),
        events_(participant_, dds::topic::kEvent, "event_reader", &wake_),
        status_(participant_, dds::topic::kControllerStatus, "status_reader", &wake_),
        thread_([this] { loop(); }) {}
  ~Probe() {
    stop_ = true;
    wake_.notify();
    thread_.join();
  }
  Probe(const Probe&) = delete;
  Probe& operator=(const Probe&) = delete;

  std::vector<cstr::msg::Measurement> measurements() {
    std::lock_guard<std::mutex> l(mutex_);
    return m_;
  }
  std::vector<cstr::msg::Event> events() {
    std::lock_guard<std::mutex> l(mutex_);
    return e_;
  }
  std::vector<cstr::msg::ControllerStatus> statuses() {
    std::lock_guard<std::mutex> l(mutex_);
    return s_;
  }
  size_t countEvents(const std::string& code) {
    std::lock_guard<std::mutex> l(mutex_);
    size_t n = 0;
    for (const auto& e : e_) n += e.code() == code;
    return n;
  }
  size_t eventCount() {
    std::lock_guard<std::mutex> l(mutex_);
    return e_.size();
  }
  bool hasEventSince(const std::string& code, size_t from) {
    std::lock_guard<std::mutex> l(mutex_);
    for (size_t i = from; i < e_.size(); ++i)
      if (e_[i].code() == code) return true;
    return false;
  }
  /// The plant reports each refusal kind at most once a second, with the count since its last
  /// report, so a kind it reported just before is reported again only when one more arrives:
  /// calls `send` every 100 ms until an event `code` arrives at or after event index `from`.
  /// Returns how many times it sent (to subtract from the reported counts), 0 on timeout.
  uint64_t sendUntilReported(const std::string& code, size_t from, const std::function<void()>& send,
                             std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
    uint64_t sent = 0;
    const bool reported = waitFor(
        [&] {
          send();
          ++sent;
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
          return hasEventSince(code, from);
        },
        timeout);
    return reported ? sent : 0;
  }
  bool lastMeasurement(cstr::msg::Measurement& out) {
    std::lock_guard<std::mutex> l(mutex_);
    if (m_.empty()) return false;
    out = m_.back();
    return true;
  }
  dds::Participant& participant() { return participant_; }

 private:
  void loop() {
    cstr::msg::Measurement m;
    cstr::msg::Event e;
    cstr::msg::ControllerStatus s;
    while (!stop_) {
      wake_.waitFor(std::chrono::milliseconds(20));
      std::lock_guard<std::mutex> l(mutex_);
      while (measurements_.take(m)) m_.push_back(m);
      while (events_.take(e)) e_.push_back(e);
      while (status_.take(s)) s_.push_back(s);
    }
  }
  dds::Wakeup wake_;
  dds::Participant participant_;
  dds::Reader<cstr::msg::Measurement> measurements_;
  dds::Reader<cstr::msg::Event> events_;
  dds::Reader<cstr::msg::ControllerStatus> status_;
  std::mutex mutex_;
  std::vector<cstr::msg::Measurement> m_;
  std::vector<cstr::msg::Event> e_;
  std::vector<cstr::msg::ControllerStatus> s_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace cstr::test
