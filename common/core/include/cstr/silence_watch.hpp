#pragma once
// A periodic stream that went quiet: the historian's measurements (docs/reliability.md, "A recorder
// that stopped hearing"). Silence counts only once the stream has been heard, so a recorder that
// starts before the plant is not silent; it is reported when it begins, again every repeat
// interval while it lasts, and once when the stream is heard again, with how long it lasted.
// Pure: the caller supplies the time (seconds on any monotonic clock).
#include <optional>

namespace cstr {

struct SilenceRules {
  double limit_s = 5.0;   // silence longer than this is reported
  double repeat_s = 2.0;  // and again this often while it lasts
  void validate() const;  // ParameterError naming the field for a non-positive or non-finite one
};

struct SilenceReport {
  enum class Kind { Began, Lasts, Ended };
  Kind kind;
  double silent_s;  // since the last sample before the silence (Ended: the whole silence)
};

class SilenceWatch {
 public:
  explicit SilenceWatch(SilenceRules rules = {});
  /// A sample of the stream arrived at now_s.
  void heard(double now_s);
  /// What to announce at now_s, if anything.
  std::optional<SilenceReport> update(double now_s);
  [[nodiscard]] bool silent() const noexcept { return silent_; }

 private:
  SilenceRules rules_;
  std::optional<double> last_heard_s_;
  double quiet_since_s_ = 0.0;  // the last sample before the reported silence
  double last_report_s_ = 0.0;
  bool silent_ = false;
};

}  // namespace cstr
