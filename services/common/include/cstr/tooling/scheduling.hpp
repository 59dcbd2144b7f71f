#pragma once
// Real-time scheduling for the processes that carry the control loop (docs/reliability.md, "Load").
// Applied once, in main(), before the DDS participant exists: Fast DDS 2.9 creates its receive and
// event threads later, and a new thread inherits its creator's policy, so they carry the loop at
// the same priority as the service's own thread.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace cstr::tooling {

enum class RtPolicy { Fifo, RoundRobin };

struct SchedulingOptions {
  int rt_priority = 0;  // 1..99: SCHED_FIFO / SCHED_RR at that priority; 0: the normal scheduler
  RtPolicy policy = RtPolicy::Fifo;
  bool lock_memory = true;  // mlockall: no page of ours is reclaimed under memory pressure
  std::vector<int> cpus;    // empty: any CPU
};

/// What applyScheduling could do; each refusal is also logged as one warning naming the privilege.
struct SchedulingOutcome {
  bool realtime = false;
  bool memory_locked = false;
  bool pinned = false;
  std::vector<std::string> warnings;
  [[nodiscard]] std::string summary() const;
};

/// --rt-priority, --rt-policy, --no-mlock, --cpus. `o` holds the service's defaults on entry.
void addSchedulingOptions(CLI::App& app, SchedulingOptions& o);

/// Parses "0,2-3" into {0, 2, 3}; throws ParameterError naming --cpus, the value and the range.
std::vector<int> parseCpuList(const std::string& text, int cpu_count);

/// Applies o to the calling process (policy and affinity to the calling thread, which every thread
/// created afterwards inherits). Never throws for a missing privilege: it warns and goes on, since
/// a loop on the normal scheduler still runs; docs/reliability.md measures what it costs.
SchedulingOutcome applyScheduling(const SchedulingOptions& o, const std::string& who);

/// Every thread allocates from one malloc arena: for a long-running service, so that free space
/// is reused rather than spread over per-thread arenas that never shrink. Call before the DDS
/// participant's threads exist (an arena, once a thread has one, stays). The supervisor (which
/// locks its memory, so an arena's pages cannot be returned at all) and cstr-hmi call it; the
/// processes that carry the loop do not (scheduling.cpp says why).
void oneMallocArena();

/// The service defaults: the plant and the controllers carry the loop, the supervisor watches it.
constexpr int kLoopRtPriority = 40;
constexpr int kSupervisorRtPriority = 20;

/// `wanted`, or 0 in a sanitizer build: instrumented code runs several times slower, and at a
/// real-time priority it would take the cores from everything else on the host, tests included.
int defaultRtPriority(int wanted);

}  // namespace cstr::tooling
