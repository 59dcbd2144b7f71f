#pragma once
// The named closed-loop studies of cstr-sim, shared with the tests and the DDS lock-step check.
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "cstr/closed_loop.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/metrics.hpp"

namespace cstr {

enum class PlantKind { Linear, Nonlinear };

struct ScenarioOptions {
  VanDeVusseParams model;
  double dt = 0.01;                // [min]
  double t_end = 0.0;              // 0 = the scenario's own length
  double setpoint = 0.0;           // 0 = the scenario's own target (nonlinear steps)
  bool allow_unreachable = false;  // run a setpoint the plant cannot hold, to show the failure
  bool physical_limits = false;    // paper study: clamp D to [0, u_max] instead of unbounded
  double u_max = 5.0;              // [1/min]
  std::size_t delay_samples = 0;   // command transport delay (ClosedLoopSpec::delay_samples)
  // Model mismatch: the plant's true kinetics when they differ from `model` (what every
  // controller is designed on). The plant then starts at its own steady state at the nominal
  // C_B, with the input that holds it.
  std::optional<VanDeVusseParams> plant_model;
  double noise_sd_cb = 0.0;  // measurement noise the controllers see [mol/L] (ClosedLoopSpec)
  double noise_sd_ca = 0.0;
  CvodeOptions cvode;
};

struct ScenarioDefinition {
  std::string name;
  std::string description;
  PlantKind plant = PlantKind::Nonlinear;
  ClosedLoopSpec spec;
  bool regulatory = false;  // disturbance rejection at constant setpoint
  InputLimits limits;       // applied to every controller of the scenario
  ReactorState x0;          // initial state (nonlinear plant)
  // The paper's controller form (derivative on the error, b = 1) for what the config leaves unset:
  // the paper study reproduces its Tables 1 and 2, the others run the product's defaults.
  bool paper_form = false;
};

struct ScenarioResult {
  std::string scenario;
  std::string controller;
  std::vector<ClosedLoopSample> trajectory;
  StepMetrics metrics;
};

/// paper, step-up, step-down, unreachable, disturbance, disturbance-down.
std::vector<std::string> scenarioNames();

/// Throws ParameterError for an unknown name, or an unreachable setpoint unless allowed.
ScenarioDefinition makeScenario(std::string_view name, const ScenarioOptions& options);

std::unique_ptr<Plant> makePlant(const ScenarioDefinition& s, const ScenarioOptions& options);

ScenarioResult runScenario(const ScenarioDefinition& s, const ScenarioOptions& options, ControllerConfig config,
                           std::string label);

StepMetrics computeMetrics(const ScenarioDefinition& s, const std::vector<ClosedLoopSample>& trajectory);

}  // namespace cstr
