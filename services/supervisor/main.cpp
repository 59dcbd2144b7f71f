// cstr-supervisor: alarms, start-up and failover decisions, and cstrctl's request/reply server.
#include <sstream>

#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"
#include "supervisor_service.hpp"

int main(int argc, char** argv) {
  CLI::App app{"cstr-supervisor: watches plant and controllers, decides start-up and failover, answers cstrctl",
               "cstr-supervisor"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  cstr::tooling::SchedulingOptions sched;
  sched.rt_priority = cstr::tooling::defaultRtPriority(cstr::tooling::kSupervisorRtPriority);
  cstr::tooling::addSchedulingOptions(app, sched);
  cstr::tooling::TelemetryOptions to;
  cstr::tooling::addTelemetryOptions(app, to);
  cstr::supervisor::SupervisorConfig c;
  std::string loops = "R1";
  app.add_option("--loop", loops, "Loop id (or a comma-separated list of ids)")->capture_default_str();
  app.add_option("--name", c.name, "Participant / event source name")->capture_default_str();
  app.add_option("--initial-controller", c.initial_controller,
                 "Controller to put in charge at start-up (default: the first alive one with the highest priority)");
  app.add_option("--u-max", c.u_max, "Highest dilution rate for the reachable-set check [1/min]")
      ->capture_default_str();
  app.add_option("--recovery-window", c.recovery_window_s,
                 "Seconds to learn the state others hold before deciding anything")
      ->capture_default_str();
  app.add_option("--stale-status", c.stale_status_s, "A controller with no status for this long is dead [s]")
      ->capture_default_str();
  app.add_option("--silence-periods", c.silence_periods, "Measurement silence alarm threshold [sample periods]")
      ->capture_default_str();

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-supervisor", so.log_level);
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::checkSocketBuffers("cstr-supervisor");
    cstr::tooling::Telemetry telemetry(to, "cstr-supervisor");
    c.loops.clear();
    std::stringstream ss(loops);
    for (std::string id; std::getline(ss, id, ',');) c.loops.push_back(id);
    // Before the participant: Fast DDS's threads inherit this thread's policy.
    cstr::tooling::applyScheduling(sched, "cstr-supervisor");
    // Its memory is locked: freed pages stay resident, so all of it in one arena to be reused.
    cstr::tooling::oneMallocArena();
    cstr::dds::ParticipantOptions po{so.domain, c.name, so.qos_file, so.security_dir};
    cstr::supervisor::SupervisorService service(po, c);
    service.run();
    return 0;
  });
}
