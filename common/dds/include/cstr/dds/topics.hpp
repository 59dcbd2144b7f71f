#pragma once
// Topic names and the QoS profile of each endpoint, in one place.
#include <chrono>
#include <cstdint>

#include "ActiveController.h"
#include "ActiveControllerPubSubTypes.h"
#include "Command.h"
#include "CommandPubSubTypes.h"
#include "ControllerStatus.h"
#include "ControllerStatusPubSubTypes.h"
#include "Disturbance.h"
#include "DisturbancePubSubTypes.h"
#include "Event.h"
#include "EventPubSubTypes.h"
#include "Measurement.h"
#include "MeasurementPubSubTypes.h"
#include "Request.h"
#include "RequestPubSubTypes.h"
#include "Setpoint.h"
#include "SetpointPubSubTypes.h"
#include "Tuning.h"
#include "TuningPubSubTypes.h"
#include "cstr/dds/type_support.hpp"

namespace cstr::dds {

template <>
struct TypeSupportOf<msg::ActiveController> {
  using type = msg::ActiveControllerPubSubType;
};
template <>
struct TypeSupportOf<msg::Command> {
  using type = msg::CommandPubSubType;
};
template <>
struct TypeSupportOf<msg::ControllerStatus> {
  using type = msg::ControllerStatusPubSubType;
};
template <>
struct TypeSupportOf<msg::Disturbance> {
  using type = msg::DisturbancePubSubType;
};
template <>
struct TypeSupportOf<msg::Event> {
  using type = msg::EventPubSubType;
};
template <>
struct TypeSupportOf<msg::Measurement> {
  using type = msg::MeasurementPubSubType;
};
template <>
struct TypeSupportOf<msg::Request> {
  using type = msg::RequestPubSubType;
};
template <>
struct TypeSupportOf<msg::Reply> {
  using type = msg::ReplyPubSubType;
};
template <>
struct TypeSupportOf<msg::Setpoint> {
  using type = msg::SetpointPubSubType;
};
template <>
struct TypeSupportOf<msg::Tuning> {
  using type = msg::TuningPubSubType;
};

namespace topic {
inline constexpr const char* kMeasurement = "cstr/measurement";
inline constexpr const char* kCommand = "cstr/command";
inline constexpr const char* kSetpoint = "cstr/setpoint";
inline constexpr const char* kActiveController = "cstr/active_controller";
inline constexpr const char* kControllerStatus = "cstr/controller_status";
inline constexpr const char* kTuning = "cstr/tuning";
inline constexpr const char* kDisturbance = "cstr/disturbance";
inline constexpr const char* kEvent = "cstr/event";
inline constexpr const char* kRequest = "cstr/request";
inline constexpr const char* kReply = "cstr/reply";
}  // namespace topic

/// Liveliness lease of command writers, in sample periods, for a fail-safe deadline of
/// `deadline_periods`: one period shorter (at least 1.5), so ownership passes to a standby before
/// the plant's deadline runs out. Plant and controllers must use the same value (RxO).
inline double commandLeasePeriods(double deadline_periods) {
  return deadline_periods - 1.0 > 1.5 ? deadline_periods - 1.0 : 1.5;
}

/// Heartbeat period of the control path's reliable writers (measurement, command), in seconds,
/// for a wall sample period `wall_period_s`: one period, within [1 ms, 3 s]. A reader asks for a
/// lost sample only when a heartbeat announces it, and RELIABLE in-order delivery holds every
/// later sample back until the repair: with Fast DDS's default (3 s), 5 % loss kept the plant in
/// fail-safe 42 % of the time. It also bounds the writer's unacknowledged changes, which Fast DDS
/// 2.9 scans on every write (docs/performance.md, "Scale").
inline double controlHeartbeatSeconds(double wall_period_s) {
  return wall_period_s < 1e-3 ? 1e-3 : (wall_period_s > 3.0 ? 3.0 : wall_period_s);
}

/// How long a service that stops waits for its readers to acknowledge its last samples (the
/// plant's final measurements, every service's "stopped" event). Bounded, because a reader killed
/// with -9 stays matched until its lease ends and would never acknowledge.
inline constexpr std::chrono::milliseconds kShutdownFlush{2000};

/// CLOCK_REALTIME in nanoseconds, the stamp every sample carries.
inline int64_t wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace cstr::dds
