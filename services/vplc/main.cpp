// cstr-vplc: a virtual PLC serving the simulated reactor over Modbus TCP (docs/field_io.md).
#include <spdlog/spdlog.h>

#include "cstr/field_register_map.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"
#include "cstr/tooling/service.hpp"
#include "virtual_plc.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "cstr-vplc: a virtual PLC. The simulated Van de Vusse reactor behind a Modbus TCP server laid out by a "
      "register map (the file the plant's Modbus backend reads); holds its own safe D when the heartbeat stops",
      "cstr-vplc"};
  std::string log_level = "info";
  cstr::tooling::addCommonOptions(app, log_level);
  // A PLC's scan is real-time: at the normal scheduler a busy host delays its answers past the
  // client's timeout (seen on 2 shared cores: 3 ms timeouts and reconnects every few seconds).
  cstr::tooling::SchedulingOptions sched;
  sched.rt_priority = cstr::tooling::defaultRtPriority(cstr::tooling::kLoopRtPriority);
  cstr::tooling::addSchedulingOptions(app, sched);
  std::string map_file;
  cstr::vplc::VplcConfig c;
  app.add_option("--io-config", map_file, "Register map (TOML, e.g. deploy/config/field-io-vplc.toml)")->required();
  app.add_option("--listen", c.listen, "IPv4 address to listen on (0.0.0.0: every interface)")->capture_default_str();
  app.add_option("--port", c.port, "TCP port to listen on (default: the map's [device] port)")
      ->check(CLI::Range(1, 65535));
  app.add_option("--period", c.period, "Scan and integration period [model min]")->capture_default_str();
  app.add_option("--time-scale", c.time_scale, "Model minutes per wall second")->capture_default_str();
  app.add_option("--safe-d", c.safe_d, "The device's own fail-safe dilution rate [1/min]")->capture_default_str();
  app.add_option("--heartbeat-timeout", c.heartbeat_timeout_s,
                 "Wall seconds without a new heartbeat before the safe D (default: the map's [heartbeat] timeout-ms)");
  app.add_option("--duration", c.duration_s, "Wall seconds to run (0 = until SIGINT/SIGTERM)")->capture_default_str();
  app.add_option("--fault-delay-ms", c.fault_delay_ms,
                 "TEST FAULT: answer every request this many milliseconds late (a slow device)")
      ->capture_default_str();
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-vplc", log_level);
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::applyScheduling(sched, "cstr-vplc");
    cstr::FieldRegisterMap map = cstr::readFieldRegisterMap(map_file);
    if (app.count("--port") == 0) c.port = map.device.port;
    cstr::vplc::VirtualPlc plc(std::move(map), c);
    plc.run();
    return 0;
  });
}
