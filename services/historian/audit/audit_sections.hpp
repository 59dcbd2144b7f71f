#pragma once
// Sections of the audit report that writeAudit composes: the findings and the alarms, each as
// Markdown for the first page (bounded), Markdown for the details (complete) and JSON. No DDS.
#include <nlohmann/json.hpp>

#include <ostream>
#include <vector>

#include "audit/alarm_table.hpp"
#include "audit/audit_data.hpp"
#include "audit/findings.hpp"
#include "audit/reexecution.hpp"

namespace cstr::historian {

/// "## Findings": at most kFirstPagePerKind rows per kind, the rest of each kind as one row.
void writeFindingsFirstPage(std::ostream& md, const std::vector<Finding>& findings, const FindingRules& rules);
/// Every finding, where the first page left some out (nothing otherwise).
void writeFindingsDetails(std::ostream& md, const std::vector<Finding>& findings);
nlohmann::ordered_json findingsJson(const std::vector<Finding>& findings, const FindingRules& rules);

/// "## Alarms": the counts, the rate against ISA-18.2 / EEMUA 191, the floods and the first rows
/// of the table; the other ALARM/CRITICAL events counted by code.
void writeAlarmsFirstPage(std::ostream& md, const AuditData& d, const std::vector<AlarmRecord>& alarms,
                          const AlarmRate& rate);
void writeAlarmsDetails(std::ostream& md, const std::vector<AlarmRecord>& alarms);
nlohmann::ordered_json alarmsJson(const AuditData& d, const std::vector<AlarmRecord>& alarms, const AlarmRate& rate);

/// ALARM/CRITICAL events that are not the alarm book's announcements (the plant's failsafe.enter,
/// the supervisor's failover, refusals): code -> count. Not acknowledgeable, so not in the table.
std::map<std::string, uint64_t> otherAlarmEvents(const AuditData& d);

/// What a plant process declared its measurements come from, in its plant.started event
/// (docs/field_io.md): the simulator, or a field device over Modbus TCP.
struct PlantSource {
  int64_t t_ns = 0;
  std::string loop, plant;  // the event's loop and source (the plant's --name)
  std::string declared;     // as the plant wrote it: "simulator", "modbus 127.0.0.1:1502 unit 1"
  std::string backend;      // "modbus", "simulator", or "unknown" (a text this audit cannot read)
  bool joined = false;      // received on joining (the plant started before the recording)
  /// "field I/O over Modbus TCP (modbus 127.0.0.1:1502 unit 1)", "simulator (the plant's CVODE model)".
  [[nodiscard]] std::string describe() const;
};
/// Every plant start in the record, in time order (a restarted plant declares itself again).
std::vector<PlantSource> plantSources(const AuditData& d);
/// The first page's cell: each distinct declaration with the plant and when; or why there is none.
std::string plantSourceSummary(const std::vector<PlantSource>& sources);
nlohmann::ordered_json plantSourcesJson(const std::vector<PlantSource>& sources);

/// "'cascade' run 2 (writer 01.0f...00000103, 2026-...Z to 2026-...Z, epochs 5, 7)": which
/// process of the controller, when, and the epochs it held (its active commands claimed).
std::string runLabel(const ControllerReexecution& r);
/// The first page's line for a run: its label, what was compared (samples) and explained.
std::string reexecutionSummary(const ControllerReexecution& r);

}  // namespace cstr::historian
