#pragma once
// What the supervisor knows about one loop. Everything here is rebuilt from what the other
// services still hold (measurements, transient-local statuses and events) after a restart;
// nothing is persisted by the supervisor itself.
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cstr/alarm_book.hpp"
#include "cstr/loop_supervisor.hpp"

namespace prometheus {
class Counter;
class Gauge;
}  // namespace prometheus
#include "cstr/dds/topics.hpp"
#include "cstr/dds/wire_names.hpp"

namespace cstr::supervisor {

using Clock = std::chrono::steady_clock;
/// The AlarmBook's clock: seconds of the steady clock.
inline double steadySeconds(Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

struct ControllerView {
  cstr::msg::ControllerStatus status;  // the latest one received (liveness: LoopSupervisor)
  Clock::time_point last_seen{};       // when it arrived
};

struct LoopState {
  LoopState(std::string loop_id, SupervisorRules rules) : id(loop_id), sup(std::move(loop_id), std::move(rules)) {}
  std::string id;
  // The loop's decisions: epochs, liveness, alarms (cstr/loop_supervisor.hpp).
  LoopSupervisor sup;
  // Plant.
  std::optional<cstr::msg::Measurement> measurement;  // the newest
  double prev_u_applied = 0.0;                        // u_applied of the sample before it
  bool has_prev = false;
  // The C_B setpoint the supervisor stands for [mol/L].
  std::optional<double> setpoint;
  // Controllers' newest statuses, keyed by id (the replies show them whole).
  std::map<std::string, ControllerView> controllers;
  std::deque<cstr::msg::Event> events;  // the newest kMaxEvents, in arrival order
  // Metrics series of this loop (docs/operations.md), set once by the supervisor's constructor.
  prometheus::Counter* swaps_total = nullptr;
  prometheus::Counter* failovers_total = nullptr;
  prometheus::Gauge* standing_alarms = nullptr;
  int64_t last_refusal_wall_ns = 0;  // newest command.refused.* event from the plant
  std::string last_refusal_text;
  int64_t last_slew_wall_ns = 0;  // newest command.slew_limited event from the plant
  std::string last_slew_text;

  [[nodiscard]] const ControllerView* controller(const std::string& controller_id) const {
    auto it = controllers.find(controller_id);
    return it == controllers.end() ? nullptr : &it->second;
  }
  [[nodiscard]] bool alive(const std::string& controller_id) const { return sup.alive(controller_id); }
  /// "pid (active), hybrid (lost)" for refusal messages: the words of cstrctl status.
  [[nodiscard]] std::string knownControllers() const { return sup.knownControllers(); }
};

/// The wire enums as the core's (cstr/loop_supervisor.hpp).
ControlRole toCore(cstr::msg::ControllerRole r);
PlantMode toCore(cstr::msg::PlantMode m);

/// Bodies of the status, controllers and events replies (the JSON cstrctl prints with --json).
nlohmann::json plantJson(const LoopState& l);
/// The yield peak and the setpoint in force for the newest measurement (null before one).
nlohmann::json peakJson(const LoopState& l);
nlohmann::json controllersJson(const LoopState& l, Clock::time_point now);
/// The standing alarms; `active_only` leaves out the cleared ones that await acknowledgement.
nlohmann::json alarmsJson(const LoopState& l, bool active_only, Clock::time_point now);
nlohmann::json alarmJson(const Alarm& a, Clock::time_point now);
nlohmann::json statusJson(const LoopState& l, Clock::time_point now);
/// The newest `last` events at or above `min_severity` whose code starts with `code_prefix`.
nlohmann::json eventsJson(const LoopState& l, std::size_t last, int min_severity = 0,
                          const std::string& code_prefix = {});

/// Serialises untrusted text (event texts, ids) without throwing on invalid UTF-8.
std::string dumpJson(const nlohmann::json& j);

}  // namespace cstr::supervisor
