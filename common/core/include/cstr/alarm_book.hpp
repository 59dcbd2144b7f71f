#pragma once
// The standing alarms of one loop, kept as ISA-18.2 and EEMUA 191 ask: a condition becomes an
// alarm only after it has held for its on-delay; an alarm stays standing until it has cleared
// *and* an operator has acknowledged it; and a condition that comes and goes (chatters) stays one
// alarm with a count, reported at most once per repeat interval, not hundreds of times.
//
//   normal --(condition for on_delay)--> active, unacknowledged --ack--> active, acknowledged
//      ^                                        | clears                     | clears
//      |                                        v                            v
//      +---------------ack----------- cleared, unacknowledged          normal (removed)
//
// Pure: the caller supplies the time (seconds on any monotonic clock) and announces the changes.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cstr {

struct AlarmRules {
  double on_delay_s = 0.0;        // the condition must hold this long before it is an alarm
  double repeat_report_s = 10.0;  // a chattering alarm is announced at most once per interval
};

struct Alarm {
  uint64_t id = 0;     // stable while standing; what an operator acknowledges
  std::string code;    // "plant.failsafe", "redundancy.lost", ...
  int severity = 0;    // the caller's severity scale (the wire enum's value)
  std::string text;    // the newest description
  bool active = true;  // the condition holds now
  bool acknowledged = false;
  std::string acknowledged_by;
  uint32_t count = 1;     // times the condition became true while the alarm stood
  double raised_s = 0.0;  // first activation
  double last_change_s = 0.0;
  uint64_t sample = 0;                               // plant sample at the first activation
  [[nodiscard]] const char* state() const noexcept;  // "active-unacked", "active-acked", "cleared-unacked"
};

struct AlarmChange {
  enum class Kind { Raised, Repeated, Cleared, Acknowledged, Removed };
  Kind kind;
  Alarm alarm;  // as it is after the change
};
const char* toString(AlarmChange::Kind k) noexcept;  // "raised", "repeated", ...

class AlarmBook {
 public:
  /// Evaluates `code`'s condition now. Returns a change to announce, if any.
  std::optional<AlarmChange> update(const std::string& code, bool condition, int severity, const std::string& text,
                                    double now_s, uint64_t sample, const AlarmRules& rules = {});
  /// An analog high alarm with a deadband (ISA-18.2's hysteresis): the condition becomes true when
  /// value > high_limit and false only when value < high_limit - deadband, so a value hovering at
  /// the limit (noise) is one alarm, not a chattering one. In between it keeps its last state; a
  /// NaN value does too. The on-delay then applies as in update(). Throws ParameterError for a
  /// negative or non-finite deadband or a NaN limit.
  std::optional<AlarmChange> updateLevel(const std::string& code, double value, double high_limit, double deadband,
                                         int severity, const std::string& text, double now_s, uint64_t sample,
                                         const AlarmRules& rules = {});
  /// An event that is an alarm on its own (a controller died and another took over): raised and
  /// cleared at once, it stands until acknowledged. Repeats of the same code add to its count.
  std::optional<AlarmChange> latch(const std::string& code, int severity, const std::string& text, double now_s,
                                   uint64_t sample, const AlarmRules& rules = {});
  /// Acknowledges the standing alarm with this id, or with this code. nullopt if none stands.
  std::optional<AlarmChange> acknowledge(const std::string& id_or_code, const std::string& by, double now_s);
  /// Announces what chattering held back: a clear suppressed within the repeat interval.
  std::vector<AlarmChange> flush(double now_s, const AlarmRules& rules = {});

  [[nodiscard]] const std::vector<Alarm>& standing() const noexcept { return alarms_; }
  [[nodiscard]] const Alarm* find(const std::string& code) const;
  [[nodiscard]] bool active(const std::string& code) const;

  /// Codes tracked at most (on-delays included): conditions are the supervisor's own, so this is
  /// far above what it uses; beyond it new codes are dropped rather than grow without end.
  static constexpr std::size_t kMaxCodes = 64;

 private:
  struct Track {
    std::string code;
    double true_since = -1.0;  // on-delay: when the condition became true (-1: false)
    double last_report_s = -1e300;
    bool clear_pending = false;  // a clear not yet announced (chattering)
    bool level_high = false;     // updateLevel's condition, held through its deadband
  };
  Track* track(const std::string& code);
  Alarm* findMutable(const std::string& code);
  std::optional<AlarmChange> evaluate(Track& t, const std::string& code, bool condition, int severity,
                                      const std::string& text, double now_s, uint64_t sample, const AlarmRules& rules);
  std::optional<AlarmChange> activate(Track& t, const std::string& code, int severity, const std::string& text,
                                      double now_s, uint64_t sample, const AlarmRules& rules);
  std::optional<AlarmChange> deactivate(Track& t, Alarm& a, double now_s, const AlarmRules& rules);

  std::vector<Alarm> alarms_;
  std::vector<Track> tracks_;
  uint64_t next_id_ = 1;
};

}  // namespace cstr
