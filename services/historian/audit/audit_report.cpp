#include "audit/audit_report.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "audit/audit_sections.hpp"
#include "cstr/number_text.hpp"
#include "cstr/tooling/plot.hpp"
#include "cstr/version.hpp"
#include "store/verify.hpp"
#include "cstr/plant_sequence.hpp"

namespace cstr::historian {

using nlohmann::ordered_json;
namespace fs = std::filesystem;

namespace {

std::string num(double v, int digits = 6) { return std::isnan(v) ? "n/a" : significant(v, digits); }

ordered_json metricsJson(const StepMetrics& m) {
  return ordered_json{{"rise_time", m.rise_time},
                      {"settling_time", m.settling_time},
                      {"overshoot_pct", m.overshoot_pct},
                      {"peak_time", m.peak_time},
                      {"iae", m.iae},
                      {"ise", m.ise},
                      {"itae", m.itae},
                      {"u_min", m.u_min},
                      {"u_max", m.u_max},
                      {"u_total_variation", m.u_total_variation},
                      {"undershoot_pct", m.undershoot_pct}};
}

std::string controllerLabel(const std::string& c) { return c.empty() ? "(none: starting or fail-safe)" : c; }

struct Entry {
  int64_t t_ns = 0;
  std::string kind;
  std::string text;
  ordered_json extra = ordered_json::object();
  // Entries with the same non-empty group that repeat are printed as one line in the Markdown
  // (e.g. fail-safe flapping); "" = always on a line of its own (requests, decisions).
  std::string group{};
};

// A change of the controller the plant applied, at measurement `index`, classified once for the
// timeline, the in-charge table and the trend plot.
struct ControllerChange {
  std::size_t index = 0;
  std::string kind;  // controller.changed | swap.effective | failover
  std::string why;
  const ActiveControllerRow* decision = nullptr;  // swap.effective: the decision that named it
};

std::vector<ControllerChange> controllerChanges(const LoopData& d) {
  std::vector<ControllerChange> out;
  const auto& ms = d.measurements;
  for (std::size_t i = 1; i < ms.size(); ++i) {
    const auto& a = ms[i - 1];
    const auto& b = ms[i];
    if (b.applied_controller == a.applied_controller || b.applied_controller.empty()) continue;
    ControllerChange c{i, "controller.changed", "", nullptr};
    if (a.applied_controller.empty()) {
      c.why = a.mode == PlantMode::FailSafe ? "control resumed after fail-safe" : "first command applied";
    } else {
      const ActiveControllerRow* decision = nullptr;
      for (const auto& ac : d.actives)
        if (ac.src_ns <= b.src_ns) decision = &ac;
      if (decision && decision->controller_id == b.applied_controller) {
        c.kind = "swap.effective";
        c.why = "swap to epoch " + std::to_string(decision->epoch);
        c.decision = decision;
      } else {
        c.kind = "failover";
        c.why = "no supervisor decision named it: failover by ownership";
      }
    }
    out.push_back(std::move(c));
  }
  return out;
}

// Maximal runs of FAILSAFE samples, as [first, last] indices into the measurements.
std::vector<std::pair<std::size_t, std::size_t>> failsafeRuns(const std::vector<MeasurementRow>& ms) {
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (std::size_t i = 0; i < ms.size();) {
    if (ms[i].mode != PlantMode::FailSafe) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < ms.size() && ms[j + 1].mode == PlantMode::FailSafe) ++j;
    out.emplace_back(i, j);
    i = j + 1;
  }
  return out;
}

// First measurement at or after t_ns satisfying pred, from index `from`.
template <class Pred>
std::optional<std::size_t> firstAfter(const std::vector<MeasurementRow>& ms, int64_t t_ns, Pred pred) {
  for (std::size_t i = 0; i < ms.size(); ++i)
    if (ms[i].src_ns >= t_ns && pred(ms[i])) return i;
  return std::nullopt;
}

// A decision written before the recording began reached the historian as durable history on
// joining. Its delay to the first measurement would measure the historian's start, not the loop:
// none is given, only whether the record opens with it in force.
template <class InForce>
void markJoined(Entry& e, const std::vector<MeasurementRow>& ms, InForce in_force) {
  e.text = kBeforeRecording + e.text + "; received on joining (durable history)";
  e.text += ms.empty()             ? "; no measurement recorded"
            : in_force(ms.front()) ? "; in force at the first recorded sample " + std::to_string(ms.front().seq)
                                   : "; not in force at the first recorded sample " + std::to_string(ms.front().seq);
  e.extra["joined"] = true;
}

double bumpAt(const std::vector<MeasurementRow>& ms, std::size_t k) {
  return k > 0 && ms[k].seq == ms[k - 1].seq + 1 ? ms[k].u_applied - ms[k - 1].u_applied : std::nan("");
}

std::vector<Entry> loopTimeline(const LoopData& d) {
  std::vector<Entry> out;
  const auto& ms = d.measurements;
  for (const auto& s : d.setpoints) {
    Entry e{s.src_ns, "setpoint",
            "setpoint " + num(s.value) + " mol/L requested by '" + s.requested_by + "' (request " +
                std::to_string(s.request_id) + ")"};
    e.extra = {{"value", s.value}, {"requested_by", s.requested_by}, {"request_id", s.request_id}, {"rid", s.rid}};
    if (s.joined) {
      markJoined(e, ms, [&](const MeasurementRow& m) { return m.setpoint == s.value; });
    } else if (auto k = firstAfter(ms, s.src_ns, [&](const MeasurementRow& m) { return m.setpoint == s.value; })) {
      const double delay = static_cast<double>(ms[*k].src_ns - s.src_ns) / 1e6;
      e.text += "; in force from sample " + std::to_string(ms[*k].seq) + " (t = " + num(ms[*k].model_time) + " min), " +
                num(delay, 4) + " ms later";
      e.extra["effective_sample"] = ms[*k].seq;
      e.extra["effective_model_time"] = ms[*k].model_time;
      e.extra["delay_ms"] = delay;
    } else {
      e.text += "; never in force in the record";
    }
    out.push_back(std::move(e));
  }
  for (const auto& a : d.actives) {
    Entry e{a.src_ns, "swap",
            "epoch " + std::to_string(a.epoch) + ": '" + a.controller_id + "' put in charge by '" + a.requested_by +
                "' (" + a.reason + ")"};
    e.extra = {{"epoch", a.epoch},
               {"controller", a.controller_id},
               {"requested_by", a.requested_by},
               {"reason", a.reason},
               {"rid", a.rid}};
    if (a.joined) {
      markJoined(e, ms, [&](const MeasurementRow& m) { return m.applied_controller == a.controller_id; });
    } else if (auto k = firstAfter(ms, a.src_ns,
                                   [&](const MeasurementRow& m) { return m.applied_controller == a.controller_id; })) {
      const double bump = bumpAt(ms, *k);
      e.text += "; took effect at sample " + std::to_string(ms[*k].seq) + ", " +
                num(static_cast<double>(ms[*k].src_ns - a.src_ns) / 1e6, 4) + " ms later, bump " + num(bump) + " 1/min";
      e.extra["effective_sample"] = ms[*k].seq;
      e.extra["delay_ms"] = static_cast<double>(ms[*k].src_ns - a.src_ns) / 1e6;
      e.extra["bump"] = bump;
    } else {
      e.text += "; never took effect in the record";
    }
    out.push_back(std::move(e));
  }
  for (const auto& dist : d.disturbances) {
    Entry e{dist.src_ns, "disturbance",
            "C_Af " + num(dist.c_af) + " mol/L requested by '" + dist.requested_by + "' (request " +
                std::to_string(dist.request_id) + ")"};
    e.extra = {{"c_af", dist.c_af}, {"requested_by", dist.requested_by}, {"rid", dist.rid}};
    if (dist.joined) markJoined(e, ms, [&](const MeasurementRow& m) { return m.c_af == dist.c_af; });
    else if (auto k = firstAfter(ms, dist.src_ns, [&](const MeasurementRow& m) { return m.c_af == dist.c_af; }))
      e.text += "; in force from sample " + std::to_string(ms[*k].seq);
    out.push_back(std::move(e));
  }
  // Who the plant applied, sample by sample: changes of controller and fail-safe periods.
  for (const auto& c : controllerChanges(d)) {
    const auto& a = ms[c.index - 1];
    const auto& b = ms[c.index];
    const double bump = bumpAt(ms, c.index);
    Entry e{b.src_ns, c.kind,
            "sample " + std::to_string(b.seq) + ": '" + controllerLabel(a.applied_controller) + "' -> '" +
                b.applied_controller + "' (" + c.why + "), bump " + num(bump) + " 1/min"};
    e.extra = {{"sample", b.seq}, {"from", a.applied_controller}, {"to", b.applied_controller}, {"bump", bump}};
    // A resumption after fail-safe repeats with every fail-safe episode; swaps and failovers are
    // decisions and always stand alone.
    if (c.kind == "controller.changed") e.group = "'" + b.applied_controller + "' applied again (" + c.why + ")";
    out.push_back(std::move(e));
  }
  for (const auto& [i, j] : failsafeRuns(ms)) {
    const double wall = static_cast<double>(ms[j].src_ns - ms[i].src_ns) / 1e9;
    Entry e{ms[i].src_ns, "failsafe",
            "fail-safe from sample " + std::to_string(ms[i].seq) + " to " + std::to_string(ms[j].seq) + " (" +
                std::to_string(j - i + 1) + " samples, " + num(ms[j].model_time - ms[i].model_time) + " min, " +
                num(wall, 4) + " s wall), D held at " + num(ms[i].u_applied) + " 1/min" +
                (j + 1 < ms.size() ? "" : "; still in fail-safe at the end of the record")};
    e.extra = {{"first_sample", ms[i].seq}, {"last_sample", ms[j].seq}, {"samples", j - i + 1}, {"wall_s", wall}};
    e.group = "fail-safe period";
    out.push_back(std::move(e));
  }
  for (const auto& ev : d.events) {
    const bool alarm = isAlarmSeverity(ev.severity);
    const std::string severity = recordText(ev.severity);
    const bool refused = ev.code.find("refused") != std::string::npos;
    const bool notable = ev.severity == EventSeverity::Warning || ev.code.rfind("failsafe.", 0) == 0 ||
                         ev.code.rfind("controller.", 0) == 0 || ev.code.rfind("tune.", 0) == 0 ||
                         ev.code.rfind("plant.", 0) == 0;
    if (!alarm && !refused && !notable) continue;
    Entry e{ev.src_ns,
            alarm     ? "alarm"
            : refused ? "refused"
                      : "event",
            severity + " " + ev.code + " from '" + ev.source + "': " + ev.text};
    e.extra = {{"severity", severity}, {"code", ev.code},   {"source", ev.source}, {"seq", ev.seq},
               {"sample", ev.sample},  {"value", ev.value}, {"rid", ev.rid}};
    if (ev.joined) {
      e.text = kBeforeRecording + e.text;
      e.extra["joined"] = true;
    }
    e.group = severity + " " + ev.code + " from '" + ev.source + "'";
    out.push_back(std::move(e));
  }
  for (const auto& r : d.replies) {
    if (r.ok) continue;
    std::string command;
    for (const auto& q : d.requests)
      if (q.request_id == r.request_id && q.client_id == r.client_id) command = q.command + " " + q.args;
    Entry e{r.src_ns, "refused",
            "request " + std::to_string(r.request_id) + " from '" + r.client_id + "'" +
                (command.empty() ? "" : " (" + command + ")") + " refused (code " + std::to_string(r.code) +
                "): " + r.message};
    e.extra = {{"request_id", r.request_id}, {"client", r.client_id}, {"code", r.code}, {"rid", r.rid}};
    out.push_back(std::move(e));
  }
  std::stable_sort(out.begin(), out.end(), [](const Entry& a, const Entry& b) { return a.t_ns < b.t_ns; });
  return out;
}

// The rows of durable topics received on joining, every loop: how many, and the oldest's time.
std::pair<uint64_t, int64_t> joinedRows(const AuditData& d) {
  uint64_t n = 0;
  int64_t oldest = INT64_MAX;
  const auto count = [&](const auto& rows) {
    for (const auto& r : rows)
      if (r.joined) {
        ++n;
        oldest = std::min(oldest, r.src_ns);
      }
  };
  for (const auto& [loop, ld] : d.loops) {
    count(ld.setpoints);
    count(ld.actives);
    count(ld.disturbances);
    count(ld.events);
  }
  count(d.global_events);
  return {n, oldest};
}

// The record's span is the recording sessions': from the first session's start to the last
// recorded measurement. Durable history older than that is counted apart, never as record time.
ordered_json recordJson(const AuditData& d) {
  const auto [joined, oldest] = joinedRows(d);
  ordered_json r{{"recording_started_utc", d.sessions.empty() ? "" : isoUtc(d.sessions.front().started_ns)},
                 {"first_measurement_utc", d.span.empty() ? "" : isoUtc(d.span.first_ns)},
                 {"last_measurement_utc", d.span.empty() ? "" : isoUtc(d.span.last_ns)},
                 {"measurements", d.span.measurements},
                 {"rows_received_on_joining", joined},
                 {"oldest_received_on_joining_utc", joined ? isoUtc(oldest) : ""}};
  return r;
}

std::string recordSpanText(const AuditData& d) {
  std::string t =
      d.sessions.empty() ? "no recording session" : "recorded from " + isoUtc(d.sessions.front().started_ns);
  t += d.span.empty() ? ", no measurement"
                      : " to " + isoUtc(d.span.last_ns) + " (UTC), first measurement " + isoUtc(d.span.first_ns) +
                            " (+S/-S count from the first/last)";
  const auto [joined, oldest] = joinedRows(d);
  if (joined)
    t += "; " + std::to_string(joined) + " row(s) received on joining, written before recording began (from " +
         isoUtc(oldest) + "), marked [before recording]";
  return t;
}

ordered_json entriesJson(const std::vector<Entry>& es) {
  ordered_json a = ordered_json::array();
  for (const auto& e : es) {
    ordered_json j{{"time_utc", isoUtc(e.t_ns)}, {"t_ns", e.t_ns}, {"kind", e.kind}, {"text", e.text}};
    for (const auto& [k, v] : e.extra.items()) j[k] = v;
    a.push_back(j);
  }
  return a;
}

// One Markdown row of the timeline: a single entry, or a group of repeated ones.
struct TimelineRow {
  int64_t t0 = 0, t1 = 0;
  std::string kind;
  std::string text;
  std::size_t count = 1;
};

// An entry stands alone unless at least kGroupMin entries of its group occur with no ungrouped
// entry (a request, a decision) between them: those become one row, so a stretch of flapping
// reads as one line between the decisions that frame it.
std::vector<TimelineRow> groupTimeline(const std::vector<Entry>& es) {
  constexpr std::size_t kGroupMin = 3;
  std::vector<TimelineRow> rows;
  auto single = [](const Entry& e) { return TimelineRow{e.t_ns, e.t_ns, e.kind, e.text, 1}; };
  for (std::size_t i = 0; i < es.size();) {
    if (es[i].group.empty()) {
      rows.push_back(single(es[i++]));
      continue;
    }
    std::size_t j = i;
    while (j < es.size() && !es[j].group.empty()) ++j;
    std::map<std::string, std::vector<std::size_t>> members;
    for (std::size_t k = i; k < j; ++k) members[es[k].group].push_back(k);
    for (std::size_t k = i; k < j; ++k) {
      const auto& m = members[es[k].group];
      if (m.size() < kGroupMin) {
        rows.push_back(single(es[k]));
        continue;
      }
      if (m.front() != k) continue;
      const Entry& first = es[m.front()];
      const Entry& last = es[m.back()];
      uint64_t samples = 0;
      double wall = 0;
      for (std::size_t x : m) {
        if (es[x].extra.contains("samples")) samples += es[x].extra["samples"].get<uint64_t>();
        if (es[x].extra.contains("wall_s")) wall += es[x].extra["wall_s"].get<double>();
      }
      TimelineRow r{first.t_ns, last.t_ns, first.kind, "", m.size()};
      r.text = first.group + " \u00d7" + std::to_string(m.size()) + " between " + isoUtc(first.t_ns) + " and " +
               isoUtc(last.t_ns);
      if (samples > 0) r.text += ", " + std::to_string(samples) + " samples and " + num(wall, 4) + " s wall in all";
      r.text += "; first: " + first.text;
      rows.push_back(std::move(r));
    }
    i = j;
  }
  return rows;
}

// "HH:MM:SS" (UTC) of a source timestamp: the wall-clock tics of the trend.
std::string clockUtc(int64_t ns) {
  const std::string iso = isoUtc(ns);  // 2025-03-01T12:00:00.250Z
  const auto t = iso.find('T');
  return t == std::string::npos ? iso : iso.substr(t + 1, 8);
}

void writePng(const std::string& loop, const LoopData& d, const std::string& path) {
  const auto& ms = d.measurements;
  tooling::Figure fig;
  fig.title = "loop " + loop + ": recorded trend";
  fig.subtitle = "UTC " + isoUtc(ms.front().src_ns) + " to " + isoUtc(ms.back().src_ns) + "; model time " +
                 num(ms.front().model_time, 6) + " to " + num(ms.back().model_time, 6) + " min";
  fig.xlabel = "model time [min]";
  fig.x2label = "UTC (source time of the sample)";
  fig.height = 900;
  tooling::Series y{"C_B", {}, {}, "lines lw 1.5 lc rgb '#1f77b4'"};
  tooling::Series r{"setpoint", {}, {}, "steps lw 1.2 dt 2 lc rgb 'black'"};
  tooling::Series caf{"C_Af", {}, {}, "steps lw 1.5 lc rgb '#8c564b'"};
  tooling::Series u{"D applied", {}, {}, "steps lw 1.2 lc rgb '#2ca02c'"};
  for (const auto& m : ms) {
    y.x.push_back(m.model_time);
    y.y.push_back(m.c_b);
    r.x.push_back(m.model_time);
    r.y.push_back(m.setpoint);
    caf.x.push_back(m.model_time);
    caf.y.push_back(m.c_af);
    u.x.push_back(m.model_time);
    u.y.push_back(m.u_applied);
  }
  fig.panels.push_back({"C_B [mol/L]", {y, r}, ""});
  fig.panels.push_back({"C_Af [mol/L]", {caf}, ""});
  fig.panels.push_back({"D [1/min]", {u}, ""});
  // Six wall-clock tics at evenly spaced samples: model time and wall time need not be
  // proportional (a plant restart, a different time scale), so each tic is a real sample's.
  constexpr std::size_t kTics = 6;
  for (std::size_t k = 0; k < kTics && ms.size() > 1; ++k) {
    const auto& m = ms[k * (ms.size() - 1) / (kTics - 1)];
    fig.x2tics.emplace_back(m.model_time, clockUtc(m.src_ns));
  }
  // What explains a jump in C_B: each change the plant reports, at the first sample showing it.
  for (std::size_t i = 1; i < ms.size(); ++i) {
    if (ms[i].setpoint != ms[i - 1].setpoint)
      fig.markers.push_back({ms[i].model_time, "setpoint step", "#d62728", "r = " + num(ms[i].setpoint, 4)});
    if (ms[i].c_af != ms[i - 1].c_af)
      fig.markers.push_back({ms[i].model_time, "disturbance", "#8c564b", "C_Af = " + num(ms[i].c_af, 4)});
  }
  for (const auto& c : controllerChanges(d)) {
    if (c.kind == "swap.effective")
      fig.markers.push_back({ms[c.index].model_time, "swap", "#9467bd", "-> " + ms[c.index].applied_controller});
    else if (c.kind == "failover")
      fig.markers.push_back(
          {ms[c.index].model_time, "failover", "#ff7f0e", "failover -> " + ms[c.index].applied_controller});
  }
  // Too many labels overlap into noise; the colours and the legend still tell the kinds apart.
  if (fig.markers.size() > 24)
    for (auto& m : fig.markers) m.label.clear();
  for (const auto& [i, j] : failsafeRuns(ms)) {
    // A one-sample period still gets a visible width: up to the next sample.
    const double x1 = j + 1 < ms.size() ? ms[j + 1].model_time : ms[j].model_time;
    fig.spans.push_back({ms[i].model_time, x1, "fail-safe", "#ff9896"});
  }
  tooling::renderPng(fig, path);
}

}  // namespace

