#pragma once
// Re-execution: the recorded measurements and setpoints are fed offline through the algorithm
// and parameters each controller declared in its ControllerStatus, through the same
// cstr::ControlSession that cstr-controller feeds (activation, alignment, re-activation, retune),
// and each output is compared with the command recorded for that measurement. Every command the
// declared algorithm does not explain is listed.
// docs/historian.md, "Re-execution". No DDS.
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "audit/audit_data.hpp"

namespace cstr::historian {

struct ReexecOptions {
  double abs_tol = 1e-9;  // |u_recorded - u_reexecuted| <= abs_tol + rel_tol |u_reexecuted| [1/min]
  double rel_tol = 1e-9;
  int warmup = 5;  // samples not compared after a warm start; its state then from the last one
  // The silence rule's deadline where a controller did not declare its own (records before
  // ControllerStatus.deadline_periods): cstr-controller's --deadline-periods default.
  double deadline_periods = 3.0;
  std::size_t max_listed = 200;
};

struct UnexplainedCommand {
  int64_t rid = 0;
  uint64_t answers_seq = 0;
  double recorded = 0;
  double expected = 0;
  std::string why;
};

/// One run of one controller process (its DDS participant): declared once, activated once.
struct ControllerReexecution {
  std::string controller_id;
  std::string participant;  // GUID prefix of the controller's process
  std::string algorithm;
  std::vector<std::pair<std::string, double>> parameters;  // as declared (first status)
  std::vector<std::string> ignored_parameters;             // declared but not settable offline
  std::string start;                                       // how re-execution started (exact activation or warm start)
  // The session's timing it was re-executed with: declared by the controller's status, or (older
  // records) the plant's measured period and ReexecOptions::deadline_periods.
  double period = 0;            // [model min]
  double deadline_periods = 0;  // [periods]
  bool timing_declared = false;
  // Which run: the n-th process of this controller id (1 = first in the record), its writers'
  // GUIDs, the source times of its first and last command or status, and the epochs its commands
  // claimed while active (in charge); compared samples as Measurement.seq (0, 0: none).
  int run = 0;
  std::vector<std::string> writers;
  int64_t first_ns = 0, last_ns = 0;
  std::vector<uint64_t> epochs;
  uint64_t first_compared_seq = 0, last_compared_seq = 0;
  uint64_t commands = 0;  // recorded commands of this run
  uint64_t compared = 0;
  uint64_t explained = 0;
  uint64_t not_checked = 0;  // in a warm-up, or answering a measurement not in the record
  uint64_t not_seen = 0;     // recorded measurements the controller never answered (unseen)
  uint64_t unexplained_total = 0;
  uint64_t parameter_changes = 0;
  double max_abs_diff = 0;                      // over compared commands
  std::vector<UnexplainedCommand> unexplained;  // at most max_listed
  std::string error;                            // why the run could not be re-executed at all ("" if it could)
};

/// gaps: the record's own (AuditData::gaps); those of the measurement writers tell a plant that
/// skipped sample indices (nothing missing) from samples the record lost.
std::vector<ControllerReexecution> reexecute(const LoopData& loop, const std::map<int64_t, std::string>& writer_guid,
                                             const std::vector<GapRow>& gaps, const ReexecOptions& o);

}  // namespace cstr::historian
