// The audit's decisions on hand-built records, no DDS and no file: the alarm table's pairing,
// the alarm rate against ISA-18.2 / EEMUA 191, each kind of finding with its times, the verdict
// and its exit code (services/historian/audit/alarm_table.hpp, findings.hpp).
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "audit/alarm_table.hpp"
#include "audit/audit_sections.hpp"
#include "audit/findings.hpp"
#include "store/time_window.hpp"

namespace h = cstr::historian;

namespace {

constexpr int64_t kT0 = 1'800'000'000'000'000'000;  // 2027-01-15: any epoch time
constexpr int64_t kPeriodNs = 10'000'000;           // 10 ms a sample, the default plant period

int64_t at(uint64_t sample) { return kT0 + static_cast<int64_t>(sample) * kPeriodNs; }

h::EventRow event(int64_t rid, uint64_t sample, const char* severity, const char* code, double id,
                  const std::string& text) {
  h::EventRow e;
  e.rid = rid;
  e.src_ns = at(sample);
  e.loop_id = "R1";
  e.source = "supervisor";
  e.severity = cstr::parseEnum<cstr::EventSeverity>(severity);
  e.code = code;
  e.value = id;
  e.sample = sample;
  e.text = text;
  return e;
}

// The supervisor's announcements, spelled as services/supervisor announce() spells them.
h::AuditData alarmRecord() {
  h::AuditData d;
  auto& ev = d.loops["R1"].events;
  ev.push_back(event(1, 100, "ALARM", "alarm.raised", 1, "plant.failsafe: the plant is in fail-safe"));
  ev.push_back(event(2, 150, "ALARM", "alarm.raised", 2, "active.not-applied: the plant applies 'pid'"));
  ev.push_back(event(3, 160, "ALARM", "failsafe.enter", 0, "no new command for 3 samples"));  // the plant's
  ev.push_back(event(4, 200, "INFO", "alarm.cleared", 1, "plant.failsafe; awaits acknowledgement"));
  ev.push_back(event(5, 250, "INFO", "alarm.acknowledged", 1,
                     "plant.failsafe (alarm 1) acknowledged by alice via cstr-hmi (unauthenticated); cleared"));
  ev.push_back(event(6, 300, "INFO", "alarm.acknowledged", 2,
                     "active.not-applied (alarm 2) acknowledged by bob (claimed) via cstrctl (CN=cstrctl, "
                     "authenticated); the condition still holds"));
  ev.push_back(event(7, 400, "INFO", "alarm.cleared", 2, "active.not-applied"));  // acknowledged before: removed
  ev.push_back(event(8, 500, "WARNING", "alarm.raised", 3, "loop.deviation: C_B is off its setpoint"));
  ev.push_back(event(9, 510, "INFO", "alarm.cleared", 3, "loop.deviation; awaits acknowledgement"));
  ev.push_back(event(10, 520, "WARNING", "alarm.repeated", 3, "loop.deviation: again (2 times since it was raised)"));
  // Raised before the record began: known from its acknowledgement alone.
  ev.push_back(event(11, 600, "INFO", "alarm.acknowledged", 9,
                     "redundancy.lost (alarm 9) acknowledged by carol via cstrctl (unauthenticated); the condition "
                     "still holds"));
  return d;
}

}  // namespace

TEST(HistorianCore, AlarmTablePairsEachRaiseWithItsAcknowledgementAndClearByAlarmId) {
  const auto t = h::alarmTable(alarmRecord());
  ASSERT_EQ(t.size(), 4u);
  // Sorted by raise; the one raised before the record first (raised_ns 0).
  EXPECT_EQ(t[0].code, "redundancy.lost");
  EXPECT_EQ(t[0].raised_ns, 0);
  EXPECT_EQ(t[0].acknowledged_by, "carol via cstrctl (unauthenticated)");
  EXPECT_TRUE(t[0].open_at_end);

  const auto& failsafe = t[1];
  EXPECT_EQ(failsafe.code, "plant.failsafe");
  EXPECT_EQ(failsafe.id, 1u);
  EXPECT_EQ(failsafe.severity, "ALARM");
  EXPECT_EQ(failsafe.text, "the plant is in fail-safe");
  EXPECT_EQ(failsafe.raised_ns, at(100));
  EXPECT_EQ(failsafe.cleared_ns, at(200));
  EXPECT_EQ(failsafe.acknowledged_ns, at(250));
  EXPECT_EQ(failsafe.acknowledged_by, "alice via cstr-hmi (unauthenticated)");
  EXPECT_EQ(failsafe.removed_ns, at(250));  // cleared first, so the acknowledgement removed it
  EXPECT_FALSE(failsafe.open_at_end);

  const auto& not_applied = t[2];
  EXPECT_EQ(not_applied.code, "active.not-applied");
  EXPECT_EQ(not_applied.acknowledged_ns, at(300));
  EXPECT_EQ(not_applied.acknowledged_by, "bob (claimed) via cstrctl (CN=cstrctl, authenticated)");
  EXPECT_EQ(not_applied.cleared_ns, at(400));  // acknowledged while active: the clear removed it
  EXPECT_EQ(not_applied.removed_ns, at(400));

  const auto& deviation = t[3];
  EXPECT_EQ(deviation.severity, "WARNING");
  EXPECT_EQ(deviation.repeats, 1u);
  EXPECT_EQ(deviation.cleared_ns, 0);  // active again after its repeat
  EXPECT_EQ(deviation.acknowledged_ns, 0);
  EXPECT_TRUE(deviation.open_at_end);
}

