#include "audit/findings.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "cstr/number_text.hpp"
#include "cstr/request_identity.hpp"

namespace cstr::historian {

namespace {

std::string seconds(int64_t from_ns, int64_t to_ns) {
  return significant(static_cast<double>(to_ns - from_ns) / 1e9, 4) + " s";
}

Finding sampleFinding(const char* kind, const std::string& loop, const MeasurementRow& a, const MeasurementRow& b,
                      uint64_t count) {
  return Finding{kind, loop, a.src_ns, b.src_ns, a.seq, b.seq, count, ""};
}

// Maximal runs [first, last] of consecutive samples (no plant restart between) for which key(m)
// is non-empty and the same; `emit` gets each run with its key.
template <class Key, class Emit>
void runsOf(const std::vector<MeasurementRow>& ms, Key key, Emit emit) {
  std::size_t first = 0;
  std::string current;
  for (std::size_t i = 0; i <= ms.size(); ++i) {
    const bool restart = i < ms.size() && i > 0 && ms[i].seq < ms[i - 1].seq;
    const std::string k = i < ms.size() ? key(i) : std::string();
    if (!current.empty() && (k != current || restart)) emit(first, i - 1, current);
    if (k != current || restart) {
      first = i;
      current = k;
    }
  }
}

// The plant applied another controller than the supervisor's newest decision names.
void disagreements(const std::string& loop, const LoopData& ld, const FindingRules& rules, std::vector<Finding>& out) {
  const auto& ms = ld.measurements;
  std::vector<const ActiveControllerRow*> named(ms.size(), nullptr);
  for (std::size_t i = 0; i < ms.size(); ++i)
    for (const auto& a : ld.actives)
      if (a.src_ns <= ms[i].src_ns && (named[i] == nullptr || a.src_ns >= named[i]->src_ns)) named[i] = &a;
  auto key = [&](std::size_t i) {
    const auto& m = ms[i];
    if (named[i] == nullptr || m.applied_controller.empty() || m.applied_controller == named[i]->controller_id)
      return std::string();
    return m.applied_controller + "\n" + named[i]->controller_id + "\n" + std::to_string(named[i]->epoch);
  };
  runsOf(ms, key, [&](std::size_t a, std::size_t b, const std::string&) {
    const uint64_t n = b - a + 1;
    if (n <= rules.grace_samples) return;
    Finding f = sampleFinding("controller.disagreement", loop, ms[a], ms[b], n);
    const auto& decision = *named[a];
    f.text = "the plant applied '" + ms[a].applied_controller + "' while the supervisor named '" +
             decision.controller_id + "' (epoch " + std::to_string(decision.epoch) + ", " + decision.reason +
             "), for " + std::to_string(n) + " samples (" + seconds(ms[a].src_ns, ms[b].src_ns) + "), samples " +
             std::to_string(ms[a].seq) + " to " + std::to_string(ms[b].seq) +
             "; allowed: " + std::to_string(rules.grace_samples) + " samples";
    out.push_back(std::move(f));
  });
}

void failsafes(const std::string& loop, const LoopData& ld, std::vector<Finding>& out) {
  const auto& ms = ld.measurements;
  runsOf(
      ms, [&](std::size_t i) { return ms[i].mode == PlantMode::FailSafe ? std::string("f") : std::string(); },
      [&](std::size_t a, std::size_t b, const std::string&) {
        Finding f = sampleFinding("failsafe", loop, ms[a], ms[b], b - a + 1);
        f.text = "fail-safe for " + std::to_string(b - a + 1) + " samples (" + seconds(ms[a].src_ns, ms[b].src_ns) +
                 "), samples " + std::to_string(ms[a].seq) + " to " + std::to_string(ms[b].seq) + ", D held at " +
                 significant(ms[a].u_applied) + " 1/min" +
                 (b + 1 < ms.size() ? "" : "; still at the end of the record");
        out.push_back(std::move(f));
      });
}

// A setpoint no sample showed before the next one (or the end), although grace_samples followed.
void setpointsNotInForce(const std::string& loop, const LoopData& ld, const FindingRules& rules,
                         std::vector<Finding>& out) {
  const auto& ms = ld.measurements;
  for (std::size_t k = 0; k < ld.setpoints.size(); ++k) {
    const auto& s = ld.setpoints[k];
    const int64_t until = k + 1 < ld.setpoints.size() ? ld.setpoints[k + 1].src_ns : INT64_MAX;
    uint64_t after = 0;
    bool shown = false;
    const MeasurementRow* last = nullptr;
    for (const auto& m : ms) {
      if (m.src_ns < s.src_ns || m.src_ns >= until) continue;
      ++after;
      last = &m;
      shown = shown || m.setpoint == s.value;
    }
    if (shown || after < rules.grace_samples || last == nullptr) continue;
    Finding f{"setpoint.not_in_force", loop, s.src_ns, last->src_ns, 0, last->seq, after, ""};
    f.text = "setpoint " + significant(s.value) + " mol/L requested by '" + s.requested_by + "' (request " +
             std::to_string(s.request_id) + ") was never in force: " + std::to_string(after) + " samples (" +
             seconds(s.src_ns, last->src_ns) + ") followed it " +
             (until == INT64_MAX ? "to the end of the record" : "until the next setpoint");
    out.push_back(std::move(f));
  }
}

// Applied D differs from the u of the command the sample says it applied (the slew limit).
void clippedCommands(const std::string& loop, const LoopData& ld, std::vector<Finding>& out) {
  const auto& ms = ld.measurements;
  std::map<std::pair<std::string, uint64_t>, std::vector<const CommandRow*>> by_answer;
  for (const auto& c : ld.commands) by_answer[{c.controller_id, c.answers_seq}].push_back(&c);
  std::vector<double> diff(ms.size(), 0.0);
  auto key = [&](std::size_t i) {
    const auto& m = ms[i];
    if (m.mode != PlantMode::Normal || m.applied_controller.empty()) return std::string();
    const auto it = by_answer.find({m.applied_controller, m.applied_command_seq});
    if (it == by_answer.end()) return std::string();  // not recorded: nothing to compare
    const CommandRow* c = nullptr;
    for (const auto* x : it->second)
      if (x->rid < m.rid) c = x;  // the newest before the sample (a plant restart reuses seqs)
    if (c == nullptr || c->u == m.u_applied) return std::string();
    diff[i] = m.u_applied - c->u;
    return m.applied_controller;
  };
  runsOf(ms, key, [&](std::size_t a, std::size_t b, const std::string& who) {
    double worst = 0;
    for (std::size_t i = a; i <= b; ++i) worst = std::max(worst, std::abs(diff[i]));
    Finding f = sampleFinding("command.clipped", loop, ms[a], ms[b], b - a + 1);
    f.text = "the plant applied another D than '" + who + "' commanded for " + std::to_string(b - a + 1) +
             " samples (" + seconds(ms[a].src_ns, ms[b].src_ns) + "), samples " + std::to_string(ms[a].seq) + " to " +
             std::to_string(ms[b].seq) + "; largest |applied - commanded| " + significant(worst, 4) + " 1/min";
    out.push_back(std::move(f));
  });
}

void losses(const AuditData& d, std::vector<Finding>& out) {
  for (const auto& g : d.gaps) {
    if (g.basis != "dds" || (g.kind != "loss" && g.kind != "outage") || !d.window.contains(g.detected_ns)) continue;
    Finding f{"samples.lost", "", g.detected_ns, g.detected_ns, 0, 0, g.count, ""};
    f.text = std::to_string(g.count) + " sample(s) of " + g.topic + " lost (" + g.kind + "), writer " + g.writer_guid +
             ", sequence numbers " + std::to_string(g.first_missing) + " to " + std::to_string(g.last_missing);
    out.push_back(std::move(f));
  }
}

// Operator actions whose identity the supervisor did not authenticate, one finding per identity.
void identities(const AuditData& d, const std::vector<AlarmRecord>& alarms, std::vector<Finding>& out) {
  struct Actions {
    int64_t first_ns = INT64_MAX, last_ns = INT64_MIN;
    uint64_t count = 0;
    std::set<std::string> kinds;
  };
  std::map<std::string, Actions> by;
  auto act = [&](const std::string& who, int64_t t, const char* what) {
    if (recordedAuthenticated(who)) return;
    auto& a = by[who];
    a.first_ns = std::min(a.first_ns, t);
    a.last_ns = std::max(a.last_ns, t);
    ++a.count;
    a.kinds.insert(what);
  };
  // The supervisor's own decisions (start-up, failover, a recovered setpoint, request id 0) are
  // not an operator's: only requests carry an identity.
  for (const auto& [loop, ld] : d.loops) {
    for (const auto& s : ld.setpoints)
      if (s.request_id != 0) act(s.requested_by, s.src_ns, "setpoint");
    for (const auto& x : ld.disturbances)
      if (x.request_id != 0) act(x.requested_by, x.src_ns, "disturbance");
    for (const auto& a : ld.actives)
      if (a.reason == "swap") act(a.requested_by, a.src_ns, "swap");
  }
  for (const auto& a : alarms)
    if (a.acknowledged_ns != 0 && !a.acknowledged_by.empty()) act(a.acknowledged_by, a.acknowledged_ns, "acknowledge");
  const std::size_t first = out.size();
  for (const auto& [who, a] : by) {
    std::string kinds;
    for (const auto& k : a.kinds) kinds += (kinds.empty() ? "" : ", ") + k;
    Finding f{"identity.unauthenticated", "", a.first_ns, a.last_ns, 0, 0, a.count, ""};
    f.text = "'" + who + "': " + std::to_string(a.count) + " action(s) (" + kinds +
             ") recorded without an authenticated identity (DDS Security off, or a record from before it)";
    out.push_back(std::move(f));
  }
  std::stable_sort(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(),
                   [](const Finding& a, const Finding& b) { return a.first_ns < b.first_ns; });
}

}  // namespace

std::vector<Finding> findFindings(const AuditData& d, const std::vector<AlarmRecord>& alarms,
                                  const FindingRules& rules) {
  std::vector<Finding> out;
  for (const auto& [loop, ld] : d.loops) disagreements(loop, ld, rules, out);
  for (const auto& [loop, ld] : d.loops) failsafes(loop, ld, out);
  for (const auto& [loop, ld] : d.loops) setpointsNotInForce(loop, ld, rules, out);
  for (const auto& [loop, ld] : d.loops) clippedCommands(loop, ld, out);
  losses(d, out);
  identities(d, alarms, out);
  return out;
}

Verdict auditVerdict(bool chain_ok, uint64_t unexplained, std::size_t findings) noexcept {
  if (!chain_ok || unexplained > 0) return Verdict::Fail;
  return findings == 0 ? Verdict::Pass : Verdict::PassWithFindings;
}

std::string_view toString(Verdict v) noexcept {
  switch (v) {
    case Verdict::Pass: return "PASS";
    case Verdict::PassWithFindings: return "PASS WITH FINDINGS";
    case Verdict::Fail: return "FAIL";
  }
  return "FAIL";
}

tooling::ExitCode exitCode(Verdict v) noexcept {
  switch (v) {
    case Verdict::Pass: return tooling::ExitCode::Ok;
    case Verdict::PassWithFindings: return tooling::ExitCode::Findings;
    case Verdict::Fail: return tooling::ExitCode::Failure;
  }
  return tooling::ExitCode::Failure;
}

}  // namespace cstr::historian