std::vector<Segment> segmentLoop(const std::vector<MeasurementRow>& ms) {
  std::vector<Segment> out;
  if (ms.empty()) return out;
  std::size_t first = 0;
  std::string kind = "start";
  auto close = [&](std::size_t last) {
    Segment s;
    s.first = first;
    s.last = last;
    s.kind = kind;
    s.controller = ms[first].applied_controller;
    for (std::size_t i = first + 1; i <= last; ++i)
      if (ms[i].seq > ms[i - 1].seq + 1) s.missing += ms[i].seq - ms[i - 1].seq - 1;
    const std::size_t n = last - first + 1;
    if (n >= 2) {
      std::vector<double> t, y, r, u;
      for (std::size_t i = first; i <= last; ++i) {
        t.push_back(ms[i].model_time);
        y.push_back(ms[i].c_b);
        r.push_back(ms[i].setpoint);
        u.push_back(ms[i].u_applied);
      }
      const double r0 = r.front();
      const double y0 = y.front();
      const bool step =
          (kind == "setpoint step" || (kind == "start" && std::abs(r0 - y0) > 0.02 * std::abs(r0))) && r0 != y0;
      try {
        if (step) {
          s.metrics = stepMetrics(t, y, r, u, StepWindow{t.front(), y0, r0});
          s.metrics_kind = "step";
        } else {
          s.metrics = disturbanceMetrics(t, y, r, u, t.front());
          s.metrics_kind = "regulatory";
        }
      } catch (const std::exception&) {
        s.metrics.reset();
        s.metrics_kind = "";
      }
    }
    out.push_back(std::move(s));
  };
  for (std::size_t i = 1; i < ms.size(); ++i) {
    const auto& a = ms[i - 1];
    const auto& b = ms[i];
    std::string k;
    if (plantRestarted(a.seq, b.seq)) k = "plant restart";
    else if (b.setpoint != a.setpoint) k = "setpoint step";
    else if (b.c_af != a.c_af) k = "disturbance";
    else if (b.applied_controller != a.applied_controller) k = "controller change";
    if (k.empty()) continue;
    close(i - 1);
    first = i;
    kind = k;
  }
  close(ms.size() - 1);
  return out;
}

