#pragma once
// cstr-supervisor: watches the plant and the controllers of its loops, decides start-up and
// failover epochs, raises alarms, answers cstrctl, and records every decision as an Event.
// One thread does all the work; DDS listeners only wake it. A request whose effect must show in
// the plant (swap, setpoint, disturbance, tuning) becomes a Pending entry that later
// measurements or statuses complete, so the loop never blocks on one.
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/event_log.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/event_throttle.hpp"
#include "cstr/loop_supervisor.hpp"
#include "cstr/reactor_model.hpp"
#include "cstr/request_identity.hpp"
#include "loop_state.hpp"
#include "request.hpp"

namespace cstr::supervisor {

/// The decision rules (name, initial controller, timings: cstr/loop_supervisor.hpp) and what only
/// the service needs.
struct SupervisorConfig : SupervisorRules {
  std::vector<std::string> loops{"R1"};
  double u_max = 5.0;  // [1/min] highest dilution rate for the reachable-set check
  VanDeVusseParams model;
  void validate() const;
};

class SupervisorService {
 public:
  SupervisorService(const dds::ParticipantOptions& dds_options, SupervisorConfig config);
  ~SupervisorService();
  SupervisorService(const SupervisorService&) = delete;
  SupervisorService& operator=(const SupervisorService&) = delete;
  /// Runs until stopRequested().
  void run();

 private:
  struct Pending {
    enum class Kind { Swap, Setpoint, Disturbance, Tune };
    Pending(Kind k, std::string loop_id, const cstr::msg::Request& r, const CheckedIdentity& who, Clock::time_point now,
            std::chrono::milliseconds timeout)
        : kind(k),
          loop(std::move(loop_id)),
          client(r.client_id()),
          by(who.text()),
          request_id(r.request_id()),
          started(now),
          deadline(now + timeout) {}
    Kind kind;
    std::string loop;
    std::string client;
    std::string by;  // the checked identity, as the record shows it
    uint64_t request_id = 0;
    Clock::time_point started;
    Clock::time_point deadline;
    std::string controller;                                         // swap target / tuned controller
    uint32_t epoch = 0;                                             // swap epoch
    double value = 0.0;                                             // setpoint or C_Af
    uint64_t tune_id = 0;                                           // Tuning.request_id we forwarded
    double u_before = 0.0;                                          // swap: the input in force when it was requested
    std::vector<std::pair<std::string, double>> parameters_before;  // tune: as the controller reported them
  };

  // Inputs (supervisor_service.cpp).
  void drainInputs(Clock::time_point now);
  void readStatuses(Clock::time_point now);
  void onMeasurement(const cstr::msg::Measurement& m, Clock::time_point now);
  void onEvent(const cstr::msg::Event& e);
  // Supervision: LoopSupervisor decides, these carry it out (supervisor_service.cpp).
  /// What the decisions of one pass read beyond the loop's own samples.
  [[nodiscard]] PassFacts passFacts(const LoopState& l) const;
  /// Publishes the epochs, records the events and announces the alarm changes, in order.
  void carryOut(LoopState& l, const SupervisorActions& actions);
  /// Records an alarm's change as an event (the audit trail and every operator tool see it).
  void announce(LoopState& l, const AlarmChange& c, const std::string& by = {});
  void publishActive(LoopState& l, const EpochDecision& d);
  void publishSetpoint(LoopState& l, double value, const std::string& by, uint64_t request_id);
  LoopState* loop(const std::string& id);

  // Requests (request_handler.cpp). A request arrives with who wrote it (its writer's GUID, and
  // its certificate's CN under DDS Security); RequestIdentityCheck decides what its identity is.
  /// A request and its checked identity: what every handler reads.
  struct Asked {
    cstr::msg::Request r;
    CheckedIdentity who;
  };
  void onRequest(const cstr::msg::Request& r, const dds::SampleMeta& meta, Clock::time_point now);
  void onChecked(const Asked& a, Clock::time_point now);
  void handle(LoopState& l, const Asked& a, const ParsedRequest& p, Clock::time_point now);
  void handleSwap(LoopState& l, const Asked& a, const SwapCmd& c, const ParsedRequest& p, Clock::time_point now);
  void handleSetpoint(LoopState& l, const Asked& a, const SetpointCmd& c, const ParsedRequest& p,
                      Clock::time_point now);
  void handleDisturb(LoopState& l, const Asked& a, const DisturbCmd& c, const ParsedRequest& p, Clock::time_point now);
  void handleTune(LoopState& l, const Asked& a, const TuneCmd& c, const ParsedRequest& p, Clock::time_point now);
  void completeOnMeasurement(LoopState& l, Clock::time_point now);
  void completeOnStatus(Clock::time_point now);
  // A pending feed change the plant refused (a device that measures the feed): refused now.
  void refuseOnPlantEvent(const LoopState& l, const cstr::msg::Event& e);
  void expirePending(Clock::time_point now);
  void supersede(const std::string& loop, Pending::Kind kind, const Asked& by, const std::string& controller);
  void reply(const std::string& loop, const std::string& client, uint64_t request_id, msg::ReplyCode code,
             const std::string& message, const nlohmann::json& body = nullptr);
  void refuse(LoopState& l, const Asked& a, const std::string& event_code, const std::string& message);
  uint64_t nextTuneId();

  SupervisorConfig config_;
  RequestIdentityCheck identity_check_;
  EventThrottle forged_events_;  // request.refused.forged, per certificate CN
  dds::Wakeup wakeup_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::EventLog> events_;
  std::unique_ptr<dds::Reader<cstr::msg::Measurement>> measurements_;
  std::unique_ptr<dds::Reader<cstr::msg::ControllerStatus>> statuses_;
  std::unique_ptr<dds::Reader<cstr::msg::Event>> event_reader_;
  std::unique_ptr<dds::Reader<cstr::msg::ActiveController>> active_in_;
  std::unique_ptr<dds::Reader<cstr::msg::Request>> requests_;
  // Setpoints written by others (a peer supervisor, a replay): the plant applies any writer's,
  // so the supervisor stands for the latest one too (docs/historian.md, "Replay safety").
  std::unique_ptr<dds::Reader<cstr::msg::Setpoint>> setpoint_in_;
  std::unique_ptr<dds::Writer<cstr::msg::ActiveController>> active_out_;
  std::unique_ptr<dds::Writer<cstr::msg::Setpoint>> setpoint_out_;
  std::unique_ptr<dds::Writer<cstr::msg::Disturbance>> disturbance_out_;
  std::unique_ptr<dds::Writer<cstr::msg::Tuning>> tuning_out_;
  std::unique_ptr<dds::Writer<cstr::msg::Reply>> reply_out_;

  std::map<std::string, LoopState> loops_;
  std::set<dds::WriterGuid> status_writers_seen_;
  int64_t last_storage_fault_wall_ns_ = 0;  // newest historian.disk_full event (the historian serves every loop)
  std::string last_storage_fault_text_;
  int64_t last_record_silence_wall_ns_ = 0;  // newest historian.silent event
  std::string last_record_silence_text_;
  std::vector<Pending> pending_;
  std::vector<Asked> deferred_;  // arrived before the start-up decision
  // cstrctl repeats a request until it hears back: answer repeats from here, never twice.
  std::map<std::string, cstr::msg::Reply> recent_replies_;
  std::deque<std::string> recent_order_;
  uint64_t last_tune_id_ = 0;
};

}  // namespace cstr::supervisor