TEST(HistorianCore, AlarmTableOpensANewAlarmWhenARestartedSupervisorReusesAnId) {
  h::AuditData d;
  auto& ev = d.loops["R1"].events;
  ev.push_back(event(1, 10, "ALARM", "alarm.raised", 1, "active.dead: 'hybrid' is dead"));
  ev.push_back(event(2, 20, "ALARM", "alarm.raised", 1, "plant.failsafe: fail-safe"));  // a new run counts from 1
  const auto t = h::alarmTable(d);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].code, "active.dead");
  EXPECT_FALSE(t[0].open_at_end);  // its fate is unknown: the supervisor that held it is gone
  EXPECT_TRUE(t[0].superseded);
  EXPECT_EQ(t[1].code, "plant.failsafe");
  EXPECT_TRUE(t[1].open_at_end);
}

// An alarm raised an hour before the historian joined arrives as durable history: it is in the
// table, marked, but its raise is no annunciation of the recorded time.
TEST(HistorianCore, AnAlarmReceivedOnJoiningIsMarkedAndLeftOutOfTheRate) {
  h::AuditData d;
  auto& ev = d.loops["R1"].events;
  ev.push_back(event(1, 0, "ALARM", "alarm.raised", 4, "redundancy.lost: no standby"));
  ev.back().src_ns -= 3'600'000'000'000;
  ev.back().joined = true;
  ev.push_back(event(2, 100, "ALARM", "alarm.raised", 5, "plant.failsafe: the plant is in fail-safe"));
  const auto alarms = h::alarmTable(d);
  ASSERT_EQ(alarms.size(), 2u);
  EXPECT_TRUE(alarms[0].joined);
  EXPECT_EQ(alarms[0].code, "redundancy.lost");
  EXPECT_FALSE(alarms[1].joined);
  EXPECT_EQ(h::annunciationTimes(d), std::vector<int64_t>{at(100)});
}

