#pragma once
// cstrctl watch: a live terminal view of one loop until Ctrl-C.
#include <chrono>

#include "client.hpp"

namespace cstr::cli {

struct WatchOptions {
  double window_s = 120.0;  // trend span [wall s]
  double rate_hz = 4.0;     // screen refreshes per second
  int domain = 0;
  std::chrono::milliseconds status_timeout{1000};  // also bounds how long Ctrl-C takes
};

/// Draws until SIGINT/SIGTERM; the measurements come straight from the plant's topic (every
/// sample), the rest from the supervisor's status, asked twice a second. Returns the exit code.
int watchLoop(SupervisorClient& client, const WatchOptions& options);

}  // namespace cstr::cli
