#pragma once
// Tables, CSV, JSON and plots of scenario results.
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "cstr/scenario.hpp"

namespace cstr::sim {

nlohmann::json toJson(const ScenarioResult& r);
void writeCsv(const ScenarioResult& r, const std::string& path);
/// The paper's Table 1 and Table 2 with our numbers beside the paper's.
void printPaperTables(std::ostream& os, const std::vector<ScenarioResult>& paper_results);
/// One metrics table for any scenario.
void printMetricsTable(std::ostream& os, const std::vector<ScenarioResult>& results);
/// Output and input of every result of one scenario, two panels (the paper's Figure 5 for "paper").
void plotScenario(const std::vector<ScenarioResult>& results, const std::string& png_path, bool deviation);

}  // namespace cstr::sim
