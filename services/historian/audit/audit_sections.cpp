#include "audit/audit_sections.hpp"

#include <algorithm>
#include <map>
#include <string>

#include "cstr/number_text.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

using nlohmann::ordered_json;

namespace {

constexpr std::size_t kFirstPagePerKind = 3;  // rows of one kind of finding on the first page
constexpr std::size_t kFirstPageAlarms = 12;  // rows of the alarm table on the first page

std::string utcOrDash(int64_t ns) { return ns == 0 ? "-" : isoUtc(ns); }

// A Markdown cell: a '|' in recorded text would split the row.
std::string cell(std::string s) {
  for (std::size_t at = s.find('|'); at != std::string::npos; at = s.find('|', at + 2)) s.replace(at, 1, "\\|");
  return s;
}

std::string findingRow(const Finding& f) {
  return "| " + f.kind + " | " + (f.loop.empty() ? "all" : f.loop) + " | " + isoUtc(f.first_ns) + " | " +
         isoUtc(f.last_ns) + " | " + cell(f.text) + " |\n";
}

std::string activeFor(const AlarmRecord& a) {
  if (a.raised_ns == 0) return "raised before the record";
  if (a.cleared_ns != 0) return significant(static_cast<double>(a.cleared_ns - a.raised_ns) / 1e9, 4) + " s";
  if (a.removed_ns != 0) return "cleared before its acknowledgement (not announced)";
  if (a.superseded) return "not recorded (its supervisor restarted)";
  return "still active at the end of the record";
}

std::string acknowledged(const AlarmRecord& a) {
  return a.acknowledged_ns == 0 ? std::string("no") : "by " + a.acknowledged_by + " at " + isoUtc(a.acknowledged_ns);
}

std::string cleared(const AlarmRecord& a) {
  if (a.cleared_ns != 0) return isoUtc(a.cleared_ns);
  return a.open_at_end ? "standing at the end" : "-";
}

void alarmRows(std::ostream& md, const std::vector<AlarmRecord>& alarms, std::size_t max) {
  md << "| raised (UTC) | loop | alarm | severity | source | acknowledged | cleared (UTC) | active for | text |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t i = 0; i < alarms.size() && i < max; ++i) {
    const auto& a = alarms[i];
    md << "| " << (a.joined ? kBeforeRecording : "") << utcOrDash(a.raised_ns) << " | " << a.loop << " | " << a.code
       << " (" << a.id << (a.repeats ? ", repeated " + std::to_string(a.repeats) + "x" : "") << ") | " << a.severity
       << " | " << a.source << " | " << cell(acknowledged(a)) << " | " << cleared(a) << " | " << activeFor(a) << " | "
       << cell(a.text) << " |\n";
  }
}

}  // namespace

void writeFindingsFirstPage(std::ostream& md, const std::vector<Finding>& findings, const FindingRules& rules) {
  md << "## Findings\n\n";
  if (findings.empty()) {
    md << "None: the plant applied the named controller (grace " << rules.grace_samples
       << " samples), never went fail-safe, put every setpoint in force, applied every command as sent, lost no "
          "sample, and every operator action was authenticated.\n\n";
    return;
  }
  std::map<std::string, std::vector<const Finding*>> by_kind;
  std::vector<std::string> order;
  for (const auto& f : findings) {
    if (!by_kind.count(f.kind)) order.push_back(f.kind);
    by_kind[f.kind].push_back(&f);
  }
  md << findings.size() << " finding(s), each with its first and last time (source time); audit.json `findings` "
     << "holds every one.\n\n| finding | loop | from (UTC) | to (UTC) | what |\n|---|---|---|---|---|\n";
  for (const auto& kind : order) {
    const auto& fs = by_kind[kind];
    for (std::size_t i = 0; i < fs.size() && i < kFirstPagePerKind; ++i) md << findingRow(*fs[i]);
    if (fs.size() > kFirstPagePerKind)
      md << "| " << kind << " | | " << isoUtc(fs[kFirstPagePerKind]->first_ns) << " | " << isoUtc(fs.back()->last_ns)
         << " | \u00d7" << fs.size() - kFirstPagePerKind << " more, listed under \"All findings\" |\n";
  }
  md << "\n";
}

void writeFindingsDetails(std::ostream& md, const std::vector<Finding>& findings) {
  std::map<std::string, std::size_t> per_kind;
  for (const auto& f : findings) ++per_kind[f.kind];
  bool truncated = false;
  for (const auto& [k, n] : per_kind) truncated = truncated || n > kFirstPagePerKind;
  if (!truncated) return;
  md << "## All findings\n\n| finding | loop | from (UTC) | to (UTC) | what |\n|---|---|---|---|---|\n";
  for (const auto& f : findings) md << findingRow(f);
  md << "\n";
}

