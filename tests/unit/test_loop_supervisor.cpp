// LoopSupervisor: the supervisor's decisions for one loop, with time advanced by hand. Before,
// these cases were covered only by fault tests that start and kill processes.
#include "cstr/loop_supervisor.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kPeriod = 0.01;  // the plant's sample period [wall s], as the default 10 ms

std::vector<EpochDecision> epochs(const SupervisorActions& a) {
  std::vector<EpochDecision> out;
  for (const auto& x : a)
    if (const auto* d = std::get_if<EpochDecision>(&x)) out.push_back(*d);
  return out;
}

std::vector<SupervisorEvent> events(const SupervisorActions& a, const std::string& code) {
  std::vector<SupervisorEvent> out;
  for (const auto& x : a)
    if (const auto* e = std::get_if<SupervisorEvent>(&x); e != nullptr && e->code == code) out.push_back(*e);
  return out;
}

std::vector<AlarmChange> alarms(const SupervisorActions& a, const std::string& code) {
  std::vector<AlarmChange> out;
  for (const auto& x : a)
    if (const auto* c = std::get_if<AlarmChange>(&x); c != nullptr && c->alarm.code == code) out.push_back(*c);
  return out;
}

void append(SupervisorActions& to, SupervisorActions from) {
  for (auto& x : from) to.push_back(std::move(x));
}

// One loop as cstr-supervisor drives it: controllers refresh their statuses, the plant publishes a
// sample every 10 ms, and every 10 ms the service runs one pass in the order of its run loop.
struct Loop {
  explicit Loop(SupervisorRules rules = {}) : sup("R1", std::move(rules)) { sup.start(0.0); }

  LoopSupervisor sup;
  double t = 0.0;
  uint64_t seq = 0;
  std::map<std::string, ControllerReport> reporting;  // controllers whose statuses keep coming
  std::string applied;                                // whom the plant applies
  PlantMode mode = PlantMode::Starting;
  bool plant_publishes = false;
  std::string refusal_text;
  int64_t last_refusal_ns = 0;
  std::string slew_text;
  int64_t last_slew_ns = 0;
  std::string storage_text;
  int64_t last_storage_ns = 0;
  std::string silence_text;
  int64_t last_silence_ns = 0;
  double u = 1.0;                     // D the plant applies [1/min]
  double caf = 10.0;                  // [mol/L]
  std::function<double(double)> c_b;  // C_B at model time t [min]; unset: on the setpoint 0.9

  SupervisorActions status(const std::string& id, ControlRole role, int32_t strength, uint32_t epoch = 0) {
    reporting[id] = ControllerReport{id, "pid", role, strength, epoch};
    SupervisorActions out;
    if (auto e = sup.onStatus(reporting[id], true, true, t)) out.push_back(*e);
    return out;
  }
  /// The controller's process dies: its status writer loses liveliness.
  void kill(const std::string& id) {
    reporting.erase(id);
    sup.onStatus(ControllerReport{id, "pid", ControlRole::Standby, 0, 0}, false, false, t);
  }
  SupervisorActions sample() {
    ++seq;
    SupervisorActions out;
    const double model_time = static_cast<double>(seq) * 0.01;
    sup.onSample(PlantSample{seq, static_cast<int64_t>(seq) * 10'000'000, mode, applied, u, 0.9, caf, model_time,
                             c_b ? c_b(model_time) : 0.9},
                 t, out);
    return out;
  }
  PassFacts facts() const {
    return PassFacts{0,
                     0,
                     3,
                     static_cast<int64_t>(t * 1e9),
                     last_refusal_ns,
                     refusal_text,
                     last_slew_ns,
                     slew_text,
                     last_storage_ns,
                     storage_text,
                     last_silence_ns,
                     silence_text};
  }
  SupervisorActions pass() {
    SupervisorActions out = sup.updateLiveness(t);
    if (!sup.decided()) {
      if (!sup.readyToDecide(t, facts())) return out;
      append(out, sup.decideAtStart(t, facts()));
    }
    append(out, sup.supervise(t));
    append(out, sup.updateAlarms(t, facts()));
    return out;
  }
  /// Advances `seconds` in 10 ms steps; returns everything decided on the way.
  SupervisorActions run(double seconds) {
    SupervisorActions out;
    const int steps = static_cast<int>(seconds / kPeriod + 0.5);
    for (int i = 0; i < steps; ++i) {
      t += kPeriod;
      for (const auto& [id, r] : reporting) sup.onStatus(r, true, true, t);
      if (plant_publishes) append(out, sample());
      append(out, pass());
    }
    return out;
  }
  /// Start-up as in the demo: pid (priority 10) and hybrid (20) standby, the plant applying the
  /// strongest, and the supervisor's start-up decision made (hybrid, epoch 1).
  void startTwo() {
    status("pid", ControlRole::Standby, 10);
    status("hybrid", ControlRole::Standby, 20);
    plant_publishes = true;
    mode = PlantMode::Normal;
    applied = "hybrid";
    run(1.1);
    reporting["hybrid"].role = ControlRole::Active;
    reporting["hybrid"].epoch = 1;
    reporting["pid"].epoch = 1;
    ASSERT_EQ(sup.active(), "hybrid");
    ASSERT_EQ(sup.epoch(), 1U);
  }
};

