#pragma once
// A command-line call that never hangs: Fast DDS 2.9 under DDS Security now and then blocks for
// good, in a participant's teardown or in a key exchange it never completes (docs/reliability.md,
// "A key exchange that never completes"). A caller (a script, the HMI's tests, an operator) must
// get an answer and an exit code within its --timeout, not a silent process it has to kill.
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

namespace cstr::tooling {

class StuckGuard {
 public:
  explicit StuckGuard(std::string program);
  ~StuckGuard();
  StuckGuard(const StuckGuard&) = delete;
  StuckGuard& operator=(const StuckGuard&) = delete;

  // From now on, if `until` passes before the next arm() or disarm(): stdout is flushed, then
  // `document` is written to it (a --json caller's one document), `message` goes to stderr,
  // prefixed with the program's name, and the process ends with `exit_code`.
  void arm(std::chrono::steady_clock::time_point until, std::string message, int exit_code, std::string document = {});
  void disarm();

 private:
  void watch();

  std::mutex mutex_;
  std::condition_variable changed_;
  bool armed_ = false;
  bool stop_ = false;
  std::chrono::steady_clock::time_point until_{};
  std::string program_;
  std::string message_;
  std::string document_;
  int exit_code_ = 0;
  std::thread thread_;  // last: started once the members above exist
};

}  // namespace cstr::tooling
