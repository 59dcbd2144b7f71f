#include "cstr/field_io/field_tool.hpp"

#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"

namespace cstr::field_io {

void addFieldToolOptions(CLI::App& app, FieldToolOptions& o, const std::string& port_help) {
  tooling::addCommonOptions(app, o.log_level);
  // A PLC's scan and the plant's poll are real-time: on the normal scheduler a busy host delayed
  // the vPLC's answers past the 3 ms timeout (2 shared cores: a reconnect every few seconds).
  o.scheduling.rt_priority = tooling::defaultRtPriority(tooling::kLoopRtPriority);
  tooling::addSchedulingOptions(app, o.scheduling);
  app.add_option("--io-config", o.map_file, "Register map (TOML, e.g. deploy/config/field-io-vplc.toml)")->required();
  if (!port_help.empty())
    app.add_option("--port", o.port, port_help + " (default: the map's [device] port)")->check(CLI::Range(1, 65535));
}

FieldRegisterMap startFieldTool(const FieldToolOptions& o, const std::string& program) {
  tooling::setupLogging(program, o.log_level);
  tooling::installShutdownHandlers();
  tooling::applyScheduling(o.scheduling, program);
  FieldRegisterMap map = readFieldRegisterMap(o.map_file);
  if (o.port != 0) map.device.port = o.port;
  return map;
}

}  // namespace cstr::field_io