TEST(LoopSupervisor, RulesOutOfRangeNameTheField) {
  SupervisorRules r;
  r.stale_status_s = 0.0;
  try {
    LoopSupervisor s("R1", r);
    FAIL() << "accepted stale_status 0";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("stale_status [s] = 0"), std::string::npos) << e.what();
  }
}

TEST(LoopSupervisor, StartUpWaitsForTheSettleTimeThenPutsTheHighestPriorityInCharge) {
  SupervisorRules rules;
  rules.recovery_window_s = 0.2;  // decide early, so the settle time is what holds the choice
  Loop l(rules);
  const auto found = l.status("pid", ControlRole::Standby, 10);
  ASSERT_EQ(events(found, "controller.discovered").size(), 1U);
  EXPECT_EQ(events(found, "controller.discovered")[0].text, "controller 'pid' (pid, standby, epoch 0, strength 10)");
  EXPECT_DOUBLE_EQ(events(found, "controller.discovered")[0].value, 10.0);
  l.plant_publishes = true;
  l.run(0.1);
  l.status("hybrid", ControlRole::Standby, 20);  // starts 100 ms later, with the higher priority
  auto a = l.run(0.15);                          // t = 0.25: decided, but the settle time runs
  ASSERT_TRUE(l.sup.decided());
  ASSERT_EQ(events(a, "supervisor.recovered").size(), 1U);
  const auto recovered = events(a, "supervisor.recovered")[0];
  EXPECT_EQ(
      recovered.text.rfind("no active controller; setpoint 0.9 mol/L and C_Af 10 mol/L from the plant at sample ", 0),
      0U)
      << recovered.text;
  EXPECT_NE(recovered.text.find("controllers: hybrid (standby), pid (standby); 3 event(s)"), std::string::npos)
      << recovered.text;
  EXPECT_TRUE(epochs(a).empty());
  a = l.run(0.24);  // t = 0.49: still within 0.5 s of the first controller
  EXPECT_TRUE(epochs(a).empty());
  a = l.run(0.02);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "hybrid");
  EXPECT_EQ(e[0].epoch, 1U);
  EXPECT_EQ(e[0].by, "supervisor");
  EXPECT_EQ(e[0].reason, "startup");
  ASSERT_EQ(events(a, "controller.selected").size(), 1U);
  EXPECT_EQ(events(a, "controller.selected")[0].text, "'hybrid' put in charge at start-up (epoch 1, strongest alive)");
  EXPECT_TRUE(epochs(l.run(1.0)).empty());  // decided once
}

TEST(LoopSupervisor, StartUpOnATieOfPrioritiesTakesTheFirstDiscovered) {
  Loop l;
  l.status("smc", ControlRole::Standby, 15);
  l.status("imc", ControlRole::Standby, 15);
  const auto e = epochs(l.run(1.05));
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "smc");  // not the first in id order ("imc")
}

TEST(LoopSupervisor, InitialControllerIsPutInChargeOverPriorityAndWaitedFor) {
  SupervisorRules rules;
  rules.initial_controller = "pid";
  Loop l(rules);
  l.status("hybrid", ControlRole::Standby, 20);
  auto a = l.run(2.0);  // pid is not there yet: nobody is put in charge, not even the strongest
  EXPECT_TRUE(l.sup.decided());
  EXPECT_TRUE(epochs(a).empty());
  l.status("pid", ControlRole::Standby, 10);
  a = l.run(0.01);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(e[0].epoch, 1U);
  EXPECT_EQ(events(a, "controller.selected")[0].text,
            "'pid' put in charge at start-up (epoch 1, --initial-controller)");
}

TEST(LoopSupervisor, AControllerBuiltToFailIsNeverChosenAndAnActiveOneInFaultRaisesActiveFault) {
  Loop l;
  l.status("faulty", ControlRole::Fault, 90);  // the highest priority, but it reports ROLE_FAULT
  l.status("pid", ControlRole::Standby, 10);
  auto e = epochs(l.run(1.05));
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(l.sup.strongestAlive()->report.id, "pid");
  // The only other controller is in fault: nobody could take over, so redundancy is lost.
  l.reporting["pid"].role = ControlRole::Active;
  l.reporting["pid"].epoch = 1;
  auto a = l.run(1.02);
  ASSERT_EQ(alarms(a, "redundancy.lost").size(), 1U);
  // Now the active one fails (its law threw): the alarm the service raises for it.
  l.reporting["pid"].role = ControlRole::Fault;
  a = l.run(0.01);
  const auto fault = alarms(a, "active.fault");
  ASSERT_EQ(fault.size(), 1U);
  EXPECT_EQ(fault[0].kind, AlarmChange::Kind::Raised);
  EXPECT_EQ(fault[0].alarm.text, "active controller 'pid' reports a fault");
  EXPECT_EQ(fault[0].alarm.severity, static_cast<int>(EventSeverity::Alarm));
  EXPECT_TRUE(l.sup.alarms().active("active.fault"));
  EXPECT_EQ(l.sup.strongestAlive(), nullptr);  // nobody left to fail over to
  EXPECT_EQ(l.sup.knownControllers(), "faulty (fault), pid (fault)");
}

