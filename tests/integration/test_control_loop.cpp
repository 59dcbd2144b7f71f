// The control loop over DDS with real processes: lock-step equals the in-process simulation,
// failover by ownership, fail-safe and recovery, and rogue commands that never reach the reactor.
#include <gtest/gtest.h>

#include <cmath>

#include "cstr/closed_loop.hpp"
#include "cstr/controller_factory.hpp"
#include "harness.hpp"
#include "probe.hpp"

using namespace std::chrono_literals;
using cstr::test::Probe;
using cstr::test::Process;

namespace {

class ControlLoop : public cstr::test::ServiceFixture {};

// Samples of the probe with consecutive sequence numbers from the first one seen.
bool sequenceUnbroken(const std::vector<cstr::msg::Measurement>& ms, uint64_t& first_gap) {
  for (size_t i = 1; i < ms.size(); ++i)
    if (ms[i].seq() != ms[i - 1].seq() + 1) {
      first_gap = ms[i - 1].seq();
      return false;
    }
  return true;
}

}  // namespace

TEST_F(ControlLoop, LockStepReproducesInProcessSimulation) {
  Probe probe(domain_);
  Process controller("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  // Two measurement readers: the controller and this test's probe (the whole run takes ~0.1 s).
  Process plant("cstr-plant", args({"--lockstep", "--lockstep-timeout", "60", "--lockstep-readers", "2", "--setpoint",
                                    "1.2", "--duration", "3"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() >= 301; }, 90s)) << plant.log();
  EXPECT_EQ(plant.wait(20s), 0) << plant.log();

  // The same loop in-process: same controller config, same plant, same order of operations.
  cstr::ControllerConfig cfg;
  cfg.algorithm = cstr::Algorithm::Pid;
  auto ctrl = cstr::makeController(cfg);
  cstr::VanDeVusseParams p;
  cstr::NonlinearReactorPlant reactor(p, cstr::steadyState(p, p.d_s, p.caf_s));
  cstr::ClosedLoopSpec spec;
  spec.dt = 0.01;
  spec.t_end = 3.0;
  spec.setpoint = {1.2, 1.2, 0.0};
  spec.caf = {p.caf_s, p.caf_s, 0.0};
  spec.u_initial = p.d_s;
  const auto sim = cstr::runClosedLoop(reactor, *ctrl, spec);

  auto ms = probe.measurements();
  // Lock-step may republish a sample while discovery settles; keep the first of each seq.
  std::vector<cstr::msg::Measurement> unique;
  for (const auto& m : ms)
    if (unique.empty() || m.seq() > unique.back().seq()) unique.push_back(m);
  ASSERT_GE(unique.size(), 301u);
  ASSERT_EQ(unique.front().seq(), 0u);
  double worst = 0.0;
  for (size_t k = 1; k <= 300; ++k) {
    ASSERT_EQ(unique[k].seq(), k);
    worst = std::max(worst, std::abs(unique[k].c_b() - sim[k].y));
    // measurement k reports the input held over [t_(k-1), t_k], i.e. the simulation's u_(k-1)
    EXPECT_NEAR(unique[k].u_applied(), sim[k - 1].u, 1e-9) << "sample " << k;
  }
  EXPECT_LT(worst, 1e-9) << "largest |C_B(DDS) - C_B(in-process)|";
  // The loop really moved: C_B approached the setpoint.
  EXPECT_GT(unique[300].c_b(), 1.15);
}

// The plant's actuator slew limit (--max-slew): the PID's answer to a setpoint step 1.117 -> 1.2
// asks for a first step of 0.017 1/min (its proportional part; no derivative kick); the plant
// moves D by at most 0.005 per sample, and says so.
TEST_F(ControlLoop, SlewLimitBoundsEveryChangeOfTheInputAndIsAlarmed) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--max-slew", "0.005"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  auto samplesUnderPid = [&] {
    size_t n = 0;
    for (const auto& m : probe.measurements()) n += m.applied_controller() == "pid";
    return n;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return samplesUnderPid() >= 50; }, 30s)) << plant.log();
  cstr::dds::Writer<cstr::msg::Setpoint> setpoint(probe.participant(), cstr::dds::topic::kSetpoint, "state_writer");
  ASSERT_TRUE(setpoint.waitForMatched(1, 10s));
  cstr::msg::Setpoint sp;
  sp.loop_id("R1");
  sp.value(1.2);
  sp.requested_by("test");
  setpoint.write(sp);
  const size_t before = probe.measurements().size();
  ASSERT_TRUE(cstr::test::waitFor(
      [&] { return probe.countEvents("command.slew_limited") >= 1 && probe.measurements().size() > before + 200; },
      20s))
      << plant.log();
  double largest = 0.0;
  size_t at_limit = 0;
  const auto ms = probe.measurements();
  for (size_t i = 1; i < ms.size(); ++i) {
    const double step = std::abs(ms[i].u_applied() - ms[i - 1].u_applied());
    largest = std::max(largest, step);
    at_limit += step > 0.005 - 1e-12;
  }
  EXPECT_LE(largest, 0.005 + 1e-12);
  EXPECT_GE(at_limit, 1u) << "the limit never bit: the test proves nothing";
  for (const auto& e : probe.events())
    if (e.code() == "command.slew_limited") {
      EXPECT_EQ(e.severity(), cstr::msg::SEVERITY_ALARM);
      EXPECT_NE(e.text().find("is more than 0.005"), std::string::npos) << e.text();
      // What the PID asked for (the event's value): its first step on the setpoint, 0.017 1/min
      // (no derivative kick any more: the derivative acts on the measurement), beyond the limit.
      EXPECT_GT(e.value(), 0.5714 + 0.005) << e.text();
    }
  std::printf("slew limit 0.005: %zu samples at the limit, largest |dD| %.6f 1/min\n", at_limit, largest);
}

