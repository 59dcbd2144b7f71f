#pragma once
// A number as the operator reads it in replies, events, reports and range messages: printf's %g
// with `digits` significant digits ("0.571429", "1e-05"), the same spelling everywhere; and in
// tables, with a fixed number of decimals.
#include <cmath>
#include <cstdio>
#include <string>

namespace cstr {

inline std::string significant(double v, int digits = 6) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

/// printf's %.Nf ("0.0830" for 4 decimals); "n/a" for a value that is not a number or infinite,
/// as a table shows a cell it has no figure for.
inline std::string fixed(double v, int decimals) {
  if (!std::isfinite(v)) return "n/a";
  char buf[512];  // %f of 1e308 takes 309 digits
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

}  // namespace cstr
