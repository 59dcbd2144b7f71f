#pragma once
// Test harness for tests that run the real services: child processes owned by RAII (killed by
// pid and reaped even when the test fails), a private DDS domain per test, and waiting on
// conditions with a deadline instead of bare sleeps.
#include <gtest/gtest.h>
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace cstr::test {

/// A domain id unique to this process and test: (pid + counter) mod 200 + 20.
int uniqueDomain();

/// Runs `fastdds shm clean` (stale shared-memory segments of killed processes).
void cleanSharedMemory();

/// Path of an executable in the build's bin/ directory.
std::string bin(const std::string& name);

class Process {
 public:
  /// Starts bin(name) with args; stdout+stderr go to a log file under the test's temp dir.
  Process(const std::string& name, std::vector<std::string> args);
  ~Process();  // SIGKILL if still running, then waitpid
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  Process(Process&& o) noexcept;

  [[nodiscard]] pid_t pid() const noexcept { return pid_; }
  [[nodiscard]] bool running();
  /// SIGTERM, wait up to timeout, then SIGKILL. Returns the exit code (or 128+signal).
  int stop(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  void kill9();
  /// Waits for exit; returns exit code or -1 on timeout.
  int wait(std::chrono::milliseconds timeout);
  [[nodiscard]] std::string log() const;
  [[nodiscard]] const std::string& logPath() const noexcept { return log_path_; }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
  std::string log_path_;
};

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout
  std::string error;   // stderr
};

/// Runs a command to completion (with a timeout, killed by pid on expiry).
RunResult run(const std::string& name, const std::vector<std::string>& args,
              std::chrono::milliseconds timeout = std::chrono::milliseconds(30000));

/// Busy-loop hogs (`sh -c 'while :; do :; done'`, normal scheduling), killed by pid and reaped in
/// the destructor: a busy host, as a test's own condition (docs/reliability.md, "Load").
class HostLoad {
 public:
  explicit HostLoad(int hogs);
  ~HostLoad();
  HostLoad(const HostLoad&) = delete;
  HostLoad& operator=(const HostLoad&) = delete;
  [[nodiscard]] int hogs() const noexcept { return static_cast<int>(pids_.size()); }

 private:
  std::vector<pid_t> pids_;
};

/// Polls cond every 10 ms until true or timeout; returns the final value.
bool waitFor(const std::function<bool()>& cond, std::chrono::milliseconds timeout);

/// A fresh temporary directory for this test (removed by the OS tmp policy, not by us).
std::string tempDir();

/// The fixture of every test that runs services: stale shared memory cleaned, a domain of its
/// own, and the services' arguments on that domain. Processes are Process members of the test
/// (killed by pid and reaped whatever happens).
class ServiceFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    cleanSharedMemory();
    domain_ = uniqueDomain();
  }
  /// --domain <this test's> --log-level <level> (none if empty), then extra.
  [[nodiscard]] std::vector<std::string> args(std::vector<std::string> extra,
                                              const std::string& log_level = "info") const;
  /// --domain <domain>, then extra (another domain: a replay target, a second plant).
  [[nodiscard]] static std::vector<std::string> on(int domain, std::vector<std::string> extra);
  [[nodiscard]] std::string d() const { return std::to_string(domain_); }

  int domain_ = 0;
};

}  // namespace cstr::test
