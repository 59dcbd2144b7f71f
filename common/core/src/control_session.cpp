#include "cstr/control_session.hpp"

#include <algorithm>
#include <cmath>

#include "cstr/ownership_strength.hpp"
#include "cstr/validation.hpp"
#include "cstr/plant_sequence.hpp"

namespace cstr {

std::string_view toString(Activation a) noexcept {
  switch (a) {
    case Activation::None: return "none";
    case Activation::First: return "first sample";
    case Activation::PlantRestart: return "plant restart";
    case Activation::Silence: return "silence";
    case Activation::Requested: return "requested";
  }
  return "?";
}

// ---- OwnershipPolicy ---------------------------------------------------------------------------

OwnershipPolicy::OwnershipPolicy(std::string controller_id, double deadline_periods)
    : id_(std::move(controller_id)), hand_over_(static_cast<uint64_t>(std::ceil(deadline_periods)) + 1) {}

RoleChange OwnershipPolicy::set(ControlRole role, std::string why, uint64_t last_seq) {
  RoleChange c{role_, role, std::move(why), last_seq};
  if (role_ == ControlRole::Active && role == ControlRole::Standby) {
    demoted_ = true;
    demoted_at_seq_ = last_seq;
  }
  role_ = role;
  return c;
}

std::optional<RoleChange> OwnershipPolicy::onEpoch(uint32_t epoch, std::string_view named, std::string_view reason,
                                                   uint64_t last_seq) {
  if (epoch < epoch_) return std::nullopt;
  epoch_ = epoch;
  named_ = named;
  return set(named_ == id_ ? ControlRole::Active : ControlRole::Standby,
             "epoch " + std::to_string(epoch_) + " (" + std::string(reason) + ") names " + named_, last_seq);
}

std::optional<RoleChange> OwnershipPolicy::onApplied(const Sample& m, uint64_t last_seq) {
  const bool applied_mine = m.applied_controller == id_;
  // The new owner takes over within the deadline: our answers applied up to then are the
  // hand-over, not a failover to us.
  const bool after_hand_over = !demoted_ || m.applied_command_seq > demoted_at_seq_ + hand_over_;
  if (!applied_mine && !m.applied_controller.empty()) last_other_owner_ = m.applied_controller;
  applied_streak_ = applied_mine ? applied_streak_ + 1 : 0;
  // A lapse of the owner's liveliness lease on a starved host (seen under ASan) hands us a few
  // samples, then the stronger owner is back: take the loop from another controller, and the
  // strength that keeps it, only once the plant has applied us for twice the hand-over.
  const bool sustained = last_other_owner_.empty() || applied_streak_ >= 2 * hand_over_;
  if (role_ == ControlRole::Standby && applied_mine && after_hand_over && sustained) {
    took_over_ = !last_other_owner_.empty();
    return set(ControlRole::Active, "the plant applies our commands (failover by ownership)", last_seq);
  }
  if (role_ == ControlRole::Active && named_ != id_ && !applied_mine && !m.applied_controller.empty())
    return set(ControlRole::Standby, "the plant applies " + std::string(m.applied_controller), last_seq);
  return std::nullopt;
}

RoleChange OwnershipPolicy::fault(std::string why, uint64_t last_seq) {
  return set(ControlRole::Fault, std::move(why), last_seq);
}

std::optional<int32_t> OwnershipPolicy::claim() const noexcept {
  if (role_ != ControlRole::Active) return std::nullopt;
  // When the loop was only ever ours (start-up without a supervisor) there is nothing to claim
  // against: the standby priority decides.
  const bool named = named_ == id_;
  if (!named && !took_over_) return std::nullopt;
  return named ? ownership::named(epoch_) : ownership::failover(epoch_);
}

void WriterStrength::add(const OwnershipPolicy& loop) noexcept {
  const auto c = loop.claim();
  if (!c) in_charge_everywhere_ = false;
  else lowest_claim_ = std::min(lowest_claim_, *c);
}

int32_t WriterStrength::value() const noexcept {
  if (!in_charge_everywhere_) return priority_;
  return lowest_claim_;
}

// ---- ControlSession ----------------------------------------------------------------------------

void SessionConfig::validate() const {
  if (controller_id.empty()) throw ParameterError("controller_id is empty; allowed: 1..32 characters");
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("deadline_periods", deadline_periods, 1.0, 1000.0);
}

ControlSession::ControlSession(SessionConfig config, std::unique_ptr<Controller> controller,
                               std::optional<PeakGuardRules> peak_guard)
    : ControlSession(std::move(config), std::move(controller), nullptr, std::move(peak_guard)) {}

ControlSession::ControlSession(SessionConfig config, Controller& controller, std::optional<PeakGuardRules> peak_guard)
    : ControlSession(std::move(config), nullptr, &controller, std::move(peak_guard)) {}

ControlSession::ControlSession(SessionConfig config, std::unique_ptr<Controller> owned, Controller* controller,
                               std::optional<PeakGuardRules> peak_guard)
    : config_(std::move(config)),
      owned_(std::move(owned)),
      controller_(owned_ ? owned_.get() : controller),
      ownership_(config_.controller_id, config_.deadline_periods),
      guard_rules_(std::move(peak_guard)) {
  config_.validate();
  if (!controller_) throw ParameterError("ControlSession: no controller");
  if (guard_rules_) observer_.emplace(guard_rules_->model);
  makeGuard();
}

void ControlSession::makeGuard() {
  if (!guard_rules_) return;
  PeakGuardRules rules = *guard_rules_;
  rules.limits = controller_->limits();  // a retuned u_max moves the guard's limit with it
  guard_.emplace(rules);
}

std::optional<RoleChange> ControlSession::onEpoch(uint32_t epoch, std::string_view named, std::string_view reason) {
  auto c = ownership_.onEpoch(epoch, named, reason, last_seq_);
  if (c) c->last_u = last_u_;
  return c;
}

void ControlSession::continueFrom(double u) {
  controller_->align(u);
  last_u_ = u;
}

void ControlSession::reactivate() noexcept {
  if (!activated_) return;  // already due: keep the reason it is due for
  activated_ = false;
  pending_ = Activation::Requested;
}

Answer ControlSession::faulted(Answer a, std::string why) {
  a.kind = Answer::Kind::Faulted;
  a.command = false;
  a.fault = why;
  a.roles.push_back(ownership_.fault(std::move(why), last_seq_));
  a.roles.back().last_u = last_u_;
  return a;
}

Answer ControlSession::onSample(const Sample& m) {
  Answer a;
  if (activated_ && m.seq <= last_seq_) {
    if (!plantRestarted(last_seq_, m.seq)) return a;  // duplicate or reordered
    // The plant restarted from sample 0: start over from the input it holds.
    activated_ = false;
    pending_ = a.reactivating = Activation::PlantRestart;
    a.previous_seq = last_seq_;
  }
  if (activated_ && m.model_time - last_model_time_ > silenceLimit()) {
    // Back after a silence longer than the deadline (a cut link, a stalled plant): the plant held
    // its input meanwhile, and integrating the error over the whole gap would make the first
    // answer jump. Start over from the input in force, as after a plant restart.
    activated_ = false;
    pending_ = a.reactivating = Activation::Silence;
    a.silence = m.model_time - last_model_time_;
  }
  double dt = activated_ ? m.model_time - last_model_time_ : config_.period;
  if (!(dt > 0.0)) dt = config_.period;
  if (!std::isfinite(m.setpoint) || !std::isfinite(m.c_b) || !std::isfinite(m.u_applied)) return a;

  const double r = setpointInForce(m, dt, a);
  if (!activated_) {
    if (!activate(m, r, a)) return a;
  } else if (tracksAppliedInput(m.applied_controller == config_.controller_id, m.plant_applies_commands)) {
    // Bumpless by construction: continue from the input in force when someone else supplied it.
    controller_->align(m.u_applied);
  }
  if (auto c = ownership_.onApplied(m, last_seq_)) {
    c->last_u = last_u_;
    a.roles.push_back(std::move(*c));
  }

  double u = m.u_applied;
  try {
    u = controller_->update(r, {m.c_b, m.c_a}, dt);
  } catch (const std::exception& e) {
    return faulted(std::move(a), e.what());
  }
  if (!std::isfinite(u)) return faulted(std::move(a), "the control law returned u = " + std::to_string(u));
  if (a.peak && u > a.peak->u_cap) {
    // Anti-windup at the guard's limit as at the law's own: the law continues from what it sent.
    u = a.peak->u_cap;
    controller_->align(u);
    a.capped = true;
  }
  last_seq_ = m.seq;
  last_model_time_ = m.model_time;
  last_u_ = u;
  a.kind = Answer::Kind::Answered;
  a.u = u;
  a.command = ownership_.role() != ControlRole::Fault;
  return a;
}

double ControlSession::setpointInForce(const Sample& m, double dt, Answer& a) {
  // The law regulates to the setpoint in force: the requested one, clamped to what the guarded
  // loop can hold at this feed (an unreachable setpoint would wind it past the yield peak).
  if (!guard_) return m.setpoint;
  const double estimate = observer_->update(m.c_a, m.u_applied, dt);
  a.peak = guard_->assess(std::isfinite(m.c_af) ? m.c_af : estimate, m.setpoint, m.u_applied, dt);
  return a.peak->setpoint;
}

bool ControlSession::activate(const Sample& m, double r, Answer& a) {
  try {
    // C_A too: a state-based law (cascade-smc) needs both measurements.
    controller_->activate(m.u_applied, r, {m.c_b, m.c_a});
  } catch (const std::exception& e) {
    // A sample the law cannot start from (cascade-smc without a finite C_A): a fault, as in
    // update(). The next sample tries again.
    a = faulted(std::move(a), e.what());
    return false;
  }
  activated_ = true;
  a.activation = pending_;
  return true;
}

Answer ControlSession::activateOn(const Sample& m) {
  Answer a;
  if (!std::isfinite(m.setpoint) || !std::isfinite(m.c_b) || !std::isfinite(m.u_applied)) return a;
  if (!activate(m, setpointInForce(m, config_.period, a), a)) return a;
  last_seq_ = m.seq;
  last_model_time_ = m.model_time;
  last_u_ = m.u_applied;
  a.kind = Answer::Kind::Answered;
  a.u = m.u_applied;
  return a;
}

std::vector<std::pair<std::string, std::string>> ControlSession::retune(
    const std::vector<std::pair<std::string, double>>& changes) {
  std::vector<std::pair<std::string, std::string>> refused;
  auto apply = [&](const std::string& k, double v) {
    try {
      controller_->setParameter(k, v);
    } catch (const std::exception& e) {
      refused.emplace_back(k, e.what());
    }
    if (k == "u_min" || k == "u_max") makeGuard();
  };
  auto isGain = [](const std::string& k) { return k == "kp" || k == "ki" || k == "kd"; };
  for (const auto& [k, v] : changes)
    if (!isGain(k)) apply(k, v);
  // Gains last: a structural key set after them (an IMC lambda) would discard them.
  for (const char* g : {"kp", "ki", "kd"})
    for (const auto& [k, v] : changes)
      if (k == g) apply(k, v);
  return refused;
}

}  // namespace cstr