TEST_F(ControlLoop, ActiveControllerKilledStandbyTakesOverByOwnership) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  Process hybrid("cstr-controller", args({"--id", "hybrid", "--algorithm", "hybrid", "--priority", "5", "--set",
                                          "switching=sat", "--set", "phi=0.5"}));
  auto applied = [&](const std::string& who) {
    cstr::msg::Measurement m;
    return probe.lastMeasurement(m) && m.applied_controller() == who;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return applied("pid"); }, 30s)) << plant.log();
  // Let the hybrid see a good number of samples in standby.
  const auto before = probe.measurements().size();
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > before + 100; }, 20s));
  const int64_t killed_ns = cstr::dds::wallNowNs();
  pid.kill9();
  ASSERT_TRUE(cstr::test::waitFor([&] { return applied("hybrid"); }, 10s)) << plant.log();
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > before + 250; }, 20s));

  const auto ms = probe.measurements();
  uint64_t gap = 0;
  EXPECT_TRUE(sequenceUnbroken(ms, gap)) << "plant sample sequence broke after " << gap;
  // Find the hand-over: last sample under pid, first under hybrid.
  // The hybrid may also have driven the first samples, before the plant had matched the pid's
  // writer (the only live writer owns the instance), so look only after the pid's last sample.
  size_t last_pid = 0, first_hybrid = 0;
  for (size_t i = 0; i < ms.size(); ++i)
    if (ms[i].applied_controller() == "pid") last_pid = i;
  for (size_t i = last_pid + 1; i < ms.size() && first_hybrid == 0; ++i)
    if (ms[i].applied_controller() == "hybrid") first_hybrid = i;
  ASSERT_GT(first_hybrid, last_pid);
  ASSERT_GT(ms[last_pid].wall_time_ns(), killed_ns - 1'000'000'000) << "pid's last sample long before the kill";
  // From kill -9 to the first sample integrated under the standby's command.
  const double takeover_ms = static_cast<double>(ms[first_hybrid].wall_time_ns() - killed_ns) / 1e6;
  const double bump = ms[first_hybrid].u_applied() - ms[first_hybrid - 1].u_applied();
  std::printf("failover: %.1f ms from kill -9 to the first sample under hybrid, bump %.6f 1/min\n", takeover_ms, bump);
  // Target 3 periods (30 ms); on a loaded 2-core CI machine allow 20 periods.
  EXPECT_LT(takeover_ms, 200.0);
  // No bump beyond the fail-safe hold: the standby continued from the input in force.
  EXPECT_LT(std::abs(bump), 0.05);
  EXPECT_GE(probe.countEvents("controller.changed"), 1u);
}

