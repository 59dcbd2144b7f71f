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
  cstr::msg::ControllerStatus status;  // the latest one received
  Clock::time_point last_seen{};       // when it arrived (staleness is judged on our clock)
  uint64_t order = 0;                  // discovery order: "the first alive one" on a tie
  bool writer_alive = false;           // DDS liveliness of its status writer (instance state)
  bool alive = false;                  // writer_alive and a status within the staleness limit
};

struct LoopState {
  std::string id;
  // Plant.
  std::optional<cstr::msg::Measurement> measurement;  // the newest
  double prev_u_applied = 0.0;                        // u_applied of the sample before it
  bool has_prev = false;
  Clock::time_point last_measurement_at{};
  double wall_period_s = 0.01;  // estimated from the plant's stamps; the silence alarm scales with it
  uint64_t applied_since = 0;   // first seq at which the current applied_controller appeared
  // Decisions.
  std::optional<double> setpoint;  // the C_B setpoint the supervisor stands for [mol/L]
  std::string active_id;
  uint32_t epoch = 0;
  uint32_t epoch_seen = 0;  // the highest epoch anyone announced (never go below it)
  bool decided = false;     // the start-up / recovery decision is made
  Clock::time_point decided_at{};
  Clock::time_point active_dead_since{};
  Clock::time_point mismatch_since{};  // the plant applies someone other than the live active one
  // Controllers, keyed by id.
  std::map<std::string, ControllerView> controllers;
  uint64_t next_order = 0;
  Clock::time_point first_controller_at{};  // when the first controller of this loop was seen
  // Alarms (ISA-18.2 states: cstr/alarm_book.hpp) and the audit trail.
  AlarmBook alarms;
  // Measurement silence as this supervisor lived it: a pass after a stall of our own (the host
  // descheduled us) adds at most kSilenceCredit, so our lateness is not the plant's silence.
  double silence_s = 0.0;
  uint64_t measurements_received = 0;
  uint64_t measurements_at_last_pass = 0;
  Clock::time_point last_pass{};
  std::deque<cstr::msg::Event> events;  // the newest kMaxEvents, in arrival order
  // Metrics series of this loop (docs/operations.md), set once by the supervisor's constructor.
  prometheus::Counter* swaps_total = nullptr;
  prometheus::Counter* failovers_total = nullptr;
  prometheus::Gauge* standing_alarms = nullptr;
  int64_t last_refusal_wall_ns = 0;     // newest command.refused.* event from the plant
  std::string last_refusal_text;
  uint64_t period_samples = 0;  // measurements that went into wall_period_s

  [[nodiscard]] const ControllerView* controller(const std::string& controller_id) const {
    auto it = controllers.find(controller_id);
    return it == controllers.end() ? nullptr : &it->second;
  }
  [[nodiscard]] bool alive(const std::string& controller_id) const {
    const auto* c = controller(controller_id);
    return c != nullptr && c->alive;
  }
  /// The alive controller with the highest standby strength (= priority); the earliest seen on a tie.
  [[nodiscard]] const ControllerView* strongestAlive(const std::string& except = {}) const;
  /// "pid (active, alive), hybrid (standby, dead)" for refusal messages.
  [[nodiscard]] std::string knownControllers() const;
};


/// Bodies of the status, controllers and events replies (the JSON cstrctl prints with --json).
nlohmann::json plantJson(const LoopState& l);
nlohmann::json controllersJson(const LoopState& l, Clock::time_point now);
/// The standing alarms; `active_only` leaves out the cleared ones that await acknowledgement.
nlohmann::json alarmsJson(const LoopState& l, bool active_only, Clock::time_point now);
nlohmann::json alarmJson(const Alarm& a, Clock::time_point now);
nlohmann::json statusJson(const LoopState& l, Clock::time_point now);
/// The newest `last` events at or above `min_severity` whose code starts with `code_prefix`.
nlohmann::json eventsJson(const LoopState& l, std::size_t last, int min_severity = 0, const std::string& code_prefix = {});

/// Serialises untrusted text (event texts, ids) without throwing on invalid UTF-8.
std::string dumpJson(const nlohmann::json& j);

}  // namespace cstr::supervisor
