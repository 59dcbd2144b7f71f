#include "cstr/tooling/stuck_guard.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>

namespace cstr::tooling {

namespace {
// write(2) itself: nothing buffered between this and the caller when _exit follows.
void writeAll(int fd, const std::string& text) {
  for (std::size_t done = 0; done < text.size();) {
    const auto n = ::write(fd, text.data() + done, text.size() - done);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}
}  // namespace

StuckGuard::StuckGuard(std::string program) : program_(std::move(program)), thread_([this] { watch(); }) {}

StuckGuard::~StuckGuard() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  thread_.join();
}

void StuckGuard::arm(std::chrono::steady_clock::time_point until, std::string message, int exit_code,
                     std::string document) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    armed_ = true;
    until_ = until;
    message_ = std::move(message);
    document_ = std::move(document);
    exit_code_ = exit_code;
  }
  changed_.notify_all();
}

void StuckGuard::disarm() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    armed_ = false;
  }
  changed_.notify_all();
}

void StuckGuard::watch() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stop_) {
    if (!armed_) {
      changed_.wait(lock);
      continue;
    }
    if (changed_.wait_until(lock, until_) == std::cv_status::no_timeout) continue;
    if (!armed_ || stop_ || std::chrono::steady_clock::now() < until_) continue;
    // The main thread is blocked inside Fast DDS: what it printed so far must reach the caller,
    // and nothing may run the destructors it is blocked in.
    std::cout.flush();
    std::fflush(stdout);
    writeAll(STDOUT_FILENO, document_);
    writeAll(STDERR_FILENO, program_ + ": " + message_ + '\n');
    ::_exit(exit_code_);
  }
}

}  // namespace cstr::tooling
