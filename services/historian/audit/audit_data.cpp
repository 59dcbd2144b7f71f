#include "audit/audit_data.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>

#include "store/database.hpp"
#include "store/schema.hpp"

namespace cstr::historian {

std::string participantOf(const std::string& writer_guid) { return writer_guid.substr(0, writer_guid.find('.')); }

namespace {
// Selects the sample columns by name so that the schema's column order only matters in one place.
Statement selectWindow(const Database& db, Table t, const std::string& cols, const TimeWindow& w) {
  Statement s = db.prepare("SELECT " + cols + " FROM " + std::string(spec(t).name) +
                           " WHERE src_ns >= ?1 AND src_ns <= ?2 ORDER BY rid");
  s.bind(1, w.from_ns);
  s.bind(2, w.to_ns);
  return s;
}
std::string str(const Statement& s, int c) { return std::string(s.text(c)); }
uint64_t u64(const Statement& s, int c) { return static_cast<uint64_t>(s.i64(c)); }

/// What one file's rows are read with: its snapshot, the window, the loops asked for and whether
/// a row was received on joining (durable history older than its recording).
struct FileReader {
  Database& db;
  const TimeWindow& window;
  const std::set<std::string>& loops;
  AuditData& d;

  [[nodiscard]] bool wanted(const std::string& loop) const { return loops.empty() || loops.count(loop) > 0; }
  // The recording in force at reception is the newest one started at or before it; a rotation
  // continues its recording (its session row only opens the new file), so it is no join.
  [[nodiscard]] bool joined(int64_t recv_ns, int64_t src_ns) const {
    for (auto it = d.sessions.rbegin(); it != d.sessions.rend(); ++it)
      if (it->reason != "rotation" && it->started_ns <= recv_ns) return src_ns < it->started_ns;
    return false;
  }

