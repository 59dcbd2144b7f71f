#include "cstr/silence_watch.hpp"

#include "cstr/validation.hpp"

namespace cstr {

void SilenceRules::validate() const {
  requirePositive("limit_s", limit_s);
  requirePositive("repeat_s", repeat_s);
}

SilenceWatch::SilenceWatch(SilenceRules rules) : rules_(rules) { rules_.validate(); }

void SilenceWatch::heard(double now_s) { last_heard_s_ = now_s; }

std::optional<SilenceReport> SilenceWatch::update(double now_s) {
  if (!last_heard_s_) return std::nullopt;
  if (silent_) {
    if (*last_heard_s_ > quiet_since_s_) {  // heard again: the silence ran to that sample
      silent_ = false;
      return SilenceReport{SilenceReport::Kind::Ended, *last_heard_s_ - quiet_since_s_};
    }
    if (now_s - last_report_s_ < rules_.repeat_s) return std::nullopt;
    last_report_s_ = now_s;
    return SilenceReport{SilenceReport::Kind::Lasts, now_s - quiet_since_s_};
  }
  if (now_s - *last_heard_s_ <= rules_.limit_s) return std::nullopt;
  silent_ = true;
  quiet_since_s_ = *last_heard_s_;
  last_report_s_ = now_s;
  return SilenceReport{SilenceReport::Kind::Began, now_s - quiet_since_s_};
}

}  // namespace cstr
