#pragma once
// A number as the operator reads it in replies, events, reports and range messages: printf's %g
// with `digits` significant digits ("0.571429", "1e-05"), the same spelling everywhere.
#include <cstdio>
#include <string>

namespace cstr {

inline std::string significant(double v, int digits = 6) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

}  // namespace cstr
