#pragma once
// Human-readable rendering of the supervisor's reply bodies (the --json output is the body itself).
#include <nlohmann/json.hpp>
#include <string>

namespace cstr::cli {

/// Text for a successful reply of `command` (status, controllers, events; otherwise the message).
std::string formatReply(const std::string& command, const std::string& message, const nlohmann::json& body);

}  // namespace cstr::cli
