// cstr-wakeup-probe: a cyclictest-style wake-up latency probe (docs/reliability.md, "Load").
// Sleeps to absolute deadlines one period apart, as the plant's tick does, and reports how late
// each wake-up came, under the same scheduling options the services take.
#include <spdlog/spdlog.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <vector>

#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"

namespace {
// Nanoseconds this thread has waited on a run queue (the second field of /proc/self/schedstat):
// what the guest's scheduler cost it. Lateness beyond that was spent outside it.
double runQueueWaitNs() {
  std::ifstream f("/proc/thread-self/schedstat");
  double on_cpu = 0.0, waited = 0.0;
  f >> on_cpu >> waited;
  return waited;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-wakeup-probe: wake-up latency of a periodic thread (cyclictest-style)", "cstr-wakeup-probe"};
  std::string log_level = "info";
  cstr::tooling::addCommonOptions(app, log_level);
  cstr::tooling::SchedulingOptions sched;
  cstr::tooling::addSchedulingOptions(app, sched);
  double period_ms = 10.0;
  double seconds = 30.0;
  bool json = false;
  app.add_option("--period-ms", period_ms, "Wake-up period [ms]")
      ->check(CLI::Range(0.1, 1000.0))
      ->capture_default_str();
  app.add_option("--seconds", seconds, "How long to probe [s]")->check(CLI::Range(0.1, 86400.0))->capture_default_str();
  app.add_flag("--json", json, "Print the figures as one JSON object");
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-wakeup-probe", log_level);
    const auto outcome = cstr::tooling::applyScheduling(sched, "cstr-wakeup-probe");
    const long period_ns = static_cast<long>(period_ms * 1e6);
    const auto n = static_cast<size_t>(seconds * 1e3 / period_ms);
    std::vector<double> late_us;
    late_us.reserve(n);
    const double waited_before = runQueueWaitNs();
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (size_t i = 0; i < n; ++i) {
      next.tv_nsec += period_ns;
      while (next.tv_nsec >= 1'000'000'000L) {
        next.tv_nsec -= 1'000'000'000L;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      late_us.push_back(static_cast<double>(now.tv_sec - next.tv_sec) * 1e6 +
                        static_cast<double>(now.tv_nsec - next.tv_nsec) * 1e-3);
    }
    const double waited_ms = (runQueueWaitNs() - waited_before) * 1e-6;
    std::vector<double> s = late_us;
    std::sort(s.begin(), s.end());
    auto q = [&](double f) {
      return s[std::min(s.size() - 1, static_cast<size_t>(f * static_cast<double>(s.size())))];
    };
    const auto over = [&](double limit_us) {
      return std::count_if(s.begin(), s.end(), [&](double v) { return v > limit_us; });
    };
    if (json)
      std::printf(
          "{\"realtime\": %s, \"wakeups\": %zu, \"p50_us\": %.1f, \"p99_us\": %.1f, \"p999_us\": %.1f, \"max_us\": %.1f, "
          "\"over_1_period\": %ld, \"over_2_periods\": %ld, \"runqueue_wait_ms_per_s\": %.3f}\n",
          outcome.realtime ? "true" : "false", s.size(), q(0.5), q(0.99), q(0.999), s.back(), over(period_ms * 1e3),
          over(2 * period_ms * 1e3), waited_ms / seconds);
    else
      std::printf(
          "%zu wake-ups every %.1f ms (%s): late p50 %.1f us, p99 %.1f, p99.9 %.1f, max %.1f; "
          "%ld later than one period, %ld later than two; run-queue wait %.3f ms/s\n",
          s.size(), period_ms, outcome.summary().c_str(), q(0.5), q(0.99), q(0.999), s.back(), over(period_ms * 1e3),
          over(2 * period_ms * 1e3), waited_ms / seconds);
    return 0;
  });
}