std::string shellCommand(const std::vector<std::string>& args) {
  std::string out;
  for (const auto& a : args) {
    const bool plain = !a.empty() && a.find_first_not_of(
                                         "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                         "0123456789-_./=:,+@%") == std::string::npos;
    std::string q = a;
    if (!plain) {
      q = "'";
      for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      q += "'";
    }
    out += (out.empty() ? "" : " ") + q;
  }
  return out;
}

namespace {

// Who the plant applied, as stretches an auditor can read: a fail-safe interruption between two
// stretches of the same controller is counted inside that controller's stretch, not a new one.
struct Stint {
  std::size_t first = 0, last = 0;  // measurement indices, inclusive
  std::string controller;           // "" = nobody (starting, fail-safe)
  std::string how;
  std::size_t failsafe_periods = 0;
  std::size_t failsafe_samples = 0;
};

std::vector<Stint> inCharge(const LoopData& d) {
  const auto& ms = d.measurements;
  std::map<std::size_t, ControllerChange> change;
  for (auto& c : controllerChanges(d)) change[c.index] = c;
  struct Run {
    std::size_t first, last;
  };
  std::vector<Run> runs;
  for (std::size_t i = 0; i < ms.size();) {
    std::size_t j = i;
    while (j + 1 < ms.size() && ms[j + 1].applied_controller == ms[i].applied_controller) ++j;
    runs.push_back({i, j});
    i = j + 1;
  }
  std::vector<Stint> out;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const auto& r = runs[k];
    const std::string& who = ms[r.first].applied_controller;
    if (!out.empty() && !out.back().controller.empty()) {
      const bool gap_then_same =
          who.empty() && k + 1 < runs.size() && ms[runs[k + 1].first].applied_controller == out.back().controller;
      if (gap_then_same || who == out.back().controller) {
        if (who.empty()) {
          ++out.back().failsafe_periods;
          for (std::size_t i = r.first; i <= r.last; ++i)
            out.back().failsafe_samples += ms[i].mode == PlantMode::FailSafe;
        }
        out.back().last = r.last;
        continue;
      }
    }
    Stint s{r.first, r.last, who, "", 0, 0};
    if (who.empty()) {
      s.how = ms[r.first].mode == PlantMode::FailSafe ? "fail-safe: no valid command, input held" : "plant starting";
    } else if (r.first == 0) {
      s.how = "in charge at the start of the record";
    } else if (auto it = change.find(r.first); it != change.end()) {
      const auto& c = it->second;
      s.how = c.decision ? "swap, epoch " + std::to_string(c.decision->epoch) + ", requested by '" +
                               c.decision->requested_by + "' (" + c.decision->reason + ")"
                         : c.why;
    }
    out.push_back(std::move(s));
  }
  return out;
}

// The verdict's reason in one sentence, samples lost beside it: a gap is reported, not hidden.
std::string verdictReason(const AuditOutcome& o) {
  std::string why;
  if (!o.chain_ok) why += "the hash chain does not verify (the record was altered)";
  if (o.unexplained)
    why += (why.empty() ? "" : "; ") + std::to_string(o.unexplained) +
           " recorded command(s) are not explained by the declared controllers";
  if (why.empty()) why = "the record is unaltered and the declared controllers explain every recorded command";
  if (o.verdict == Verdict::Pass) why += "; no invariant of the loop is violated";
  if (!o.findings.empty()) why += "; " + std::to_string(o.findings.size()) + " finding(s), listed below";
  if (o.lost) why += "; " + std::to_string(o.lost) + " sample(s) were lost (see completeness)";
  return why;
}

struct LoopReport {
  std::vector<Entry> timeline;
  std::vector<Segment> segments;
  std::vector<ControllerReexecution> runs;
  std::vector<Stint> stints;
};

/// What the completeness section found, for the first page.
struct Completeness {
  std::map<std::string, uint64_t> by_kind;  // missing samples per gap kind
  uint64_t lost = 0;                        // DDS gaps of kind loss or outage
  uint64_t seq_missing = 0;                 // Measurement.seq holes per plant writer
};

void writeHeaderJson(ordered_json& j, const AuditOptions& o, const AuditData& d) {
  j["report"] = "cstr-historian audit";
  j["tool"] = std::string("cstr-historian ") + kVersion;
  j["command"] = o.command_line;
  j["generated_utc"] =
      isoUtc(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
                 .count());
  j["files"] = o.files;
  j["window"] = {{"from_utc", o.window.from_ns == INT64_MIN ? "" : isoUtc(o.window.from_ns)},
                 {"to_utc", o.window.to_ns == INT64_MAX ? "" : isoUtc(o.window.to_ns)}};
  j["record"] = recordJson(d);
}

void writeChain(ordered_json& j, std::ostream& md, const VerifyResult& chain) {
  j["chain"] = chain.toJson();
  md << "## Chain verification\n\n"
     << (chain.ok() ? "**Intact.** " : "**FAILED.** ") << "\n\n```\n"
     << chain.summary() << "```\n\n";
}

void writeSessions(ordered_json& j, std::ostream& md, const AuditData& d) {
  ordered_json sessions = ordered_json::array();
  md << "## Recording sessions\n\n| started (UTC) | reason | domain | host | pid | file |\n|---|---|---|---|---|---|\n";
  for (const auto& s : d.sessions) {
    sessions.push_back({{"rid", s.rid},
                        {"started_utc", isoUtc(s.started_ns)},
                        {"reason", s.reason},
                        {"domain", s.domain},
                        {"host", s.host},
                        {"pid", s.pid},
                        {"version", s.version},
                        {"file", s.file}});
    md << "| " << isoUtc(s.started_ns) << " | " << s.reason << " | " << s.domain << " | " << s.host << " | " << s.pid
       << " | " << fs::path(s.file).filename().string() << " |\n";
  }
  j["sessions"] = sessions;
  md << "\n";
}

/// Measurement.seq continuity per plant writer (a restarted plant is a new writer).
ordered_json measurementContinuity(const AuditData& d, uint64_t& seq_missing) {
  ordered_json continuity = ordered_json::array();
  for (const auto& [loop, ld] : d.loops) {
    std::map<int64_t, std::vector<uint64_t>> per_writer;
    for (const auto& m : ld.measurements) per_writer[m.writer].push_back(m.seq);
    for (auto& [w, seqs] : per_writer) {
      std::sort(seqs.begin(), seqs.end());
      seqs.erase(std::unique(seqs.begin(), seqs.end()), seqs.end());
      const uint64_t expected = seqs.back() - seqs.front() + 1;
      seq_missing += expected - seqs.size();
      continuity.push_back({{"loop", loop},
                            {"plant_writer", d.writer_guid.count(w) ? d.writer_guid.at(w) : ""},
                            {"first_seq", seqs.front()},
                            {"last_seq", seqs.back()},
                            {"received", seqs.size()},
                            {"missing", expected - seqs.size()}});
    }
  }
  return continuity;
}

Completeness writeCompleteness(ordered_json& j, std::ostream& md, const AuditData& d, const TimeWindow& window) {
  Completeness c;
  ordered_json gaps = ordered_json::array();
  for (const auto& g : d.gaps) {
    if (!window.contains(g.detected_ns)) continue;
    c.by_kind[g.kind] += g.count;
    if (g.basis == "dds" && (g.kind == "loss" || g.kind == "outage")) c.lost += g.count;
    gaps.push_back({{"rid", g.rid},
                    {"detected_utc", isoUtc(g.detected_ns)},
                    {"topic", g.topic},
                    {"writer", g.writer_guid},
                    {"basis", g.basis},
                    {"source", g.source},
                    {"first_missing", g.first_missing},
                    {"last_missing", g.last_missing},
                    {"count", g.count},
                    {"kind", g.kind}});
  }
  const ordered_json continuity = measurementContinuity(d, c.seq_missing);
  j["completeness"] = {{"samples_per_topic", d.samples_per_topic},
                       {"gaps", gaps},
                       {"missing_by_kind", c.by_kind},
                       {"samples_lost", c.lost},
                       {"measurement_continuity", continuity}};
  md << "## Data completeness\n\n";
  md << "Samples lost (DDS sequence gaps of kind loss or outage): **" << c.lost << "**.\n\n";
  md << "| topic | samples recorded |\n|---|---|\n";
  for (const auto& [t, n] : d.samples_per_topic) md << "| " << t << " | " << n << " |\n";
  md << "\n";
  if (gaps.empty()) {
    md << "No gap in any writer's sequence numbers.\n\n";
  } else {
    md << "| detected (UTC) | topic | writer / source | seq | count | kind |\n|---|---|---|---|---|---|\n";
    for (const auto& g : gaps)
      md << "| " << g["detected_utc"].get<std::string>() << " | " << g["topic"].get<std::string>() << " | "
         << (g["basis"] == "dds" ? g["writer"].get<std::string>() : "source " + g["source"].get<std::string>()) << " | "
         << g["first_missing"].get<uint64_t>() << ".." << g["last_missing"].get<uint64_t>() << " | "
         << g["count"].get<uint64_t>() << " | " << g["kind"].get<std::string>() << " |\n";
    md << "\n";
  }
  md << "Measurement sequence continuity (Measurement.seq per plant writer):\n\n| loop | first | last | received | "
        "missing |\n|---|---|---|---|---|\n";
  for (const auto& row : continuity)
    md << "| " << row["loop"].get<std::string>() << " | " << row["first_seq"].get<uint64_t>() << " | "
       << row["last_seq"].get<uint64_t>() << " | " << row["received"].get<uint64_t>() << " | "
       << row["missing"].get<uint64_t>() << " |\n";
  md << "\n";
  return c;
}

void writeTimeline(ordered_json& jl, std::ostream& md, const LoopData& ld, const AuditData& d, LoopReport& rep) {
  rep.timeline = loopTimeline(ld);
  jl["timeline"] = entriesJson(rep.timeline);
  rep.stints = inCharge(ld);
  ordered_json js_in = ordered_json::array();
  for (const auto& st : rep.stints)
    js_in.push_back({{"controller", st.controller},
                     {"from_utc", isoUtc(ld.measurements[st.first].src_ns)},
                     {"to_utc", isoUtc(ld.measurements[st.last].src_ns)},
                     {"first_sample", ld.measurements[st.first].seq},
                     {"last_sample", ld.measurements[st.last].seq},
                     {"how", st.how},
                     {"failsafe_periods", st.failsafe_periods},
                     {"failsafe_samples", st.failsafe_samples}});
  jl["in_charge"] = js_in;
  md << "### Timeline\n\nEvery entry in time order; an entry repeated at least 3 times with no request or decision "
        "between its repetitions is one line (\u00d7N, first and last time; each is in audit.json).\n\n";
  if (rep.timeline.empty()) {
    md << "Nothing notable.\n\n";
    return;
  }
  md << "| time (UTC) | kind | what |\n|---|---|---|\n";
  bool before = false;  // durable history comes first (it is older); a line marks where recording began
  for (const auto& r : groupTimeline(rep.timeline)) {
    const bool joined = r.text.rfind(kBeforeRecording, 0) == 0;
    if (before && !joined && !d.sessions.empty())
      md << "| " << isoUtc(d.sessions.front().started_ns)
         << " | recording | **recording began**: the rows above were received on joining |\n";
    before = joined;
    md << "| " << isoUtc(r.t0) << (r.count > 1 ? " .. " + isoUtc(r.t1) : "") << " | " << r.kind
       << (r.count > 1 ? " \u00d7" + std::to_string(r.count) : "") << " | " << r.text << " |\n";
  }
  md << "\n";
}

/// flap_end[i]: for the first of >= 3 consecutive controller-change segments, one past the last of
/// them; for the others of such a run, 1 (printed within the first's row); else 0. Only hand-overs
/// between nobody and one controller: a swap to another one ends the run.
std::vector<std::size_t> flapRuns(const std::vector<Segment>& segments) {
  std::vector<std::size_t> flap_end(segments.size(), 0);
  for (std::size_t i = 0; i < segments.size();) {
    std::size_t k = i;
    std::string who;
    while (k < segments.size() && segments[k].kind == "controller change" &&
           (segments[k].controller.empty() || who.empty() || segments[k].controller == who)) {
      if (who.empty()) who = segments[k].controller;
      ++k;
    }
    if (k - i >= 3) {
      flap_end[i] = k;
      for (std::size_t x = i + 1; x < k; ++x) flap_end[x] = 1;
    }
    i = k > i ? k : i + 1;
  }
  return flap_end;
}

ordered_json segmentJson(const Segment& s, std::size_t index, const MeasurementRow& a, const MeasurementRow& b) {
  ordered_json seg{{"index", index},
                   {"kind", s.kind},
                   {"controller", s.controller},
                   {"first_sample", a.seq},
                   {"last_sample", b.seq},
                   {"first_rid", a.rid},
                   {"last_rid", b.rid},
                   {"t_start", a.model_time},
                   {"t_end", b.model_time},
                   {"samples", s.last - s.first + 1},
                   {"missing_samples", s.missing},
                   {"setpoint", a.setpoint},
                   {"y0", a.c_b},
                   {"metrics_kind", s.metrics_kind}};
  seg["metrics"] = s.metrics ? metricsJson(*s.metrics) : ordered_json(nullptr);
  return seg;
}

/// One Markdown row for the stretch of hand-overs segments[first, end) (fail-safe flapping).
void writeFlapRow(std::ostream& md, const LoopData& ld, const std::vector<Segment>& segments, std::size_t first,
                  std::size_t end) {
  std::set<std::string> who;
  std::size_t samples = 0;
  for (std::size_t k = first; k < end; ++k) {
    who.insert(controllerLabel(segments[k].controller));
    samples += segments[k].last - segments[k].first + 1;
  }
  std::string names;
  for (const auto& w : who) names += (names.empty() ? "" : ", ") + w;
  md << "| " << first << "-" << end - 1 << " | controller change \u00d7" << end - first << " | " << names << " | "
     << samples << " | " << num(ld.measurements[segments[first].first].model_time, 5) << "-"
     << num(ld.measurements[segments[end - 1].last].model_time, 5) << " | | | | | | | |\n";
}

void writeSegmentRow(std::ostream& md, const Segment& s, std::size_t i, const MeasurementRow& a,
                     const MeasurementRow& b) {
  md << "| " << i << " | " << s.kind << " | " << controllerLabel(s.controller) << " | " << s.last - s.first + 1 << " | "
     << num(a.model_time, 5) << "-" << num(b.model_time, 5) << " | " << s.metrics_kind << " | "
     << (s.metrics ? num(s.metrics->rise_time, 4) : "") << " | " << (s.metrics ? num(s.metrics->settling_time, 4) : "")
     << " | " << (s.metrics ? num(s.metrics->overshoot_pct, 4) : "") << " | "
     << (s.metrics ? num(s.metrics->iae, 5) : "") << " | " << (s.metrics ? num(s.metrics->ise, 5) : "") << " | "
     << (s.metrics ? num(s.metrics->itae, 5) : "") << " |\n";
}

void writePerformance(ordered_json& jl, std::ostream& md, const LoopData& ld, LoopReport& rep) {
  rep.segments = segmentLoop(ld.measurements);
  const auto& segments = rep.segments;
  ordered_json js = ordered_json::array();
  struct Totals {
    uint64_t segments = 0, samples = 0;
    double minutes = 0, iae = 0, ise = 0;
  };
  std::map<std::string, Totals> per_controller;
  md << "### Performance per segment\n\nMetrics of common/ (cstr::stepMetrics for setpoint steps, "
        "cstr::disturbanceMetrics otherwise); times in model minutes from the segment start.\n\n"
        "| # | kind | controller | samples | t [min] | metrics | rise | settling | overshoot % | IAE | ISE | ITAE |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  const auto flap_end = flapRuns(segments);
  for (std::size_t i = 0; i < segments.size(); ++i) {
    const auto& s = segments[i];
    const auto& a = ld.measurements[s.first];
    const auto& b = ld.measurements[s.last];
    js.push_back(segmentJson(s, i, a, b));
    auto& tot = per_controller[s.controller];
    ++tot.segments;
    tot.samples += s.last - s.first + 1;
    tot.minutes += b.model_time - a.model_time;
    if (s.metrics) {
      tot.iae += s.metrics->iae;
      tot.ise += s.metrics->ise;
    }
    // A stretch of hand-overs (fail-safe flapping) is one row; each segment is in audit.json.
    if (flap_end[i] > i + 1) writeFlapRow(md, ld, segments, i, flap_end[i]);
    if (flap_end[i] == 0) writeSegmentRow(md, s, i, a, b);
  }
  jl["segments"] = js;
  ordered_json jc = ordered_json::object();
  md << "\n### Performance per controller\n\n| controller | segments | samples | minutes | IAE | ISE |\n"
        "|---|---|---|---|---|---|\n";
  for (const auto& [c, t] : per_controller) {
    jc[c] = {{"segments", t.segments}, {"samples", t.samples}, {"minutes", t.minutes}, {"iae", t.iae}, {"ise", t.ise}};
    md << "| " << controllerLabel(c) << " | " << t.segments << " | " << t.samples << " | " << num(t.minutes, 5) << " | "
       << num(t.iae, 5) << " | " << num(t.ise, 5) << " |\n";
  }
  jl["controllers"] = jc;
}

ordered_json reexecutionJson(const ControllerReexecution& r) {
  ordered_json params = ordered_json::object();
  for (const auto& [k, v] : r.parameters) params[k] = v;
  ordered_json un = ordered_json::array();
  for (const auto& u : r.unexplained)
    un.push_back({{"rid", u.rid},
                  {"answers_seq", u.answers_seq},
                  {"recorded_u", u.recorded},
                  {"reexecuted_u", u.expected},
                  {"difference", u.recorded - u.expected},
                  {"why", u.why}});
  return {{"controller", r.controller_id},
          {"run", r.run},
          {"participant", r.participant},
          {"writers", r.writers},
          {"first_utc", isoUtc(r.first_ns)},
          {"last_utc", isoUtc(r.last_ns)},
          {"epochs", r.epochs},
          {"first_compared_sample", r.first_compared_seq},
          {"last_compared_sample", r.last_compared_seq},
          {"algorithm", r.algorithm},
          {"parameters", params},
          {"ignored_parameters", r.ignored_parameters},
          {"start", r.start},
          {"period_min", r.period},
          {"deadline_periods", r.deadline_periods},
          {"timing", r.timing_declared ? "declared" : "assumed"},
          {"commands", r.commands},
          {"compared", r.compared},
          {"explained", r.explained},
          {"not_checked", r.not_checked},
          {"not_seen", r.not_seen},
          {"unexplained_count", r.unexplained_total},
          {"parameter_changes", r.parameter_changes},
          {"max_abs_difference", r.max_abs_diff},
          {"error", r.error},
          {"unexplained", un}};
}

void writeReexecutionRun(std::ostream& md, const ControllerReexecution& r) {
  md << "- " << runLabel(r) << ", " << (r.algorithm.empty() ? "?" : r.algorithm) << ": " << r.commands
     << " commands recorded, " << r.compared << " compared, " << r.explained << " explained, **" << r.unexplained_total
     << " unexplained**, " << r.not_checked << " not checked, " << r.not_seen
     << " samples it never answered left out; max |difference| " << num(r.max_abs_diff, 3) << ". " << r.start
     << (r.error.empty() ? "" : ". " + r.error) << "\n";
  if (!r.parameters.empty()) {
    md << "  - declared:";
    for (const auto& [k, v] : r.parameters) md << " " << k << "=" << num(v, 10);
    md << "\n";
  }
  if (!r.ignored_parameters.empty()) {
    md << "  - not reproducible offline:";
    for (const auto& p : r.ignored_parameters) md << " " << p;
    md << "\n";
  }
  for (const auto& u : r.unexplained)
    md << "  - unexplained: command rid " << u.rid << " answering sample " << u.answers_seq
       << ": recorded u = " << num(u.recorded, 12) << ", re-executed " << num(u.expected, 12) << " (" << u.why << ")\n";
  if (r.unexplained_total > r.unexplained.size())
    md << "  - ... and " << r.unexplained_total - r.unexplained.size() << " more\n";
}

/// Re-executes the loop's declared controllers; returns how many recorded commands they do not explain.
uint64_t writeReexecution(ordered_json& jl, std::ostream& md, const LoopData& ld, const AuditData& d,
                          const ReexecOptions& opts, LoopReport& rep) {
  rep.runs = reexecute(ld, d.writer_guid, d.gaps, opts);
  ordered_json jr = ordered_json::array();
  md << "\n### Re-execution of the declared controllers\n\nTolerance |u_recorded - u_re-executed| <= "
     << num(opts.abs_tol) << " + " << num(opts.rel_tol) << " |u_re-executed| [1/min].\n\n";
  uint64_t unexplained = 0;
  for (const auto& r : rep.runs) {
    unexplained += r.unexplained_total;
    jr.push_back(reexecutionJson(r));
    writeReexecutionRun(md, r);
  }
  if (rep.runs.empty()) md << "No controller published in this loop.\n";
  jl["reexecution"] = jr;
  return unexplained;
}

void writeTrend(ordered_json& jl, std::ostream& md, const std::string& loop, const LoopData& ld, const AuditOptions& o,
                AuditOutcome& outcome) {
  if (!o.png || ld.measurements.empty()) return;
  const std::string png = (fs::path(o.out_dir) / (o.name + "-" + loop + ".png")).string();
  try {
    writePng(loop, ld, png);
    outcome.png_paths.push_back(png);
    jl["trend_png"] = png;
    md << "\n### Trend\n\n![loop " << loop << "](" << fs::path(png).filename().string() << ")\n";
  } catch (const std::exception& e) {
    jl["trend_png_error"] = e.what();
    std::string why = e.what();  // gnuplot's message spans lines; a Markdown line must not
    std::replace(why.begin(), why.end(), '\n', ' ');
    md << "\n(trend plot not drawn: " << why << ")\n";
  }
}

/// Historian-wide events (chain anchors, starts) and the historian's log.
ordered_json historianJson(const AuditData& d) {
  ordered_json hist = ordered_json::array();
  for (const auto& e : d.global_events)
    hist.push_back({{"time_utc", isoUtc(e.src_ns)}, {"source", e.source}, {"code", e.code}, {"text", e.text}});
  for (const auto& l : d.logs)
    hist.push_back({{"time_utc", isoUtc(l.ts_ns)}, {"source", "log"}, {"code", l.kind}, {"text", l.detail}});
  return hist;
}

/// The first page's table of checks: one row per thing an auditor asks first.
void writeCheckTable(std::ostream& head, const AuditOutcome& outcome, const VerifyResult& chain, const Completeness& c,
                     const std::vector<PlantSource>& sources, const AuditData& d,
                     const std::map<std::string, LoopReport>& reports, const AlarmRate& rate) {
  uint64_t rows = 0;
  for (const auto& s : chain.segments) rows += s.rows;
  const ChainProblem* problem = chain.firstProblem();
  std::string gap_text;
  for (const auto& [k, n] : c.by_kind) gap_text += (gap_text.empty() ? "" : ", ") + std::to_string(n) + " " + k;
  uint64_t failsafe_periods = 0, failsafe_samples = 0;
  for (const auto& [loop, ld] : d.loops)
    for (const auto& [a, b] : failsafeRuns(ld.measurements)) {
      ++failsafe_periods;
      failsafe_samples += b - a + 1;
    }
  std::string re;
  for (const auto& [loop, rep] : reports)
    for (const auto& r : rep.runs) re += (re.empty() ? "" : "<br>") + loop + " " + reexecutionSummary(r);
  head << "| check | result |\n|---|---|\n"
       << "| plant source | " << plantSourceSummary(sources) << " |\n"
       << "| hash chain | " << (outcome.chain_ok ? "intact" : "**FAILED**") << ": " << rows << " rows in "
       << chain.segments.size() << " file(s)"
       << (chain.segments.empty() ? std::string()
                                  : ", head sha256 `" + chain.segments.back().head_hex.substr(0, 16) + "...`")
       << (problem ? "; first problem: " + problem->kind + " at rid " + std::to_string(problem->rid) : "") << " |\n"
       << "| completeness | " << outcome.lost << " sample(s) lost; sequence gaps: "
       << (gap_text.empty() ? "none" : gap_text + " (join and not_owner are not losses)")
       << "; Measurement.seq missing: " << c.seq_missing << " |\n"
       << "| re-execution | " << (re.empty() ? "no controller published" : re) << " |\n"
       << "| fail-safe | " << failsafe_periods << " period(s), " << failsafe_samples << " sample(s) |\n"
       << "| alarms | " << outcome.alarms << " raised; peak " << rate.peak << " per 10 min: " << rate.guidance()
       << " |\n\n";
}

void writeWhoWasInCharge(std::ostream& head, const AuditData& d, const std::map<std::string, LoopReport>& reports) {
  head << "## Who was in charge\n\nThe controller whose commands the plant applied (Measurement.applied_controller), "
          "from the first to the last sample of each stretch; a fail-safe interruption between two stretches of the "
          "same controller is counted inside it.\n\n";
  constexpr std::size_t kMaxStints = 12;
  for (const auto& [loop, rep] : reports) {
    const auto& ms = d.loops.at(loop).measurements;
    head
        << "| loop | from (UTC) | to (UTC) | t [min] | in charge | how | fail-safe inside |\n|---|---|---|---|---|---|---|\n";
    for (std::size_t i = 0; i < rep.stints.size() && i < kMaxStints; ++i) {
      const auto& st = rep.stints[i];
      head << "| " << loop << " | " << isoUtc(ms[st.first].src_ns) << " | " << isoUtc(ms[st.last].src_ns) << " | "
           << num(ms[st.first].model_time, 5) << "-" << num(ms[st.last].model_time, 5) << " | "
           << (st.controller.empty() ? "nobody" : "**" + st.controller + "**") << " | " << st.how << " | "
           << (st.failsafe_periods ? std::to_string(st.failsafe_periods) + " period(s), " +
                                         std::to_string(st.failsafe_samples) + " sample(s)"
                                   : "")
           << " |\n";
    }
    if (rep.stints.size() > kMaxStints)
      head << "| " << loop << " | ... | | | " << rep.stints.size() - kMaxStints
           << " more stretch(es) | see the loop's timeline below | |\n";
    head << "\n";
  }
  if (reports.empty()) head << "No measurement in the window.\n\n";
}

void writeTitle(std::ostream& head, const AuditOptions& o, const AuditData& d, const std::string& verdict,
                const std::string& generated_utc) {
  head << "# Historian audit: " << verdict << "\n\n";
  head << "Made by cstr-historian " << kVersion << " on " << generated_utc << " from the database alone:";
  for (const auto& f : o.files) head << " `" << f << "`";
  head << ".  \nCommand: `" << (o.command_line.empty() ? "(not given)" : o.command_line) << "`  \n";
  head << "Record: " << recordSpanText(d) << "; window: "
       << (o.window.from_ns == INT64_MIN && o.window.to_ns == INT64_MAX
               ? std::string("the whole record")
               : (o.window.from_ns == INT64_MIN ? std::string("start") : isoUtc(o.window.from_ns)) + " to " +
                     (o.window.to_ns == INT64_MAX ? std::string("end") : isoUtc(o.window.to_ns)))
       << ".\n\n";
}

}  // namespace

