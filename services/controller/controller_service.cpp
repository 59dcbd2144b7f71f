#include "controller_service.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>

#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"

namespace cstr::controller {

using Clock = std::chrono::steady_clock;

namespace {
constexpr int32_t kActiveStrengthBase = 1000;  // above every standby priority (1..999)
const char* roleName(cstr::msg::ControllerRole r) {
  return r == cstr::msg::ROLE_ACTIVE ? "active" : r == cstr::msg::ROLE_STANDBY ? "standby" : "fault";
}
}  // namespace

void ControllerServiceConfig::validate() const {
  if (id.empty() || id.size() > 32) throw ParameterError("id = '" + id + "' is invalid; allowed: 1..32 characters");
  tooling::validateIdentifier("id", id);
  tooling::validateLoopId(loop);
  requireInRange("priority", priority, 1, 999);
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("time_scale", time_scale, 1e-3, 1e4);
  requireInRange("deadline_periods", deadline_periods, 1.0, 1000.0);
  control.validate();
}

ControllerService::ControllerService(const dds::ParticipantOptions& o, ControllerServiceConfig config)
    : config_(std::move(config)) {
  config_.validate();
  controller_ = makeController(config_.control);
  participant_ = std::make_unique<dds::Participant>(o);
  events_ = std::make_unique<dds::EventLog>(*participant_, config_.id);
  const auto deadline = dds::toDuration(config_.period / config_.time_scale * config_.deadline_periods);
  strength_ = config_.priority;
  commands_ = std::make_unique<dds::Writer<cstr::msg::Command, cstr::msg::CommandPubSubType>>(
      *participant_, dds::topic::kCommand, "command_writer", [&](auto& q) {
        q.deadline().period = deadline;
        q.liveliness().lease_duration = deadline;
        // Start as standby: a restarted controller must not take ownership back on its own.
        q.ownership_strength().value = static_cast<uint32_t>(strength_);
      });
  status_ = std::make_unique<dds::Writer<cstr::msg::ControllerStatus, cstr::msg::ControllerStatusPubSubType>>(
      *participant_, dds::topic::kControllerStatus, "status_writer");
  measurements_ = std::make_unique<dds::Reader<cstr::msg::Measurement, cstr::msg::MeasurementPubSubType>>(
      *participant_, dds::topic::kMeasurement, "measurement_reader", &wakeup_,
      [&](auto& q) { q.deadline().period = deadline; });
  active_ = std::make_unique<dds::Reader<cstr::msg::ActiveController, cstr::msg::ActiveControllerPubSubType>>(
      *participant_, dds::topic::kActiveController, "state_reader", &wakeup_);
  tuning_ = std::make_unique<dds::Reader<cstr::msg::Tuning, cstr::msg::TuningPubSubType>>(
      *participant_, dds::topic::kTuning, "request_reader", &wakeup_);
  command_.loop_id(config_.loop);
  command_.controller_id(config_.id);
}

ControllerService::~ControllerService() = default;

void ControllerService::setRole(cstr::msg::ControllerRole role, const std::string& why) {
  const int32_t strength =
      role == cstr::msg::ROLE_ACTIVE && active_id_ == config_.id
          ? kActiveStrengthBase + static_cast<int32_t>(std::min<uint32_t>(epoch_, 1'000'000))
          : config_.priority;
  if (strength != strength_) {
    if (!commands_->setStrength(strength))
      events_->raise(config_.loop, cstr::msg::SEVERITY_ALARM, "controller.strength_failed",
                     "could not set ownership strength " + std::to_string(strength), strength);
    strength_ = strength;
  }
  if (role != role_) {
    spdlog::info("{}: {} -> {} ({}), strength {}", config_.id, roleName(role_), roleName(role), why, strength_);
    events_->raise(config_.loop, cstr::msg::SEVERITY_INFO, std::string("controller.") + roleName(role),
                   config_.id + " is " + roleName(role) + ": " + why, strength_, last_seq_);
    role_ = role;
  }
  publishStatus();
}

void ControllerService::onActiveController(const cstr::msg::ActiveController& a) {
  if (a.loop_id() != config_.loop || a.epoch() < epoch_) return;
  epoch_ = a.epoch();
  active_id_ = a.controller_id();
  setRole(active_id_ == config_.id ? cstr::msg::ROLE_ACTIVE : cstr::msg::ROLE_STANDBY,
          "epoch " + std::to_string(epoch_) + " (" + a.reason() + ") names " + active_id_);
}

void ControllerService::onMeasurement(const cstr::msg::Measurement& m) {
  if (m.loop_id() != config_.loop) return;
  if (initialized_ && m.seq() <= last_seq_) {
    if (m.seq() + 100 < last_seq_) {
      // The plant restarted from sample 0: start over from the input it holds.
      spdlog::warn("{}: plant sequence went back from {} to {}; re-activating", config_.id, last_seq_, m.seq());
      initialized_ = false;
    } else {
      return;  // duplicate or reordered
    }
  }
  const double r = m.setpoint();
  const double y = m.c_b();
  double dt = initialized_ ? m.model_time() - last_model_time_ : config_.period;
  if (!(dt > 0.0)) dt = config_.period;
  if (!std::isfinite(r) || !std::isfinite(y) || !std::isfinite(m.u_applied())) return;
  if (!initialized_) {
    controller_->activate(m.u_applied(), r, y);
    initialized_ = true;
  } else {
    // Bumpless by construction: continue from the input in force, whoever supplied it
    // (a no-op when the plant applied our own previous answer).
    controller_->align(m.u_applied());
  }
  const bool applied_mine = m.applied_controller() == config_.id;
  if (role_ == cstr::msg::ROLE_STANDBY && applied_mine)
    setRole(cstr::msg::ROLE_ACTIVE, "the plant applies our commands (failover by ownership)");
  else if (role_ == cstr::msg::ROLE_ACTIVE && active_id_ != config_.id && !applied_mine && !m.applied_controller().empty())
    setRole(cstr::msg::ROLE_STANDBY, "the plant applies " + m.applied_controller());

  double u = m.u_applied();
  try {
    u = controller_->update(r, y, dt);
  } catch (const std::exception& e) {
    events_->raise(config_.loop, cstr::msg::SEVERITY_CRITICAL, "controller.fault", e.what(), 0.0, m.seq());
    setRole(cstr::msg::ROLE_FAULT, e.what());
    return;
  }
  last_seq_ = m.seq();
  last_model_time_ = m.model_time();
  last_u_ = u;
  if (role_ == cstr::msg::ROLE_FAULT) return;
  command_.answers_seq(m.seq());
  command_.u(u);
  command_.epoch(epoch_);
  command_.active(role_ == cstr::msg::ROLE_ACTIVE);
  command_.measurement_wall_ns(m.wall_time_ns());
  command_.wall_time_ns(dds::wallNowNs());
  commands_->write(command_);
  ++commands_sent_;
}

void ControllerService::onTuning(const cstr::msg::Tuning& t) {
  if (t.loop_id() != config_.loop || t.controller_id() != config_.id) return;
  last_request_id_ = t.request_id();
  try {
    // Validate the whole set on a copy first: on any error nothing changes.
    ControllerConfig trial = config_.control;
    for (const auto& p : t.parameters()) {
      requireFinite(p.name(), p.value());
      char text[32];
      std::snprintf(text, sizeof text, "%.17g", p.value());
      trial.set(p.name(), text);
    }
    (void)makeController(trial);
    const PidGains before = resolveGains(config_.control);
    const PidGains after = resolveGains(trial);
    for (const auto& p : t.parameters()) {
      if (p.name() == "lambda" || p.name() == "ks" || p.name() == "preset") continue;  // via gains below
      if (p.name() == "kp" || p.name() == "ki" || p.name() == "kd") continue;
      controller_->setParameter(p.name(), p.value());
    }
    if (before.kp != after.kp) controller_->setParameter("kp", after.kp);
    if (before.ki != after.ki) controller_->setParameter("ki", after.ki);
    if (before.kd != after.kd) controller_->setParameter("kd", after.kd);
    config_.control = trial;
    last_request_ok_ = true;
    last_request_message_ = "applied " + std::to_string(t.parameters().size()) + " parameter(s)";
    events_->raise(config_.loop, cstr::msg::SEVERITY_INFO, "tune.applied", config_.id + ": " + last_request_message_,
                   0.0, last_seq_);
  } catch (const std::exception& e) {
    last_request_ok_ = false;
    last_request_message_ = e.what();
    events_->raise(config_.loop, cstr::msg::SEVERITY_WARNING, "tune.refused", config_.id + ": " + e.what(), 0.0,
                   last_seq_);
  }
  publishStatus();
}

void ControllerService::publishStatus() {
  cstr::msg::ControllerStatus s;
  s.loop_id(config_.loop);
  s.controller_id(config_.id);
  s.algorithm(std::string(controller_->algorithm()));
  s.role(role_);
  s.epoch(epoch_);
  s.strength(strength_);
  for (const auto& [name, value] : controller_->parameters()) {
    cstr::msg::Parameter p;
    p.name(name);
    p.value(value);
    s.parameters().push_back(p);
  }
  s.last_answered_seq(last_seq_);
  s.last_u(last_u_);
  s.commands_sent(commands_sent_);
  s.last_request_id(last_request_id_);
  s.last_request_ok(last_request_ok_);
  s.last_request_message(last_request_message_);
  s.wall_time_ns(dds::wallNowNs());
  status_->write(s);
}

void ControllerService::run() {
  spdlog::info("{}: {} on loop {}, standby priority {}", config_.id, controller_->algorithm(), config_.loop,
               config_.priority);
  events_->raise(config_.loop, cstr::msg::SEVERITY_INFO, "controller.started",
                 config_.id + " (" + std::string(controller_->algorithm()) + ") started as standby");
  publishStatus();
  const auto heartbeat = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(config_.heartbeat_s));
  auto next_status = Clock::now() + heartbeat;
  cstr::msg::ActiveController a;
  cstr::msg::Measurement m;
  cstr::msg::Tuning t;
  while (!tooling::stopRequested()) {
    wakeup_.waitUntil(next_status);
    // Role first, so the answer to a measurement already carries the new epoch.
    while (active_->take(a)) onActiveController(a);
    while (tuning_->take(t)) onTuning(t);
    while (measurements_->take(m)) onMeasurement(m);
    if (Clock::now() >= next_status) {
      publishStatus();
      next_status = Clock::now() + heartbeat;
    }
  }
  events_->raise(config_.loop, cstr::msg::SEVERITY_INFO, "controller.stopped",
                 config_.id + " stopped after " + std::to_string(commands_sent_) + " commands");
}

}  // namespace cstr::controller
