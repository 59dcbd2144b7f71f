#pragma once
// The feed concentration C_Af a plant loop publishes in Measurement.c_af, decided once. Either an
// operator's disturbance sets it (the simulator, or a device's written test input), or the device
// measures it (an analyser: [c_af] function = "input") and no request can. No DDS.
#include <optional>

#include "cstr/feed_range.hpp"
#include "cstr/field_register_map.hpp"

namespace cstr {

class FeedInForce {
 public:
  /// What became of a cstr/disturbance request.
  enum class Verdict {
    Applied,     // the C_Af in force changed
    Unchanged,   // already in force
    OutOfRange,  // outside feedConcentrationRange() (a rogue writer)
    Measured,    // the device measures the feed: refused, whatever the value
  };
  /// `nominal`: in force until the first request or good reading (the model's C_Afs).
  FeedInForce(double nominal, bool measured) noexcept : value_(nominal), measured_(measured) {}

  Verdict request(double c_af) noexcept {
    if (!feedConcentrationAllowed(c_af)) return Verdict::OutOfRange;
    if (measured_) return Verdict::Measured;
    if (c_af == value_) return Verdict::Unchanged;
    value_ = c_af;
    return Verdict::Applied;
  }

  /// The device's reading of the feed. A good one is the C_Af in force; a bad one keeps the last
  /// good: C_Af is not the controlled output, and NaN in Measurement.c_af would be read as a
  /// disturbance at every sample by its consumers (audit markers, the peak guard).
  void measure(const std::optional<FieldValue>& reading) noexcept {
    if (measured_ && reading && reading->good()) value_ = reading->value;
  }

  [[nodiscard]] double value() const noexcept { return value_; }
  [[nodiscard]] bool measured() const noexcept { return measured_; }

 private:
  double value_;
  bool measured_;
};

}  // namespace cstr
