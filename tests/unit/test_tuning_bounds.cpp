// TuningBounds: a boundary layer below the sampled-loop bound and a linear loop without its
// gain and phase margins are refused; every shipped design passes. The margins are checked
// against a brute-force simulation of the sampled linear loop (the independent computation).
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <deque>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "cstr/pid_controller.hpp"
#include "cstr/plant.hpp"
#include "cstr/sliding_mode_analysis.hpp"
#include "cstr/tuning_bounds.hpp"
#include "cstr/validation.hpp"

namespace cstr {
namespace {

constexpr double kDt = 0.01;

ControllerConfig config(Algorithm a) {
  ControllerConfig c;
  c.algorithm = a;
  return c;
}

ControllerConfig satHybrid(double phi, GainPreset preset = GainPreset::Derived) {
  ControllerConfig c = config(Algorithm::Hybrid);
  c.preset = preset;
  c.set("switching", "sat");
  c.set("phi", std::to_string(phi));
  return c;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(TuningBounds, BoundaryLayerBelowTheSampledBoundIsRefused) {
  const TuningBounds bounds;
  // The paper's printed IMC gains: the bound of cstr-sim --derivation, 0.1909 at dt = 0.01.
  const TuningVerdict v = bounds.check(satHybrid(0.05, GainPreset::Paper), kDt);
  EXPECT_FALSE(v.ok);
  EXPECT_FALSE(static_cast<bool>(v));
  EXPECT_TRUE(contains(v.message, "phi = 0.05 is below the sampled-loop bound 0.1909")) << v.message;
  EXPECT_TRUE(contains(v.message, "hybrid, switching=sat, dt = 0.01 min")) << v.message;
  // The derived gains (the default preset) have their own bound, computed the same way.
  const ControllerConfig derived = satHybrid(0.05);
  const double bound = hybridSampledBoundaryLayerBound(derived.model, resolveGains(derived), derived.smc, kDt);
  const TuningVerdict d = bounds.check(derived, kDt);
  EXPECT_FALSE(d.ok);
  std::ostringstream b;
  b.precision(4);
  b << bound;
  EXPECT_TRUE(contains(d.message, "bound " + b.str())) << d.message;
  // The stand-alone smc with a boundary layer too.
  ControllerConfig smc = config(Algorithm::Smc);
  smc.set("switching", "sat");
  smc.set("phi", "0.01");
  EXPECT_FALSE(bounds.check(smc, kDt).ok);
}

TEST(TuningBounds, BoundaryLayerAboveTheBoundIsAccepted) {
  const TuningBounds bounds;
  for (const GainPreset p : {GainPreset::Paper, GainPreset::Derived}) {
    const TuningVerdict v = bounds.check(satHybrid(0.3, p), kDt);
    EXPECT_TRUE(v.ok) << v.message;
    EXPECT_TRUE(v.message.empty());
  }
  // Sign switching (the paper's law) has no phi to bound: phi = 0.05 is not used and passes.
  ControllerConfig sign = config(Algorithm::Hybrid);
  sign.set("phi", "0.05");
  EXPECT_TRUE(bounds.check(sign, kDt).ok);
}

TEST(TuningBounds, PidGainThatDestabilisesTheSampledLoopIsRefusedNamingKp) {
  const TuningBounds bounds;
  ControllerConfig c = config(Algorithm::Pid);
  c.set("kp", "10");
  const LoopMargins m = sampledLoopMargins(c, kDt);
  EXPECT_GT(m.spectral_radius, 1.0);
  const TuningVerdict v = bounds.check(c, kDt);
  EXPECT_FALSE(v.ok);
  EXPECT_TRUE(contains(v.message, "kp = 10")) << v.message;
  EXPECT_TRUE(contains(v.message, "unstable")) << v.message;
  EXPECT_TRUE(contains(v.message, "pid, dt = 0.01 min")) << v.message;
  // Stable but with less than the minimum gain margin: refused as well, with the margin named.
  ControllerConfig close = config(Algorithm::ImcPid);
  const LoopMargins base = sampledLoopMargins(close, kDt);
  const PidGains g = resolveGains(close);
  const double f = 0.7 * base.gain_margin;  // margin 1/0.7 = 1.43 < 2
  close.gains = PidGains{g.kp * f, g.ki * f, g.kd * f};
  const TuningVerdict w = bounds.check(close, kDt);
  EXPECT_FALSE(w.ok);
  EXPECT_TRUE(contains(w.message, "gain margin 1.429 is below the minimum 2")) << w.message;
  EXPECT_TRUE(contains(w.message, "kp = ")) << w.message;
  // The cascade's outer PI is checked on its reduced model.
  ControllerConfig cascade = config(Algorithm::CascadeSmc);
  cascade.set("kp", "50");
  const TuningVerdict cv = bounds.check(cascade, kDt);
  EXPECT_FALSE(cv.ok);
  EXPECT_TRUE(contains(cv.message, "kp = 50")) << cv.message;
  EXPECT_TRUE(contains(cv.message, "outer PI")) << cv.message;
}

TEST(TuningBounds, CascadeInnerLayerBelowTheSampledBoundIsRefused) {
  const TuningBounds bounds;
  ControllerConfig c = config(Algorithm::CascadeSmc);
  c.set("phi_ca", "0.02");  // eta dt / 2 = 5 * 0.01 / 2 = 0.025
  const TuningVerdict v = bounds.check(c, kDt);
  EXPECT_FALSE(v.ok);
  EXPECT_TRUE(contains(v.message, "phi_ca = 0.02 is below the sampled inner-loop bound eta dt / 2 = 0.025"))
      << v.message;
  c.set("phi_ca", "0.1");
  EXPECT_TRUE(bounds.check(c, kDt).ok) << bounds.check(c, kDt).message;
}

TEST(TuningBounds, ProportionalOnlyHasNoIntegratorMode) {
  // ki = 0: the integrator is a constant bias, not a pole at z = 1 (which would read as unstable).
  ControllerConfig c = config(Algorithm::Pid);
  c.gains = PidGains{0.1, 0.0, 0.0};
  EXPECT_LT(sampledLoopMargins(c, kDt).spectral_radius, 1.0);
}

TEST(TuningBounds, EveryShippedDefaultIsAccepted) {
  const TuningBounds bounds;
  for (const Algorithm a :
       {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid, Algorithm::CascadeSmc}) {
    for (const GainPreset p : {GainPreset::Derived, GainPreset::Paper}) {
      ControllerConfig c = config(a);
      c.preset = p;
      const TuningVerdict v = bounds.check(c, kDt);
      EXPECT_TRUE(v.ok) << toString(a) << ": " << v.message;
    }
  }
  EXPECT_TRUE(bounds.check(satHybrid(0.5), kDt).ok);
}

// The keys of deploy/config/controller-*.toml that shape the law: algorithm, lambda, preset, set.
ControllerConfig fromToml(const std::string& path, double& period) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  ControllerConfig c;
  const std::regex kv(R"(^\s*([a-z-]+)\s*=\s*(.*?)\s*$)");
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (line.empty() || line[0] == '#' || !std::regex_match(line, m, kv)) continue;
    const std::string key = m[1], value = m[2];
    auto unquote = [](std::string s) { return s.size() >= 2 && s.front() == '"' ? s.substr(1, s.size() - 2) : s; };
    if (key == "algorithm") c.algorithm = parseAlgorithm(unquote(value));
    else if (key == "lambda") c.set("lambda", value);
    else if (key == "preset") c.set("preset", unquote(value));
    else if (key == "period") period = std::stod(value);
    else if (key == "set") {
      const std::regex item(R"re("([a-z_]+)=([^"]*)")re");
      for (auto it = std::sregex_iterator(value.begin(), value.end(), item); it != std::sregex_iterator(); ++it)
        c.set((*it)[1].str(), (*it)[2].str());
    }
  }
  return c;
}

TEST(TuningBounds, EveryDeployedControllerConfigIsAccepted) {
  const TuningBounds bounds;
  for (const char* name : {"controller-pid.toml", "controller-hybrid.toml", "controller-cascade.toml"}) {
    double period = 0.0;
    const ControllerConfig c = fromToml(std::string(CSTR_SOURCE_DIR) + "/deploy/config/" + name, period);
    ASSERT_GT(period, 0.0) << name;
    const TuningVerdict v = bounds.check(c, period);
    EXPECT_TRUE(v.ok) << name << ": " << v.message;
  }
}

// Brute force: the PID (the real PidController) on the linearised plant (LinearPlant's own exact
// ZOH), from an offset state, for `minutes`: the peak |y| over the last tenth of the run against
// the tenth before it (< 1: the loop converges, > 1: it diverges, whatever the transient).
double growth(const ControllerConfig& c, double scale, std::size_t delay_samples, double minutes) {
  const VanDeVusseParams p;
  PidParameters prm;
  const PidGains g = resolveGains(c);
  prm.gains = {g.kp * scale, g.ki * scale, g.kd * scale};
  prm.limits = InputLimits::unbounded();
  prm.derivative_on = DerivativeOn::Measurement;
  PidController pid(prm);
  LinearPlant plant(linearize(p, operatingPoint(p, p.d_s, p.caf_s)), Eigen::Vector2d(0.1, 0.05));
  pid.activate(0.0, 0.0, plant.output());
  std::deque<double> in_flight(delay_samples, 0.0);
  const int n = static_cast<int>(minutes / kDt);
  double before = 0.0, last = 0.0;
  for (int k = 0; k < n; ++k) {
    in_flight.push_back(pid.update(0.0, plant.output(), kDt));
    const double u = in_flight.front();
    in_flight.pop_front();
    plant.step(u, 0.0, kDt);
    const double y = std::abs(plant.output());
    if (y > 1e6) return 1e12;  // diverged
    if (k >= n - n / 10) last = std::max(last, y);
    else if (k >= n - 2 * (n / 10)) before = std::max(before, y);
  }
  return last / before;
}

TEST(TuningBounds, ImcPidMarginsAgreeWithABruteForceSimulation) {
  const ControllerConfig c = config(Algorithm::ImcPid);
  const LoopMargins m = sampledLoopMargins(c, kDt);
  std::cout << "imc-pid at dt = 0.01 min: spectral radius " << m.spectral_radius << ", gain margin " << m.gain_margin
            << " at " << m.phase_crossover << " rad/min, phase margin " << m.phase_margin_deg << " deg at "
            << m.gain_crossover << " rad/min\n";
  EXPECT_LT(m.spectral_radius, 1.0);
  EXPECT_NEAR(m.gain_margin, 2.3232, 1e-3);  // at the derivative's high-frequency phase crossover
  EXPECT_NEAR(m.phase_crossover, 16.845, 1e-2);
  EXPECT_NEAR(m.phase_margin_deg, 65.15, 1e-2);
  EXPECT_NEAR(m.gain_crossover, 1.2943, 1e-3);
  // The whole law scaled 2 % below the gain margin settles, 2 % above it diverges.
  EXPECT_LT(growth(c, 0.98 * m.gain_margin, 0, 400.0), 1.0);
  EXPECT_GT(growth(c, 1.02 * m.gain_margin, 0, 400.0), 1.0);
  std::cout << "growth per 40 min at 0.98 / 1.02 GM: " << growth(c, 0.98 * m.gain_margin, 0, 400.0) << " / "
            << growth(c, 1.02 * m.gain_margin, 0, 400.0) << "\n";
  // Phase margin: k samples of delay add k w dt of lag at every w and leave |L| alone, so the
  // loop loses stability between the whole samples around PM / (w_c dt).
  const double delay_margin = m.phase_margin_deg * 3.14159265358979 / 180.0 / (m.gain_crossover * kDt);
  const auto below = static_cast<std::size_t>(std::floor(delay_margin - 0.05));
  const auto above = static_cast<std::size_t>(std::ceil(delay_margin + 0.05));
  EXPECT_NEAR(delay_margin, 87.86, 0.01);
  EXPECT_LT(growth(c, 1.0, below, 2000.0), 1.0) << "delay margin " << delay_margin << " samples";
  EXPECT_GT(growth(c, 1.0, above, 2000.0), 1.0) << "delay margin " << delay_margin << " samples";
}

TEST(TuningBounds, MarginsOfEveryDefaultDesign) {
  // Printed for the report, and asserted above the floors.
  const TuningLimits floor;
  for (const Algorithm a :
       {Algorithm::Pid, Algorithm::ImcPid, Algorithm::Smc, Algorithm::Hybrid, Algorithm::CascadeSmc}) {
    const LoopMargins m = sampledLoopMargins(config(a), kDt);
    std::cout << toString(a) << ": radius " << m.spectral_radius << ", GM " << m.gain_margin << " at "
              << m.phase_crossover << " rad/min, PM " << m.phase_margin_deg << " deg at " << m.gain_crossover
              << " rad/min\n";
    EXPECT_LT(m.spectral_radius, 1.0) << toString(a);
    EXPECT_GE(m.gain_margin, floor.min_gain_margin) << toString(a);
    EXPECT_GE(m.phase_margin_deg, floor.min_phase_margin_deg) << toString(a);
  }
}

TEST(TuningBounds, InvalidInputIsAnError) {
  const TuningBounds bounds;
  EXPECT_THROW((void)bounds.check(config(Algorithm::Pid), 0.0), ParameterError);
  ControllerConfig bad = config(Algorithm::Pid);
  bad.lambda = -1.0;
  EXPECT_THROW((void)bounds.check(bad, kDt), ParameterError);
  EXPECT_THROW(TuningBounds(TuningLimits{0.0, 30.0}), ParameterError);
}

}  // namespace
}  // namespace cstr
