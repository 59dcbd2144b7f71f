#include "cstr/plant_arbiter.hpp"

#include <algorithm>
#include <tuple>

#include "cstr/validation.hpp"

namespace cstr {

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

void PlantArbiter::offer(std::string_view controller, uint64_t answers_seq, double u, uint32_t epoch, bool active) {
  Source* s = find(controller);
  if (s == nullptr) {
    if (sources_.size() >= kMaxControllers) {
      // Evict the longest silent controller that is not the owner.
      auto victim = sources_.end();
      for (auto it = sources_.begin(); it != sources_.end(); ++it)
        if (it->id != owner_ && (victim == sources_.end() || it->silent > victim->silent)) victim = it;
      if (victim == sources_.end()) return;
      sources_.erase(victim);
    }
    sources_.push_back(Source{std::string(controller)});
    s = &sources_.back();
  } else if (s->fresh && answers_seq < s->answers_seq) {
    return;  // keep the newest of this period
  } else if (!s->fresh && answers_seq <= s->answers_seq) {
    return;  // not new: a repeat does not prove the controller is still answering
  }
  s->answers_seq = answers_seq;
  s->u = u;
  s->epoch = epoch;
  s->active = active;
  s->fresh = true;
}

bool PlantArbiter::answered(uint64_t seq) const {
  if (const Source* o = find(owner_)) return o->fresh && o->answers_seq == seq;
  return std::any_of(sources_.begin(), sources_.end(), [&](const Source& s) { return s.fresh && s.answers_seq == seq; });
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
  for (auto& s : sources_) s.silent = s.fresh ? 0 : s.silent + 1;
  ArbiterDecision d;
  Source* owner = find(owner_);
  // Lock-step: every sample waits for its answer, so an unanswered one is a fault at once.
  if (rules_.lockstep)
    for (auto& s : sources_)
      if (s.fresh && s.answers_seq != published_seq) s.fresh = false;

  // A swap: a controller active under a newer epoch than the owner's takes the loop at once.
  Source* best = nullptr;
  for (auto& s : sources_) {
    if (!s.fresh || &s == owner) continue;
    auto rank = [](const Source& x) { return std::make_tuple(x.active, x.epoch, x.answers_seq); };
    if (best == nullptr || rank(s) > rank(*best)) best = &s;
  }
  const uint32_t handover = rules_.lockstep ? 1 : rules_.handover_samples;
  const uint32_t failsafe = rules_.lockstep ? 1 : rules_.failsafe_samples;
  const bool owner_in_charge = owner != nullptr && owner->silent < handover;
  if (best != nullptr && owner != nullptr && best->active && best->epoch > owner->epoch) {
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
