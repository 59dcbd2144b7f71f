#include "store/schema.hpp"

#include <array>
#include <stdexcept>

namespace cstr::historian {

namespace {
using enum ColumnType;

// The common head of every DDS sample row. DDS sequence numbers are per writer and start at 1;
// they are what gap detection counts (docs/historian.md, "Completeness").
constexpr std::array kSampleHead{
    Column{"session", Integer, "rid of the session row of the recording run"},
    Column{"recv_ns", Integer, "reception time at the historian, CLOCK_REALTIME [ns]"},
    Column{"src_ns", Integer, "DDS source timestamp set by the writer [ns since 1970 UTC]"},
    Column{"writer", Integer, "rid of the writer row (DDS writer GUID)"},
    Column{"dds_seq", Integer, "DDS sequence number of the sample within its writer (from 1)"},
    Column{"loop_id", Text, "loop (keyed instance)"},
};

template <std::size_t N>
constexpr std::array<Column, N + kSampleHead.size()> sampleTable(const std::array<Column, N>& own) {
  std::array<Column, N + kSampleHead.size()> out{};
  for (std::size_t i = 0; i < kSampleHead.size(); ++i) out[i] = kSampleHead[i];
  for (std::size_t i = 0; i < N; ++i) out[kSampleHead.size() + i] = own[i];
  return out;
}

constexpr std::array kSession{
    Column{"started_ns", Integer, "start of the recording run [ns since 1970 UTC]"},
    Column{"domain", Integer, "DDS domain recorded (replay refuses to publish onto it)"},
    Column{"host", Text, "host name"},
    Column{"pid", Integer, "process id of the recorder"},
    Column{"version", Text, "cstr-historian version"},
    Column{"config", Text, "recorder settings as JSON"},
    Column{"reason", Text, "start | rotation (the run continues in a new segment)"},
};
constexpr std::array kWriter{
    Column{"session", Integer, "session that first saw the writer"},
    Column{"recv_ns", Integer, "first reception [ns]"},
    Column{"guid", Text, "DDS writer GUID: 12-byte prefix . 4-byte entity id, hex"},
    Column{"topic", Text, "DDS topic"},
};
constexpr auto kMeasurement = sampleTable(std::array{
    Column{"seq", Integer, "sample index k"},
    Column{"model_time", Real, "t_k [min]"},
    Column{"wall_ns", Integer, "plant's CLOCK_REALTIME at publication [ns]"},
    Column{"c_a", Real, "C_A [mol/L]"},
    Column{"c_b", Real, "C_B, the controlled output [mol/L]"},
    Column{"c_af", Real, "feed concentration in force [mol/L]"},
    Column{"setpoint", Real, "C_B setpoint in force [mol/L]"},
    Column{"u_applied", Real, "dilution rate D held over [t_(k-1), t_k] [1/min]"},
    Column{"applied_controller", Text, "who supplied u_applied ('' in fail-safe / starting)"},
    Column{"applied_command_seq", Integer, "measurement seq the applied command answered"},
    Column{"mode", Text, "NORMAL | FAILSAFE | STARTING"},
});
constexpr auto kCommand = sampleTable(std::array{
    Column{"answers_seq", Integer, "measurement seq k this command answers"},
    Column{"u", Real, "dilution rate D [1/min]"},
    Column{"controller_id", Text, "writer's controller id"},
    Column{"epoch", Integer, "active-controller epoch the writer believes in"},
    Column{"active", Integer, "1 if the writer thinks it is in charge"},
    Column{"wall_ns", Integer, "controller's CLOCK_REALTIME when written [ns]"},
    Column{"measurement_wall_ns", Integer, "echo of the answered measurement's stamp [ns]"},
});
constexpr auto kSetpoint = sampleTable(std::array{
    Column{"value", Real, "C_B setpoint [mol/L]"},
    Column{"requested_by", Text, "who asked"},
    Column{"request_id", Integer, "request id"},
});
constexpr auto kActiveController = sampleTable(std::array{
    Column{"controller_id", Text, "controller put in charge"},
    Column{"epoch", Integer, "epoch (a higher one supersedes)"},
    Column{"requested_by", Text, "who asked"},
    Column{"reason", Text, "swap | failover | startup | ..."},
    Column{"wall_ns", Integer, "supervisor's CLOCK_REALTIME [ns]"},
});
constexpr auto kControllerStatus = sampleTable(std::array{
    Column{"controller_id", Text, "controller instance"},
    Column{"algorithm", Text, "pid | imc-pid | smc | hybrid"},
    Column{"role", Text, "STANDBY | ACTIVE | FAULT"},
    Column{"epoch", Integer, "epoch"},
    Column{"strength", Integer, "ownership strength in use"},
    Column{"parameters", Text,
           "JSON object name -> value (values printed with 17 digits); \"_target\": the economic target C_B "
           "[mol/L] when the law aims at one; \"_forecast\": {seq, from [min], step [min], c_b [mol/L]...}, "
           "what the law predicts when it does; \"_timing\": {period [model min], deadline_periods}, its "
           "session's timing"},
    Column{"last_answered_seq", Integer, "last measurement seq answered"},
    Column{"last_u", Real, "last output [1/min]"},
    Column{"commands_sent", Integer, "commands written since start"},
    Column{"last_request_id", Integer, "last tuning request handled"},
    Column{"last_request_ok", Integer, "1 if it was applied"},
    Column{"last_request_message", Text, "its outcome"},
    Column{"wall_ns", Integer, "controller's CLOCK_REALTIME [ns]"},
});
constexpr auto kTuning = sampleTable(std::array{
    Column{"controller_id", Text, "target controller"},
    Column{"request_id", Integer, "request id"},
    Column{"parameters", Text, "JSON object name -> value"},
});
constexpr auto kDisturbance = sampleTable(std::array{
    Column{"c_af", Real, "new feed concentration [mol/L]"},
    Column{"requested_by", Text, "who asked"},
    Column{"request_id", Integer, "request id"},
});
constexpr auto kEvent = sampleTable(std::array{
    Column{"source", Text, "service instance that raised it"},
    Column{"seq", Integer, "per-source sequence number (from 1; gaps are checked too)"},
    Column{"wall_ns", Integer, "source's CLOCK_REALTIME [ns]"},
    Column{"model_time", Real, "[min], -1 if not tied to a sample"},
    Column{"sample", Integer, "measurement seq it refers to, 0 if none"},
    Column{"severity", Text, "INFO | WARNING | ALARM | CRITICAL"},
    Column{"code", Text, "stable machine code, e.g. failsafe.enter"},
    Column{"text", Text, "human-readable"},
    Column{"value", Real, "the offending or measured value"},
});
constexpr auto kRequest = sampleTable(std::array{
    Column{"client_id", Text, "requesting client"},
    Column{"request_id", Integer, "request id"},
    Column{"command", Text, "status | controllers | events | swap | setpoint | disturb | tune"},
    Column{"args", Text, "JSON array of the arguments"},
});
constexpr auto kReply = sampleTable(std::array{
    Column{"client_id", Text, "requesting client"},
    Column{"request_id", Integer, "request id answered"},
    Column{"ok", Integer, "1 if accepted"},
    Column{"code", Integer, "0 ok, 1 refused, 2 bad request, 3 timeout"},
    Column{"message", Text, "answer"},
    Column{"body_json", Text, "machine-readable answer"},
});
constexpr std::array kGap{
    Column{"session", Integer, "session that detected it"},
    Column{"detected_ns", Integer, "when [ns since 1970 UTC]"},
    Column{"topic", Text, "DDS topic"},
    Column{"writer", Integer, "rid of the writer row"},
    Column{"basis", Text, "dds (writer sequence numbers) | event_seq (Event.seq of one source)"},
    Column{"source", Text, "event source for basis event_seq, else ''"},
    Column{"first_missing", Integer, "first sequence number not received"},
    Column{"last_missing", Integer, "last sequence number not received"},
    Column{"count", Integer, "last_missing - first_missing + 1"},
    Column{"kind", Text, "loss | outage | join | not_owner (docs/historian.md)"},
};
constexpr std::array kLog{
    Column{"session", Integer, "session"},
    Column{"ts_ns", Integer, "when [ns since 1970 UTC]"},
    Column{"kind", Text, "session.stopped | segment.sealed | segment.opened | ..."},
    Column{"detail", Text, "JSON detail"},
};

constexpr std::array<TableSpec, kTableCount> kTables{{
    {Table::Session, "session", "", "one row per recording run (and per rotated segment it continues in)", kSession},
    {Table::Writer, "writer", "", "every DDS writer seen, first time", kWriter},
    {Table::Measurement, "measurement", "cstr/measurement", "plant samples", kMeasurement, true},
    {Table::Command, "command", "cstr/command", "the owning controller's commands (exclusive ownership)", kCommand,
     true},
    {Table::Setpoint, "setpoint", "cstr/setpoint", "setpoint requests", kSetpoint, true},
    {Table::ActiveController, "active_controller", "cstr/active_controller", "supervisor decisions", kActiveController,
     true},
    {Table::ControllerStatus, "controller_status", "cstr/controller_status", "controller status and heartbeats",
     kControllerStatus, true},
    {Table::Tuning, "tuning", "cstr/tuning", "live parameter changes", kTuning, true},
    {Table::Disturbance, "disturbance", "cstr/disturbance", "feed concentration changes", kDisturbance, true},
    {Table::Event, "event", "cstr/event", "alarms and audit events", kEvent, true},
    {Table::Request, "request", "cstr/request", "cstrctl requests", kRequest, true},
    {Table::Reply, "reply", "cstr/reply", "answers to requests", kReply, true},
    {Table::Gap, "gap", "", "every gap in sequence numbers the historian could not fill", kGap},
    {Table::Log, "log", "", "the historian's own audit trail (stops, rotations)", kLog},
}};

std::string_view sqlType(ColumnType t) {
  switch (t) {
    case Integer: return "INTEGER";
    case Real: return "REAL";
    case Text: return "TEXT";
    case Blob: return "BLOB";
  }
  return "BLOB";
}
}  // namespace

const TableSpec& spec(Table t) { return kTables.at(static_cast<std::size_t>(t)); }
std::span<const TableSpec> allTables() { return kTables; }

std::optional<Table> tableByName(std::string_view name) {
  for (const auto& t : kTables)
    if (t.name == name) return t.id;
  return std::nullopt;
}

std::optional<Table> tableByTopic(std::string_view name) {
  for (const auto& t : kTables)
    if (!t.topic.empty() && (t.topic == name || t.name == name)) return t.id;
  return std::nullopt;
}

int columnIndex(Table t, std::string_view column) {
  const auto& s = spec(t);
  for (std::size_t i = 0; i < s.columns.size(); ++i)
    if (s.columns[i].name == column) return static_cast<int>(i);
  throw std::out_of_range("no column " + std::string(column) + " in table " + std::string(s.name));
}

std::string createSql() {
  std::string sql;
  // Bookkeeping, not chained: meta (format, chain genesis), the chain head (updated in the same
  // transaction as the rows, so it is consistent after kill -9) and the sequence-number progress
  // that gap detection resumes from after a restart.
  sql += "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);\n";
  sql +=
      "CREATE TABLE chain_head (id INTEGER PRIMARY KEY CHECK (id = 1), last_rid INTEGER NOT NULL, "
      "last_hash BLOB NOT NULL, rows INTEGER NOT NULL);\n";
  sql += "CREATE TABLE progress (key TEXT PRIMARY KEY, last_seq INTEGER NOT NULL);\n";
  for (const auto& t : kTables) {
    sql += "CREATE TABLE " + std::string(t.name) + " (\n  rid INTEGER PRIMARY KEY";
    for (const auto& c : t.columns) sql += ",\n  " + std::string(c.name) + " " + std::string(sqlType(c.type));
    sql += ",\n  hash BLOB NOT NULL\n);\n";
  }
  // Views for people with the sqlite3 CLI: UTC times and the writer GUID spelled out.
  for (const auto& t : kTables) {
    if (!t.dds_sample) continue;
    sql += "CREATE VIEW " + std::string(t.name) +
           "_v AS SELECT strftime('%Y-%m-%dT%H:%M:%fZ', s.src_ns / 1e9, 'unixepoch') AS src_utc, w.guid AS "
           "writer_guid, s.* FROM " +
           std::string(t.name) + " s LEFT JOIN writer w ON w.rid = s.writer;\n";
  }
  return sql;
}

std::string insertSql(Table t) {
  const auto& s = spec(t);
  std::string cols = "rid";
  std::string vals = "?1";
  int n = 1;
  for (const auto& c : s.columns) {
    cols += ", " + std::string(c.name);
    vals += ", ?" + std::to_string(++n);
  }
  cols += ", hash";
  vals += ", ?" + std::to_string(++n);
  return "INSERT INTO " + std::string(s.name) + " (" + cols + ") VALUES (" + vals + ")";
}

std::string selectSql(Table t) {
  const auto& s = spec(t);
  std::string cols = "rid";
  for (const auto& c : s.columns) cols += ", " + std::string(c.name);
  return "SELECT " + cols + ", hash FROM " + std::string(s.name);
}

}  // namespace cstr::historian