TEST(LoopSupervisor, FailoverConfirmsTheStandbyThePlantAlreadyAppliesWithANewEpoch) {
  Loop l;
  l.startTwo();
  l.run(0.5);
  l.kill("hybrid");
  auto a = l.run(0.01);
  const auto lost = events(a, "controller.lost");
  ASSERT_EQ(lost.size(), 1U);
  EXPECT_EQ(lost[0].text, "controller 'hybrid' lost: its status writer lost liveliness (it is the active controller)");
  ASSERT_EQ(alarms(a, "active.dead").size(), 1U);
  EXPECT_EQ(alarms(a, "active.dead")[0].kind, AlarmChange::Kind::Raised);
  EXPECT_EQ(alarms(a, "active.dead")[0].alarm.text, "active controller 'hybrid' is dead");
  EXPECT_TRUE(epochs(a).empty()) << "failed over while the plant still applies hybrid's last command";
  // The plant holds hybrid's last command for a few samples, then its arbiter hands over to pid.
  l.applied = "pid";
  const uint64_t took_over = l.seq + 1;
  a = l.run(0.01);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(e[0].epoch, 2U);
  EXPECT_EQ(e[0].reason, "failover");
  EXPECT_EQ(e[0].lost, "hybrid");
  const auto f = events(a, "failover");
  ASSERT_EQ(f.size(), 1U);
  EXPECT_EQ(f[0].severity, EventSeverity::Alarm);
  EXPECT_EQ(f[0].text,
            "active controller 'hybrid' lost; 'pid' took over at sample " + std::to_string(took_over) + "; epoch 2");
  EXPECT_DOUBLE_EQ(f[0].value, 2.0);
  EXPECT_EQ(f[0].sample, took_over);
  // The loop is in charge again, but hybrid is still gone: the alarm stands active, saying what
  // happened, until hybrid is back (and then until an operator acknowledges it).
  const Alarm* dead = l.sup.alarms().find("active.dead");
  ASSERT_NE(dead, nullptr);
  EXPECT_TRUE(dead->active);
  EXPECT_FALSE(dead->acknowledged);
  EXPECT_EQ(dead->text, "active controller 'hybrid' was lost; 'pid' took over at sample " + std::to_string(took_over) +
                            " (epoch 2); it is still dead");
  EXPECT_EQ(l.sup.active(), "pid");
  EXPECT_TRUE(epochs(l.run(2.0)).empty());  // confirmed once
  EXPECT_TRUE(l.sup.alarms().active("active.dead"));
  l.status("hybrid", ControlRole::Standby, 20, 2);  // restarted by an operator
  a = l.run(0.05);
  ASSERT_EQ(alarms(a, "active.dead").size(), 1U);
  EXPECT_EQ(alarms(a, "active.dead")[0].kind, AlarmChange::Kind::Cleared);
  ASSERT_NE(l.sup.alarms().find("active.dead"), nullptr) << "cleared, not yet acknowledged";
}

