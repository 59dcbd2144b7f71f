#include "cstr/tooling/telemetry.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <prometheus/collectable.h>
#include <prometheus/exposer.h>
#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>

#include "cstr/dds/endpoint_totals.hpp"
#include "cstr/validation.hpp"
#include "cstr/version.hpp"

namespace cstr::tooling {

namespace {

Telemetry* g_current = nullptr;

constexpr auto kHealthFileEvery = std::chrono::seconds(1);

/// Reads a participant's EndpointTotals at scrape time, on the exposer's thread.
class EndpointCollectable final : public prometheus::Collectable {
 public:
  explicit EndpointCollectable(std::shared_ptr<const dds::EndpointTotals> t) : totals_(std::move(t)) {}
  std::vector<prometheus::MetricFamily> Collect() const override {
    auto metric = [](const char* kind, double value, bool counter) {
      prometheus::ClientMetric m;
      m.label = {{"kind", kind}};
      (counter ? m.counter.value : m.gauge.value) = value;
      return m;
    };
    prometheus::MetricFamily matched{"cstr_dds_matched_endpoints",
                                     "Remote DDS endpoints matched: readers matched by this process's writers "
                                     "(kind=writer), writers matched by its readers (kind=reader)",
                                     prometheus::MetricType::Gauge,
                                     {metric("writer", static_cast<double>(totals_->writers_matched.load()), false),
                                      metric("reader", static_cast<double>(totals_->readers_matched.load()), false)}};
    prometheus::MetricFamily missed{
        "cstr_dds_deadline_missed_total",
        "DDS deadline misses: offered (a writer of this process did not write in time) and requested (a reader did "
        "not receive in time)",
        prometheus::MetricType::Counter,
        {metric("offered", static_cast<double>(totals_->offered_deadline_missed.load()), true),
         metric("requested", static_cast<double>(totals_->requested_deadline_missed.load()), true)}};
    return {matched, missed};
  }

