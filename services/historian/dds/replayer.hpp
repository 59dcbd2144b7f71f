#pragma once
// `cstr-historian replay`: republishes a recorded window over DDS at 1x, k x or as fast as
// possible, on a domain the database was not recorded on (or, with --force, only inside a
// partition), after checking that no live plant publishes on it. docs/historian.md, "Replay
// safety".
#include <cstdint>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "cstr/dds/participant.hpp"
#include "store/schema.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

struct ReplayConfig {
  std::vector<std::string> files;  // segments, oldest first
  double rate = 1.0;               // speed factor; ignored with max_rate
  bool max_rate = false;
  TimeWindow window;
  std::set<std::string> loops;  // empty = every loop
  std::vector<Table> tables;    // topics to republish
  std::string partition;        // "" = the default partition
  bool force = false;           // allow the recorded domain (then only inside a partition)
  double probe_s = 1.5;         // how long to look for a live plant before publishing [s]
  int wait_readers = 0;         // wait for this many readers of the first topic before starting
  double wait_timeout_s = 10.0;
  bool original_timestamps = false;  // DDS source timestamps as recorded (default: now)
  void validate() const;
};

/// The default topic set: what watchers need; never tuning/request/reply (commands to services)
/// unless asked for by name.
std::vector<Table> defaultReplayTables();

/// Fewer readers than --wait-readers matched within --wait-timeout: nobody listened, nothing was
/// published (exit 4, as a cstrctl request nobody answers).
class ReplayTimeout : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ReplaySummary {
  uint64_t published = 0;
  double wall_s = 0.0;      // from first to last publication
  double recorded_s = 0.0;  // source-time span of what was published
  std::string partition;    // partition actually used
  [[nodiscard]] double speed() const { return wall_s > 0 ? recorded_s / wall_s : 0.0; }
};

ReplaySummary replay(const dds::ParticipantOptions& dds_options, ReplayConfig config);

}  // namespace cstr::historian