TEST(HistorianCore, AlarmRateCountsAnnunciationsPerTenMinutesAndFindsEachFlood) {
  constexpr int64_t kMin = 60'000'000'000;
  EXPECT_EQ(h::alarmRate({}).guidance(), "no alarm announced");
  // One every 11 minutes: within the steady-operation guidance.
  const auto steady = h::alarmRate({kT0, kT0 + 11 * kMin, kT0 + 22 * kMin});
  EXPECT_EQ(steady.peak, 1u);
  EXPECT_TRUE(steady.floods.empty());
  EXPECT_EQ(steady.guidance().rfind("within", 0), 0u) << steady.guidance();
  // Five in 4 minutes: above the guidance, no flood.
  std::vector<int64_t> busy;
  for (int i = 0; i < 5; ++i) busy.push_back(kT0 + i * kMin);
  const auto above = h::alarmRate(busy);
  EXPECT_EQ(above.peak, 5u);
  EXPECT_TRUE(above.floods.empty());
  EXPECT_EQ(above.guidance().rfind("above", 0), 0u) << above.guidance();
  // 12 in 110 s, then quiet for an hour, then 11 in 50 s: two floods, each with its span.
  std::vector<int64_t> floods;
  for (int i = 0; i < 12; ++i) floods.push_back(kT0 + i * 10'000'000'000);
  const int64_t later = kT0 + 60 * kMin;
  for (int i = 0; i < 11; ++i) floods.push_back(later + i * 5'000'000'000);
  floods.push_back(later + 30 * kMin);  // alone: no flood
  const auto r = h::alarmRate(floods);
  EXPECT_EQ(r.annunciations, 24u);
  EXPECT_EQ(r.peak, 12u);
  EXPECT_EQ(r.peak_from_ns, kT0);
  ASSERT_EQ(r.floods.size(), 2u);
  EXPECT_EQ(r.floods[0].first_ns, kT0);
  EXPECT_EQ(r.floods[0].last_ns, kT0 + 110'000'000'000);
  EXPECT_EQ(r.floods[0].annunciations, 12u);
  EXPECT_EQ(r.floods[1].first_ns, later);
  EXPECT_EQ(r.floods[1].last_ns, later + 50'000'000'000);
  EXPECT_EQ(r.floods[1].annunciations, 11u);
  EXPECT_EQ(r.guidance(), "alarm flood: more than 10 per 10 min in 2 period(s)");
  // Exactly 10 in a window is the most that is not a flood.
  EXPECT_TRUE(h::alarmRate(std::vector<int64_t>(floods.begin() + 2, floods.begin() + 12)).floods.empty());
}

namespace {

// 1000 samples of one loop at 10 ms: pid named and applied, hybrid named at sample 300 by an
// unauthenticated operator but applied only from 450 (150 samples), fail-safe 600..609, a
// setpoint at 700 never in force, commands clipped 800..804, then a swap back to pid at 900
// applied within 3 samples (no finding).
h::AuditData loopRecord() {
  h::AuditData d;
  auto& l = d.loops["R1"];
  int64_t rid = 0;
  auto decide = [&](uint64_t sample, const char* who, uint64_t epoch, const char* by, const char* reason) {
    h::ActiveControllerRow a;
    a.rid = ++rid;
    a.src_ns = at(sample);
    a.controller_id = who;
    a.epoch = epoch;
    a.requested_by = by;
    a.reason = reason;
    l.actives.push_back(a);
  };
  decide(0, "pid", 1, "supervisor", "startup");
  for (uint64_t k = 0; k < 1000; ++k) {
    if (k == 300) decide(k, "hybrid", 2, "root via cstrctl (unauthenticated)", "swap");
    if (k == 900) decide(k, "pid", 3, "bob (claimed) via cstrctl (CN=cstrctl, authenticated)", "swap");
    if (k == 700) {
      h::SetpointRow s;
      s.rid = ++rid;
      s.src_ns = at(k);
      s.value = 1.25;
      s.requested_by = "root via cstrctl (unauthenticated)";
      s.request_id = 4;
      l.setpoints.push_back(s);
    }
    const bool failsafe = k >= 600 && k < 610;
    const std::string who = failsafe ? "" : (k < 450 || k >= 903) ? "pid" : "hybrid";
    h::CommandRow c;
    c.rid = ++rid;
    c.src_ns = at(k);
    c.controller_id = who;
    c.answers_seq = k;
    c.u = 0.7;
    c.active = true;
    if (!who.empty()) l.commands.push_back(c);
    h::MeasurementRow m;
    m.rid = ++rid;
    m.src_ns = at(k) + 5'000'000;
    m.seq = k;
    m.model_time = 0.01 * static_cast<double>(k);
    m.setpoint = 1.2;
    m.applied_controller = who;
    m.applied_command_seq = k;
    m.mode = failsafe ? cstr::PlantMode::FailSafe : cstr::PlantMode::Normal;
    m.u_applied = k >= 800 && k < 805 ? 0.65 : 0.7;
    l.measurements.push_back(m);
  }
  h::GapRow g;
  g.detected_ns = at(950);
  g.topic = "cstr/measurement";
  g.basis = "dds";
  g.kind = "loss";
  g.writer_guid = "01.02.03.04.05.06.07.08.09.0a.0b.0c.00000102";
  g.first_missing = 951;
  g.last_missing = 952;
  g.count = 2;
  d.gaps.push_back(g);
  g.kind = "join";  // not a loss
  d.gaps.push_back(g);
  return d;
}

const h::Finding* only(const std::vector<h::Finding>& fs, const std::string& kind) {
  const h::Finding* found = nullptr;
  for (const auto& f : fs)
    if (f.kind == kind) {
      EXPECT_EQ(found, nullptr) << "more than one " << kind << ": " << f.text;
      found = &f;
    }
  EXPECT_NE(found, nullptr) << "no " << kind;
  return found;
}

// The finding's samples, first to last, and how many.
void expectSamples(const h::Finding* f, uint64_t first, uint64_t last, uint64_t count) {
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->first_sample, first) << f->text;
  EXPECT_EQ(f->last_sample, last) << f->text;
  EXPECT_EQ(f->count, count) << f->text;
}

}  // namespace

TEST(HistorianCore, FindingsNameEachViolatedInvariantWithItsTimes) {
  const auto d = loopRecord();
  const auto fs = h::findFindings(d, h::alarmTable(d), h::FindingRules{100});
  ASSERT_EQ(fs.size(), 6u);

  const auto* dis = only(fs, "controller.disagreement");
  expectSamples(dis, 300, 449, 150);  // from the first sample after the decision, still pid
  ASSERT_NE(dis, nullptr);
  EXPECT_EQ(dis->loop, "R1");
  EXPECT_EQ(dis->first_ns, at(300) + 5'000'000);
  EXPECT_EQ(dis->last_ns, at(449) + 5'000'000);
  EXPECT_NE(dis->text.find("applied 'pid' while the supervisor named 'hybrid' (epoch 2, swap)"), std::string::npos)
      << dis->text;

  expectSamples(only(fs, "failsafe"), 600, 609, 10);

  const auto* sp = only(fs, "setpoint.not_in_force");
  ASSERT_NE(sp, nullptr);
  EXPECT_EQ(sp->first_ns, at(700));
  EXPECT_EQ(sp->last_sample, 999u);
  EXPECT_EQ(sp->count, 300u);
  EXPECT_NE(sp->text.find("setpoint 1.25 mol/L requested by 'root via cstrctl (unauthenticated)'"), std::string::npos)
      << sp->text;

  const auto* clip = only(fs, "command.clipped");
  expectSamples(clip, 800, 804, 5);
  ASSERT_NE(clip, nullptr);
  EXPECT_NE(clip->text.find("0.05 1/min"), std::string::npos) << clip->text;

  const auto* lost = only(fs, "samples.lost");
  ASSERT_NE(lost, nullptr);
  EXPECT_EQ(lost->count, 2u);
  EXPECT_EQ(lost->first_ns, at(950));

  // One per identity, the authenticated one not at all; the supervisor's start-up is its own.
  const auto* who = only(fs, "identity.unauthenticated");
  ASSERT_NE(who, nullptr);
  EXPECT_EQ(who->count, 2u);  // the swap and the setpoint
  EXPECT_EQ(who->first_ns, at(300));
  EXPECT_EQ(who->last_ns, at(700));
  EXPECT_NE(who->text.find("'root via cstrctl (unauthenticated)': 2 action(s) (setpoint, swap)"), std::string::npos)
      << who->text;

  // A grace above the disagreement's 150 samples lets it pass as a slow swap.
  const auto lenient = h::findFindings(d, {}, h::FindingRules{150});
  for (const auto& f : lenient) EXPECT_NE(f.kind, "controller.disagreement") << f.text;
}

TEST(HistorianCore, AnAcknowledgementIsAnOperatorActionWhoseIdentityIsChecked) {
  const auto d = alarmRecord();
  const auto fs = h::findFindings(d, h::alarmTable(d));
  std::vector<std::string> texts;
  for (const auto& f : fs) {
    EXPECT_EQ(f.kind, "identity.unauthenticated") << f.text;
    texts.push_back(f.text);
  }
  ASSERT_EQ(texts.size(), 2u);  // alice and carol; bob's acknowledgement was authenticated
  EXPECT_EQ(texts[0].rfind("'alice via cstr-hmi (unauthenticated)': 1 action(s) (acknowledge)", 0), 0u) << texts[0];
  EXPECT_EQ(texts[1].rfind("'carol via cstrctl (unauthenticated)'", 0), 0u) << texts[1];
}

TEST(HistorianCore, TheVerdictIsPassOnlyWithoutFindingsAndFailsOnTamperingOrUnexplainedCommands) {
  using h::Verdict;
  EXPECT_EQ(h::auditVerdict(true, 0, 0), Verdict::Pass);
  EXPECT_EQ(h::auditVerdict(true, 0, 3), Verdict::PassWithFindings);
  EXPECT_EQ(h::auditVerdict(false, 0, 0), Verdict::Fail);
  EXPECT_EQ(h::auditVerdict(true, 1, 3), Verdict::Fail);
  EXPECT_EQ(h::toString(Verdict::PassWithFindings), "PASS WITH FINDINGS");
  EXPECT_EQ(static_cast<int>(h::exitCode(Verdict::Pass)), 0);
  EXPECT_EQ(static_cast<int>(h::exitCode(Verdict::PassWithFindings)), 5);
  EXPECT_EQ(static_cast<int>(h::exitCode(Verdict::Fail)), 1);
}

// Two processes of one controller id: numbered in record order, each with its writers, span and
// the epochs its active commands claimed; one that never commanded in charge says so.
TEST(HistorianCore, ReexecutionRowsNameTheRunItsWritersSpanAndEpochs) {
  h::LoopData l;
  const std::map<int64_t, std::string> guids{{1, "0a.00000103"}, {2, "0b.00000103"}};
  auto command = [&](int64_t rid, int64_t writer, uint64_t sample, uint64_t epoch, bool active) {
    h::CommandRow c;
    c.rid = rid;
    c.src_ns = at(sample);
    c.writer = writer;
    c.controller_id = "cascade";
    c.answers_seq = sample;
    c.epoch = epoch;
    c.active = active;
    l.commands.push_back(c);
  };
  command(1, 2, 500, 7, true);  // the second process, listed first: ordered by time, not by rid
  command(2, 2, 600, 9, true);
  command(3, 1, 100, 0, false);
  command(4, 1, 200, 0, false);
  const auto runs = h::reexecute(l, guids, {}, h::ReexecOptions{});
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].run, 1);
  EXPECT_EQ(runs[0].writers, (std::vector<std::string>{"0a.00000103"}));
  EXPECT_EQ(runs[0].first_ns, at(100));
  EXPECT_EQ(runs[0].last_ns, at(200));
  EXPECT_TRUE(runs[0].epochs.empty());
  EXPECT_EQ(runs[1].run, 2);
  EXPECT_EQ(runs[1].epochs, (std::vector<uint64_t>{7, 9}));
  EXPECT_EQ(h::runLabel(runs[0]).rfind("'cascade' run 1 (writer 0a.00000103, ", 0), 0u) << h::runLabel(runs[0]);
  EXPECT_NE(h::runLabel(runs[0]).find(", never in charge)"), std::string::npos) << h::runLabel(runs[0]);
  EXPECT_NE(h::runLabel(runs[1]).find(", epochs 7, 9)"), std::string::npos) << h::runLabel(runs[1]);
  // Undeclared (no status recorded): the summary says it was not re-executed, and why.
  EXPECT_NE(h::reexecutionSummary(runs[1]).find("not re-executed: no controller_status"), std::string::npos)
      << h::reexecutionSummary(runs[1]);
}

// The plant's declared source (its plant.started event, services/plant): a run through a PLC and a
// simulated run must read differently in the audit, and a record without the event says so.
TEST(HistorianCore, TheAuditStatesThePlantsDeclaredSource) {
  h::AuditData d;
  auto plant = [](int64_t rid, uint64_t sample, const std::string& text) {
    h::EventRow e = event(rid, sample, "INFO", "plant.started", 0, text);
    e.source = "plant";
    return e;
  };
  EXPECT_EQ(h::plantSources(d).size(), 0u);
  EXPECT_NE(h::plantSourceSummary(h::plantSources(d)).find("not declared in the record"), std::string::npos);

  d.loops["R1"].events.push_back(plant(1, 0, "1 loop(s), real time, source modbus 127.0.0.1:15020 unit 1"));
  auto s = h::plantSources(d);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].backend, "modbus");
  EXPECT_EQ(s[0].declared, "modbus 127.0.0.1:15020 unit 1");
  EXPECT_EQ(s[0].plant, "plant");
  EXPECT_EQ(s[0].t_ns, at(0));
  EXPECT_EQ(h::plantSourceSummary(s),
            "field I/O over Modbus TCP (modbus 127.0.0.1:15020 unit 1), declared by "
            "'plant' at " +
                h::isoUtc(at(0)));

  // Restarted twice on the simulator: the distinct declarations once each, in time order, and the count.
  d.loops["R1"].events.push_back(plant(2, 500, "1 loop(s), real time, source simulator"));
  d.loops["R1"].events.push_back(plant(3, 900, "1 loop(s), real time, source simulator"));
  s = h::plantSources(d);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[1].backend, "simulator");
  const std::string summary = h::plantSourceSummary(s);
  EXPECT_LT(summary.find("Modbus TCP"), summary.find("simulator (the plant's own CVODE model)")) << summary;
  EXPECT_NE(summary.find("<br>3 plant starts in all"), std::string::npos) << summary;
  const auto j = h::plantSourcesJson(s);
  ASSERT_EQ(j.size(), 3u);
  EXPECT_EQ(j[0]["backend"], "modbus");
  EXPECT_EQ(j[2]["description"], "simulator (the plant's own CVODE model)");

  // A text this audit cannot read is shown as written, never guessed.
  d.loops["R1"].events.push_back(plant(4, 950, "1 loop(s), real time, source opcua opc.tcp://plc:4840"));
  EXPECT_EQ(h::plantSources(d).back().backend, "unknown");
  EXPECT_EQ(h::plantSources(d).back().describe(), "'opcua opc.tcp://plc:4840' (a source this audit does not know)");
}
