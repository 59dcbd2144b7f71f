#pragma once
// The recorded data an audit needs, read from the database files alone into plain structs,
// grouped by loop, in record-id (reception) order. No DDS.
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "cstr/loop_enums.hpp"
#include "store/session_timing.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

struct MeasurementRow {
  int64_t rid = 0, src_ns = 0, writer = 0;
  uint64_t dds_seq = 0;  // the writer's own sequence number (the record's gaps are in these)
  uint64_t seq = 0, applied_command_seq = 0;
  double model_time = 0, c_a = 0, c_b = 0, c_af = 0, setpoint = 0, u_applied = 0;
  std::string applied_controller;
  std::optional<PlantMode> mode;  // nullopt: the record's "?" (a value outside the wire's table)
};
struct CommandRow {
  int64_t rid = 0, src_ns = 0, writer = 0;
  uint64_t dds_seq = 0;  // the writer's own sequence number: consecutive ones have nothing between them
  uint64_t answers_seq = 0;
  double u = 0;
  std::string controller_id;
  uint64_t epoch = 0;
  bool active = false;
};
struct StatusRow {
  int64_t rid = 0, src_ns = 0, writer = 0;
  std::string controller_id, algorithm;
  std::optional<ControlRole> role;  // nullopt: the record's "?"
  uint64_t epoch = 0, last_answered_seq = 0, commands_sent = 0;
  double last_u = 0;
  std::vector<std::pair<std::string, double>> parameters;
  std::string parameters_json;
  // Its session's declared timing; nullopt in records from before controllers declared it.
  std::optional<SessionTiming> timing;
};
struct SetpointRow {
  int64_t rid = 0, src_ns = 0;
  double value = 0;
  std::string requested_by;
  uint64_t request_id = 0;
  bool joined = false;  // received on joining, written before recording began (see loadAuditData)
};
struct ActiveControllerRow {
  int64_t rid = 0, src_ns = 0;
  std::string controller_id, requested_by, reason;
  uint64_t epoch = 0;
  bool joined = false;  // received on joining, written before recording began (see loadAuditData)
};
struct DisturbanceRow {
  int64_t rid = 0, src_ns = 0;
  double c_af = 0;
  std::string requested_by;
  uint64_t request_id = 0;
  bool joined = false;  // received on joining, written before recording began (see loadAuditData)
};
struct EventRow {
  int64_t rid = 0, src_ns = 0;
  std::string loop_id, source;
  std::optional<EventSeverity> severity;  // nullopt: the record's "?"
  std::string code, text;
  uint64_t seq = 0, sample = 0;
  double model_time = 0, value = 0;
  bool joined = false;  // received on joining, written before recording began (see loadAuditData)
};
struct RequestRow {
  int64_t rid = 0, src_ns = 0;
  std::string client_id, command, args;
  uint64_t request_id = 0;
};
struct ReplyRow {
  int64_t rid = 0, src_ns = 0;
  std::string client_id, message;
  uint64_t request_id = 0;
  bool ok = false;
  int64_t code = 0;
};
struct GapRow {
  int64_t rid = 0, detected_ns = 0, writer = 0;
  std::string topic, basis, source, kind, writer_guid;
  uint64_t first_missing = 0, last_missing = 0, count = 0;
};
struct SessionRow {
  int64_t rid = 0, started_ns = 0, domain = -1, pid = 0;
  std::string host, version, reason, file;
};
struct LogRow {
  int64_t rid = 0, ts_ns = 0;
  std::string kind, detail;
};

/// A recorded enum as the record spells it ("FAILSAFE"; "?" for nullopt).
template <class Enum>
std::string recordText(const std::optional<Enum>& v) {
  return v ? std::string(recordName(*v)) : std::string("?");
}
[[nodiscard]] inline bool isAlarmSeverity(const std::optional<EventSeverity>& s) noexcept {
  return s >= EventSeverity::Alarm;  // nullopt compares below every value
}

struct LoopData {
  std::vector<MeasurementRow> measurements;
  std::vector<CommandRow> commands;
  std::vector<StatusRow> statuses;
  std::vector<SetpointRow> setpoints;
  std::vector<ActiveControllerRow> actives;
  std::vector<DisturbanceRow> disturbances;
  std::vector<EventRow> events;
  std::vector<RequestRow> requests;
  std::vector<ReplyRow> replies;
};

struct AuditData {
  std::vector<std::string> files;
  TimeWindow window;
  RecordedSpan span;  // the first and last recorded measurement, every loop (what +S/-S count from)
  std::map<std::string, LoopData> loops;
  std::vector<EventRow> global_events;  // loop_id "" (the historian's own, service-wide ones)
  std::vector<GapRow> gaps;
  std::vector<SessionRow> sessions;
  std::vector<LogRow> logs;
  std::map<int64_t, std::string> writer_guid;  // writer rid -> GUID
  std::map<std::string, uint64_t> samples_per_topic;
};

/// How the report marks a row `joined` (received on joining), in the timeline and the alarm table.
inline constexpr const char* kBeforeRecording = "[before recording] ";

/// Reads every file (oldest first). `loops` empty = every loop. A row of a durable topic is
/// `joined` when its source time is earlier than the start of the recording session that
/// received it: durable history handed over on joining, not recorded live. (Across hosts, a
/// writer's clock behind the historian's by more than the transport delay would mark a row
/// written just after the start as joined too: an error toward caution.)
AuditData loadAuditData(const std::vector<std::string>& files, const TimeWindow& window,
                        const std::set<std::string>& loops);

/// "0102...0c.00000103" -> "0102...0c": the participant (process) part of a writer GUID.
std::string participantOf(const std::string& writer_guid);

}  // namespace cstr::historian
