#pragma once
// Prints every intermediate of the paper's derivation (section 2-3) from the corrected model,
// so docs/paper-reproduction.md can quote numbers that a command reproduces.
#include <nlohmann/json.hpp>
#include <ostream>

#include "cstr/reactor_model.hpp"

namespace cstr::sim {

nlohmann::json derivation(const VanDeVusseParams& p, double lambda, double u_max);
void printDerivation(std::ostream& os, const nlohmann::json& d);

}  // namespace cstr::sim