// Every controller dies; pid comes back first and takes the loop by ownership at its failover
// strength under epoch 1 (which names hybrid); hybrid comes back before the supervisor confirmed
// pid, and is named, alive and "active" too: both active, the plant applying pid for good (seen
// 1 in 5 tries before this rule). The supervisor follows the plant once it lasts follow_plant_s.
TEST(LoopSupervisor, TwoActiveAtOnceTheSupervisorFollowsThePlantWithinTheStatedTime) {
  Loop l;
  l.startTwo();
  l.run(0.5);
  l.kill("hybrid");
  l.kill("pid");
  l.applied = "";
  l.mode = PlantMode::FailSafe;
  l.run(0.5);
  // pid back first, in charge by ownership under epoch 1; hybrid back 10 ms later, named by epoch 1.
  l.status("pid", ControlRole::Active, 1003, 1);
  l.mode = PlantMode::Normal;
  l.applied = "pid";
  l.status("hybrid", ControlRole::Active, 1002, 1);
  auto a = l.run(0.01);
  EXPECT_TRUE(epochs(a).empty()) << "hybrid, the named one, is alive: no failover";
  EXPECT_EQ(l.sup.active(), "hybrid");
  // The alarm first: after failover_grace_s (1 s) it stands.
  a = l.run(1.5);
  EXPECT_TRUE(epochs(a).empty());
  EXPECT_TRUE(l.sup.alarms().active("active.not-applied"));
  // Then, past follow_plant_s (3 s) of it, the supervisor names pid under a new epoch.
  a = l.run(2.0);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(e[0].epoch, 2U);
  EXPECT_EQ(e[0].reason, "followed");
  EXPECT_EQ(e[0].lost, "hybrid");
  const auto f = events(a, "active.followed");
  ASSERT_EQ(f.size(), 1U);
  EXPECT_EQ(f[0].severity, EventSeverity::Alarm);
  EXPECT_NE(f[0].text.find("the plant applied 'pid', not the named 'hybrid', for 30"), std::string::npos) << f[0].text;
  EXPECT_NE(
      f[0].text.find("'pid' confirmed in charge as the plant applies it (epoch 2); cstrctl swap hybrid puts it back"),
      std::string::npos)
      << f[0].text;
  EXPECT_EQ(l.sup.active(), "pid");
  // pid confirms the epoch, hybrid steps down: the disagreement and its alarm are over, and no
  // further decision follows.
  l.reporting["pid"].epoch = 2;
  l.reporting["hybrid"] = ControllerReport{"hybrid", "pid", ControlRole::Standby, 1001, 2};
  a = l.run(2.0);
  EXPECT_TRUE(epochs(a).empty());
  EXPECT_FALSE(l.sup.alarms().active("active.not-applied"));
}

TEST(LoopSupervisor, ActiveDeadAndNoStandbyAppliedWithinTheGraceTheSupervisorPicksOne) {
  SupervisorRules rules;
  Loop l(rules);
  l.startTwo();
  l.status("smc", ControlRole::Standby, 5);
  l.run(0.6);  // past redundancy and settle noise
  l.kill("hybrid");
  l.mode = PlantMode::FailSafe;  // the plant holds its fail-safe input, still naming hybrid
  auto a = l.run(0.01);
  const auto dead_at = l.t;
  EXPECT_EQ(alarms(a, "plant.failsafe").size(), 1U);
  a = l.run(rules.failover_grace_s - 0.02);
  EXPECT_TRUE(epochs(a).empty()) << "failover before the grace period";
  for (int i = 0; i < 4 && epochs(a).empty(); ++i) a = l.run(0.01);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_GT(l.t - dead_at, rules.failover_grace_s);
  EXPECT_LT(l.t - dead_at, rules.failover_grace_s + 0.02);
  EXPECT_EQ(e[0].controller, "pid");  // the strongest alive standby (10 over smc's 5)
  EXPECT_EQ(e[0].epoch, 2U);
  EXPECT_EQ(e[0].reason, "failover");
  const auto f = events(a, "failover");
  ASSERT_EQ(f.size(), 1U);
  EXPECT_EQ(f[0].text,
            "active controller 'hybrid' lost; 'pid' chosen as the strongest alive standby (the plant had "
            "not moved to it); epoch 2");
  EXPECT_EQ(f[0].sample, l.seq);
}

TEST(LoopSupervisor, AStarvedActiveStillAppliedByThePlantIsNotFailedOver) {
  Loop l;
  l.startTwo();
  // hybrid's statuses stop coming (a starved host), but the plant keeps applying it.
  l.reporting.erase("hybrid");
  auto a = l.run(0.6);
  EXPECT_EQ(events(a, "controller.lost").size(), 1U);
  a = l.run(2.0);
  EXPECT_TRUE(epochs(a).empty());
  EXPECT_EQ(l.sup.active(), "hybrid");
}

TEST(LoopSupervisor, EpochsNeverGoBelowTheHighestSeen) {
  Loop l;
  l.startTwo();
  // A peer supervisor's older decision is still in a standby's status: epoch 6.
  l.reporting["pid"].epoch = 6;
  l.run(0.01);
  EXPECT_EQ(l.sup.epochSeen(), 6U);
  EXPECT_EQ(l.sup.epoch(), 1U);
  const auto swap = l.sup.swapTo("pid", "cstrctl-1");
  EXPECT_EQ(swap.epoch, 7U);
  EXPECT_EQ(swap.reason, "swap");
  EXPECT_EQ(swap.by, "cstrctl-1");
  EXPECT_EQ(l.sup.active(), "pid");
  // A lower announcement (our own echoed, or a stale peer) changes nothing.
  EXPECT_FALSE(l.sup.onAnnouncement(EpochDecision{"hybrid", 3, "peer", "swap", {}}));
  EXPECT_EQ(l.sup.epoch(), 7U);
  // A higher one is another supervisor deciding: followed, and said so.
  const auto adopted = l.sup.onAnnouncement(EpochDecision{"hybrid", 9, "peer", "swap", {}});
  ASSERT_TRUE(adopted);
  EXPECT_EQ(adopted->code, "active.adopted");
  EXPECT_EQ(adopted->text, "epoch 9 from 'peer' names 'hybrid' (swap); another supervisor is deciding for this loop");
  EXPECT_EQ(l.sup.active(), "hybrid");
  EXPECT_EQ(l.sup.epoch(), 9U);
  // And a failover after it counts on from there.
  l.reporting["hybrid"].epoch = 9;
  l.reporting["pid"].epoch = 9;
  l.kill("hybrid");
  l.applied = "pid";
  const auto e = epochs(l.run(0.02));
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].epoch, 10U);
}

