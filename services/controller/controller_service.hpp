#pragma once
// cstr-controller: one control algorithm behind DDS, for one loop or several. Active or standby,
// it answers every measurement; standby answers come from a controller that follows the applied
// input, so whoever the plant's exclusive-ownership reader picks, the input continues without a
// bump. Several loops in one process (docs/performance.md, "Scale") each have their own
// Controller instance, role, epoch and status, and share the DDS entities: ownership is decided
// per instance (loop), so one command writer serves them all.

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <optional>

#include "cstr/control_session.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/event_log.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/pairing_watch.hpp"

namespace cstr::controller {

using Clock = std::chrono::steady_clock;

struct ControllerServiceConfig {
  std::string id;
  std::vector<std::string> loops{"R1"};
  int priority = 1;         // standby ownership strength, 1..ownership::kMaxPriority (higher first)
  double period = 0.01;     // nominal sample period [model min], for the first dt and QoS timing
  double time_scale = 1.0;  // model minutes per wall second (QoS timing only)
  double deadline_periods = 3.0;
  double heartbeat_s = 0.1;  // status heartbeat of each loop [wall s]
  ControllerConfig control;
  bool force_tuning = false;  // start with a tuning the core's stability bounds refuse (--force-tuning)
  PairingRules pairing;       // when a plant or supervisor that does not hear us makes us rejoin
  // Test fault (--fault-unpaired commands|status): the first participant's command (or status)
  // writer is on a topic nobody reads, as when Fast DDS never completes that pair's key exchange.
  std::string fault_unpaired;
  void validate() const;
};

struct ControllerCounters {
  uint64_t commands_sent = 0;            // over all loops
  int rejoins = 0;                       // participants made anew (PairingWatch)
  long measurement_deadline_missed = 0;  // the measurement reader's requested-deadline-missed count
  long measurement_samples_lost = 0;     // the measurement reader's sample-lost count
};

class ControllerService {
 public:
  ControllerService(const dds::ParticipantOptions& dds_options, ControllerServiceConfig config);
  ~ControllerService();
  /// Runs until stopRequested(); returns counters for the summary.
  /// The run's counters as JSON (--stats-out); throws if FILE cannot be written.
  void writeStats(const std::string& file, const ControllerCounters& counters) const;
  ControllerCounters run();

 private:
  struct Loop;
  Loop* find(const std::string& loop_id);
  void reportGuard(Loop& l, const Answer& a, uint64_t seq);
  void onMeasurement(Loop& l, const cstr::msg::Measurement& m);
  void onActiveController(Loop& l, const cstr::msg::ActiveController& a);
  void onTuning(Loop& l, const cstr::msg::Tuning& t);
  void setRole(Loop& l, const RoleChange& change);  // carries out a change the session decided
  void updateStrength(Loop& l);
  void refreshParameters(Loop& l);
  void publishStatus(Loop& l);
  void publishStatus(Loop& l, uint64_t last_seq, double last_u);
  void takeMeasurements();
  void join(const std::string& unpaired);  // makes the participant and every endpoint (anew)
  void checkPairing(Clock::time_point now);
  void rejoin(const std::string& why);

  ControllerServiceConfig config_;
  dds::ParticipantOptions dds_options_;
  dds::Wakeup wakeup_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::EventLog> events_;
  std::unique_ptr<dds::Writer<cstr::msg::Command>> commands_;
  std::unique_ptr<dds::Writer<cstr::msg::ControllerStatus>> status_;
  std::unique_ptr<dds::Reader<cstr::msg::Measurement>> measurements_;
  std::unique_ptr<dds::Reader<cstr::msg::ActiveController>> active_;
  std::unique_ptr<dds::Reader<cstr::msg::Tuning>> tuning_;

  // Measurements are taken in batches, loaned by Fast DDS (see takeMeasurements).
  std::vector<std::unique_ptr<Loop>> loops_;  // in configuration order (the heartbeat's order)
  std::map<std::string, Loop*, std::less<>> by_id_;
  int32_t strength_ = 0;  // of the one command writer, shared by all loops
  uint64_t commands_sent_ = 0;
  // Who hears us (PairingWatch): the plant whose measurements we hear must match our command
  // writer, and the supervisor whose state writer we hear from must match our status writer.
  std::optional<dds::ParticipantPrefix> plant_;
  Clock::time_point plant_heard_at_{};
  std::optional<dds::WriterGuid> supervisor_;  // its ActiveController writer
  PairingWatch plant_pairing_;
  PairingWatch supervisor_pairing_;
  int rejoins_ = 0;
};

}  // namespace cstr::controller