AuditOutcome writeAudit(const AuditOptions& o) {
  AuditOutcome outcome;
  fs::create_directories(o.out_dir);
  const VerifyResult chain = verifyFiles(o.files);  // also refuses corrupt or foreign files first
  const AuditData d = loadAuditData(o.files, o.window, o.loops);
  outcome.chain_ok = chain.ok();

  ordered_json j;
  std::ostringstream md;  // the details, after the first page
  writeHeaderJson(j, o, d);
  writeChain(j, md, chain);
  writeSessions(j, md, d);
  const Completeness completeness = writeCompleteness(j, md, d, o.window);
  outcome.lost = completeness.lost;

  std::map<std::string, LoopReport> reports;
  ordered_json loops = ordered_json::object();
  for (const auto& [loop, ld] : d.loops) {
    auto& rep = reports[loop];
    ordered_json jl;
    md << "## Loop " << loop << "\n\n";
    writeTimeline(jl, md, ld, d, rep);
    writePerformance(jl, md, ld, rep);
    outcome.unexplained += writeReexecution(jl, md, ld, d, o.reexec, rep);
    writeTrend(jl, md, loop, ld, o, outcome);
    md << "\n";
    loops[loop] = jl;
  }
  j["loops"] = loops;
  j["historian"] = historianJson(d);

  // --- The first page: what an auditor reads before anything else ------------------------
  // The verdict is the exit code's rule (findings.hpp): tampering or an unexplained command
  // fails; any violated invariant of the loop is a finding beside a pass.
  const auto alarms = alarmTable(d);
  const auto rate = alarmRate(annunciationTimes(d));
  outcome.alarms = alarms.size();
  outcome.findings = findFindings(d, alarms, o.findings);
  outcome.verdict = auditVerdict(outcome.chain_ok, outcome.unexplained, outcome.findings.size());
  const std::string verdict(toString(outcome.verdict));
  // What the measurements came from, as the plant declared it: the same audit reads a simulated
  // run and one through a PLC, and must say which it was.
  const auto sources = plantSources(d);
  std::string backends;
  for (const auto& s : sources)
    if (backends.find(s.backend) == std::string::npos) backends += (backends.empty() ? "" : ", ") + s.backend;
  j["summary"] = {{"verdict", verdict},
                  {"plant_source", backends.empty() ? "undeclared" : backends},
                  {"chain_ok", outcome.chain_ok},
                  {"samples_lost", outcome.lost},
                  {"unexplained_commands", outcome.unexplained},
                  {"findings", outcome.findings.size()},
                  {"alarms", outcome.alarms},
                  {"loops", d.loops.size()}};
  j["plant_sources"] = plantSourcesJson(sources);
  j["findings"] = findingsJson(outcome.findings, o.findings);
  j["alarms"] = alarmsJson(d, alarms, rate);
  writeFindingsDetails(md, outcome.findings);
  writeAlarmsDetails(md, alarms);
  std::ostringstream head;
  writeTitle(head, o, d, verdict, j["generated_utc"].get<std::string>());
  head << "## Verdict\n\n**" << verdict << "**: " << verdictReason(outcome) << ".\n\n";
  writeCheckTable(head, outcome, chain, completeness, sources, d, reports, rate);
  writeFindingsFirstPage(head, outcome.findings, o.findings);
  writeAlarmsFirstPage(head, d, alarms, rate);
  writeWhoWasInCharge(head, d, reports);
  head << "The details follow: chain verification, recording sessions, completeness, then per loop the timeline, "
          "performance, re-execution and the trend.\n\n";

  outcome.markdown_path = (fs::path(o.out_dir) / (o.name + ".md")).string();
  outcome.json_path = (fs::path(o.out_dir) / (o.name + ".json")).string();
  std::ofstream(outcome.markdown_path) << head.str() << md.str();
  std::ofstream(outcome.json_path) << j.dump(2) << "\n";
  return outcome;
}

}  // namespace cstr::historian
