// cstr-field-bench: the field I/O's cost per period, the Modbus backend beside the simulator
// backend in the same run (docs/field_io.md, "Timing"; scripts/bench_field_io.sh runs it against
// cstr-vplc). Each period: write D and read the process through ModbusFieldIo, then the same
// through SimulatedFieldIo; the wall time of each pair is recorded.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "cstr/field_io/modbus_field_io.hpp"
#include "cstr/simulated_field_io.hpp"
#include "cstr/field_io/field_tool.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"

namespace {

using Clock = std::chrono::steady_clock;

struct Summary {
  std::size_t n = 0;
  double p50_us = 0.0;
  double p99_us = 0.0;
  double max_us = 0.0;
};

Summary summarise(std::vector<double> us) {
  Summary s;
  s.n = us.size();
  if (us.empty()) return s;
  std::sort(us.begin(), us.end());
  auto at = [&](double q) { return us[static_cast<std::size_t>(std::ceil(q * static_cast<double>(us.size()))) - 1]; };
  s.p50_us = at(0.50);
  s.p99_us = at(0.99);
  s.max_us = us.back();
  return s;
}

nlohmann::json toJson(const Summary& s) {
  return {{"n", s.n}, {"p50_us", s.p50_us}, {"p99_us", s.p99_us}, {"max_us", s.max_us}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "cstr-field-bench: the Modbus field backend's round trip per period (write D, read the process) "
      "beside the simulator backend's tick, in the same run",
      "cstr-field-bench"};
  cstr::field_io::FieldToolOptions tool;
  cstr::field_io::addFieldToolOptions(app, tool, "The device's TCP port");
  std::string json_out;
  double seconds = 10.0;
  double d = 0.8;
  app.add_option("--seconds", seconds, "Wall seconds to run")->check(CLI::Range(0.1, 86400.0))->capture_default_str();
  app.add_option("--d", d, "Dilution rate written every period [1/min]")->capture_default_str();
  app.add_option("--json", json_out, "Write the summary as JSON to FILE");
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    const cstr::FieldRegisterMap map = cstr::field_io::startFieldTool(tool, "cstr-field-bench");
    const double period_s = map.polling.period_s;
    cstr::field_io::ModbusFieldIo modbus(map);
    const cstr::VanDeVusseParams p;
    // The simulator as cstr-plant runs it at 1 model min per wall second: a period of 0.01 s wall
    // integrates 0.01 model min per tick.
    cstr::SimulatedFieldIo sim(p, cstr::steadyState(p, p.d_s, p.caf_s), period_s);
    std::vector<double> modbus_us;
    std::vector<double> sim_us;
    const auto periods = static_cast<std::size_t>(std::llround(seconds / period_s));
    modbus_us.reserve(periods);
    sim_us.reserve(periods);
    uint64_t bad = 0;
    uint64_t late = 0;
    const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(period_s));
    auto next = Clock::now();
    for (std::size_t k = 0; k < periods && !cstr::tooling::stopRequested(); ++k) {
      const auto t0 = Clock::now();
      modbus.write({d, p.caf_s});
      const bool good = modbus.read().good();
      const auto t1 = Clock::now();
      sim.write({d, p.caf_s});
      sim.read();
      const auto t2 = Clock::now();
      // Only polls of a connected device are round trips; the rest are counted as bad.
      if (good) modbus_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      else ++bad;
      sim_us.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
      for (const auto& e : modbus.takeEvents())
        spdlog::log(e.alarm() ? spdlog::level::warn : spdlog::level::info, "{}: {}", e.code, e.text);
      next += period;
      if (Clock::now() > next) {
        ++late;
        next = Clock::now();
      }
      std::this_thread::sleep_until(next);
    }
    const Summary m = summarise(modbus_us);
    const Summary s = summarise(sim_us);
    std::printf("%-30s %8s %10s %10s %10s\n", "backend (per period)", "n", "p50 [us]", "p99 [us]", "max [us]");
    std::printf("%-30s %8zu %10.1f %10.1f %10.1f\n", "modbus (write D + read)", m.n, m.p50_us, m.p99_us, m.max_us);
    std::printf("%-30s %8zu %10.1f %10.1f %10.1f\n", "simulator (write + CVODE read)", s.n, s.p50_us, s.p99_us,
                s.max_us);
    std::printf("period %.1f ms; %llu bad modbus polls; %llu late ticks; retries %llu\n", period_s * 1e3,
                static_cast<unsigned long long>(bad), static_cast<unsigned long long>(late),
                static_cast<unsigned long long>(modbus.counters().retries));
    if (!json_out.empty()) {
      std::ofstream f(json_out);
      f << nlohmann::json{{"period_ms", period_s * 1e3}, {"modbus", toJson(m)},
                          {"simulator", toJson(s)},      {"bad_polls", bad},
                          {"late_ticks", late},          {"retries", modbus.counters().retries}}
               .dump(2)
        << '\n';
      if (!f) throw std::runtime_error("cannot write '" + json_out + "'");
    }
    return bad == 0 ? 0 : 1;
  });
}
