#pragma once
// The operator's typed request (cstr/request, idl/Request.idl), validated into commands before any
// state is looked at. Pure: no DDS endpoints, no logging, so hostile input is handled in one
// testable place.
#include <chrono>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "Request.h"
#include "cstr/dds/requests.hpp"
#include "cstr/identifiers.hpp"

namespace cstr::supervisor {

struct StatusCmd {};
struct ControllersCmd {};
struct EventsCmd {
  std::size_t last = 50;
  int min_severity = 0;     // the wire Severity's value: 0 info .. 3 critical
  std::string code_prefix;  // "" = every code
};
struct AlarmsCmd {};
struct AckCmd {
  std::string alarm;  // the alarm's id, or its code
};
struct SwapCmd {
  std::string controller;
};
struct SetpointCmd {
  double value = 0.0;  // C_B [mol/L]
};
struct DisturbCmd {
  double caf = 0.0;  // C_Af [mol/L]
};
/// One parameter of a tuning request: a number, or a named choice (switching=sign).
struct TuneValue {
  std::string name;
  double value = 0.0;
  std::string text;  // the choice; empty for a number
};
struct TuneCmd {
  std::string controller;
  std::vector<TuneValue> parameters;
  bool force = false;  // past the stability bounds: the controller applies it and records that
};
/// A tool's security notice, recorded as the supervisor's event (a code of kNoticeCodes).
struct NoticeCmd {
  std::string code;
  std::string text;
};
using Command = std::variant<StatusCmd, ControllersCmd, EventsCmd, AlarmsCmd, AckCmd, SwapCmd, SetpointCmd, DisturbCmd,
                             TuneCmd, NoticeCmd>;

struct ParsedRequest {
  Command command;
  std::chrono::milliseconds timeout{requests::kDefaultTimeoutMs};  // how long a change may take to show in the plant
};

/// A request that cannot be understood (cstr::msg::REPLY_BAD_REQUEST); what() is the sentence sent back.
class BadRequest : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using requests::kMaxParameters;                     // of one tuning request
inline constexpr std::size_t kMaxTextLength = 256;  // of any text field
inline constexpr std::size_t kMaxEvents = 1000;
/// The notices a tool may report: the supervisor records nothing else on its word.
inline constexpr std::string_view kNoticeCodes[] = {"hmi.login_throttled"};

/// The request's typed fields checked (identifiers, finite numbers, counts, the timeout); throws
/// BadRequest naming the field, its value and what is allowed.
ParsedRequest validateRequest(const cstr::msg::Request& request);

// The shared validator (common/core cstr/identifiers.hpp): the same rules as cstrctl and the services.
using cstr::parseNumber;
using cstr::printable;
using cstr::significant;  // numbers in replies and events (cstr/number_text.hpp)

}  // namespace cstr::supervisor