TEST_F(ControlLoop, NoControllerFailSafeThenRecovery) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  auto mode = [&](cstr::msg::PlantMode want) {
    cstr::msg::Measurement m;
    return probe.lastMeasurement(m) && m.mode() == want;
  };
  {
    Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return mode(cstr::msg::PLANT_NORMAL); }, 30s)) << plant.log();
    const auto n = probe.measurements().size();
    ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > n + 100; }, 20s));
    pid.kill9();
  }
  ASSERT_TRUE(cstr::test::waitFor([&] { return mode(cstr::msg::PLANT_FAILSAFE); }, 5s)) << plant.log();
  EXPECT_TRUE(cstr::test::waitFor([&] { return probe.countEvents("failsafe.enter") >= 1; }, 5s));
  // Fail-safe holds the last input: constant while no controller lives.
  const auto n = probe.measurements().size();
  ASSERT_TRUE(cstr::test::waitFor([&] { return probe.measurements().size() > n + 50; }, 10s));
  auto ms = probe.measurements();
  const double held = ms.back().u_applied();
  for (size_t i = ms.size() - 40; i < ms.size(); ++i) EXPECT_EQ(ms[i].u_applied(), held);

  Process hybrid("cstr-controller",
                 args({"--id", "hybrid", "--algorithm", "hybrid", "--set", "switching=sat", "--set", "phi=0.5"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return mode(cstr::msg::PLANT_NORMAL); }, 30s)) << plant.log();
  EXPECT_TRUE(cstr::test::waitFor([&] { return probe.countEvents("failsafe.exit") >= 1; }, 5s));
  ms = probe.measurements();
  for (size_t i = 1; i < ms.size(); ++i) {
    if (ms[i - 1].mode() == cstr::msg::PLANT_FAILSAFE && ms[i].mode() == cstr::msg::PLANT_NORMAL) {
      // Resume without a jump: the new controller started from the held input.
      EXPECT_LT(std::abs(ms[i].u_applied() - ms[i - 1].u_applied()), 0.05);
    }
  }
  uint64_t gap = 0;
  EXPECT_TRUE(sequenceUnbroken(ms, gap)) << "gap after " << gap;
}

TEST_F(ControlLoop, RogueCommandsNeverReachTheReactor) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        cstr::msg::Measurement m;
        return probe.lastMeasurement(m) && m.applied_controller() == "pid";
      },
      30s));
  // A rogue writer stronger than any controller.
  cstr::dds::Writer<cstr::msg::Command> rogue(probe.participant(), cstr::dds::topic::kCommand, "command_writer",
                                              cstr::dds::EndpointQos{.strength = 5000});
  ASSERT_TRUE(rogue.waitForMatched(1, 10000ms));
  const double bad[] = {std::nan(""), INFINITY, -INFINITY, -1.0, 50.0};
  cstr::msg::Measurement m;
  for (int burst = 0; burst < 20; ++burst) {
    for (double u : bad) {
      ASSERT_TRUE(probe.lastMeasurement(m));
      cstr::msg::Command c;
      c.loop_id("R1");
      c.controller_id("rogue");
      c.u(u);
      c.answers_seq(m.seq());
      rogue.write(c);
    }
    cstr::msg::Command stale;  // plausible value, but answers sample 0
    stale.loop_id("R1");
    stale.controller_id("rogue");
    stale.u(1.0);
    stale.answers_seq(0);
    rogue.write(stale);
    cstr::msg::Command foreign;  // for a loop this plant does not host
    foreign.loop_id("R9");
    foreign.controller_id("rogue");
    foreign.u(1.0);
    rogue.write(foreign);
    std::this_thread::sleep_for(5ms);  // pacing of the burst, not a synchronisation
  }
  // A kind the plant reported just before the burst is reported again only when one more comes.
  auto reportedAfterMore = [&](const std::string& code, double u, uint64_t answers, const std::string& loop,
                               size_t from) {
    return probe.sendUntilReported(code, from, [&] {
      cstr::msg::Command c;
      c.loop_id(loop);
      c.controller_id("rogue");
      c.u(u);
      c.answers_seq(answers);
      rogue.write(c);
    }) > 0;
  };
  ASSERT_TRUE(probe.lastMeasurement(m));
  ASSERT_TRUE(reportedAfterMore("command.refused.not-finite", std::nan(""), m.seq(), "R1", probe.eventCount()));
  ASSERT_TRUE(reportedAfterMore("command.refused.out-of-range", 50.0, m.seq(), "R1", probe.eventCount()));
  ASSERT_TRUE(reportedAfterMore("command.refused.stale", 1.0, 0, "R1", probe.eventCount()));
  // A foreign loop id is told once, not rate-limited: its report may have come with the burst.
  ASSERT_TRUE(reportedAfterMore("command.refused.wrong-loop", 1.0, m.seq(), "R9", 0));
  for (const auto& x : probe.measurements()) {
    ASSERT_NE(x.applied_controller(), "rogue") << "sample " << x.seq();
    ASSERT_TRUE(std::isfinite(x.u_applied()));
    ASSERT_GE(x.u_applied(), 0.0);
    ASSERT_LE(x.u_applied(), 5.0);
  }
}