ordered_json findingsJson(const std::vector<Finding>& findings, const FindingRules& rules) {
  ordered_json a = ordered_json::array();
  for (const auto& f : findings)
    a.push_back({{"kind", f.kind},
                 {"loop", f.loop},
                 {"from_utc", isoUtc(f.first_ns)},
                 {"to_utc", isoUtc(f.last_ns)},
                 {"first_ns", f.first_ns},
                 {"last_ns", f.last_ns},
                 {"first_sample", f.first_sample},
                 {"last_sample", f.last_sample},
                 {"count", f.count},
                 {"text", f.text}});
  return {{"grace_samples", rules.grace_samples}, {"items", a}};
}

std::string PlantSource::describe() const {
  if (backend == "modbus") return "field I/O over Modbus TCP (" + declared + ")";
  if (backend == "simulator") return "simulator (the plant's own CVODE model)";
  return "'" + declared + "' (a source this audit does not know)";
}

std::vector<PlantSource> plantSources(const AuditData& d) {
  // services/plant raises "N loop(s), real time, source X" on its first loop at start.
  static const std::string kTag = ", source ";
  std::vector<PlantSource> out;
  auto add = [&](const EventRow& e) {
    if (e.code != "plant.started") return;
    PlantSource s;
    s.t_ns = e.src_ns;
    s.loop = e.loop_id;
    s.plant = e.source;
    s.joined = e.joined;
    const auto at = e.text.rfind(kTag);
    s.declared = at == std::string::npos ? std::string() : e.text.substr(at + kTag.size());
    s.backend = s.declared.rfind("modbus ", 0) == 0 ? "modbus" : s.declared == "simulator" ? "simulator" : "unknown";
    out.push_back(std::move(s));
  };
  for (const auto& [loop, ld] : d.loops)
    for (const auto& e : ld.events) add(e);
  for (const auto& e : d.global_events) add(e);
  std::stable_sort(out.begin(), out.end(), [](const PlantSource& a, const PlantSource& b) { return a.t_ns < b.t_ns; });
  return out;
}

std::string plantSourceSummary(const std::vector<PlantSource>& sources) {
  if (sources.empty())
    return "not declared in the record (no plant.started event: the plant started before the recording and its "
           "event was not received)";
  std::string out;
  std::vector<std::string> seen;
  for (const auto& s : sources) {
    const std::string key = s.plant + "\n" + s.declared;
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) continue;
    seen.push_back(key);
    out += (out.empty() ? "" : "<br>") + cell(s.describe()) + ", declared by '" + cell(s.plant) + "' at " +
           isoUtc(s.t_ns) + (s.joined ? " (before the recording)" : "");
  }
  if (sources.size() > seen.size()) out += "<br>" + std::to_string(sources.size()) + " plant starts in all";
  return out;
}

ordered_json plantSourcesJson(const std::vector<PlantSource>& sources) {
  ordered_json j = ordered_json::array();
  for (const auto& s : sources)
    j.push_back({{"time_utc", isoUtc(s.t_ns)},
                 {"loop", s.loop},
                 {"plant", s.plant},
                 {"declared", s.declared},
                 {"backend", s.backend},
                 {"description", s.describe()},
                 {"joined", s.joined}});
  return j;
}

std::map<std::string, uint64_t> otherAlarmEvents(const AuditData& d) {
  std::map<std::string, uint64_t> out;
  auto add = [&](const std::vector<EventRow>& es) {
    for (const auto& e : es)
      if (isAlarmSeverity(e.severity) && e.code.rfind("alarm.", 0) != 0) ++out[e.code];
  };
  for (const auto& [loop, ld] : d.loops) add(ld.events);
  add(d.global_events);
  return out;
}

void writeAlarmsFirstPage(std::ostream& md, const AuditData& d, const std::vector<AlarmRecord>& alarms,
                          const AlarmRate& rate) {
  std::size_t acked = 0, standing = 0;
  for (const auto& a : alarms) {
    acked += a.acknowledged_ns != 0;
    standing += a.open_at_end;
  }
  md << "## Alarms\n\n"
     << alarms.size() << " alarm(s) of the supervisor's alarm book, " << acked << " acknowledged, " << standing
     << " standing at the end of the record; " << rate.annunciations << " annunciation(s) (raised or repeated). Peak "
     << rate.peak << " per 10 min (sliding window" << (rate.peak ? " from " + isoUtc(rate.peak_from_ns) : std::string())
     << "): **" << rate.guidance() << "** (ISA-18.2 / EEMUA 191: at most " << AlarmRate::kSteadyMax
     << " per 10 min in steady operation; a flood is more than " << AlarmRate::kFloodAbove << ").";
  if (!rate.floods.empty()) {
    md << " Floods:";
    for (const auto& f : rate.floods)
      md << " " << isoUtc(f.first_ns) << " to " << isoUtc(f.last_ns) << " (" << f.annunciations << ");";
  }
  const auto others = otherAlarmEvents(d);
  if (!others.empty()) {
    md << " Other events of severity ALARM or CRITICAL, not acknowledgeable (in the loop's timeline):";
    for (const auto& [code, n] : others) md << " " << code << " \u00d7" << n << ";";
  }
  md << "\n\n";
  if (alarms.empty()) return;
  alarmRows(md, alarms, kFirstPageAlarms);
  if (alarms.size() > kFirstPageAlarms)
    md << "| ... | | \u00d7" << alarms.size() - kFirstPageAlarms << " more under \"All alarms\" | | | | | | |\n";
  md << "\n";
}

