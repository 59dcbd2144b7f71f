// cstr-plant: the simulated Van de Vusse reactor(s), integrated by CVODE, over DDS.
#include <spdlog/spdlog.h>

#include <sstream>

#include "cstr/field_io/modbus_field_io.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"
#include "plant_service.hpp"

namespace {

/// --io modbus: one device, polled at the plant's own sample period.
std::function<std::unique_ptr<cstr::FieldIo>(const std::string&)> modbusBackend(const std::string& file,
                                                                                const cstr::plant::PlantConfig& c) {
  if (file.empty()) throw cstr::ParameterError("--io-config: missing; --io modbus needs the device's register map");
  if (c.loops.size() != 1)
    throw cstr::ParameterError(cstr::formatRangeError("loops with --io modbus", static_cast<double>(c.loops.size()),
                                                      "1 (one device per plant process)"));
  const cstr::FieldRegisterMap map = cstr::readFieldRegisterMap(file);
  const double wall_ms = c.wallPeriodSeconds() * 1e3;
  if (std::abs(map.polling.period_s * 1e3 - wall_ms) > 1e-6)
    throw cstr::ParameterError(cstr::formatRangeError("config '" + file + "': [polling] period-ms",
                                                      map.polling.period_s * 1e3,
                                                      std::to_string(wall_ms) + " (the plant's period / time-scale)"));
  return [map](const std::string&) { return std::make_unique<cstr::field_io::ModbusFieldIo>(map); };
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-plant: simulated isothermal Van de Vusse CSTR(s) publishing measurements over DDS", "cstr-plant"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  cstr::tooling::SchedulingOptions sched;
  sched.rt_priority = cstr::tooling::defaultRtPriority(cstr::tooling::kLoopRtPriority);
  cstr::tooling::addSchedulingOptions(app, sched);
  cstr::tooling::TelemetryOptions to;
  cstr::tooling::addTelemetryOptions(app, to);
  cstr::plant::PlantConfig c;
  std::string name = "plant";
  std::string loop = "R1";
  int nloops = 0;
  std::string failsafe = "hold";
  app.add_option("--name", name, "Participant / event source name")->capture_default_str();
  app.add_option("--loop", loop, "Loop id (or a comma-separated list of ids)")->capture_default_str();
  app.add_option("--loops", nloops, "Host N loops named R1..RN (overrides --loop)")->check(CLI::Range(1, 10000));
  app.add_option("--period", c.period, "Sample period [model min]")->capture_default_str();
  app.add_option("--time-scale", c.time_scale, "Model minutes per wall second")->capture_default_str();
  app.add_flag("--lockstep", c.lockstep, "Integrate sample k+1 only when the command answering k has arrived");
  app.add_option("--lockstep-timeout", c.lockstep_timeout, "Lock-step: wall seconds to wait before fail-safe")
      ->capture_default_str();
  app.add_option("--lockstep-readers", c.lockstep_readers,
                 "Lock-step: wait until this many measurement readers (controllers, historian, ...) have matched "
                 "before publishing sample 0, so that every one of them sees the run from its start")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--duration", c.duration, "Model minutes to run (0 = until SIGINT/SIGTERM)")->capture_default_str();
  app.add_option("--deadline-periods", c.deadline_periods,
                 "Fail-safe after this many samples without a new command (the DDS deadline, in periods)")
      ->capture_default_str();
  app.add_option("--handover-samples", c.handover_samples,
                 "A standby takes over after the controller in charge left this many samples unanswered "
                 "(counted in samples, so a stall of the whole host is nobody's fault)")
      ->capture_default_str();
  app.add_option("--setpoint", c.setpoint, "Initial C_B setpoint [mol/L] (default: the steady state)");
  app.add_option("--failsafe", failsafe, "Fail-safe policy: hold the last input, or apply --safe-input")
      ->check(CLI::IsMember({"hold", "safe"}))
      ->capture_default_str();
  app.add_option("--safe-input", c.safe_input, "Fail-safe dilution rate [1/min]")->capture_default_str();
  app.add_option("--u-min", c.limits.u_min, "Lowest dilution rate accepted [1/min]")->capture_default_str();
  app.add_option("--u-max", c.limits.u_max, "Highest dilution rate accepted [1/min]")->capture_default_str();
  app.add_option("--max-slew", c.max_slew,
                 "Largest change of D applied from one sample to the next [1/min]; larger commands are clipped "
                 "and alarmed (0 = no limit)")
      ->capture_default_str();
  app.add_option("--rtol", c.cvode.rtol, "CVODE relative tolerance")->capture_default_str();
  app.add_option("--atol", c.cvode.atol, "CVODE absolute tolerance")->capture_default_str();
  app.add_option("--fault-ignore-epoch-periods", c.fault_ignore_epoch_periods,
                 "TEST FAULT, never on a real plant: after each change of owner keep applying the previous "
                 "owner's last command for N samples, as a plant ignoring the new epoch would (tests the audit's "
                 "disagreement finding; 0 = off)")
      ->check(CLI::Range(0, 1'000'000))
      ->capture_default_str();
  std::string io = "simulator";
  std::string io_config;
  app.add_option("--io", io, "Field backend: the simulated reactor, or a Modbus TCP device (docs/field_io.md)")
      ->check(CLI::IsMember({"simulator", "modbus"}))
      ->capture_default_str();
  app.add_option("--io-config", io_config,
                 "--io modbus: the device's register map (TOML, deploy/config/field-io-*.toml)");
  // Benchmark instrumentation (scripts/bench_latency.sh, bench_scale.sh; docs/performance.md).
  std::string latency_out;
  std::string stats_out;
  size_t latency_capacity = 2'000'000;
  app.add_option("--latency-out", latency_out,
                 "Write the loop round trip [us] of every answered sample to FILE at exit (one per line)");
  app.add_option("--latency-capacity", latency_capacity, "Round trips kept for --latency-out (reserved at start)")
      ->check(CLI::Range(size_t{1}, size_t{100'000'000}))
      ->capture_default_str();
  std::string e2e_out;
  app.add_option("--e2e-latency-out", e2e_out,
                 "Write the field-to-field latencies [us] to PREFIX.sensor-to-command (start of reading sample k "
                 "from the field I/O to taking the command answering it) and PREFIX.sensor-to-actuator (to the end "
                 "of writing that command to the field I/O) at exit (scripts/bench_e2e_latency.py)");
  app.add_option("--stats-out", stats_out,
                 "Write run counters (samples, fail-safe, deadline misses, start-up) "
                 "as JSON to FILE at exit");

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-plant", so.log_level);
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::checkSocketBuffers("cstr-plant");
    cstr::tooling::Telemetry telemetry(to, "cstr-plant");
    c.failsafe = failsafe == "hold" ? cstr::plant::FailSafePolicy::Hold : cstr::plant::FailSafePolicy::SafeInput;
    c.loops.clear();
    if (nloops > 0) {
      for (int i = 1; i <= nloops; ++i) c.loops.push_back("R" + std::to_string(i));
    } else {
      std::stringstream ss(loop);
      for (std::string id; std::getline(ss, id, ',');) c.loops.push_back(id);
    }
    c.latency_capacity = latency_out.empty() ? 0 : latency_capacity;
    c.e2e_capacity = e2e_out.empty() ? 0 : latency_capacity;
    if (io == "modbus") c.field_io = modbusBackend(io_config, c);
    // Lock-step runs as fast as its controllers answer: at a real-time priority that is a busy
    // loop nobody else could preempt, so it keeps the normal scheduler unless asked.
    if (c.lockstep && app.count("--rt-priority") == 0) sched.rt_priority = 0;
    // Before the participant: Fast DDS's threads inherit this thread's policy.
    cstr::tooling::applyScheduling(sched, "cstr-plant");
    cstr::dds::ParticipantOptions po{so.domain, name, so.qos_file, so.security_dir};
    cstr::plant::PlantService service(po, c);
    const auto counters = service.run();
    if (!latency_out.empty()) service.latency().write(latency_out);
    if (!e2e_out.empty()) {
      service.sensorToCommand().write(e2e_out + ".sensor-to-command");
      service.sensorToActuator().write(e2e_out + ".sensor-to-actuator");
    }
    if (!stats_out.empty()) service.writeStats(stats_out, counters);
    return 0;
  });
}
