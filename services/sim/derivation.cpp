#include "derivation.hpp"

#include <cmath>
#include <iomanip>
#include <sstream>
#include <string>

#include "cstr/cascade_sliding_mode_controller.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/imc_pid_tuning.hpp"
#include "cstr/sliding_mode_analysis.hpp"
#include "cstr/linearization.hpp"
#include "cstr/tuning_bounds.hpp"

namespace cstr::sim {

nlohmann::json derivation(const VanDeVusseParams& p, double lambda, double u_max) {
  const auto op = operatingPoint(p, p.d_s, p.caf_s);
  const auto ss = linearize(p, op);
  const auto gd = transferFunction(ss, 0);
  const auto gf = transferFunction(ss, 1);
  const auto n = normalise(gd);
  const auto imc = ImcPidTuning::fromModel(n, lambda);
  const auto paper_model = SecondOrderRhpZero{0.5848, 0.3549, 0.4275, 1.009};
  const auto imc_paper_model = ImcPidTuning::fromModel(paper_model, 0.5);
  const auto uc = ultimateCycle(gd);
  const auto zn = zieglerNicholsPid(uc);
  const auto top = maximumProduct(p, p.caf_s);
  const auto top11 = maximumProduct(p, p.caf_s + 1.0);
  const auto reach = reachableSet(p, p.caf_s, 0.0, u_max);
  // Section 5 of paper-reproduction.md: the hybrid's boundary layer, printed gains, K = c = 0.1.
  const SlidingModeParameters paper_smc;
  const PidGains printed = ImcPidTuning::paperPrinted();
  const double dt = 0.01;
  // docs/sliding-mode-design.md: cascade-smc at its defaults.
  const CascadeOuterModel outer = cascadeOuterModel(p, p.d_s, p.caf_s);
  const PidGains outer_gains = cascadeOuterGains(p, lambda);
  const ControllerConfig defaults;
  // TuningBounds on every shipped design at its defaults (lambda as given): margins, verdict and
  // the setpoint weight b the factory resolves (controller_factory.hpp).
  const TuningBounds bounds;
  nlohmann::json tuning = nlohmann::json::array();
  for (const char* name : {"pid", "imc-pid", "smc", "hybrid", "hybrid switching=sat phi=0.5", "cascade-smc"}) {
    ControllerConfig c;
    const std::string label(name);
    c.algorithm = parseAlgorithm(label.substr(0, label.find(' ')));
    c.lambda = lambda;
    c.model = p;
    if (label.find("sat") != std::string::npos) {
      c.set("switching", "sat");
      c.set("phi", "0.5");
    }
    const LoopMargins m = sampledLoopMargins(c, dt);
    const TuningVerdict v = bounds.check(c, dt);
    const PidGains g = resolveGains(c);
    auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); };
    tuning.push_back({{"controller", label},
                      {"kp", g.kp},
                      {"ki", g.ki},
                      {"kd", g.kd},
                      {"setpoint_weight", resolveSetpointWeight(c)},
                      {"spectral_radius", m.spectral_radius},
                      {"gain_margin", num(m.gain_margin)},
                      {"phase_crossover", num(m.phase_crossover)},
                      {"phase_margin_deg", num(m.phase_margin_deg)},
                      {"gain_crossover", num(m.gain_crossover)},
                      {"phi_min_sampled", c.smc.switching == SwitchingFunction::BoundaryLayer
                                              ? nlohmann::json(hybridSampledBoundaryLayerBound(p, g, c.smc, dt))
                                              : nlohmann::json(nullptr)},
                      {"accepted", v.ok},
                      {"refusal", v.message}});
  }
  auto m2 = [](const Eigen::Matrix2d& m) { return nlohmann::json{{m(0, 0), m(0, 1)}, {m(1, 0), m(1, 1)}}; };
  return {
      {"steady_state", {{"d", op.d}, {"caf", op.caf}, {"ca", op.x.ca}, {"cb", op.x.cb}}},
      {"A", m2(ss.A)},
      {"B", m2(ss.B)},
      {"G_D", {{"b1", gd.b1}, {"b0", gd.b0}, {"a1", gd.a1}, {"a0", gd.a0}}},
      {"G_Caf", {{"b1", gf.b1}, {"b0", gf.b0}, {"a1", gf.a1}, {"a0", gf.a0}}},
      {"normalised", {{"kp", n.kp}, {"beta", n.beta}, {"tau", n.tau}, {"zeta", n.zeta}, {"tau2", n.tau * n.tau}}},
      {"imc", {{"lambda", lambda}, {"kp", imc.kp}, {"ki", imc.ki}, {"kd", imc.kd}}},
      {"imc_from_paper_printed_model",
       {{"kp", imc_paper_model.kp}, {"ki", imc_paper_model.ki}, {"kd", imc_paper_model.kd}}},
      {"ultimate", {{"ku", uc.ku}, {"pu", uc.pu}}},
      {"ziegler_nichols_pid", {{"kp", zn.kp}, {"ki", zn.ki}, {"kd", zn.kd}}},
      {"paper_zn_gains", {{"kp", 0.20}, {"ki", 0.95}, {"kd", 0.23}}},
      {"ise_lower_bound_unit_step", 2.0 * n.beta},
      {"max_cb", {{"d", top.d}, {"cb", top.cb}}},
      {"max_cb_caf11", {{"d", top11.d}, {"cb", top11.cb}}},
      {"reachable", {{"d_min", 0.0}, {"d_max", u_max}, {"cb_lo", reach.cb_lo}, {"cb_hi", reach.cb_hi}}},
      {"feedthrough_dCb_dD", ss.B(1, 0)},
      {"hybrid_boundary_layer",
       {{"k", paper_smc.k},
        {"kd", printed.kd},
        {"phi_min_continuous", hybridBoundaryLayerBound(p, printed, paper_smc)},
        {"phi_min_sampled", hybridSampledBoundaryLayerBound(p, printed, paper_smc, dt)},
        {"phi_min_switching_path_only", -ss.B(1, 0) * paper_smc.k},
        {"dt", dt}}},
      {"cascade_smc",
       {{"dsigma_dot_dD", op.caf - op.x.ca},
        {"zero_dynamics_eigenvalue", -(op.d + p.k2)},
        {"outer_ko", outer.ko},
        {"outer_beta", outer.beta},
        {"outer_tau", outer.tau},
        {"lambda", lambda},
        {"kp", outer_gains.kp},
        {"ki", outer_gains.ki},
        {"eta", defaults.eta},
        {"phi_ca", defaults.phi_ca},
        {"inner_time_constant", defaults.phi_ca / defaults.eta},
        {"inner_sample_factor", 1.0 - defaults.eta * dt / defaults.phi_ca}}},
      {"tuning_bounds",
       {{"dt", dt},
        {"min_gain_margin", bounds.limits().min_gain_margin},
        {"min_phase_margin_deg", bounds.limits().min_phase_margin_deg},
        {"designs", tuning}}},
  };
}

