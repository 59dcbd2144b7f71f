#pragma once
// `cstr-historian audit`: from the database files alone, a report as Markdown and JSON plus a
// PNG trend per loop: timeline, per-segment and per-controller performance (common/ metrics),
// completeness, chain verification and re-execution. Definitions in docs/historian.md, "Audit".
// No DDS.
#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "audit/audit_data.hpp"
#include "audit/findings.hpp"
#include "cstr/metrics.hpp"
#include "audit/reexecution.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

/// A stretch of one loop's measurements with the same setpoint, feed concentration and applied
/// controller (and no plant restart): the unit the performance metrics are computed over.
struct Segment {
  std::size_t first = 0;  // indices into LoopData::measurements, inclusive
  std::size_t last = 0;
  std::string kind;          // start | setpoint step | disturbance | controller change | plant restart
  std::string controller;    // applied_controller ("" = none: starting or fail-safe)
  std::string metrics_kind;  // step | regulatory | "" (fewer than 2 samples)
  std::optional<StepMetrics> metrics;
  uint64_t missing = 0;  // measurement seqs missing inside the segment
};

/// Splits the loop's measurements and computes each segment's metrics: stepMetrics with
/// t0 = t[first], y0 = y[first], r_final = r[first] for a setpoint step (and for the start of
/// the record when |r - y| > 2 % |r| there); disturbanceMetrics with t0 = t[first] otherwise.
/// t = model_time [min], y = c_b, r = setpoint, u = u_applied.
std::vector<Segment> segmentLoop(const std::vector<MeasurementRow>& ms);

struct AuditOptions {
  std::vector<std::string> files;  // oldest first
  TimeWindow window;
  std::set<std::string> loops;  // empty = every loop
  std::string out_dir = ".";
  std::string name = "audit";  // <out_dir>/<name>.md, .json, <name>-<loop>.png
  ReexecOptions reexec;
  FindingRules findings;
  bool png = true;
  std::string command_line;  // the command that made the report, printed in it ("" = unknown)
};

struct AuditOutcome {
  bool chain_ok = false;
  uint64_t lost = 0;         // samples in loss/outage gaps
  uint64_t unexplained = 0;  // commands the declared algorithms do not explain
  uint64_t alarms = 0;       // alarms of the supervisor's alarm book (the report's alarm table)
  Verdict verdict = Verdict::Fail;
  std::vector<Finding> findings;
  std::string markdown_path;
  std::string json_path;
  std::vector<std::string> png_paths;
};

AuditOutcome writeAudit(const AuditOptions& o);

/// argv as one line a POSIX shell reads back as the same arguments (quoted where needed).
std::string shellCommand(const std::vector<std::string>& args);

}  // namespace cstr::historian