 private:
  std::shared_ptr<const dds::EndpointTotals> totals_;
};

[[noreturn]] void badMetrics(const std::string& value, const std::string& why) {
  throw ParameterError("metrics = '" + value + "' is invalid" + (why.empty() ? "" : " (" + why + ")") +
                       "; allowed: PORT, :PORT or IPV4:PORT, PORT in 1..65535 (no host = 127.0.0.1)");
}

}  // namespace

void addTelemetryOptions(CLI::App& app, TelemetryOptions& o) {
  app.add_option("--metrics", o.metrics,
                 "Serve Prometheus metrics on http://ADDR:PORT/metrics (PORT alone or :PORT = 127.0.0.1:PORT; "
                 "default: off)");
  app.add_option("--health-file", o.health_file,
                 "Rewrite FILE with a timestamp every second from the loop thread (a container health check tests "
                 "its age; docs/operations.md, \"Health\")");
}

std::string metricsListenAddress(const std::string& value) {
  // IPv4 only: Debian's civetweb (under prometheus-cpp) is built without IPv6 and refuses [::1]:P.
  if (!value.empty() && value.front() == '[') badMetrics(value, "IPv6 addresses are not supported by civetweb here");
  const auto colon = value.rfind(':');
  std::string host = colon == std::string::npos ? "" : value.substr(0, colon);
  const std::string port = colon == std::string::npos ? value : value.substr(colon + 1);
  if (host.empty()) host = "127.0.0.1";
  in_addr a4{};
  if (inet_pton(AF_INET, host.c_str(), &a4) != 1) badMetrics(value, "'" + host + "' is not an IPv4 address");
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
    badMetrics(value, "'" + port + "' is not a port number");
  const int p = std::stoi(port);
  if (p < 1 || p > 65535) badMetrics(value, "port " + port + " is out of range");
  return host + ":" + std::to_string(p);
}

StateGauge::StateGauge(prometheus::Family<prometheus::Gauge>& family, const prometheus::Labels& labels,
                       const std::vector<std::string>& states, const std::string& state_label, std::size_t initial) {
  for (const auto& s : states) {
    prometheus::Labels l = labels;
    l[state_label] = s;
    gauges_.push_back(&family.Add(l));
  }
  current_ = initial;
  gauges_.at(current_)->Set(1.0);
}

void StateGauge::set(std::size_t state) noexcept {
  if (state == current_ || state >= gauges_.size()) return;
  gauges_[current_]->Set(0.0);
  gauges_[state]->Set(1.0);
  current_ = state;
}

Telemetry::Telemetry(const TelemetryOptions& o, std::string service)
    : service_(std::move(service)), registry_(std::make_shared<prometheus::Registry>()), health_file_(o.health_file) {
  // Parsed before anything binds: a bad value is exit code 2, whatever else is wrong.
  const std::string listen = o.metrics.empty() ? "" : metricsListenAddress(o.metrics);
  if (!health_file_.empty()) health_tmp_ = health_file_ + ".tmp";
  notify_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  uint64_t usec = 0;
  // Not unset: a service restarted in-process (tests) finds it again. WATCHDOG_PID, when set,
  // must be ours (sd_watchdog_enabled checks it).
  if (notify_ && sd_watchdog_enabled(0, &usec) > 0 && usec > 0)
    watchdog_interval_ = std::chrono::microseconds(usec / 2);
  beat_every_ = std::chrono::steady_clock::duration::max();
  if (watchdog_interval_.count() > 0) beat_every_ = watchdog_interval_;
  if (!health_file_.empty() && beat_every_ > kHealthFileEvery) beat_every_ = kHealthFileEvery;
  next_beat_ = std::chrono::steady_clock::time_point::min();
  gauge("cstr_service_info", "The service and its version (always 1)", {{"service", service_}, {"version", kVersion}})
      .Set(1.0);
  if (!listen.empty()) {
    try {
      exposer_ = std::make_unique<prometheus::Exposer>(listen, 1);
    } catch (const std::exception& e) {
      throw std::runtime_error("metrics = '" + o.metrics + "': cannot listen on " + listen + " (" + e.what() +
                               "; is the port in use?)");
    }
    exposer_->RegisterCollectable(registry_);
    spdlog::info("{}: metrics on http://{}/metrics", service_, listen);
  }
  if (watchdog_interval_.count() > 0)
    spdlog::info("{}: systemd watchdog, a ping every {} ms from the loop thread", service_,
                 watchdog_interval_.count() / 1000);
  // Last, once nothing can throw. The newest one is the process's: a quiet one made by an early
  // telemetry() call gives way.
  previous_ = g_current;
  g_current = this;
}

Telemetry::~Telemetry() {
  if (ready_sent_) sd_notify(0, "STOPPING=1");
  if (g_current == this) g_current = previous_;
}

prometheus::Counter& Telemetry::counter(const std::string& name, const std::string& help,
                                        const prometheus::Labels& labels) {
  return prometheus::BuildCounter().Name(name).Help(help).Register(*registry_).Add(labels);
}

prometheus::Gauge& Telemetry::gauge(const std::string& name, const std::string& help,
                                    const prometheus::Labels& labels) {
  return gaugeFamily(name, help).Add(labels);
}

prometheus::Family<prometheus::Gauge>& Telemetry::gaugeFamily(const std::string& name, const std::string& help) {
  return prometheus::BuildGauge().Name(name).Help(help).Register(*registry_);
}

prometheus::Histogram& Telemetry::histogram(const std::string& name, const std::string& help,
                                            const prometheus::Histogram::BucketBoundaries& buckets,
                                            const prometheus::Labels& labels) {
  return prometheus::BuildHistogram().Name(name).Help(help).Register(*registry_).Add(labels, buckets);
}

void Telemetry::watchEndpoints(std::shared_ptr<const dds::EndpointTotals> totals) {
  // One participant's series at a time: a second would export every series twice, and a scrape
  // with duplicates is refused whole.
  for (const auto& old : collectables_)
    if (exposer_) exposer_->RemoveCollectable(old);
  collectables_.clear();
  auto c = std::make_shared<EndpointCollectable>(std::move(totals));
  collectables_.push_back(c);
  if (exposer_) exposer_->RegisterCollectable(c);
}

void Telemetry::beat(std::chrono::steady_clock::time_point now) noexcept {
  if (!ready_sent_) {
    ready_sent_ = true;
    if (notify_) sd_notify(0, "READY=1");
  }
  if (watchdog_interval_.count() > 0) sd_notify(0, "WATCHDOG=1");
  if (!health_file_.empty()) writeHealthFile();
  next_beat_ = beat_every_ == std::chrono::steady_clock::duration::max() ? std::chrono::steady_clock::time_point::max()
                                                                         : now + beat_every_;
}

void Telemetry::writeHealthFile() noexcept {
  // Written aside and renamed: a health check never reads a half-written file.
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  char text[96];
  const int n = std::snprintf(text, sizeof text, "%lld.%03ld pid %d\n", static_cast<long long>(ts.tv_sec),
                              ts.tv_nsec / 1'000'000, static_cast<int>(getpid()));
  const int fd = ::open(health_tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  bool ok = fd >= 0 && ::write(fd, text, static_cast<size_t>(n)) == n;
  if (fd >= 0) ok = ::close(fd) == 0 && ok;
  ok = ok && ::rename(health_tmp_.c_str(), health_file_.c_str()) == 0;
  // Once, then every 60th failure: a full disk must not flood the log from the loop thread.
  if (!ok && health_write_errors_++ % 60 == 0)
    spdlog::warn("{}: cannot write health file '{}'", service_, health_file_);
}

Telemetry& telemetry() {
  if (g_current != nullptr) return *g_current;
  static Telemetry quiet(TelemetryOptions{}, "cstr");
  return quiet;
}

}  // namespace cstr::tooling
