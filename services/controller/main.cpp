// cstr-controller: a PID, IMC-PID, SMC or hybrid controller for one loop (or several), over DDS.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "controller_service.hpp"
#include "cstr/ownership_strength.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"

int main(int argc, char** argv) {
  CLI::App app{"cstr-controller: one control algorithm for one CSTR loop (or several); active or hot standby over DDS",
               "cstr-controller"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  cstr::tooling::SchedulingOptions sched;
  sched.rt_priority = cstr::tooling::defaultRtPriority(cstr::tooling::kLoopRtPriority);
  cstr::tooling::addSchedulingOptions(app, sched);
  cstr::tooling::TelemetryOptions to;
  cstr::tooling::addTelemetryOptions(app, to);
  cstr::controller::ControllerServiceConfig c;
  std::string algorithm;
  std::vector<std::string> params;
  double lambda = 0.5;
  std::string preset = "derived";
  app.add_option("--id", c.id, "Controller instance id (unique per loop)")->required();
  app.add_option("--algorithm", algorithm,
                 "pid | imc-pid | smc | hybrid | cascade-smc | mpc (cascade-smc and mpc read C_A too; "
                 "docs/sliding-mode-design.md, docs/mpc.md)")
      ->required()
      ->check(CLI::IsMember({"pid", "imc-pid", "smc", "hybrid", "cascade-smc", "mpc"}));
  std::string loop = "R1";
  int nloops = 0;
  std::string stats_out;
  app.add_option("--loop", loop, "Loop id (or a comma-separated list of ids, one controller instance each)")
      ->capture_default_str();
  app.add_option("--loops", nloops, "Serve N loops named R1..RN (overrides --loop)")->check(CLI::Range(1, 10000));
  app.add_option("--stats-out", stats_out, "Write run counters (commands, deadline misses) as JSON to FILE at exit");
  app.add_option("--priority", c.priority,
                 "Standby priority = ownership strength (1.." + std::to_string(cstr::ownership::kMaxPriority) +
                     "; higher takes over first)")
      ->capture_default_str();
  app.add_option("--lambda", lambda, "IMC filter time constant [min]")->capture_default_str();
  app.add_option("--preset", preset, "IMC gains: paper | derived")
      ->check(CLI::IsMember({"paper", "derived"}))
      ->capture_default_str();
  app.add_option("--set", params, "Parameter key=value (repeatable): the algorithm's keys, listed below");
  app.footer("Keys of --set, by algorithm:\n" + cstr::parameterKeysHelp(false));
  app.add_flag("--force-tuning", c.force_tuning,
               "Start even if the tuning is unstable on the linearised loop or below the minimum gain or phase "
               "margin (otherwise refused with the bound, exit code 2)");
  app.add_option("--period", c.period, "Nominal sample period [model min]")->capture_default_str();
  app.add_option("--time-scale", c.time_scale, "Model minutes per wall second (for QoS deadlines)")
      ->capture_default_str();
  app.add_option("--deadline-periods", c.deadline_periods, "Command deadline and lease in periods")
      ->capture_default_str();
  app.add_option("--pairing-grace", c.pairing.grace_s,
                 "Seconds the plant (the supervisor) may be heard while its command (status) reader has not matched "
                 "ours, before the participant is made anew (doubling after each rejoin, up to 60 s)")
      ->capture_default_str();
  app.add_option("--fault-unpaired", c.fault_unpaired,
                 "TEST FAULT, never on a real plant: the first participant's command writer (commands) or status "
                 "writer (status) is on a topic nobody reads, as when Fast DDS never completes that pair's key "
                 "exchange")
      ->check(CLI::IsMember({"commands", "status"}));

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-controller", so.log_level);
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::checkSocketBuffers("cstr-controller");
    cstr::tooling::Telemetry telemetry(to, "cstr-controller");
    c.control.algorithm = cstr::parseAlgorithm(algorithm);
    // %.17g: std::to_string keeps 6 decimals, which made a lambda of 1e-7 "0.000000".
    char lambda_text[32];
    std::snprintf(lambda_text, sizeof lambda_text, "%.17g", lambda);
    c.control.set("lambda", lambda_text);
    c.control.set("preset", preset);
    for (const auto& kv : params) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw cstr::ParameterError("--set '" + kv + "' is not key=value");
      cstr::requireParameterKey(c.control.algorithm, kv.substr(0, eq), false);
      c.control.set(kv.substr(0, eq), kv.substr(eq + 1));
    }
    c.loops.clear();
    if (nloops > 0) {
      for (int i = 1; i <= nloops; ++i) c.loops.push_back("R" + std::to_string(i));
    } else {
      std::stringstream ss(loop);
      for (std::string id; std::getline(ss, id, ',');) c.loops.push_back(id);
    }
    // Before the participant: Fast DDS's threads inherit this thread's policy.
    cstr::tooling::applyScheduling(sched, "cstr-controller");
    cstr::dds::ParticipantOptions po{so.domain, c.id, so.qos_file, so.security_dir};
    cstr::controller::ControllerService service(po, c);
    const auto counters = service.run();
    if (!stats_out.empty()) service.writeStats(stats_out, counters);
    return 0;
  });
}
