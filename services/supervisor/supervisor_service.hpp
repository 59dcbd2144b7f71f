#pragma once
// cstr-supervisor: watches the plant and the controllers of its loops, decides start-up and
// failover epochs, raises alarms, answers cstrctl, and records every decision as an Event.
// One thread does all the work; DDS listeners only wake it. A request whose effect must show in
// the plant (swap, setpoint, disturbance, tuning) waits in the RequestBook until a later
// measurement or status completes it, so the loop never blocks on one.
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
#include "cstr/request_book.hpp"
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
  void answerTuning(const PendingRequest& q, const ControllerView& c, Clock::time_point now);
  /// A pending request of `kind` for `a`, asked at `now`, due by its timeout.
  static PendingRequest pendingFor(PendingRequest::Kind kind, const Asked& a, const ParsedRequest& p,
                                   Clock::time_point now);
  // A pending feed change the plant refused (a device that measures the feed): refused now.
  void refuseOnPlantEvent(const LoopState& l, const cstr::msg::Event& e);
  void expirePending(Clock::time_point now);
  void supersede(const std::string& loop, PendingRequest::Kind kind, const Asked& by, const std::string& controller);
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
  // Requests in progress, and the recent answers: cstrctl repeats a request until it hears back,
  // and a repeat is answered from here, never carried out twice.
  RequestBook book_;
  std::vector<Asked> deferred_;  // arrived before the start-up decision
  uint64_t last_tune_id_ = 0;
};

}  // namespace cstr::supervisor
