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

/// "'cascade' run 2 (writer 01.0f...00000103, 2026-...Z to 2026-...Z, epochs 5, 7)": which
/// process of the controller, when, and the epochs it held (its active commands claimed).
std::string runLabel(const ControllerReexecution& r);
/// The first page's line for a run: its label, what was compared (samples) and explained.
std::string reexecutionSummary(const ControllerReexecution& r);

}  // namespace cstr::historian