TEST(LoopSupervisor, AfterARestartTheControllerThePlantAppliesIsResumedUnderItsEpoch) {
  Loop l;
  // A restarted supervisor: the controllers still hold epoch 7; no measurement has arrived yet.
  l.status("pid", ControlRole::Active, 10, 7);
  l.status("hybrid", ControlRole::Standby, 20, 7);
  auto a = l.run(2.0);
  EXPECT_FALSE(l.sup.decided()) << "decided from statuses alone, before the plant showed whom it applies";
  l.plant_publishes = true;
  l.mode = PlantMode::Normal;
  l.applied = "pid";
  a = l.run(0.01);
  ASSERT_TRUE(l.sup.decided());
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");  // not hybrid, though its priority is higher
  EXPECT_EQ(e[0].epoch, 7U);          // resumed, not a new decision
  EXPECT_EQ(e[0].reason, "recovered");
  const auto r = events(a, "supervisor.recovered");
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(
      r[0].text.rfind("active 'pid' epoch 7 from its status (role active, applied by the plant); setpoint 0.9", 0), 0U)
      << r[0].text;
  EXPECT_EQ(r[0].value, 7.0);
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(std::count_if(a.begin(), a.end(), [](const auto& x) { return std::holds_alternative<SetpointTaken>(x); }),
            1);
  EXPECT_TRUE(epochs(l.run(2.0)).empty());
}

TEST(LoopSupervisor, AfterARestartItWaitsForTheStatusOfTheControllerThePlantApplies) {
  Loop l;
  l.status("hybrid", ControlRole::Standby, 20, 7);
  l.plant_publishes = true;
  l.mode = PlantMode::Normal;
  l.applied = "pid";  // pid's status has not arrived yet (slow discovery)
  auto a = l.run(3.0);
  EXPECT_FALSE(l.sup.decided());
  EXPECT_TRUE(epochs(a).empty());
  l.status("pid", ControlRole::Active, 10, 7);
  a = l.run(0.01);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(e[0].epoch, 7U);
}

TEST(LoopSupervisor, AfterARestartWhoseAppliedControllerNeverReportsThePlantsChoiceIsConfirmed) {
  SupervisorRules rules;
  Loop l(rules);
  l.status("hybrid", ControlRole::Standby, 20, 7);
  l.plant_publishes = true;
  l.mode = PlantMode::Normal;
  l.applied = "pid";  // its status never comes (a starved host), its commands do
  auto a = l.run(rules.recovery_wait_s + 0.02);
  ASSERT_TRUE(l.sup.decided());
  ASSERT_TRUE(epochs(a).empty()) << "named someone as soon as it decided";
  EXPECT_EQ(events(a, "supervisor.recovered")[0].text.rfind("no live active controller (highest epoch seen 7)", 0), 0U);
  a = l.run(rules.recovery_wait_s);  // waits recovery_wait_s again after the decision for pid's status
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");  // not the stronger hybrid: the loop stays with its owner
  EXPECT_EQ(e[0].epoch, 8U);
  EXPECT_EQ(e[0].reason, "failover");
  EXPECT_NE(events(a, "failover")[0].text.find("'pid' confirmed, as the plant applies it; epoch 8"), std::string::npos);
}

TEST(LoopSupervisor, RedundancyLostOnlyAfterTheDelay) {
  SupervisorRules rules;
  Loop l(rules);
  l.startTwo();
  auto a = l.run(2.0);
  EXPECT_TRUE(alarms(a, "redundancy.lost").empty());
  l.kill("pid");  // the standby
  a = l.run(rules.redundancy_delay_s - 0.05);
  EXPECT_TRUE(alarms(a, "redundancy.lost").empty()) << "raised before redundancy_delay_s";
  a = l.run(0.1);
  const auto r = alarms(a, "redundancy.lost");
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].kind, AlarmChange::Kind::Raised);
  EXPECT_EQ(r[0].alarm.severity, static_cast<int>(EventSeverity::Warning));
  EXPECT_EQ(r[0].alarm.text, "no standby left for loop R1: if 'hybrid' fails, the plant holds fail-safe");
  // The standby comes back: the condition clears (the alarm awaits acknowledgement).
  l.status("pid", ControlRole::Standby, 10, 1);
  a = l.run(0.01);
  ASSERT_EQ(alarms(a, "redundancy.lost").size(), 1U);
  EXPECT_EQ(alarms(a, "redundancy.lost")[0].kind, AlarmChange::Kind::Cleared);
  EXPECT_EQ(events(a, "controller.alive").size(), 1U);
}

