// cstr-bench-control-timing: the per-sample compute time of control laws (issue 26, item 3),
// measured in one run on the same closed loop: the nonlinear plant (CVODE, not timed) under a
// schedule of setpoint steps (1.2, 1.26 near the peak, 1.05, 1.117) and feed steps (C_Af 9, 11),
// each law timed around Controller::update only, with the steady clock. docs/mpc.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "cstr/controller_factory.hpp"
#include "cstr/model_predictive_controller.hpp"
#include "cstr/plant.hpp"
#include "cstr/tooling/cli.hpp"

namespace {

struct Timing {
  std::string algorithm;
  std::vector<double> us;  // one per sample
  std::string note;        // mpc: its QPs and fallbacks
  [[nodiscard]] double quantile(double q) const {
    std::vector<double> v = us;
    const auto k = static_cast<size_t>(q * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  }
  [[nodiscard]] double max() const { return *std::max_element(us.begin(), us.end()); }
};

Timing timeLaw(const std::string& name, size_t samples) {
  cstr::ControllerConfig cfg;
  cfg.algorithm = cstr::parseAlgorithm(name);
  auto law = cstr::makeController(cfg);
  const cstr::VanDeVusseParams p;
  cstr::NonlinearReactorPlant plant(p, cstr::steadyState(p, p.d_s, p.caf_s));
  constexpr double kDt = 0.01;  // [min], the loop's period
  const double setpoints[] = {1.2, 1.26, 1.05, 1.117};
  const double feeds[] = {10.0, 11.0, 10.0, 9.0};
  Timing t{name, {}, {}};
  t.us.reserve(samples);
  double u = p.d_s;
  law->activate(u, 1.117, {plant.state().cb, plant.state().ca});
  for (size_t k = 0; k < samples; ++k) {
    const size_t phase = (k / 300) % 4;  // a new setpoint every 3 min, a feed step every 12 min
    const double r = setpoints[phase];
    const double caf = feeds[(k / 1200) % 4];
    const cstr::ReactorState x = plant.state();
    const auto start = std::chrono::steady_clock::now();
    u = law->update(r, {x.cb, x.ca}, kDt);
    const auto stop = std::chrono::steady_clock::now();
    t.us.push_back(std::chrono::duration<double, std::micro>(stop - start).count());
    plant.step(u, caf, kDt);
  }
  if (const auto* mpc = dynamic_cast<const cstr::ModelPredictiveController*>(law.get()))
    t.note = std::to_string(mpc->solverStatus().solves) + " QPs, " + std::to_string(mpc->solverStatus().fallbacks) +
             " fallbacks";
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-bench-control-timing: per-sample compute time of control laws", "cstr-bench-control-timing"};
  std::string log_level = "warn";
  cstr::tooling::addCommonOptions(app, log_level);
  std::vector<std::string> algorithms{"pid", "cascade-smc", "mpc"};
  size_t samples = 100000;
  app.add_option("--controller,-c", algorithms, "Comma-separated algorithms, timed one after another")
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--samples", samples, "Samples per algorithm (0.01 min each)")
      ->check(CLI::Range(size_t{10}, size_t{100000000}))
      ->capture_default_str();
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    for (const std::string& name : algorithms) (void)cstr::parseAlgorithm(name);  // refused before any output
    std::printf("%-12s %9s %9s %9s %9s  (per-sample compute time of update() [us], %zu samples)\n", "algorithm", "p50",
                "p99", "p99.9", "max", samples);
    for (const std::string& name : algorithms) {
      const Timing t = timeLaw(name, samples);
      std::printf("%-12s %9.2f %9.2f %9.2f %9.2f  %s\n", t.algorithm.c_str(), t.quantile(0.5), t.quantile(0.99),
                  t.quantile(0.999), t.max(), t.note.c_str());
    }
    return 0;
  });
}
