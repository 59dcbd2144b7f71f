// ControllerConfig::set(key, value), the parser behind `cstr-controller --set key=value` and the
// values of live tuning requests. Input: lines of key=value applied in order (as repeated --set),
// the first byte choosing the algorithm. Properties: set() and validate() refuse with
// ParameterError and nothing else; a controller that makeController() accepts gives a finite input
// within its limits for any finite setpoint and measurement.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "cstr/controller_factory.hpp"
#include "cstr/validation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  cstr::ControllerConfig c;
  constexpr cstr::Algorithm kAlgorithms[] = {cstr::Algorithm::Pid, cstr::Algorithm::ImcPid, cstr::Algorithm::Smc,
                                             cstr::Algorithm::Hybrid};
  c.algorithm = kAlgorithms[data[0] % 4];
  const std::string_view in(reinterpret_cast<const char*>(data + 1), size - 1);
  for (size_t pos = 0; pos < in.size();) {
    size_t nl = in.find('\n', pos);
    if (nl == std::string_view::npos) nl = in.size();
    const std::string_view line = in.substr(pos, nl - pos);
    pos = nl + 1;
    const size_t eq = line.find('=');
    try {
      if (eq == std::string_view::npos) c.set(line, "");
      else c.set(line.substr(0, eq), line.substr(eq + 1));
    } catch (const cstr::ParameterError&) {
    }
  }
  std::unique_ptr<cstr::Controller> ctl;
  try {
    ctl = cstr::makeController(c);
  } catch (const cstr::ParameterError&) {
    return 0;
  }
  const double lo = c.limits.u_min, hi = c.limits.u_max;
  ctl->activate(std::clamp(0.5714, lo, hi), 1.117, 1.117);
  const double ys[] = {1.117, 1.0, 1.3, 0.0, 5.0, 1.2, 1e6, -1e6, 1.117};
  for (double y : ys) {
    double u = 0.0;
    try {
      u = ctl->update(1.15, y, 0.01);
    } catch (const std::exception&) {
      continue;  // the service reports it (controller.fault) and stops commanding
    }
    if (!std::isfinite(u) || u < lo || u > hi) std::abort();  // would reach the plant's gate
    ctl->align(u);
  }
  return 0;
}
