#pragma once
// Parameter checks shared by every configurable part of the core. Each failure names the field,
// the value and the allowed range, because that message ends up in front of a plant engineer.
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace cstr {

class ParameterError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

inline std::string formatRangeError(std::string_view field, double value, std::string_view range) {
  std::ostringstream os;
  os << field << " = " << value << " is out of range; allowed: " << range;
  return os.str();
}

inline void requireFinite(std::string_view field, double v) {
  if (!std::isfinite(v)) throw ParameterError(formatRangeError(field, v, "a finite number"));
}
inline void requirePositive(std::string_view field, double v) {
  if (!(std::isfinite(v) && v > 0.0)) throw ParameterError(formatRangeError(field, v, "> 0 and finite"));
}
inline void requireNonNegative(std::string_view field, double v) {
  if (!(std::isfinite(v) && v >= 0.0)) throw ParameterError(formatRangeError(field, v, ">= 0 and finite"));
}
inline void requireInRange(std::string_view field, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    std::ostringstream r;
    r << "[" << lo << ", " << hi << "]";
    throw ParameterError(formatRangeError(field, v, r.str()));
  }
}

}  // namespace cstr