void printDerivation(std::ostream& os, const nlohmann::json& d) {
  os << std::setprecision(6);
  const auto& s = d["steady_state"];
  os << "Steady state at D = " << s["d"].get<double>() << " 1/min, C_Af = " << s["caf"].get<double>()
     << " mol/L: C_A = " << s["ca"].get<double>() << ", C_B = " << s["cb"].get<double>() << " mol/L\n";
  os << "A = " << d["A"].dump() << "\nB = " << d["B"].dump() << "  (columns: D, C_Af)\n";
  const auto& g = d["G_D"];
  os << "G_D(s) = (" << g["b1"].get<double>() << " s + " << g["b0"].get<double>() << ") / (s^2 + "
     << g["a1"].get<double>() << " s + " << g["a0"].get<double>() << ")\n";
  const auto& gf = d["G_Caf"];
  os << "G_Caf(s) = (" << gf["b1"].get<double>() << " s + " << gf["b0"].get<double>() << ") / (s^2 + "
     << gf["a1"].get<double>() << " s + " << gf["a0"].get<double>() << ")\n";
  const auto& n = d["normalised"];
  os << "Normalised: Kp = " << n["kp"].get<double>() << ", beta = " << n["beta"].get<double>()
     << " min, tau^2 = " << n["tau2"].get<double>() << ", tau = " << n["tau"].get<double>()
     << " min, zeta = " << n["zeta"].get<double>() << "\n";
  const auto& i = d["imc"];
  os << "IMC-PID (lambda = " << i["lambda"].get<double>() << "): Kc = " << i["kp"].get<double>()
     << ", Ki = " << i["ki"].get<double>() << ", Kd = " << i["kd"].get<double>() << "\n";
  const auto& ip = d["imc_from_paper_printed_model"];
  os << "IMC-PID from the paper's printed Kp, beta, tau, zeta: Kc = " << ip["kp"].get<double>()
     << ", Ki = " << ip["ki"].get<double>() << ", Kd = " << ip["kd"].get<double>() << "\n";
  const auto& u = d["ultimate"];
  const auto& z = d["ziegler_nichols_pid"];
  os << "Ultimate gain Ku = " << u["ku"].get<double>() << ", period Pu = " << u["pu"].get<double>()
     << " min -> Ziegler-Nichols PID: Kc = " << z["kp"].get<double>() << ", Ki = " << z["ki"].get<double>()
     << ", Kd = " << z["kd"].get<double>() << " (paper: 0.20, 0.95, 0.23)\n";
  os << "ISE lower bound for a unit step (one RHP zero at 1/beta): 2 beta = "
     << d["ise_lower_bound_unit_step"].get<double>() << " min\n";
  const auto& mx = d["max_cb"];
  os << "Maximum steady-state C_B = " << mx["cb"].get<double>() << " mol/L at D = " << mx["d"].get<double>()
     << " 1/min (C_Af = 11: " << d["max_cb_caf11"]["cb"].get<double>() << ")\n";
  os << "Direct feed-through of D into dC_B/dt: " << d["feedthrough_dCb_dD"].get<double>()
     << " (mol/L per 1/min) / min\n";
  const auto& h = d["hybrid_boundary_layer"];
  os << "Hybrid boundary layer (K = " << h["k"].get<double>() << ", Kd = " << h["kd"].get<double>()
     << "): phi > C_Bs K / (1 - C_Bs Kd) = " << h["phi_min_continuous"].get<double>()
     << " (eq. SM-11; switching path alone: " << h["phi_min_switching_path_only"].get<double>()
     << "); sampled loop at dt = " << h["dt"].get<double>() << " min stable for phi > "
     << h["phi_min_sampled"].get<double>() << "\n";
  const auto& c = d["cascade_smc"];
  os << "cascade-smc: dsigma_dot/dD = C_Af - C_A = " << c["dsigma_dot_dD"].get<double>()
     << " (relative degree one); zero dynamics eigenvalue -(D + k2) = " << c["zero_dynamics_eigenvalue"].get<double>()
     << " 1/min\n";
  os << "  outer model C_B/C_A* = " << c["outer_ko"].get<double>() << " (-" << c["outer_beta"].get<double>()
     << " s + 1) / (" << c["outer_tau"].get<double>() << " s + 1); IMC-PI (lambda = " << c["lambda"].get<double>()
     << "): Kc = " << c["kp"].get<double>() << ", Ki = " << c["ki"].get<double>() << " 1/min\n";
  os << "  eta = " << c["eta"].get<double>() << " mol/(L min), phi_ca = " << c["phi_ca"].get<double>()
     << " mol/L: inner time constant " << c["inner_time_constant"].get<double>()
     << " min, sigma_(k+1) = " << c["inner_sample_factor"].get<double>() << " sigma_k inside the layer\n";
  const auto& tb = d["tuning_bounds"];
  os << "Sampled-loop margins at dt = " << tb["dt"].get<double>()
     << " min (linearised at the design point; refused below GM " << tb["min_gain_margin"].get<double>() << ", PM "
     << tb["min_phase_margin_deg"].get<double>() << " deg); b = setpoint weight:\n";
  auto val = [](const nlohmann::json& x) {
    if (x.is_null()) return std::string("inf");
    std::ostringstream v;
    v << std::setprecision(4) << x.get<double>();
    return v.str();
  };
  for (const auto& t : tb["designs"]) {
    os << "  " << t["controller"].get<std::string>() << " (kp = " << t["kp"].get<double>()
       << ", ki = " << t["ki"].get<double>() << ", kd = " << t["kd"].get<double>()
       << "): radius = " << t["spectral_radius"].get<double>() << ", GM = " << val(t["gain_margin"]) << " at "
       << val(t["phase_crossover"]) << " rad/min, PM = " << val(t["phase_margin_deg"]) << " deg at "
       << val(t["gain_crossover"]) << " rad/min, b = " << t["setpoint_weight"].get<double>()
       << (t["phi_min_sampled"].is_null() ? "" : ", phi > " + val(t["phi_min_sampled"])) << ": "
       << (t["accepted"].get<bool>() ? "accepted" : "refused: " + t["refusal"].get<std::string>()) << "\n";
  }
}

}  // namespace cstr::sim
