// cstr-controller: a PID, IMC-PID, SMC or hybrid controller for one loop, over DDS.
#include <spdlog/spdlog.h>

#include "controller_service.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"

int main(int argc, char** argv) {
  CLI::App app{"cstr-controller: one control algorithm for one CSTR loop; active or hot standby over DDS",
               "cstr-controller"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  cstr::controller::ControllerServiceConfig c;
  std::string algorithm;
  std::vector<std::string> params;
  double lambda = 0.5;
  std::string preset = "derived";
  app.add_option("--id", c.id, "Controller instance id (unique per loop)")->required();
  app.add_option("--algorithm", algorithm, "pid | imc-pid | smc | hybrid")
      ->required()
      ->check(CLI::IsMember({"pid", "imc-pid", "smc", "hybrid"}));
  app.add_option("--loop", c.loop, "Loop id")->capture_default_str();
  app.add_option("--priority", c.priority, "Standby priority = ownership strength (1..999; higher takes over first)")
      ->capture_default_str();
  app.add_option("--lambda", lambda, "IMC filter time constant [min]")->capture_default_str();
  app.add_option("--preset", preset, "IMC gains: paper | derived")->check(CLI::IsMember({"paper", "derived"}))
      ->capture_default_str();
  app.add_option("--set", params, "Parameter key=value (repeatable): kp, ki, kd, c, k, phi, switching, n, "
                                  "derivative_on, anti_windup, u_min, u_max, ks");
  app.add_option("--period", c.period, "Nominal sample period [model min]")->capture_default_str();
  app.add_option("--time-scale", c.time_scale, "Model minutes per wall second (for QoS deadlines)")
      ->capture_default_str();
  app.add_option("--deadline-periods", c.deadline_periods, "Command deadline and lease in periods")
      ->capture_default_str();

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-controller", so.log_level);
    cstr::tooling::installShutdownHandlers();
    c.control.algorithm = cstr::parseAlgorithm(algorithm);
    c.control.set("lambda", std::to_string(lambda));
    c.control.set("preset", preset);
    for (const auto& kv : params) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw cstr::ParameterError("--set '" + kv + "' is not key=value");
      c.control.set(kv.substr(0, eq), kv.substr(eq + 1));
    }
    cstr::dds::ParticipantOptions po{so.domain, c.id, so.qos_file, so.security_dir};
    cstr::controller::ControllerService service(po, c);
    service.run();
    return 0;
  });
}
