#pragma once
// Human-readable rendering of the supervisor's reply bodies (the --json output is the body itself).
#include <nlohmann/json.hpp>
#include <string>

namespace cstr::cli {

/// Member `k` of an object, or null: bodies come from another process and may lack fields.
const nlohmann::json& at(const nlohmann::json& j, const char* k);
/// A string as it is, null as "-", anything else as JSON text.
std::string str(const nlohmann::json& v);

/// Text for a successful reply of `command` (status, controllers, events; otherwise the message).
std::string formatReply(const std::string& command, const std::string& message, const nlohmann::json& body);

}  // namespace cstr::cli
