#pragma once
// The feed concentration C_Af an operator may ask for, decided once: cstrctl and the HMI check a
// request against it, the supervisor refuses outside it, and the plant refuses a Disturbance
// sample outside it (a rogue writer). No DDS.
#include <cmath>
#include <string>

#include "cstr/number_text.hpp"

namespace cstr {

/// [mol/L]. The paper's feed is 10 mol/L; 100, ten times that, is a bound on what an operator
/// types (a slipped digit), not a property of the chemistry.
inline constexpr double kFeedConcentrationMin = 0.0;
inline constexpr double kFeedConcentrationMax = 100.0;

[[nodiscard]] inline bool feedConcentrationAllowed(double c_af) noexcept {
  return std::isfinite(c_af) && c_af >= kFeedConcentrationMin && c_af <= kFeedConcentrationMax;
}

/// "[0, 100] mol/L", for the messages that name the allowed range.
[[nodiscard]] inline std::string feedConcentrationRange() {
  return "[" + significant(kFeedConcentrationMin) + ", " + significant(kFeedConcentrationMax) + "] mol/L";
}

}  // namespace cstr