TEST(LoopSupervisor, MeasurementSilenceIsAnAlarmAfterFiftyPeriodsButOurOwnStallIsNot) {
  Loop l;
  l.startTwo();
  EXPECT_NEAR(l.sup.wallPeriod(), kPeriod, 1e-9);
  // The supervisor itself is descheduled for 2 s: one pass after the gap credits at most 50 ms.
  l.t += 2.0;
  for (auto& [id, r] : l.reporting) l.sup.onStatus(r, true, true, l.t);
  auto a = l.pass();
  EXPECT_TRUE(alarms(a, "measurement.silent").empty());
  // The plant goes silent while we keep running every 10 ms: 50 periods = 0.5 s.
  l.plant_publishes = false;
  a = l.run(0.45);
  EXPECT_TRUE(alarms(a, "measurement.silent").empty());
  a = l.run(0.1);
  const auto s = alarms(a, "measurement.silent");
  ASSERT_EQ(s.size(), 1U);
  EXPECT_EQ(s[0].kind, AlarmChange::Kind::Raised);
  EXPECT_EQ(s[0].alarm.sample, l.seq);
  EXPECT_NE(s[0].alarm.text.find(" ms (period 10 ms); last sample " + std::to_string(l.seq)), std::string::npos)
      << s[0].alarm.text;
  l.plant_publishes = true;
  a = l.run(0.01);
  ASSERT_EQ(alarms(a, "measurement.silent").size(), 1U);
  EXPECT_EQ(alarms(a, "measurement.silent")[0].kind, AlarmChange::Kind::Cleared);
}

TEST(LoopSupervisor, DuplicatesAreIgnoredAndAPlantRestartIsReported) {
  Loop l;
  l.startTwo();
  SupervisorActions out;
  EXPECT_EQ(l.sup.onSample(PlantSample{l.seq, 0, PlantMode::Normal, "hybrid", 1.0, 0.9, 10.0}, l.t, out),
            SampleKind::Duplicate);
  EXPECT_TRUE(out.empty());
  const uint64_t before = l.seq;
  EXPECT_EQ(l.sup.onSample(PlantSample{1, 0, PlantMode::Normal, "hybrid", 1.0, 0.9, 10.0}, l.t, out),
            SampleKind::PlantRestarted);
  const auto r = events(out, "plant.restarted");
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].text, "plant sequence went back from " + std::to_string(before) + " to 1");
  EXPECT_EQ(l.sup.appliedSince(), 1U);
}

TEST(LoopSupervisor, AnActiveControllerUnderANewerEpochThanOursIsFollowed) {
  Loop l;
  l.startTwo();
  // A decision we missed (a peer's swap): pid is active under epoch 4.
  l.reporting["pid"].role = ControlRole::Active;
  l.reporting["pid"].epoch = 4;
  l.applied = "pid";
  const auto a = l.run(0.01);
  const auto e = epochs(a);
  ASSERT_EQ(e.size(), 1U);
  EXPECT_EQ(e[0].controller, "pid");
  EXPECT_EQ(e[0].epoch, 4U);
  EXPECT_EQ(e[0].reason, "recovered");
  EXPECT_EQ(events(a, "active.adopted")[0].text,
            "'pid' is in charge under epoch 4, newer than ours (1 naming 'hybrid'); following it");
}

TEST(LoopSupervisor, RefusedCommandsStandForTheHoldTime) {
  SupervisorRules rules;
  Loop l(rules);
  l.startTwo();
  l.last_refusal_ns = static_cast<int64_t>(l.t * 1e9);
  l.refusal_text = "plant: command.refused.not-finite";
  auto a = l.run(0.01);
  ASSERT_EQ(alarms(a, "command.refused").size(), 1U);
  EXPECT_EQ(alarms(a, "command.refused")[0].alarm.text,
            "the plant refuses commands: plant: command.refused.not-finite");
  a = l.run(rules.refusal_hold_s);
  ASSERT_EQ(alarms(a, "command.refused").size(), 1U);
  EXPECT_EQ(alarms(a, "command.refused")[0].kind, AlarmChange::Kind::Cleared);
}

// The loop's own performance and its limits, as standing alarms (issue "The loop protects itself").
std::vector<std::string> standingCodes(const LoopSupervisor& sup) {
  std::vector<std::string> codes;
  for (const auto& a : sup.alarms().standing())
    if (a.active) codes.push_back(a.code);
  return codes;
}

