#pragma once
// cstr-plant: the nonlinear reactor(s) behind DDS. One thread does everything: integrate each
// loop over the sample, publish its measurement, then collect commands until the next tick
// (scaled real time) or until every loop has its answer (lock-step).
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cstr/command_gate.hpp"
#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/event_log.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/field_io.hpp"
#include "cstr/plant.hpp"
#include "cstr/plant_arbiter.hpp"
#include "latency_recorder.hpp"

namespace cstr::plant {

enum class FailSafePolicy { Hold, SafeInput };

struct PlantConfig {
  std::vector<std::string> loops{"R1"};
  double period = 0.01;     // sample period [model min]
  double time_scale = 1.0;  // model minutes per wall second
  bool lockstep = false;
  double lockstep_timeout = 2.0;  // [wall s] to wait for an answer before fail-safe
  int lockstep_readers = 0;       // lock-step: measurement readers to wait for before sample 0
  double duration = 0.0;          // [model min]; 0 = until SIGINT/SIGTERM
  double deadline_periods = 3.0;  // samples without a new command -> fail-safe (PlantArbiter)
  // samples without a new command from the owner -> a standby takes over
  int handover_samples = static_cast<int>(ArbiterRules{}.handover_samples);
  double setpoint = 0.0;  // initial C_B setpoint; 0 = the steady state C_Bs
  FailSafePolicy failsafe = FailSafePolicy::Hold;
  double safe_input = 4.0 / 7.0;
  InputLimits limits{0.0, 5.0};
  /// Largest change of D the plant applies from one sample to the next [1/min per sample]; 0 = no
  /// limit. An actuator's slew limit: it bounds what any wrong command can do, whoever sent it.
  double max_slew = 4.0;
  VanDeVusseParams model;
  CvodeOptions cvode;
  size_t latency_capacity = 0;  // round trips to record (0 = none); see LatencyRecorder
  /// Field-to-field latencies to record (0 = none): from the start of reading sample k from the
  /// field I/O to the plant taking the first command answering k, and to the end of writing it.
  size_t e2e_capacity = 0;
  /// A test fault, never for a real plant: after each change of owner the plant keeps applying the
  /// previous owner's last command for this many samples, as a plant that ignored the new epoch
  /// would; the audit's disagreement finding is tested with it. 0 = off.
  int fault_ignore_epoch_periods = 0;
  /// The field backend of a loop (docs/field_io.md); empty: the simulator (SimulatedFieldIo).
  std::function<std::unique_ptr<FieldIo>(const std::string& loop_id)> field_io;
  void validate() const;
  [[nodiscard]] double wallPeriodSeconds() const { return period / time_scale; }
};

struct PlantCounters {
  uint64_t samples = 0;
  uint64_t failsafe_samples = 0;
  uint64_t held_samples = 0;      // loop-samples that held the owner's last command (it answered late)
  uint64_t handovers = 0;         // controller.changed
  uint64_t starting_samples = 0;  // loop-samples before the loop's first command (held input)
  uint64_t refused = 0;
  uint64_t late_dropped = 0;  // answers one sample behind the applied one (ownership hand-over)
  uint64_t not_entitled = 0;  // commands from writers the supervisor's epoch does not entitle
  uint64_t slew_limited = 0;  // loop-samples whose change of D the slew limit clipped
  // Overload and start-up figures for docs/performance.md ("Scale").
  uint64_t late_ticks = 0;           // ticks whose work ended after the next tick was due
  long command_deadline_missed = 0;  // the command reader's requested-deadline-missed count
  double first_match_s = -1.0;       // [wall s from run()] until a command writer matched
  double all_commanded_s = -1.0;     // [wall s from run()] until every loop had a command applied
};

class PlantService {
 public:
  PlantService(const dds::ParticipantOptions& dds_options, PlantConfig config);
  ~PlantService();
  /// Runs until stopRequested() or the configured duration; returns counters for the summary.
  PlantCounters run();
  /// The run's counters as JSON (--stats-out); throws if FILE cannot be written.
  void writeStats(const std::string& file, const PlantCounters& counters) const;
  /// The round trips recorded by run() (empty unless latency_capacity > 0).
  [[nodiscard]] const LatencyRecorder& latency() const noexcept { return latency_; }
  /// Sensor to command taken, and sensor to actuator (written), recorded by run() (e2e_capacity).
  [[nodiscard]] const LatencyRecorder& sensorToCommand() const noexcept { return sensor_to_command_; }
  [[nodiscard]] const LatencyRecorder& sensorToActuator() const noexcept { return sensor_to_actuator_; }

 private:
  struct Loop;
  void collectInputs();
  void handleCommand(const cstr::msg::Command& c, const dds::SampleMeta& meta);
  void notEntitled(Loop& l, const cstr::msg::Command& c, const dds::WriterGuid& guid, const CommandWriter& w,
                   const OfferVerdict& v);
  void stepLoop(Loop& l);
  struct Commanded {  // what the plant applies of an Apply or Hold decision
    double u;
    std::string by;
    uint64_t answers_seq;
  };
  /// The decision, or under --fault-ignore-epoch-periods the previous owner's command still.
  Commanded faultIgnoringEpoch(Loop& l, const ArbiterDecision& d);
  double slewLimited(Loop& l, double u);
  void raiseFieldEvents(Loop& l);
  void publish(Loop& l);
  void publishAll();
  void refuse(Loop* l, const std::string& loop_id, CommandVerdict v, double u, const std::string& who);
  [[nodiscard]] bool allAnswered() const;

  PlantConfig config_;
  dds::Wakeup wakeup_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::EventLog> events_;
  std::unique_ptr<dds::Writer<cstr::msg::Measurement>> measurement_;
  std::unique_ptr<dds::Reader<cstr::msg::Command>> commands_;
  std::unique_ptr<dds::Reader<cstr::msg::Setpoint>> setpoints_;
  std::unique_ptr<dds::Reader<cstr::msg::Disturbance>> disturbances_;
  std::unique_ptr<dds::Reader<cstr::msg::ActiveController>> authority_;
  std::map<std::string, std::unique_ptr<Loop>> loops_;
  std::map<std::string, uint64_t> foreign_loops_;  // refused commands per unknown loop id (bounded)
  uint64_t foreign_overflow_ = 0;                  // refused commands for ids beyond that bound
  uint64_t seq_ = 0;
  PlantCounters counters_;
  LatencyRecorder latency_;
  LatencyRecorder sensor_to_command_;
  LatencyRecorder sensor_to_actuator_;
  size_t loops_commanded_ = 0;  // loops that have had at least one command applied
};

}  // namespace cstr::plant
