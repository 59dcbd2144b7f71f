#pragma once
// A controller status's forecast (ControllerStatus.forecast_*, Controller::forecast) as JSON, in
// one shape for the supervisor's status reply (cstrctl, the HMI) and the historian's record
// ("_forecast"): {"seq", "from" [min], "step" [min], "c_b" [mol/L]...}; null when the law does not
// predict. Json: nlohmann::json or nlohmann::ordered_json.
#include "ControllerStatus.h"

namespace cstr::dds {

template <class Json>
Json forecastJson(const cstr::msg::ControllerStatus& s) {
  if (s.forecast_c_b().empty()) return nullptr;
  return Json{
      {"seq", s.forecast_seq()}, {"from", s.forecast_from()}, {"step", s.forecast_step()}, {"c_b", s.forecast_c_b()}};
}

}  // namespace cstr::dds
