#pragma once
// cstr-controller: one control algorithm for one loop behind DDS. Active or standby, it answers
// every measurement; standby answers come from a controller that follows the applied input, so
// whoever the plant's exclusive-ownership reader picks, the input continues without a bump.
#include <chrono>
#include <memory>
#include <string>

#include "cstr/controller_factory.hpp"
#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/event_log.hpp"
#include "cstr/dds/topics.hpp"

namespace cstr::controller {

struct ControllerServiceConfig {
  std::string id;
  std::string loop = "R1";
  int priority = 1;            // standby ownership strength, 1..999 (higher takes over first)
  double period = 0.01;        // nominal sample period [model min], for the first dt and QoS timing
  double time_scale = 1.0;     // model minutes per wall second (QoS timing only)
  double deadline_periods = 3.0;
  double heartbeat_s = 0.1;    // status heartbeat [wall s]
  ControllerConfig control;
  void validate() const;
};

class ControllerService {
 public:
  ControllerService(const dds::ParticipantOptions& dds_options, ControllerServiceConfig config);
  ~ControllerService();
  void run();

 private:
  void onMeasurement(const cstr::msg::Measurement& m);
  void onActiveController(const cstr::msg::ActiveController& a);
  void onTuning(const cstr::msg::Tuning& t);
  void setRole(cstr::msg::ControllerRole role, const std::string& why);
  void publishStatus();

  ControllerServiceConfig config_;
  std::unique_ptr<Controller> controller_;
  dds::Wakeup wakeup_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::EventLog> events_;
  std::unique_ptr<dds::Writer<cstr::msg::Command, cstr::msg::CommandPubSubType>> commands_;
  std::unique_ptr<dds::Writer<cstr::msg::ControllerStatus, cstr::msg::ControllerStatusPubSubType>> status_;
  std::unique_ptr<dds::Reader<cstr::msg::Measurement, cstr::msg::MeasurementPubSubType>> measurements_;
  std::unique_ptr<dds::Reader<cstr::msg::ActiveController, cstr::msg::ActiveControllerPubSubType>> active_;
  std::unique_ptr<dds::Reader<cstr::msg::Tuning, cstr::msg::TuningPubSubType>> tuning_;

  cstr::msg::ControllerRole role_ = cstr::msg::ROLE_STANDBY;
  uint32_t epoch_ = 0;
  std::string active_id_;     // who the supervisor put in charge
  int32_t strength_ = 0;
  bool initialized_ = false;
  uint64_t last_seq_ = 0;
  double last_model_time_ = 0.0;
  double last_u_ = 0.0;
  uint64_t commands_sent_ = 0;
  uint64_t last_request_id_ = 0;
  bool last_request_ok_ = true;
  std::string last_request_message_;
  cstr::msg::Command command_;  // reused: no allocation per sample once strings are sized
};

}  // namespace cstr::controller
