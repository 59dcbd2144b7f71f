#include "audit/reexecution.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <unordered_map>

#include "cstr/control_session.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/tuning_request.hpp"
#include "cstr/plant_sequence.hpp"
#include "store/schema.hpp"

namespace cstr::historian {

namespace {

using Params = ParameterValues;

double lookup(const Params& ps, const std::string& key, double fallback) {
  for (const auto& [k, v] : ps)
    if (k == key) return v;
  return fallback;
}

// A live retune as cstr-controller applies it (ControlSession::retune): every changed key.
void retune(ControlSession& session, const Params& before, const Params& after, ControllerReexecution& r) {
  Params changed;
  for (const auto& [k, v] : after)
    if (lookup(before, k, std::nan("")) != v) changed.emplace_back(k, v);
  for (const auto& [key, why] : session.retune(changed)) r.ignored_parameters.push_back(key + " (live change)");
  ++r.parameter_changes;
}

Sample toSample(const MeasurementRow& m) {
  return Sample{m.seq,
                m.model_time,
                m.setpoint,
                m.c_b,
                m.c_a,
                m.u_applied,
                m.applied_command_seq,
                m.applied_controller,
                m.mode == PlantMode::Normal,
                m.c_af};
}

double nominalPeriod(const std::vector<MeasurementRow>& ms) {
  std::vector<double> d;
  for (std::size_t i = 1; i < ms.size() && d.size() < 2000; ++i)
    if (ms[i].seq == ms[i - 1].seq + 1 && ms[i].model_time > ms[i - 1].model_time)
      d.push_back(ms[i].model_time - ms[i - 1].model_time);
  if (d.empty()) return 0.01;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

// Samples not compared after a warm start. A PID forgets its start within the derivative
// filter's few samples (o.warmup); mpc's observers (a double pole at -omega) carry their wrong
// start as (1 + omega t) e^(-omega t), below 1e-15 of it at omega t = 40: 250 samples at the
// default 16 1/min and 10 ms. Its plan is its last QP's answer, re-made from the observers each sample.
int warmupFor(const StatusRow& decl, double period, int warmup) {
  if (decl.algorithm != "mpc") return warmup;
  const double omega = lookup(decl.parameters, "observer_bandwidth", 16.0);
  if (!(omega > 0.0) || !(period > 0.0)) return warmup;
  // Less 1e-6: the measured period's last bit must not add a sample (250.00000000000003).
  return std::max(warmup, static_cast<int>(std::ceil(40.0 / (omega * period) - 1e-6)));
}

void unexplain(ControllerReexecution& r, const CommandRow& c, double expected, std::string why, std::size_t max) {
  ++r.unexplained_total;
  if (r.unexplained.size() < max) r.unexplained.push_back({c.rid, c.answers_seq, c.u, expected, std::move(why)});
}

// The run's instance: its writers, its span and the epochs it held, from what it published.
void describeRun(ControllerReexecution& r, const std::vector<const CommandRow*>& cmds,
                 const std::vector<const StatusRow*>& sts, const std::map<int64_t, std::string>& writer_guid) {
  std::set<std::string> writers;
  std::set<uint64_t> epochs;
  r.first_ns = INT64_MAX;
  r.last_ns = INT64_MIN;
  auto seen = [&](int64_t writer, int64_t t) {
    const auto it = writer_guid.find(writer);
    writers.insert(it == writer_guid.end() ? std::string("?") : it->second);
    r.first_ns = std::min(r.first_ns, t);
    r.last_ns = std::max(r.last_ns, t);
  };
  for (const auto* c : cmds) {
    seen(c->writer, c->src_ns);
    if (c->active) epochs.insert(c->epoch);
  }
  for (const auto* s : sts) seen(s->writer, s->src_ns);
  r.writers.assign(writers.begin(), writers.end());
  r.epochs.assign(epochs.begin(), epochs.end());
}

using MeasurementIndex = std::unordered_map<uint64_t, std::vector<std::size_t>>;  // seq -> rows

/// The controller the run declared, in a session as cstr-controller runs it; nullopt (with
/// r.error) when the declaration makes none.
std::optional<ControlSession> declaredSession(ControllerReexecution& r, const StatusRow& decl) {
  try {
    // What the status declared, mapped as the controller maps a tuning (cstr/tuning_request.hpp).
    const DeclaredController declared = declaredController(parseAlgorithm(decl.algorithm), decl.parameters);
    const ControllerConfig& cfg = declared.config;
    auto ctl = makeController(cfg);
    for (const auto& [k, v] : declared.late) {
      try {
        ctl->setParameter(k, v);
      } catch (const std::exception&) {
        r.ignored_parameters.push_back(k);
      }
    }
    return ControlSession(SessionConfig{r.controller_id, r.period, r.deadline_periods}, std::move(ctl),
                          reactorGuard(cfg));
  } catch (const std::exception& e) {
    r.error = std::string("the declared algorithm and parameters do not make a controller: ") + e.what();
    return std::nullopt;
  }
}

/// Which measurement each command answers: the latest one with that seq received before it.
/// A command answering a measurement not in the record (or a second answer) is not checked.
std::map<std::size_t, const CommandRow*> answeredMeasurements(ControllerReexecution& r,
                                                              const std::vector<const CommandRow*>& cmds,
                                                              const std::vector<MeasurementRow>& ms,
                                                              const MeasurementIndex& by_seq) {
  std::map<std::size_t, const CommandRow*> answer_at;
  for (const auto* c : cmds) {
    std::size_t best = SIZE_MAX;
    if (auto it = by_seq.find(c->answers_seq); it != by_seq.end())
      for (std::size_t i : it->second)
        if (ms[i].rid < c->rid) best = i;
    if (best == SIZE_MAX || answer_at.count(best)) {
      ++r.not_checked;
      continue;
    }
    answer_at[best] = c;
  }
  return answer_at;
}

/// A live parameter change: a status with new parameters applies from after_seq + 1.
struct Change {
  uint64_t after_seq;
  const Params* params;
};

std::vector<Change> parameterChanges(const std::vector<const StatusRow*>& sts) {
  std::vector<Change> changes;
  const Params* current = &sts.front()->parameters;
  for (std::size_t i = 1; i < sts.size(); ++i)
    if (sts[i]->parameters != *current) {
      changes.push_back({sts[i]->last_answered_seq, &sts[i]->parameters});
      current = &sts[i]->parameters;
    }
  return changes;
}

/// Where the replay of a run begins in the record.
struct RunStart {
  std::size_t begin = 0;  // the first measurement fed
  bool exact = false;     // the record holds the controller's own first sample
};

/// Every status says how many commands the controller sent up to which seq, and it answers every
/// measurement from its start, so start = last_answered - sent + 1. Walks back over the contiguous
/// measurements before the first answer, to the start if it is recorded. Sets r.start's text.
RunStart findStart(ControllerReexecution& r, const std::vector<const StatusRow*>& sts,
                   const std::vector<MeasurementRow>& ms, std::size_t first_answered, int warmup) {
  uint64_t start_seq = ms[first_answered].seq;
  for (const auto* s : sts)
    if (s->commands_sent > 0 && s->commands_sent <= s->last_answered_seq + 1) {
      start_seq = s->last_answered_seq + 1 - s->commands_sent;
      break;
    }
  RunStart st{first_answered, false};
  while (st.begin > 0 && ms[st.begin - 1].seq + 1 == ms[st.begin].seq && ms[st.begin].seq > start_seq) --st.begin;
  st.exact = ms[st.begin].seq == start_seq;
  r.start = st.exact ? "exact: activated at sample " + std::to_string(start_seq) + ", as the controller was"
                     : "warm: the controller started at sample " + std::to_string(start_seq) +
                           ", before the record; its state taken from its own answer after " + std::to_string(warmup) +
                           " samples, every answer compared after that";
  return st;
}

/// Compares one recorded answer with the re-executed one.
void compare(ControllerReexecution& r, const CommandRow& c, double u_hat, const ReexecOptions& o) {
  if (r.compared++ == 0) r.first_compared_seq = c.answers_seq;
  r.last_compared_seq = c.answers_seq;
  const double diff = std::abs(c.u - u_hat);
  if (std::isfinite(diff)) r.max_abs_diff = std::max(r.max_abs_diff, diff);
  if (std::isfinite(c.u) && diff <= o.abs_tol + o.rel_tol * std::abs(u_hat)) ++r.explained;
  else unexplain(r, c, u_hat, "differs from the declared algorithm's output", o.max_listed);
}

/// The recorded measurements with samples missing from the record just before them: another
/// writer (a plant restarted), or a gap the historian recorded in the writer's sequence numbers.
/// A plant that skipped sample indices itself (its device did not answer) leaves none: the
/// controller saw the same jump, and the re-execution must not re-activate where it did not.
std::set<std::size_t> recordGaps(const std::vector<MeasurementRow>& ms, const std::vector<GapRow>& gaps) {
  const std::string_view topic = spec(Table::Measurement).topic;
  std::set<std::size_t> out;
  for (std::size_t i = 1; i < ms.size(); ++i) {
    const auto& [prev, m] = std::tie(ms[i - 1], ms[i]);
    if (m.writer != prev.writer) {
      out.insert(i);
      continue;
    }
    for (const auto& g : gaps)
      if (g.topic == topic && g.writer == m.writer && g.first_missing < m.dds_seq && g.last_missing > prev.dds_seq)
        out.insert(i);
  }
  return out;
}

/// The recorded measurements the controller never saw: between two answers its writer wrote one
/// after the other (consecutive sequence numbers: no command of it is missing from the record),
/// since a controller answers every measurement it takes. A busy host's controller reads only
/// the newest of several (its reader keeps one); fed them anyway, mpc's observers and plan
/// diverged from the live ones by 1e-8 and 72 answers went unexplained.
std::set<std::size_t> unseenMeasurements(const std::map<std::size_t, const CommandRow*>& answer_at) {
  std::set<std::size_t> unseen;
  for (auto it = answer_at.begin(); it != answer_at.end() && std::next(it) != answer_at.end(); ++it) {
    const auto& [i, c] = *it;
    const auto& [j, next] = *std::next(it);
    if (next->writer == c->writer && next->dds_seq == c->dds_seq + 1)
      for (std::size_t k = i + 1; k < j; ++k) unseen.insert(k);
  }
  return unseen;
}

/// Feeds the session the recorded measurements from the start to the last answered one, as
/// cstr-controller was fed them, and compares every answer after a warm-up.
void replayRun(ControllerReexecution& r, ControlSession& session, const std::vector<MeasurementRow>& ms,
               const RunStart& start, int warmup, const std::map<std::size_t, const CommandRow*>& answer_at,
               const std::set<std::size_t>& record_gaps, const Params& declared, const std::vector<Change>& changes,
               const ReexecOptions& o) {
  const Params* current = &declared;
  std::size_t next_change = 0;
  const std::size_t last_answered = answer_at.rbegin()->first;
  int warm = 0;
  bool fed = false;
  uint64_t prev_seq = 0;  // of the last recorded sample fed (answered or skipped)
  const std::set<std::size_t> unseen = unseenMeasurements(answer_at);
  for (std::size_t i = start.begin; i <= last_answered; ++i) {
    const MeasurementRow& m = ms[i];
    if (unseen.count(i)) {  // in the record, never in the controller's session
      ++r.not_seen;
      prev_seq = std::max(prev_seq, m.seq);
      continue;
    }
    // Samples missing from the record: the controller may have seen them, the re-execution
    // cannot replay what they did, so it re-activates and does not compare the warm-up. (A
    // silence the controller saw too is the session's own rule, and re-activates exactly.)
    if (fed && m.seq > prev_seq + 1 && record_gaps.count(i)) session.reactivate();
    if (!fed || m.seq > prev_seq || plantRestarted(prev_seq, m.seq)) prev_seq = m.seq;
    fed = true;
    while (next_change < changes.size() && m.seq > changes[next_change].after_seq && session.activated()) {
      retune(session, *current, *changes[next_change].params, r);
      current = changes[next_change].params;
      ++next_change;
    }
    // During a warm-up the law is fed the input the plant applied, as a standby is: an mpc in
    // charge otherwise feeds its observers its own re-executed answers, which from a wrong start
    // never meet the recorded ones (all 801 of a joined record unexplained, by up to 0.47 1/min).
    if (warm > 0 && session.activated()) session.continueFrom(m.u_applied);
    const Answer a = session.onSample(toSample(m));
    if (a.kind == Answer::Kind::Faulted) {
      // cstr-controller faults on such a sample and stops commanding: so does the re-execution.
      r.error = "the controller faulted at sample " + std::to_string(m.seq) + ": " + a.fault;
      return;
    }
    if (a.kind == Answer::Kind::Skipped) continue;  // the controller skips it too
    if (a.activation != Activation::None) {
      const bool exact_here =
          a.activation == Activation::First ? i == start.begin && start.exact : a.activation != Activation::Requested;
      warm = exact_here ? 0 : warmup;
    }
    const auto it = answer_at.find(i);
    if (it != answer_at.end() && warm > 0) {
      ++r.not_checked;
      // A warm start knows the law, not the state it had built before (an integral of the
      // errors before the record): that state stays a constant offset. At the warm-up's end
      // the law continues from the controller's own recorded answer, as a standby takes over
      // from the input in force; every answer after it is compared.
      if (warm == 1 && std::isfinite(it->second->u)) session.continueFrom(it->second->u);
    } else if (it != answer_at.end()) {
      compare(r, *it->second, a.u, o);
    }
    // The warm-up ends on a sample the controller answered in the record.
    if (warm > 1 || (warm == 1 && it != answer_at.end())) --warm;
  }
}

/// One run of one controller: what it declared, re-executed against what it commanded.
ControllerReexecution reexecuteRun(ControllerReexecution r, const std::vector<const CommandRow*>& cmds,
                                   const std::vector<const StatusRow*>& sts, const std::vector<MeasurementRow>& ms,
                                   const MeasurementIndex& by_seq, const std::set<std::size_t>& record_gaps,
                                   double period, const ReexecOptions& o) {
  r.commands = cmds.size();
  if (sts.empty()) {
    r.error = "no controller_status of this run was recorded: algorithm and parameters are undeclared";
    for (const auto* c : cmds) unexplain(r, *c, std::nan(""), "undeclared controller", o.max_listed);
    return r;
  }
  const StatusRow& decl = *sts.front();
  r.algorithm = decl.algorithm;
  r.parameters = decl.parameters;
  // The session's timing as the controller declared it; a record from before controllers
  // declared it gets the plant's measured period and the controller's default deadline.
  r.timing_declared = decl.timing.has_value();
  r.period = decl.timing ? decl.timing->period : period;
  r.deadline_periods = decl.timing ? decl.timing->deadline_periods : o.deadline_periods;
  std::optional<ControlSession> session = declaredSession(r, decl);
  if (!session) {
    for (const auto* c : cmds) unexplain(r, *c, std::nan(""), "declaration invalid", o.max_listed);
    return r;
  }
  if (cmds.empty()) {
    r.start = "no command of this run was recorded (it never owned the loop while recorded)";
    return r;
  }
  const auto answer_at = answeredMeasurements(r, cmds, ms, by_seq);
  if (answer_at.empty()) {
    r.start = "no recorded measurement is answered by this run's commands";
    return r;
  }
  const int warmup = warmupFor(decl, r.period, o.warmup);
  const RunStart start = findStart(r, sts, ms, answer_at.begin()->first, warmup);
  replayRun(r, *session, ms, start, warmup, answer_at, record_gaps, decl.parameters, parameterChanges(sts), o);
  return r;
}

}  // namespace

std::vector<ControllerReexecution> reexecute(const LoopData& loop, const std::map<int64_t, std::string>& writer_guid,
                                             const std::vector<GapRow>& gaps, const ReexecOptions& o) {
  auto participant = [&](int64_t writer) {
    const auto it = writer_guid.find(writer);
    return it == writer_guid.end() ? std::string("?") : participantOf(it->second);
  };
  using Key = std::pair<std::string, std::string>;  // controller id, participant
  std::map<Key, std::vector<const CommandRow*>> commands;
  std::map<Key, std::vector<const StatusRow*>> statuses;
  for (const auto& c : loop.commands) commands[{c.controller_id, participant(c.writer)}].push_back(&c);
  for (const auto& s : loop.statuses) statuses[{s.controller_id, participant(s.writer)}].push_back(&s);
  std::set<Key> runs;
  for (const auto& [k, v] : commands) runs.insert(k);
  for (const auto& [k, v] : statuses) runs.insert(k);

  const auto& ms = loop.measurements;
  const double period = nominalPeriod(ms);
  MeasurementIndex by_seq;
  for (std::size_t i = 0; i < ms.size(); ++i) by_seq[ms[i].seq].push_back(i);
  const std::set<std::size_t> record_gaps = recordGaps(ms, gaps);

  std::vector<ControllerReexecution> out;
  for (const auto& key : runs) {
    ControllerReexecution r;
    r.controller_id = key.first;
    r.participant = key.second;
    describeRun(r, commands[key], statuses[key], writer_guid);
    out.push_back(reexecuteRun(std::move(r), commands[key], statuses[key], ms, by_seq, record_gaps, period, o));
  }
  // Runs of one controller id numbered in the order they appear in the record.
  std::stable_sort(out.begin(), out.end(), [](const ControllerReexecution& a, const ControllerReexecution& b) {
    return a.controller_id != b.controller_id ? a.controller_id < b.controller_id : a.first_ns < b.first_ns;
  });
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i].run = i > 0 && out[i - 1].controller_id == out[i].controller_id ? out[i - 1].run + 1 : 1;
  return out;
}

}  // namespace cstr::historian