  void readMeta(const std::string& f) const;
  void readSamples() const;
  void readOperatorRows() const;
};

/// The file's writers, sessions, log, gaps and sample counts.
void FileReader::readMeta(const std::string& f) const {
  {
    Statement s = db.prepare("SELECT rid, guid FROM writer");
    while (s.step()) d.writer_guid[s.i64(0)] = str(s, 1);
  }
  {
    Statement s = db.prepare("SELECT rid, started_ns, domain, host, pid, version, reason FROM session ORDER BY rid");
    while (s.step()) d.sessions.push_back({s.i64(0), s.i64(1), s.i64(2), s.i64(4), str(s, 3), str(s, 5), str(s, 6), f});
  }
  {
    Statement s = db.prepare("SELECT rid, ts_ns, kind, detail FROM log ORDER BY rid");
    while (s.step()) d.logs.push_back({s.i64(0), s.i64(1), str(s, 2), str(s, 3)});
  }
  {
    Statement s = db.prepare(
        "SELECT rid, detected_ns, writer, topic, basis, source, kind, first_missing, "
        "last_missing, count FROM gap ORDER BY rid");
    while (s.step()) {
      GapRow g{s.i64(0),  s.i64(1), s.i64(2),  str(s, 3), str(s, 4), str(s, 5),
               str(s, 6), "",       u64(s, 7), u64(s, 8), u64(s, 9)};
      d.gaps.push_back(std::move(g));
    }
  }
  for (const auto& t : allTables()) {
    if (!t.dds_sample) continue;
    Statement s = db.prepare("SELECT count(*) FROM " + std::string(t.name) + " WHERE src_ns >= ?1 AND src_ns <= ?2");
    s.bind(1, window.from_ns);
    s.bind(2, window.to_ns);
    if (s.step()) d.samples_per_topic[std::string(t.topic)] += u64(s, 0);
  }
}

/// The loop's measurements, commands and controller statuses.
void FileReader::readSamples() const {
  {
    Statement s = selectWindow(db, Table::Measurement,
                               "rid, src_ns, writer, loop_id, seq, model_time, c_a, c_b, c_af, setpoint, u_applied, "
                               "applied_controller, applied_command_seq, mode, dds_seq",
                               window);
    while (s.step()) {
      const std::string loop = str(s, 3);
      if (!wanted(loop)) continue;
      MeasurementRow m;
      m.rid = s.i64(0);
      m.src_ns = s.i64(1);
      m.writer = s.i64(2);
      m.dds_seq = u64(s, 14);
      m.seq = u64(s, 4);
      m.model_time = s.real(5);
      m.c_a = s.real(6);
      m.c_b = s.real(7);
      m.c_af = s.real(8);
      m.setpoint = s.real(9);
      m.u_applied = s.real(10);
      m.applied_controller = str(s, 11);
      m.applied_command_seq = u64(s, 12);
      m.mode = parseEnum<PlantMode>(str(s, 13));
      d.loops[loop].measurements.push_back(std::move(m));
    }
  }
  {
    Statement s =
        selectWindow(db, Table::Command,
                     "rid, src_ns, writer, loop_id, answers_seq, u, controller_id, epoch, active, dds_seq", window);
    while (s.step()) {
      const std::string loop = str(s, 3);
      if (!wanted(loop)) continue;
      d.loops[loop].commands.push_back(
          {s.i64(0), s.i64(1), s.i64(2), u64(s, 9), u64(s, 4), s.real(5), str(s, 6), u64(s, 7), s.i64(8) != 0});
    }
  }
  {
    Statement s = selectWindow(db, Table::ControllerStatus,
                               "rid, src_ns, writer, loop_id, controller_id, algorithm, role, epoch, parameters, "
                               "last_answered_seq, last_u, commands_sent",
                               window);
    while (s.step()) {
      const std::string loop = str(s, 3);
      if (!wanted(loop)) continue;
      StatusRow row;
      row.rid = s.i64(0);
      row.src_ns = s.i64(1);
      row.writer = s.i64(2);
      row.controller_id = str(s, 4);
      row.algorithm = str(s, 5);
      row.role = parseEnum<ControlRole>(str(s, 6));
      row.epoch = u64(s, 7);
      row.parameters_json = str(s, 8);
      const auto j = nlohmann::ordered_json::parse(row.parameters_json, nullptr, false);
      if (j.is_object())
        for (const auto& [k, v] : j.items())
          if (v.is_number() && !isRecordAnnotation(k)) row.parameters.emplace_back(k, v.get<double>());
      row.timing = recordedTiming(j);
      row.last_answered_seq = u64(s, 9);
      row.last_u = s.real(10);
      row.commands_sent = u64(s, 11);
      d.loops[loop].statuses.push_back(std::move(row));
    }
  }
}

/// What people and the supervisor asked and decided: setpoints, swaps, disturbances, events,
/// requests and replies.
void FileReader::readOperatorRows() const {
  {
    Statement s =
        selectWindow(db, Table::Setpoint, "rid, src_ns, loop_id, value, requested_by, request_id, recv_ns", window);
    while (s.step()) {
      const std::string loop = str(s, 2);
      if (wanted(loop))
        d.loops[loop].setpoints.push_back(
            {s.i64(0), s.i64(1), s.real(3), str(s, 4), u64(s, 5), joined(s.i64(6), s.i64(1))});
    }
  }
  {
    Statement s = selectWindow(db, Table::ActiveController,
                               "rid, src_ns, loop_id, controller_id, requested_by, reason, epoch, recv_ns", window);
    while (s.step()) {
      const std::string loop = str(s, 2);
      if (wanted(loop))
        d.loops[loop].actives.push_back(
            {s.i64(0), s.i64(1), str(s, 3), str(s, 4), str(s, 5), u64(s, 6), joined(s.i64(7), s.i64(1))});
    }
  }
  {
    Statement s =
        selectWindow(db, Table::Disturbance, "rid, src_ns, loop_id, c_af, requested_by, request_id, recv_ns", window);
    while (s.step()) {
      const std::string loop = str(s, 2);
      if (wanted(loop))
        d.loops[loop].disturbances.push_back(
            {s.i64(0), s.i64(1), s.real(3), str(s, 4), u64(s, 5), joined(s.i64(6), s.i64(1))});
    }
  }
  {
    Statement s = selectWindow(
        db, Table::Event, "rid, src_ns, loop_id, source, severity, code, text, seq, sample, model_time, value, recv_ns",
        window);
    while (s.step()) {
      EventRow e{s.i64(0),  s.i64(1),  str(s, 2), str(s, 3),  parseEnum<EventSeverity>(str(s, 4)), str(s, 5), str(s, 6),
                 u64(s, 7), u64(s, 8), s.real(9), s.real(10), joined(s.i64(11), s.i64(1))};
      if (e.loop_id.empty()) d.global_events.push_back(std::move(e));
      else if (wanted(e.loop_id)) d.loops[e.loop_id].events.push_back(std::move(e));
    }
  }
  {
    Statement s =
        selectWindow(db, Table::Request, "rid, src_ns, loop_id, client_id, command, args, request_id", window);
    while (s.step()) {
      const std::string loop = str(s, 2);
      if (wanted(loop))
        d.loops[loop].requests.push_back({s.i64(0), s.i64(1), str(s, 3), str(s, 4), str(s, 5), u64(s, 6)});
    }
  }
  {
    Statement s =
        selectWindow(db, Table::Reply, "rid, src_ns, loop_id, client_id, message, request_id, ok, code", window);
    while (s.step()) {
      const std::string loop = str(s, 2);
      if (wanted(loop))
        d.loops[loop].replies.push_back({s.i64(0), s.i64(1), str(s, 3), str(s, 4), u64(s, 5), s.i64(6) != 0, s.i64(7)});
    }
  }
}

}  // namespace

AuditData loadAuditData(const std::vector<std::string>& files, const TimeWindow& window,
                        const std::set<std::string>& loops) {
  AuditData d;
  d.files = files;
  d.window = window;
  d.span = recordedSpan(files);
  for (const auto& f : files) {
    Database db = Database::openExisting(f, false);
    db.exec("BEGIN");  // one snapshot per file, even while a recorder commits to it
    const FileReader reader{db, window, loops, d};
    reader.readMeta(f);
    reader.readSamples();
    reader.readOperatorRows();
  }
  for (auto& g : d.gaps)
    if (auto it = d.writer_guid.find(g.writer); it != d.writer_guid.end()) g.writer_guid = it->second;
  return d;
}

}  // namespace cstr::historian