TEST(LoopSupervisor, ASustainedOscillationIsAStandingAlarmThatClears) {
  Loop l;
  l.startTwo();
  l.run(2.0);
  EXPECT_TRUE(standingCodes(l.sup).empty());
  l.c_b = [](double t) { return 0.9 + 0.02 * std::sin(2.0 * M_PI * t / 0.5); };  // a 0.5 min limit cycle
  l.run(8.0);
  EXPECT_TRUE(l.sup.alarms().active("loop.oscillating")) << ::testing::PrintToString(standingCodes(l.sup));
  EXPECT_FALSE(l.sup.alarms().active("loop.deviation"));
  l.c_b = nullptr;
  l.run(8.0);
  EXPECT_FALSE(l.sup.alarms().active("loop.oscillating"));
  ASSERT_NE(l.sup.alarms().find("loop.oscillating"), nullptr) << "cleared, awaiting acknowledgement";
}

TEST(LoopSupervisor, DAtItsLimitForMinutesIsSaturationNotBefore) {
  Loop l;
  l.startTwo();
  l.u = 0.0;
  l.run(4.5);  // model minutes = wall seconds here; PerformanceRules: 5 min at a limit
  EXPECT_FALSE(l.sup.alarms().active("loop.saturated"));
  l.run(1.0);
  EXPECT_TRUE(l.sup.alarms().active("loop.saturated"));
  l.u = 0.5;
  l.run(0.1);
  EXPECT_FALSE(l.sup.alarms().active("loop.saturated"));
}

TEST(LoopSupervisor, AFeedThatMakesTheSetpointUnreachableRaisesItAndTheLoopHoldsTheMaximum) {
  Loop l;
  l.startTwo();
  l.caf = 6.0;  // C_B at most 0.834 mol/L: the setpoint 0.9 is out of reach
  const auto a = l.run(0.05);
  ASSERT_EQ(alarms(a, "setpoint.unreachable").size(), 1U);
  EXPECT_EQ(alarms(a, "setpoint.unreachable")[0].kind, AlarmChange::Kind::Raised);
  const PeakAssessment p = *l.sup.peak();
  EXPECT_TRUE(p.clamped());
  EXPECT_NEAR(p.setpoint, 0.8337, 1e-3);
  EXPECT_NE(alarms(a, "setpoint.unreachable")[0].alarm.text.find("setpoint C_B = 0.9 mol/L is unreachable at C_Af = 6"),
            std::string::npos)
      << alarms(a, "setpoint.unreachable")[0].alarm.text;
  // The loop holds that maximum: no deviation alarm for the gap to the unreachable setpoint.
  l.c_b = [&](double) { return p.setpoint; };
  l.run(8.0);
  EXPECT_FALSE(l.sup.alarms().active("loop.deviation"));
  l.caf = 10.0;
  l.c_b = nullptr;
  l.run(0.05);
  EXPECT_FALSE(l.sup.alarms().active("setpoint.unreachable"));
}

TEST(LoopSupervisor, TheLoopIsJudgedAgainstTheEconomicTargetOfTheLawInCharge) {
  // mpc with max_yield = 1 holds the most product (1.2658 at C_Af = 10) whatever the setpoint
  // (0.9 here): against the setpoint that is a deviation of 0.37 mol/L, against its target none.
  Loop l;
  l.startTwo();
  l.reporting["hybrid"].target_c_b = 1.2658;
  l.c_b = [](double) { return 1.2658; };
  l.run(8.0);  // model minutes = wall seconds here; far past the deviation's hold
  EXPECT_FALSE(l.sup.alarms().active("loop.deviation")) << ::testing::PrintToString(standingCodes(l.sup));
  // Missing the target is a deviation as missing a setpoint is.
  l.c_b = [](double) { return 1.1; };
  l.run(8.0);
  ASSERT_TRUE(l.sup.alarms().active("loop.deviation"));
  EXPECT_NE(l.sup.alarms().find("loop.deviation")->text.find("r = 1.27,"), std::string::npos)
      << l.sup.alarms().find("loop.deviation")->text;
  // A standby's target is not the loop's: with the law in charge back on the setpoint, C_B at
  // 1.2658 deviates.
  l.reporting["hybrid"].target_c_b = std::numeric_limits<double>::quiet_NaN();
  l.reporting["pid"].target_c_b = 1.2658;
  l.c_b = [](double) { return 0.9; };
  l.run(8.0);
  EXPECT_FALSE(l.sup.alarms().active("loop.deviation"));
  l.c_b = [](double) { return 1.2658; };
  l.run(8.0);
  EXPECT_TRUE(l.sup.alarms().active("loop.deviation"));
}

TEST(LoopSupervisor, DPastTheYieldPeakIsAStandingAlarm) {
  Loop l;
  l.startTwo();
  l.u = 5.0;
  l.c_b = [](double) { return 0.89; };
  l.run(0.05);
  EXPECT_TRUE(l.sup.alarms().active("loop.past_peak"));
  EXPECT_EQ(l.sup.peak()->branch, Branch::High);
  l.u = 1.0;
  l.c_b = nullptr;
  l.run(0.05);
  EXPECT_FALSE(l.sup.alarms().active("loop.past_peak"));
}

