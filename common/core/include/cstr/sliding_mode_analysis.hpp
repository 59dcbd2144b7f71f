#pragma once
// The numbers behind the sliding-mode derivations (docs/sliding-mode-design.md), computed from
// the model so that cstr-sim --derivation prints them and the unit tests check them.
#include "cstr/imc_pid_tuning.hpp"
#include "cstr/reactor_model.hpp"
#include "cstr/sliding_surface.hpp"

namespace cstr {

/// The paper's hybrid inside its boundary layer: u = PID(e) + (K/phi) S with S = de/dt + c e.
/// dC_B/dt contains -C_Bs D (eq. 17, B21), so de/dt = C_Bs u + (state terms), and u reaches S
/// algebraically along two paths, the switching term's K/phi and the PID's derivative Kd
/// (eq. SM-10): the loop gain is g = C_Bs (Kd + K/phi). It is well posed (g < 1) only for
///   phi > C_Bs K / (1 - C_Bs Kd)                                              (eq. SM-11)
/// Returns that bound [mol/(L min)]; +inf if C_Bs Kd >= 1 (no boundary layer helps then).
double hybridBoundaryLayerBound(const VanDeVusseParams& p, const PidGains& g, const SlidingModeParameters& smc);

/// The same loop as it is sampled (ZOH at dt, backward-difference de/dt, the PID's integrator
/// updated before the output, as PidController does), on the linearised plant: the spectral
/// radius of the closed loop inside the boundary layer (> 1: the loop diverges until S leaves
/// the layer, then comes back: the chattering limit cycle).
double hybridSampledSpectralRadius(const VanDeVusseParams& p, const PidGains& g, const SlidingModeParameters& smc,
                                   double dt);

/// The smallest phi for which hybridSampledSpectralRadius < 1 (bisection on [1e-3, 10]).
double hybridSampledBoundaryLayerBound(const VanDeVusseParams& p, const PidGains& g, SlidingModeParameters smc,
                                       double dt);

}  // namespace cstr