void writeAlarmsDetails(std::ostream& md, const std::vector<AlarmRecord>& alarms) {
  if (alarms.size() <= kFirstPageAlarms) return;
  md << "## All alarms\n\n";
  alarmRows(md, alarms, alarms.size());
  md << "\n";
}

ordered_json alarmsJson(const AuditData& d, const std::vector<AlarmRecord>& alarms, const AlarmRate& rate) {
  ordered_json table = ordered_json::array();
  for (const auto& a : alarms)
    table.push_back(
        {{"loop", a.loop},
         {"source", a.source},
         {"id", a.id},
         {"code", a.code},
         {"severity", a.severity},
         {"text", a.text},
         {"raised_utc", a.raised_ns ? isoUtc(a.raised_ns) : ""},
         {"sample", a.sample},
         {"repeats", a.repeats},
         {"acknowledged_utc", a.acknowledged_ns ? isoUtc(a.acknowledged_ns) : ""},
         {"acknowledged_by", a.acknowledged_by},
         {"cleared_utc", a.cleared_ns ? isoUtc(a.cleared_ns) : ""},
         {"removed_utc", a.removed_ns ? isoUtc(a.removed_ns) : ""},
         {"active_s", a.raised_ns && a.cleared_ns ? ordered_json(static_cast<double>(a.cleared_ns - a.raised_ns) / 1e9)
                                                  : ordered_json(nullptr)},
         {"standing_at_end", a.open_at_end},
         {"superseded", a.superseded},
         {"joined", a.joined}});
  ordered_json floods = ordered_json::array();
  for (const auto& f : rate.floods)
    floods.push_back(
        {{"from_utc", isoUtc(f.first_ns)}, {"to_utc", isoUtc(f.last_ns)}, {"annunciations", f.annunciations}});
  return {{"table", table},
          {"annunciations", rate.annunciations},
          {"peak_per_10min", rate.peak},
          {"peak_from_utc", rate.peak ? isoUtc(rate.peak_from_ns) : ""},
          {"guidance", rate.guidance()},
          {"steady_max_per_10min", AlarmRate::kSteadyMax},
          {"flood_above_per_10min", AlarmRate::kFloodAbove},
          {"floods", floods},
          {"other_alarm_events", otherAlarmEvents(d)}};
}

std::string runLabel(const ControllerReexecution& r) {
  std::string writers;
  for (const auto& w : r.writers) writers += (writers.empty() ? "" : ", ") + w;
  std::string epochs;
  for (const auto e : r.epochs) epochs += (epochs.empty() ? "" : ", ") + std::to_string(e);
  return "'" + r.controller_id + "' run " + std::to_string(r.run) + " (writer " + writers + ", " + isoUtc(r.first_ns) +
         " to " + isoUtc(r.last_ns) + ", " + (epochs.empty() ? std::string("never in charge") : "epochs " + epochs) +
         ")";
}

std::string reexecutionSummary(const ControllerReexecution& r) {
  std::string s = runLabel(r) + ": ";
  if (!r.error.empty()) return s + "not re-executed: " + r.error;
  if (r.compared == 0)
    return s + "no command compared (" + std::to_string(r.commands) + " recorded, " + std::to_string(r.not_checked) +
           " not checked); " + r.start;
  s += std::to_string(r.explained) + " of " + std::to_string(r.compared) + " compared commands explained, samples " +
       std::to_string(r.first_compared_seq) + " to " + std::to_string(r.last_compared_seq);
  if (r.not_checked) s += ", " + std::to_string(r.not_checked) + " not checked (warm-up or not in the record)";
  if (r.not_seen) s += ", " + std::to_string(r.not_seen) + " samples it never answered left out";
  if (!r.timing_declared)
    s += ", its period (" + significant(r.period) + " min) and deadline (" + significant(r.deadline_periods) +
         " periods) assumed: the record does not declare them";
  if (r.unexplained_total) s += ", **" + std::to_string(r.unexplained_total) + " unexplained**";
  return s;
}

}  // namespace cstr::historian
