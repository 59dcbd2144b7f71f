// The default deployment on a busy host (docs/reliability.md, "Load"): with busy-loop hogs on
// every core, nobody fails, so the loop must not change hands, hold fail-safe or raise an alarm;
// and a killed controller must still be replaced within a few samples.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "harness.hpp"
#include "probe.hpp"

using namespace std::chrono_literals;
using cstr::test::Probe;
using cstr::test::Process;

namespace {

class Load : public cstr::test::ServiceFixture {
 protected:
  // The services exactly as the README starts them: default options only.
  std::vector<std::string> common(std::vector<std::string> extra) const { return on(domain_, std::move(extra)); }
};

size_t count(const std::vector<cstr::msg::Event>& events, size_t from, const std::string& prefix) {
  size_t n = 0;
  for (size_t i = from; i < events.size(); ++i) n += events[i].code().rfind(prefix, 0) == 0;
  return n;
}

std::string list(const std::vector<cstr::msg::Event>& events, size_t from) {
  std::string s;
  for (size_t i = from; i < events.size(); ++i)
    if (events[i].severity() >= cstr::msg::SEVERITY_WARNING) s += events[i].code() + ": " + events[i].text() + "\n";
  return s;
}

}  // namespace

TEST_F(Load, DefaultDeploymentHoldsTheLoopOnABusyHostAndStillFailsOverFast) {
  const int hogs = 4 * static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
  Probe probe(domain_);
  Process plant("cstr-plant", common({"--setpoint", "1.15"}));
  Process pid("cstr-controller", common({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  Process hybrid("cstr-controller", common({"--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", "--set",
                                            "switching=sat", "--set", "phi=0.5"}));
  Process supervisor("cstr-supervisor", common({"--initial-controller", "pid"}));
  auto applied = [&](const std::string& who) {
    cstr::msg::Measurement m;
    return probe.lastMeasurement(m) && m.applied_controller() == who && m.mode() == cstr::msg::PLANT_NORMAL;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.countEvents("controller.selected") > 0 && applied("pid"); }, 30s))
      << supervisor.log();
  // Settled: the supervisor's start-up alarms (if any) are behind us.
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > 300; }, 20s));

  cstr::test::HostLoad load(hogs);
  const size_t events_from = probe.eventCount();
  const size_t samples_from = probe.measurements().size();
  // 20 s of plant time under the hogs (wall time: the plant's model time pauses if the host stalls).
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > samples_from + 2000; }, 60s));
  const auto held = probe.events();
  const auto ms = probe.measurements();
  size_t failsafe = 0, not_pid = 0;
  for (size_t i = samples_from; i < ms.size(); ++i) {
    failsafe += ms[i].mode() == cstr::msg::PLANT_FAILSAFE;
    not_pid += ms[i].applied_controller() != "pid";
  }
  std::printf("load: %d hogs, %zu samples: %zu hand-overs, %zu fail-safe samples, %zu alarms raised\n", hogs,
              ms.size() - samples_from, count(held, events_from, "controller.changed"), failsafe,
              count(held, events_from, "alarm.raised"));
  EXPECT_EQ(count(held, events_from, "controller.changed"), 0u) << list(held, events_from);
  EXPECT_EQ(not_pid, 0u);
  EXPECT_EQ(failsafe, 0u) << list(held, events_from);
  EXPECT_EQ(count(held, events_from, "failsafe.enter"), 0u) << list(held, events_from);
  EXPECT_EQ(count(held, events_from, "alarm.raised"), 0u) << list(held, events_from);

  // Under the same load, kill -9 the controller in charge: the standby answers, so the plant
  // hands over after 2 unanswered samples (the default --handover-samples).
  uint64_t last_seq = 0;
  {
    cstr::msg::Measurement m;
    ASSERT_TRUE(probe.lastMeasurement(m));
    last_seq = m.seq();
  }
  pid.kill9();
  ASSERT_TRUE(cstr::test::waitFor([&] { return applied("hybrid"); }, 10s)) << plant.log();
  const auto after = probe.measurements();
  // The last sample that applied a new pid command (held ones repeat its answers_seq), and the
  // first under the hybrid.
  uint64_t last_pid = 0, last_pid_answer = 0, first_hybrid = 0;
  for (const auto& m : after) {
    if (m.applied_controller() == "pid" && m.applied_command_seq() > last_pid_answer) {
      last_pid = m.seq();
      last_pid_answer = m.applied_command_seq();
    }
    if (m.applied_controller() == "hybrid" && m.seq() > last_seq && first_hybrid == 0) first_hybrid = m.seq();
  }
  ASSERT_GT(first_hybrid, last_pid);
  size_t failover_failsafe = 0;
  double bump = 0.0;
  for (size_t i = 1; i < after.size(); ++i)
    if (after[i].seq() > last_pid && after[i].seq() <= first_hybrid) {
      failover_failsafe += after[i].mode() == cstr::msg::PLANT_FAILSAFE;
      if (after[i].seq() == first_hybrid) bump = after[i].u_applied() - after[i - 1].u_applied();
    }
  std::printf("load: failover %llu samples after pid's last new command (%zu in fail-safe), bump %.2e 1/min\n",
              static_cast<unsigned long long>(first_hybrid - last_pid), failover_failsafe, bump);
  // The hand-over sample is the 3rd unanswered one, or the 4th when the standby's first command
  // arrives one sample after the owner's lease ran out; 5 periods is the bound we promise.
  EXPECT_LE(first_hybrid - last_pid, 5u);
  EXPECT_LE(failover_failsafe, 1u);
  EXPECT_LT(std::abs(bump), 0.05);
  // The supervisor saw it as an operator should: a failover and a latched active.dead alarm.
  EXPECT_TRUE(cstr::test::waitFor([&] { return probe.countEvents("failover") > 0; }, 10s)) << supervisor.log();
  EXPECT_TRUE(cstr::test::waitFor(
      [&] {
        for (const auto& e : probe.events())
          if (e.code() == "alarm.raised" && e.text().rfind("active.dead", 0) == 0) return true;
        return false;
      },
      10s))
      << supervisor.log();
}
