#include "cstr/plant_arbiter.hpp"

#include <algorithm>
#include <tuple>

#include "cstr/ownership_strength.hpp"
#include "cstr/validation.hpp"

namespace cstr {

std::string_view toString(Entitlement e) noexcept {
  switch (e) {
    case Entitlement::Entitled: return "entitled";
    case Entitlement::AheadOfEpoch: return "ahead-of-epoch";
    case Entitlement::Undiscovered: return "undiscovered-writer";
    case Entitlement::StrengthAbove: return "strength-above-entitlement";
    case Entitlement::Impersonation: return "impersonation";
  }
  return "unknown";
}

void ArbiterRules::validate() const {
  requireInRange("handover_samples", static_cast<double>(handover_samples), 1.0, 1000.0);
  requireInRange("failsafe_samples", static_cast<double>(failsafe_samples), 1.0, 1000.0);
}

PlantArbiter::PlantArbiter(ArbiterRules rules) : rules_(rules) { rules_.validate(); }

PlantArbiter::Source* PlantArbiter::find(std::string_view id) {
  auto it = std::find_if(sources_.begin(), sources_.end(), [&](const Source& s) { return s.id == id; });
  return it == sources_.end() ? nullptr : &*it;
}
const PlantArbiter::Source* PlantArbiter::find(std::string_view id) const {
  auto it = std::find_if(sources_.begin(), sources_.end(), [&](const Source& s) { return s.id == id; });
  return it == sources_.end() ? nullptr : &*it;
}

void PlantArbiter::onAuthority(uint32_t epoch, std::string named) {
  if (epoch < epoch_) return;
  epoch_ = epoch;
  named_ = std::move(named);
}

int32_t PlantArbiter::entitledStrength(std::string_view controller) const {
  if (!named_.empty() && controller == named_) return ownership::named(epoch_);
  if (!owner_.empty() && controller == owner_) return ownership::failover(epoch_);
  return ownership::bystander(epoch_);
}

Entitlement PlantArbiter::entitlement(const CommandOffer& o) const {
  if (require_subjects_) {
    if (!o.writer.subject) return Entitlement::Undiscovered;
    if (*o.writer.subject != o.controller) return Entitlement::Impersonation;
  }
  if (!o.writer.strength) return Entitlement::Undiscovered;
  if (*o.writer.strength <= entitledStrength(o.controller)) return Entitlement::Entitled;
  // Named by an epoch the supervisor's sample has not brought here yet: it may, in a moment.
  if (o.epoch > epoch_ && *o.writer.strength <= ownership::failover(o.epoch)) {
    // The owner itself, confirmed by that epoch (a failover, or start-up under the supervisor):
    // it commands already, and holding it back would leave the loop to nobody until the
    // supervisor's sample arrives (seen for 80 ms under stress-ng: a fail-safe entry).
    if (!owner_.empty() && o.controller == owner_) return Entitlement::Entitled;
    return Entitlement::AheadOfEpoch;
  }
  return Entitlement::StrengthAbove;
}

bool PlantArbiter::quietlyHeldBack(std::string_view id) {
  auto it = std::find_if(held_back_.begin(), held_back_.end(), [&](const HeldBack& h) { return h.id == id; });
  if (it == held_back_.end()) {
    if (held_back_.size() >= kMaxControllers) held_back_.erase(held_back_.begin());  // the oldest
    held_back_.push_back(HeldBack{std::string(id), decisions_});
    return true;
  }
  return decisions_ - it->since_decision < kQuietSamples;
}

OfferVerdict PlantArbiter::offer(const CommandOffer& o) {
  OfferVerdict v;
  v.allowed_strength = entitledStrength(o.controller);
  v.entitlement = entitlement(o);
  if (v.entitlement != Entitlement::Entitled) {
    const bool may_resolve = v.entitlement == Entitlement::AheadOfEpoch || v.entitlement == Entitlement::Undiscovered;
    v.alarm = !may_resolve || !quietlyHeldBack(o.controller);
    return v;
  }
  held_back_.erase(
      std::remove_if(held_back_.begin(), held_back_.end(), [&](const HeldBack& h) { return h.id == o.controller; }),
      held_back_.end());
  const std::string_view controller = o.controller;
  const uint64_t answers_seq = o.answers_seq;
  Source* s = find(controller);
  if (s == nullptr) {
    if (sources_.size() >= kMaxControllers) {
      // Evict the longest silent controller that is not the owner.
      auto victim = sources_.end();
      for (auto it = sources_.begin(); it != sources_.end(); ++it)
        if (it->id != owner_ && (victim == sources_.end() || it->silent > victim->silent)) victim = it;
      if (victim == sources_.end()) return v;
      sources_.erase(victim);
    }
    sources_.push_back(Source{std::string(controller)});
    s = &sources_.back();
  } else if (s->fresh && answers_seq < s->answers_seq) {
    return v;  // keep the newest of this period
  } else if (!s->fresh && answers_seq <= s->answers_seq) {
    return v;  // not new: a repeat does not prove the controller is still answering
  }
  s->answers_seq = answers_seq;
  s->u = o.u;
  s->epoch = o.epoch;
  s->active = o.active;
  s->fresh = true;
  return v;
}

bool PlantArbiter::answered(uint64_t seq) const {
  if (const Source* o = find(owner_)) return o->fresh && o->answers_seq == seq;
  return std::any_of(sources_.begin(), sources_.end(),
                     [&](const Source& s) { return s.fresh && s.answers_seq == seq; });
}

ArbiterDecision PlantArbiter::apply(Source& s, ArbiterDecision d) {
  d.kind = ArbiterDecision::Kind::Apply;
  d.u = s.u;
  d.by = s.id;
  d.answers_seq = s.answers_seq;
  if (!owner_.empty() && owner_ != s.id) d.replaced = owner_;
  d.left_failsafe = failsafe_;
  owner_ = s.id;
  last_u_ = s.u;
  ever_applied_ = true;
  failsafe_ = false;
  return d;
}

ArbiterDecision PlantArbiter::decide(uint64_t published_seq) {
  ++decisions_;
  for (auto& s : sources_) s.silent = s.fresh ? 0 : s.silent + 1;
  ArbiterDecision d;
  Source* owner = find(owner_);
  // Lock-step: every sample waits for its answer, so an unanswered one is a fault at once.
  if (rules_.lockstep)
    for (auto& s : sources_)
      if (s.fresh && s.answers_seq != published_seq) s.fresh = false;

  // A swap: the controller the supervisor's newest epoch names, active under a newer epoch than
  // the owner's, takes the loop at once. Anyone else waits for the owner to be lost.
  Source* best = nullptr;
  for (auto& s : sources_) {
    if (!s.fresh || &s == owner) continue;
    auto rank = [](const Source& x) { return std::make_tuple(x.active, x.epoch, x.answers_seq); };
    if (best == nullptr || rank(s) > rank(*best)) best = &s;
  }
  const uint32_t handover = rules_.lockstep ? 1 : rules_.handover_samples;
  const uint32_t failsafe = rules_.lockstep ? 1 : rules_.failsafe_samples;
  const bool owner_in_charge = owner != nullptr && owner->silent < handover;
  if (best != nullptr && owner != nullptr && best->active && best->epoch > owner->epoch && best->id == named_) {
    d.sanctioned = true;
    d = apply(*best, d);
  } else if (owner_in_charge && owner->fresh) {
    d = apply(*owner, d);
  } else if (!owner_in_charge && best != nullptr) {
    d = apply(*best, d);  // the owner is lost (or there was none) and someone answers
  } else if (owner != nullptr && owner->silent < failsafe) {
    d.kind = ArbiterDecision::Kind::Hold;  // late, not lost: zero-order hold of its last command
    d.u = last_u_;
    d.by = owner_;
    d.answers_seq = owner->answers_seq;
  } else if (!ever_applied_) {
    d.kind = ArbiterDecision::Kind::Starting;
  } else {
    d.kind = ArbiterDecision::Kind::FailSafe;
    d.entered_failsafe = !failsafe_;
    failsafe_ = true;
  }
  for (auto& s : sources_) s.fresh = false;
  return d;
}

}  // namespace cstr
