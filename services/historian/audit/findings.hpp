#pragma once
// The loop's own invariants, checked over the record; each violation is a finding with its times,
// and the audit's verdict and exit code follow from them. Decided here once: the report, the
// exit code and the tests read these. docs/historian.md, "Audit: findings". No DDS.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "audit/alarm_table.hpp"
#include "audit/audit_data.hpp"
#include "cstr/tooling/cli.hpp"

namespace cstr::historian {

struct FindingRules {
  /// Samples the plant may take to carry out a decision before the record holds it against it:
  /// applying a controller other than the one the supervisor's newest decision names, or showing
  /// a new setpoint. 100 = 1 s at the default 10 ms period, the supervisor's own failover grace
  /// (LoopSupervisorRules::failover_grace_s) after which it alarms active.not-applied. In 4 demo
  /// records swaps took 3-4 samples and the kill -9 failover 22-27 (docs/historian.md). In samples,
  /// as the plant's arbiter counts, so a host stall that delays everybody is nobody's finding.
  uint64_t grace_samples = 100;
};

struct Finding {
  // controller.disagreement | failsafe | setpoint.not_in_force | command.clipped | samples.lost |
  // identity.unauthenticated
  std::string kind;
  std::string loop;  // "" for the whole record (losses of other topics, identities)
  int64_t first_ns = 0, last_ns = 0;
  uint64_t first_sample = 0, last_sample = 0;  // Measurement.seq, where it concerns samples
  uint64_t count = 0;                          // samples, or actions (identities), or samples lost
  std::string text;                            // one sentence: what, who, how long
};

/// Every finding of the record, per kind in time order (kinds in the order above).
std::vector<Finding> findFindings(const AuditData& d, const std::vector<AlarmRecord>& alarms,
                                  const FindingRules& rules = {});

enum class Verdict {
  Pass,              // chain intact, every command explained, no finding
  PassWithFindings,  // chain intact, every command explained, findings to read
  Fail,              // the record was altered, or a recorded command is unexplained
};
Verdict auditVerdict(bool chain_ok, uint64_t unexplained, std::size_t findings) noexcept;
std::string_view toString(Verdict v) noexcept;  // "PASS", "PASS WITH FINDINGS", "FAIL"
/// 0, 5 (tooling::ExitCode::Findings), 1.
tooling::ExitCode exitCode(Verdict v) noexcept;

}  // namespace cstr::historian
