#pragma once
// What a tuning request means, and what a controller's declared parameters stand for: the two
// directions of one mapping between ControllerConfig's keys (what cstrctl tune and --set name)
// and Controller::parameters() (what a controller's status reports). cstr-controller plans a
// live retune with the first; the historian's re-execution rebuilds the controller a record
// declares with the second.
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "cstr/controller_factory.hpp"
#include "cstr/tuning_bounds.hpp"

namespace cstr {

using ParameterValues = std::vector<std::pair<std::string, double>>;

/// One parameter of a tuning request: a number, or a word for the keys that take one (takesChoice).
struct RequestedParameter {
  std::string name;
  double value = std::numeric_limits<double>::quiet_NaN();
  std::string text;  // the word; empty for a number
};

/// A tuning request planned against the configuration in force.
struct TuningPlan {
  ControllerConfig config;  // what the controller runs once it is applied
  TuningVerdict verdict;    // the stability bounds (tuning_bounds.hpp): refused unless forced
  // What ControlSession::retune takes, in the names Controller::parameters() reports: the keys
  // asked for, except those that act through the gains (lambda, ks, preset), which come as
  // kp, ki, kd when they change; switching as boundary_layer (1: sat, 0: sign).
  ParameterValues changes;
};

/// Throws ParameterError, naming the key, the value and what is allowed, for a key that is not a
/// live key of current.algorithm, a value out of its range, or a set that makes no controller;
/// `current` is never changed. `period` [model min] is the sample period the bounds judge.
[[nodiscard]] TuningPlan planTuning(const ControllerConfig& current, const std::vector<RequestedParameter>& request,
                                    double period);

/// A controller rebuilt from what it declared.
struct DeclaredController {
  ControllerConfig config;
  // Declared keys ControllerConfig does not take (tracking_time, the mpc's): for
  // Controller::setParameter on the controller the config makes.
  ParameterValues late;
};

/// The configuration `declared` (Controller::parameters() of an `algorithm` law) stands for.
/// Gains last, since lambda would discard explicit gains. A declaration from before the setpoint
/// weight and the derivative on the measurement names neither: its controllers ran the paper's
/// form (derivative on the error, b = 1).
[[nodiscard]] DeclaredController declaredController(Algorithm algorithm, const ParameterValues& declared);

}  // namespace cstr
