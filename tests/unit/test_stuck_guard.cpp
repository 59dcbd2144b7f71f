// services/common's StuckGuard: a command-line call blocked inside Fast DDS still ends with its
// answer, its message and its exit code (cstrctl; docs/reliability.md).
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <string>
#include <thread>

#include "cstr/tooling/stuck_guard.hpp"

namespace {

using namespace std::chrono_literals;
using cstr::tooling::StuckGuard;

struct Outcome {
  int exit_code = -1;
  std::string out, err;
};

std::string drain(int fd) {
  std::string text;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) text.append(buf, static_cast<std::size_t>(n));
  return text;
}

// `body` runs in a child whose stdout and stderr are pipes (so std::cout is fully buffered, as
// for a caller that captures it); killed after 20 s if it never ends.
template <typename Body>
Outcome inChild(Body body) {
  int out[2], err[2];
  if (::pipe(out) != 0 || ::pipe(err) != 0) throw std::runtime_error("pipe");
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::dup2(err[1], STDERR_FILENO);
    ::close(out[0]);
    ::close(err[0]);
    body();
    std::cout.flush();
    ::_exit(0);
  }
  ::close(out[1]);
  ::close(err[1]);
  Outcome o;
  int status = 0;
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > until) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      break;
    }
    std::this_thread::sleep_for(5ms);
  }
  o.out = drain(out[0]);
  o.err = drain(err[0]);
  ::close(out[0]);
  ::close(err[0]);
  o.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return o;
}

void blockForever() {
  for (;;) ::pause();
}

}  // namespace

TEST(StuckGuard, ABlockedCallEndsWithWhatItPrintedItsDocumentItsMessageAndItsCode) {
  const auto started = std::chrono::steady_clock::now();
  const Outcome o = inChild([] {
    StuckGuard guard("tool");
    std::cout << "printed before\n";  // buffered: a pipe
    guard.arm(std::chrono::steady_clock::now() + 200ms, "error: stuck", 3, "{\"ok\": false}\n");
    blockForever();
  });
  const auto took = std::chrono::steady_clock::now() - started;
  EXPECT_EQ(o.exit_code, 3);
  EXPECT_EQ(o.out, "printed before\n{\"ok\": false}\n");
  EXPECT_EQ(o.err, "tool: error: stuck\n");
  EXPECT_GE(took, 200ms);
  EXPECT_LT(took, 10s);
}

TEST(StuckGuard, ArmingAgainMovesTheDeadlineAndTheCode) {
  const Outcome o = inChild([] {
    StuckGuard guard("tool");
    guard.arm(std::chrono::steady_clock::now() + 150ms, "error: first", 3);
    std::this_thread::sleep_for(50ms);
    guard.arm(std::chrono::steady_clock::now() + 400ms, "warning: closing blocked", 0);
    std::this_thread::sleep_for(200ms);  // past the first deadline
    std::cout << "answer\n";
    blockForever();
  });
  EXPECT_EQ(o.exit_code, 0);
  EXPECT_EQ(o.out, "answer\n");
  EXPECT_EQ(o.err, "tool: warning: closing blocked\n");
}

TEST(StuckGuard, ADisarmedOrDestroyedGuardLetsTheCallEndOnItsOwn) {
  const Outcome o = inChild([] {
    {
      StuckGuard guard("tool");
      guard.arm(std::chrono::steady_clock::now() + 100ms, "error: stuck", 3);
      guard.disarm();
      std::this_thread::sleep_for(300ms);
      guard.arm(std::chrono::steady_clock::now() + 100ms, "error: stuck again", 3);
    }  // destroyed before its deadline
    std::this_thread::sleep_for(300ms);
    std::cout << "done\n";
  });
  EXPECT_EQ(o.exit_code, 0);
  EXPECT_EQ(o.out, "done\n");
  EXPECT_EQ(o.err, "");
}
