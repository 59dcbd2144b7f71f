#pragma once
// What a long-running service reports about itself: Prometheus metrics on --metrics ADDR:PORT
// (prometheus-cpp), and health: READY=1 and watchdog pings to systemd (sd_notify) and a
// --health-file rewritten by the loop thread. One Telemetry per process, made by main() before
// the service; the service reaches it through telemetry() and calls alive() from its loop thread.
// docs/operations.md ("Metrics", "Health") lists the series and the checks.
#include <prometheus/counter.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

namespace prometheus {
class Exposer;
}
namespace cstr::dds {
struct EndpointTotals;
}

namespace cstr::tooling {

struct TelemetryOptions {
  std::string metrics;      // --metrics ADDR:PORT; "" = no metrics endpoint
  std::string health_file;  // --health-file PATH; "" = none
};

/// --metrics and --health-file (the long-running services only, not cstrctl or the one-shot tools).
void addTelemetryOptions(CLI::App& app, TelemetryOptions& o);

/// The address civetweb listens on for a --metrics value: "9464" and ":9464" are
/// 127.0.0.1:9464; "0.0.0.0:9464" as given (IPv4 only). Throws ParameterError naming the
/// field, the value and the allowed forms.
std::string metricsListenAddress(const std::string& value);

/// A gauge per state, 1 for the current one and 0 for the others (the Prometheus way to show an
/// enumeration, e.g. cstr_plant_mode{mode="failsafe"}). set() touches two gauges, no allocation.
class StateGauge {
 public:
  StateGauge() = default;
  StateGauge(prometheus::Family<prometheus::Gauge>& family, const prometheus::Labels& labels,
             const std::vector<std::string>& states, const std::string& state_label, std::size_t initial);
  void set(std::size_t state) noexcept;

 private:
  std::vector<prometheus::Gauge*> gauges_;
  std::size_t current_ = 0;
};

class Telemetry {
 public:
  /// Binds the metrics endpoint now (a port in use fails at start, not later); `service` names
  /// the process in the log and in cstr_service_info.
  Telemetry(const TelemetryOptions& options, std::string service);
  ~Telemetry();
  Telemetry(const Telemetry&) = delete;
  Telemetry& operator=(const Telemetry&) = delete;

  /// Where every metric of this process is registered; collected on each scrape.
  [[nodiscard]] prometheus::Registry& registry() noexcept { return *registry_; }
  /// Shortcuts that register (or find) the family `name` and return the series for `labels`.
  prometheus::Counter& counter(const std::string& name, const std::string& help, const prometheus::Labels& labels = {});
  prometheus::Gauge& gauge(const std::string& name, const std::string& help, const prometheus::Labels& labels = {});
  prometheus::Histogram& histogram(const std::string& name, const std::string& help,
                                   const prometheus::Histogram::BucketBoundaries& buckets,
                                   const prometheus::Labels& labels = {});
  prometheus::Family<prometheus::Gauge>& gaugeFamily(const std::string& name, const std::string& help);

  /// cstr_dds_matched_endpoints and cstr_dds_deadline_missed_total of a participant, read at
  /// each scrape (nothing on the control path). A later call, for a participant made anew,
  /// replaces the earlier one (its counters start again, as after a restart).
  void watchEndpoints(std::shared_ptr<const dds::EndpointTotals> totals);

  /// From the loop thread, every pass: the first call tells systemd READY=1; then, at most every
  /// half watchdog period (and every second for the health file), WATCHDOG=1 and a new health
  /// file. Between those it is one clock read, so a stuck loop thread stops both.
  void alive() noexcept {
    const auto now = std::chrono::steady_clock::now();
    if (now >= next_beat_) beat(now);
  }

  [[nodiscard]] bool metricsOn() const noexcept { return exposer_ != nullptr; }
  [[nodiscard]] std::chrono::microseconds watchdogInterval() const noexcept { return watchdog_interval_; }

 private:
  void beat(std::chrono::steady_clock::time_point now) noexcept;
  void writeHealthFile() noexcept;

  std::string service_;
  std::shared_ptr<prometheus::Registry> registry_;
  std::vector<std::shared_ptr<prometheus::Collectable>> collectables_;
  std::unique_ptr<prometheus::Exposer> exposer_;
  std::string health_file_;
  std::string health_tmp_;
  bool notify_ = false;  // NOTIFY_SOCKET is set
  bool ready_sent_ = false;
  std::chrono::microseconds watchdog_interval_{0};  // 0 = no watchdog pings
  std::chrono::steady_clock::duration beat_every_{};
  std::chrono::steady_clock::time_point next_beat_{};  // min(): the first alive() beats
  long health_write_errors_ = 0;
  Telemetry* previous_ = nullptr;  // the process's Telemetry before this one
};

/// The process's Telemetry: the one main() made, or else a quiet one (no endpoint, no health),
/// so services and tests built without it still run.
Telemetry& telemetry();

}  // namespace cstr::tooling
