// cstr-vplc: a virtual PLC serving the simulated reactor over Modbus TCP (docs/field_io.md).
#include <optional>
#include <string>
#include <vector>

#include "cstr/field_io/field_tool.hpp"
#include "cstr/tooling/cli.hpp"
#include "virtual_plc.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "cstr-vplc: a virtual PLC. The simulated Van de Vusse reactor behind a Modbus TCP server laid out by a "
      "register map (the file the plant's Modbus backend reads); holds its own safe D when the heartbeat stops",
      "cstr-vplc"};
  cstr::field_io::FieldToolOptions tool;
  cstr::field_io::addFieldToolOptions(app, tool, "");
  cstr::vplc::VplcConfig c;
  std::string listen = c.listen;
  app.add_option("--listen", listen,
                 "ADDR[:PORT] to serve Modbus TCP on (an IPv4 address, 0.0.0.0: every interface; PORT default: "
                 "the map's [device] port)")
      ->capture_default_str();
  app.add_option("--period", c.period, "Scan and integration period [model min]")->capture_default_str();
  app.add_option("--time-scale", c.time_scale, "Model minutes per wall second")->capture_default_str();
  app.add_option("--safe-input", c.safe_d, "The device's own fail-safe dilution rate [1/min]")->capture_default_str();
  app.add_option("--heartbeat-timeout", c.heartbeat_timeout_s,
                 "Wall seconds without a new heartbeat before the safe D (default: the map's [heartbeat] timeout-ms)");
  app.add_option("--seconds", c.duration_s, "Stop after this many wall seconds (0 = until SIGINT/SIGTERM)")
      ->capture_default_str();
  std::optional<double> c_af;
  app.add_option("--c-af", c_af,
                 "Initial feed C_Af [mol/L] its analyser measures, when the map's [c_af] is an input register "
                 "(function = \"input\"; within its min..max; default 10)");
  std::vector<std::string> feed_steps;
  app.add_option("--feed-step", feed_steps,
                 "MIN:VALUE: at model minute MIN (scans x --period since start) the feed its analyser measures "
                 "becomes VALUE mol/L; repeatable; only with [c_af] function = \"input\"")
      ->take_all()
      ->allow_extra_args(false);
  app.add_option("--fault-delay-ms", c.fault_delay_ms,
                 "TEST FAULT: answer every request this many milliseconds late (a slow device)")
      ->capture_default_str();
  app.add_flag("--fault-garbage-c-b", c.fault_garbage_c_b,
               "TEST FAULT: C_B's registers hold all ones (0xFFFF each; a float32 NaN) instead of the measurement");
  app.add_option("--vendor", c.vendor,
                 "VendorName it answers to Read Device Identification (function 0x2B/0x0E, object 0x00; the map's "
                 "[identity] vendor is what the plant expects)")
      ->capture_default_str();
  app.add_option("--product-code", c.product_code, "ProductCode it answers (object 0x01)")->capture_default_str();
  app.add_option("--revision", c.revision, "MajorMinorRevision it answers (object 0x02)")->capture_default_str();
  app.add_flag(
      "--fault-no-identification", c.fault_no_identification,
      "TEST FAULT: answer Read Device Identification with exception 1, illegal function (a device without it)");
  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::FieldRegisterMap map = cstr::field_io::startFieldTool(tool, "cstr-vplc");
    c.port = map.device.port;
    cstr::vplc::parseListen(listen, c);
    c.c_af = c_af;
    for (const std::string& f : feed_steps) c.feed_steps.push_back(cstr::vplc::parseFeedStep(f));
    cstr::vplc::VirtualPlc plc(std::move(map), c);
    plc.run();
    return 0;
  });
}
