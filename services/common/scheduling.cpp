#include "cstr/tooling/scheduling.hpp"

#include <malloc.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>

#include "cstr/validation.hpp"

namespace cstr::tooling {

namespace {
// mlockall under a sanitizer would try to pin its terabytes of shadow mappings.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

std::string limitText(int resource) {
  rlimit r{};
  if (getrlimit(resource, &r) != 0) return "unknown";
  return r.rlim_cur == RLIM_INFINITY ? "unlimited" : std::to_string(r.rlim_cur);
}
}  // namespace

int defaultRtPriority(int wanted) { return kSanitized ? 0 : wanted; }

std::string SchedulingOutcome::summary() const {
  std::string s = realtime ? "real-time" : "normal scheduling";
  s += memory_locked ? ", memory locked" : ", memory not locked";
  if (pinned) s += ", pinned";
  return s;
}

std::vector<int> parseCpuList(const std::string& text, int cpu_count) {
  std::vector<int> cpus;
  std::stringstream ss(text);
  const auto bad = [&](const std::string& why) {
    return ParameterError("--cpus = '" + text + "' is invalid (" + why +
                          "); allowed: a list such as 0,2-3 of CPUs in [0, " + std::to_string(cpu_count - 1) + "]");
  };
  for (std::string item; std::getline(ss, item, ',');) {
    int lo = 0;
    int hi = 0;
    char dash = 0;
    std::stringstream is(item);
    if (!(is >> lo)) throw bad("'" + item + "' is not a CPU number");
    hi = lo;
    if (is >> dash) {
      if (dash != '-' || !(is >> hi)) throw bad("'" + item + "' is not N or N-M");
    }
    if (std::string rest; is >> rest) throw bad("'" + item + "' has trailing text");
    if (lo < 0 || hi >= cpu_count || lo > hi) throw bad("'" + item + "' is out of range");
    for (int c = lo; c <= hi; ++c) cpus.push_back(c);
  }
  if (cpus.empty()) throw bad("no CPU given");
  return cpus;
}

void addSchedulingOptions(CLI::App& app, SchedulingOptions& o) {
  app.add_option("--rt-priority", o.rt_priority,
                 "Real-time priority of every thread of this process (SCHED_FIFO/RR 1..99; 0 = normal scheduler). "
                 "Needs CAP_SYS_NICE or RLIMIT_RTPRIO (systemd LimitRTPRIO=); without it the service warns and runs "
                 "on the normal scheduler")
      ->check(CLI::Range(0, 99))
      ->capture_default_str();
  app.add_option("--rt-policy", o.policy, "Real-time policy: fifo or rr")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, RtPolicy>{{"fifo", RtPolicy::Fifo}, {"rr", RtPolicy::RoundRobin}}))
      ->default_str("fifo");
  app.add_flag("!--no-mlock", o.lock_memory,
               "Do not lock the process's memory (mlockall; needs CAP_IPC_LOCK or a large RLIMIT_MEMLOCK)");
  app.add_option_function<std::string>(
      "--cpus",
      [&o](const std::string& s) {
        // Inside CLI11's parse only its own errors become "error: ..." and exit code 2.
        try {
          o.cpus = parseCpuList(s, static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN)));
        } catch (const ParameterError& e) {
          throw CLI::ValidationError(e.what());
        }
      },
      "Pin every thread of this process to these CPUs (e.g. 1 or 0,2-3; default: any)");
}

void oneMallocArena() {
  // glibc gives each contending thread an arena of its own (up to 8 per core); the free space
  // inside them is not returned, and their high-water marks creep with fragmentation. The
  // supervisor's RSS grew 68 MiB/h in the 12-fold endurance schedule with its live heap
  // (heaptrack) flat at 26 MB, and 18.8 MiB/h with one arena (docs/reliability.md, "Endurance").
  // Not for the plant and the controllers: their threads then contend for one lock, and under
  // fork and context-switch storms the loop handed over and held fail-safe (load.matrix_short,
  // historian_disk_full in a fresh-clone CI); their RSS was flat without it.
  mallopt(M_ARENA_MAX, 1);
}

SchedulingOutcome applyScheduling(const SchedulingOptions& o, const std::string& who) {
  SchedulingOutcome out;
  auto warn = [&](std::string text) {
    spdlog::warn("{}: {}", who, text);
    out.warnings.push_back(std::move(text));
  };
  if (o.rt_priority > 0) {
    sched_param p{};
    p.sched_priority = o.rt_priority;
    const int policy = o.policy == RtPolicy::Fifo ? SCHED_FIFO : SCHED_RR;
    // sched_setscheduler(0) sets the calling thread; threads created from it inherit the policy.
    if (sched_setscheduler(0, policy, &p) == 0) {
      out.realtime = true;
    } else {
      const int err = errno;
      warn(std::string("real-time priority ") + std::to_string(o.rt_priority) + " (" +
           (policy == SCHED_FIFO ? "SCHED_FIFO" : "SCHED_RR") + ") refused: " + std::strerror(err) +
           (err == EPERM ? "; it needs CAP_SYS_NICE or RLIMIT_RTPRIO >= " + std::to_string(o.rt_priority) + " (now " +
                               limitText(RLIMIT_RTPRIO) +
                               "; systemd: LimitRTPRIO=, shell: ulimit -r). Running on the normal scheduler: on a "
                               "busy host the loop may hand over without a fault (docs/reliability.md, \"Load\")"
                         : std::string()));
    }
  }
  if (o.lock_memory) {
    if (kSanitized) {
      spdlog::info("{}: memory not locked (sanitizer build)", who);
    } else {
      // Without MCL_ONFAULT: every page mapped now, all of Fast DDS's code included, is faulted
      // in and pinned at start, so that no code path first taken under load (a lapsed lease, an
      // ownership change) waits for a page from a busy disk. About 70 MB resident per service.
      if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
        out.memory_locked = true;
      } else {
        const int err = errno;
        warn(std::string("memory not locked (mlockall: ") + std::strerror(err) +
             "); it needs CAP_IPC_LOCK or RLIMIT_MEMLOCK unlimited (now " + limitText(RLIMIT_MEMLOCK) +
             " bytes; systemd: LimitMEMLOCK=infinity). Under memory pressure a page fault can delay the loop");
      }
    }
  }
  if (!o.cpus.empty()) {
    cpu_set_t set;
    CPU_ZERO(&set);
    for (int c : o.cpus) CPU_SET(c, &set);
    if (sched_setaffinity(0, sizeof set, &set) == 0) out.pinned = true;
    else warn(std::string("--cpus refused: ") + std::strerror(errno));
  }
  spdlog::info("{}: {}{}", who, out.summary(),
               out.realtime ? " (priority " + std::to_string(o.rt_priority) + ")" : std::string());
  return out;
}

}  // namespace cstr::tooling
