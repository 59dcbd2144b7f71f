#include "watch.hpp"

#include <sys/ioctl.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <mutex>
#include <thread>

#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/peak_guard.hpp"
#include "watch_view.hpp"

namespace cstr::cli {

namespace {

using Clock = std::chrono::steady_clock;

double secondsOf(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

/// The newest status body, or why there is none; written by the poller, read by the painter.
struct StatusBox {
  std::mutex mutex;
  nlohmann::json body;
  std::string problem = "not heard yet";
};

void pollStatus(SupervisorClient& client, const WatchOptions& o, StatusBox& box) {
  while (!tooling::stopRequested()) {
    const auto started = Clock::now();
    const auto reply = client.call(requests::status(), o.status_timeout, started + o.status_timeout);
    {
      const std::lock_guard<std::mutex> lock(box.mutex);
      if (reply && reply->ok()) {
        auto body = nlohmann::json::parse(reply->body_json(), nullptr, false);
        box.body = body.is_discarded() ? nlohmann::json() : std::move(body);
        box.problem.clear();
      } else {
        // Keep the last status on screen, marked stale: an operator still wants to see it.
        box.problem = reply ? "refused: " + reply->message()
                            : "did not answer within " + std::to_string(o.status_timeout.count()) + " ms";
      }
    }
    const auto next = started + std::chrono::milliseconds(500);
    while (!tooling::stopRequested() && Clock::now() < next) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

}  // namespace

int watchLoop(SupervisorClient& client, const WatchOptions& o) {
  tooling::installShutdownHandlers();
  dds::Wakeup wakeup;
  dds::Reader<cstr::msg::Measurement> measurements(client.participant(), dds::topic::kMeasurement, "measurement_reader",
                                                   &wakeup);
  StatusBox box;
  std::thread poller([&] { pollStatus(client, o, box); });

  const bool tty = isatty(STDOUT_FILENO) != 0;
  // The alternate screen keeps the operator's scrollback as it was; the cursor is hidden while we draw.
  if (tty) std::cout << "\x1b[?1049h\x1b[?25l";
  Trend trend(o.window_s, 400);
  const PeakGuard guard{PeakGuardRules{}};
  cstr::msg::Measurement m;
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.rate_hz));
  auto next = Clock::now();
  std::string applied;
  while (!tooling::stopRequested()) {
    while (measurements.take(m))
      if (m.loop_id() == client.loop()) {
        // The setpoint in force by the controllers' own rule, from the same measurement.
        const double in_force = guard.assess(m.c_af(), m.setpoint(), m.u_applied(), 0.0).setpoint;
        trend.add({secondsOf(Clock::now()), m.c_b(), in_force, m.u_applied(), m.c_af(), m.seq(), m.model_time(),
                   m.setpoint()});
        applied = m.applied_controller();
      }
    FrameInput in;
    in.applied = applied;
    in.loop = client.loop();
    in.domain = o.domain;
    in.trend = &trend;
    in.now_s = secondsOf(Clock::now());
    in.color = tty;
    winsize ws{};
    if (tty && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0) {
      in.width = ws.ws_col;
      in.height = ws.ws_row;
    }
    {
      const std::lock_guard<std::mutex> lock(box.mutex);
      in.status = box.body;
      in.status_problem = box.problem;
    }
    // Home, the frame, then clear what an earlier, longer frame left below it.
    std::cout << (tty ? "\x1b[H" : "") << renderFrame(in) << (tty ? "\x1b[J" : "\n") << std::flush;
    next += period;
    if (next < Clock::now()) next = Clock::now();  // after a stall, no burst of frames
    while (!tooling::stopRequested() && Clock::now() < next)
      wakeup.waitUntil(std::min(next, Clock::now() + std::chrono::milliseconds(50)));
  }
  poller.join();
  if (tty) std::cout << "\x1b[?25h\x1b[?1049l" << std::flush;
  return static_cast<int>(tooling::ExitCode::Ok);
}

}  // namespace cstr::cli
