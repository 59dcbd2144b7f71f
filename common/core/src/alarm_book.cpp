#include "cstr/alarm_book.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "cstr/validation.hpp"

namespace cstr {

const char* Alarm::state() const noexcept {
  if (active) return acknowledged ? "active-acked" : "active-unacked";
  return "cleared-unacked";
}

const char* toString(AlarmChange::Kind k) noexcept {
  switch (k) {
    case AlarmChange::Kind::Raised: return "raised";
    case AlarmChange::Kind::Repeated: return "repeated";
    case AlarmChange::Kind::Cleared: return "cleared";
    case AlarmChange::Kind::Acknowledged: return "acknowledged";
    case AlarmChange::Kind::Removed: return "removed";
  }
  return "unknown";
}

AlarmBook::Track* AlarmBook::track(const std::string& code) {
  auto it = std::find_if(tracks_.begin(), tracks_.end(), [&](const Track& t) { return t.code == code; });
  if (it != tracks_.end()) return &*it;
  if (tracks_.size() >= kMaxCodes) return nullptr;
  tracks_.push_back(Track{code});
  return &tracks_.back();
}

Alarm* AlarmBook::findMutable(const std::string& code) {
  auto it = std::find_if(alarms_.begin(), alarms_.end(), [&](const Alarm& a) { return a.code == code; });
  return it == alarms_.end() ? nullptr : &*it;
}

const Alarm* AlarmBook::find(const std::string& code) const {
  auto it = std::find_if(alarms_.begin(), alarms_.end(), [&](const Alarm& a) { return a.code == code; });
  return it == alarms_.end() ? nullptr : &*it;
}

bool AlarmBook::active(const std::string& code) const {
  const Alarm* a = find(code);
  return a != nullptr && a->active;
}

std::optional<AlarmChange> AlarmBook::activate(Track& t, const std::string& code, int severity, const std::string& text,
                                               double now_s, uint64_t sample, const AlarmRules& rules) {
  Alarm* a = findMutable(code);
  if (a == nullptr) {
    Alarm fresh;
    fresh.id = next_id_++;
    fresh.code = code;
    fresh.severity = severity;
    fresh.text = text;
    fresh.raised_s = fresh.last_change_s = now_s;
    fresh.sample = sample;
    alarms_.push_back(std::move(fresh));
    t.last_report_s = now_s;
    t.clear_pending = false;
    return AlarmChange{AlarmChange::Kind::Raised, alarms_.back()};
  }
  a->text = text;
  a->severity = std::max(a->severity, severity);
  if (a->active) return std::nullopt;
  // Back while it still stands (cleared, not yet acknowledged): the same alarm, once more.
  a->active = true;
  a->acknowledged = false;  // a new activation needs a new acknowledgement
  a->acknowledged_by.clear();
  ++a->count;
  a->last_change_s = now_s;
  t.clear_pending = false;
  if (now_s - t.last_report_s < rules.repeat_report_s) return std::nullopt;  // chattering: counted
  t.last_report_s = now_s;
  return AlarmChange{AlarmChange::Kind::Repeated, *a};
}

std::optional<AlarmChange> AlarmBook::deactivate(Track& t, Alarm& a, double now_s, const AlarmRules& rules) {
  a.active = false;
  a.last_change_s = now_s;
  if (a.acknowledged) {
    AlarmChange c{AlarmChange::Kind::Removed, a};
    alarms_.erase(alarms_.begin() + (&a - alarms_.data()));
    t.clear_pending = false;
    return c;
  }
  if (now_s - t.last_report_s < rules.repeat_report_s && a.count > 1) {
    t.clear_pending = true;  // announced by flush() once the chatter has settled
    return std::nullopt;
  }
  t.last_report_s = now_s;
  return AlarmChange{AlarmChange::Kind::Cleared, a};
}

std::optional<AlarmChange> AlarmBook::update(const std::string& code, bool condition, int severity,
                                             const std::string& text, double now_s, uint64_t sample,
                                             const AlarmRules& rules) {
  Track* t = track(code);
  if (t == nullptr) return std::nullopt;
  return evaluate(*t, code, condition, severity, text, now_s, sample, rules);
}

std::optional<AlarmChange> AlarmBook::updateLevel(const std::string& code, double value, double high_limit,
                                                  double deadband, int severity, const std::string& text, double now_s,
                                                  uint64_t sample, const AlarmRules& rules) {
  requireNonNegative("deadband", deadband);
  if (std::isnan(high_limit)) throw ParameterError(formatRangeError("high_limit", high_limit, "a number"));
  Track* t = track(code);
  if (t == nullptr) return std::nullopt;
  if (value > high_limit) t->level_high = true;
  else if (value < high_limit - deadband) t->level_high = false;
  return evaluate(*t, code, t->level_high, severity, text, now_s, sample, rules);
}

std::optional<AlarmChange> AlarmBook::evaluate(Track& t, const std::string& code, bool condition, int severity,
                                               const std::string& text, double now_s, uint64_t sample,
                                               const AlarmRules& rules) {
  if (condition) {
    if (t.true_since < 0.0) t.true_since = now_s;
    if (now_s - t.true_since < rules.on_delay_s) return std::nullopt;
    return activate(t, code, severity, text, now_s, sample, rules);
  }
  t.true_since = -1.0;
  Alarm* a = findMutable(code);
  if (a == nullptr || !a->active) return std::nullopt;
  return deactivate(t, *a, now_s, rules);
}

std::optional<AlarmChange> AlarmBook::latch(const std::string& code, int severity, const std::string& text,
                                            double now_s, uint64_t sample, const AlarmRules& rules) {
  Track* t = track(code);
  if (t == nullptr) return std::nullopt;
  auto raised = activate(*t, code, severity, text, now_s, sample, rules);
  Alarm* a = findMutable(code);
  if (a != nullptr) {
    a->active = false;  // the event is over; the alarm stands until acknowledged
    t->true_since = -1.0;
  }
  if (raised && a != nullptr) raised->alarm = *a;
  return raised;
}

std::optional<AlarmChange> AlarmBook::acknowledge(const std::string& id_or_code, const std::string& by, double now_s) {
  char* end = nullptr;
  const unsigned long long id = std::strtoull(id_or_code.c_str(), &end, 10);
  const bool numeric = !id_or_code.empty() && end == id_or_code.c_str() + id_or_code.size();
  auto it = std::find_if(alarms_.begin(), alarms_.end(),
                         [&](const Alarm& a) { return numeric ? a.id == id : a.code == id_or_code; });
  if (it == alarms_.end()) return std::nullopt;
  it->acknowledged = true;
  it->acknowledged_by = by;
  it->last_change_s = now_s;
  if (it->active) return AlarmChange{AlarmChange::Kind::Acknowledged, *it};
  AlarmChange c{AlarmChange::Kind::Removed, *it};
  if (Track* t = track(it->code)) t->clear_pending = false;
  alarms_.erase(it);
  return c;
}

std::vector<AlarmChange> AlarmBook::flush(double now_s, const AlarmRules& rules) {
  std::vector<AlarmChange> out;
  for (auto& t : tracks_) {
    if (!t.clear_pending || now_s - t.last_report_s < rules.repeat_report_s) continue;
    t.clear_pending = false;
    if (const Alarm* a = find(t.code); a != nullptr && !a->active) {
      t.last_report_s = now_s;
      out.push_back(AlarmChange{AlarmChange::Kind::Cleared, *a});
    }
  }
  return out;
}

}  // namespace cstr