TEST(LoopSupervisor, TheFailsafeAlarmGivesTheEpisodesFirstSample) {
  Loop l;
  l.startTwo();
  l.mode = PlantMode::FailSafe;
  l.run(0.01);
  const uint64_t first = l.seq;
  l.run(0.5);
  const Alarm* a = l.sup.alarms().find("plant.failsafe");
  ASSERT_NE(a, nullptr);
  EXPECT_NE(a->text.find("since sample " + std::to_string(first)), std::string::npos) << a->text;
}

TEST(LoopSupervisor, SlewLimitEventsStandAsOneAlarmThatClears) {
  Loop l;
  l.startTwo();
  l.slew_text = "D change clipped to 4 1/min";
  l.last_slew_ns = static_cast<int64_t>(l.t * 1e9);
  l.run(0.05);
  EXPECT_TRUE(l.sup.alarms().active("command.slew_limited"));
  l.run(SupervisorRules{}.refusal_hold_s + 0.1);
  EXPECT_FALSE(l.sup.alarms().active("command.slew_limited"));
}

// A historian event repeated every 2 s while its condition lasts (`last_ns` is the newest one's
// time) stands as one alarm, with the event's text, and clears once the events stop.
void expectOneAlarmWhileRepeated(Loop& l, const std::string& code, int64_t& last_ns, const std::string& fragment) {
  const double hold = SupervisorRules{}.refusal_hold_s;
  for (double end = l.t + 2.5 * hold; l.t < end;) {
    last_ns = static_cast<int64_t>(l.t * 1e9);
    l.run(2.0);
    ASSERT_TRUE(l.sup.alarms().active(code)) << "at t = " << l.t;
  }
  const Alarm* a = l.sup.alarms().find(code);
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->count, 1u) << "one standing alarm, not one per event";
  EXPECT_NE(a->text.find(fragment), std::string::npos) << a->text;
  l.run(hold + 0.1);  // the events stop
  EXPECT_FALSE(l.sup.alarms().active(code));
}

TEST(LoopSupervisor, TheHistoriansDiskRefusalsStandAsOneAlarmWhileTheyComeAndClearAfter) {
  Loop l;
  l.startTwo();
  l.storage_text = "historian: the record cannot be written to /data/h.db (database or disk is full)";
  expectOneAlarmWhileRepeated(l, "historian.disk_full", l.last_storage_ns, "disk is full");
}

TEST(LoopSupervisor, AHistorianThatHearsNoMeasurementWhileThePlantIsHeardIsOneStandingAlarm) {
  Loop l;
  l.startTwo();
  l.silence_text = "historian: no measurement recorded for 5.01 s while 1 measurement writer(s) are matched";
  expectOneAlarmWhileRepeated(l, "historian.silent", l.last_silence_ns, "5.01 s");
}

TEST(LoopSupervisor, AHistorianSilentBecauseThePlantIsSilentAddsNoSecondAlarm) {
  Loop l;
  l.startTwo();
  l.plant_publishes = false;  // the plant stops: the supervisor hears nothing either
  l.run(2.0);
  ASSERT_TRUE(l.sup.alarms().active("measurement.silent"));
  for (int k = 0; k < 3; ++k) {
    l.last_silence_ns = static_cast<int64_t>(l.t * 1e9);
    l.silence_text = "historian: no measurement recorded for 7 s and no measurement writer is matched";
    l.run(2.0);
    EXPECT_FALSE(l.sup.alarms().active("historian.silent")) << "one cause, one alarm (EEMUA 191)";
  }
}

TEST(LoopSupervisor, AForgedRequestIsAnAlarmThatStandsUntilAcknowledgedAndCountsRepeats) {
  LoopSupervisor sup("R1", SupervisorRules{});
  sup.start(0.0);
  const std::string text = "writer 01.0f|0.0.1.3 (certificate CN=cstrctl) claims the tool 'cstr-hmi'";
  const auto raised = sup.forgedRequest(text, 1.0);
  ASSERT_TRUE(raised.has_value());
  EXPECT_EQ(raised->kind, AlarmChange::Kind::Raised);
  EXPECT_EQ(raised->alarm.code, "request.forged");
  EXPECT_EQ(raised->alarm.text, text);
  EXPECT_EQ(raised->alarm.severity, static_cast<int>(EventSeverity::Alarm));
  (void)sup.forgedRequest(text, 2.0);  // the forger tries again
  const Alarm* a = sup.alarms().find("request.forged");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->count, 2u);
  EXPECT_FALSE(a->active) << "an event, not a condition: it stands as cleared-unacknowledged";
  ASSERT_TRUE(sup.acknowledge("request.forged", "alice", 3.0).has_value());
  EXPECT_EQ(sup.alarms().find("request.forged"), nullptr);
}

}  // namespace
}  // namespace cstr
