// cstrctl: the operator's command line for cstr-supervisor (request/reply over DDS).
#include <algorithm>
#include <cctype>
#include <limits>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string_view>
#include <thread>

#include "client.hpp"
#include "cstr/request_identity.hpp"
#include "cstr/controller_factory.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/stuck_guard.hpp"
#include "cstr/identifiers.hpp"
#include "output.hpp"
#include "watch.hpp"
#include "cstr/feed_range.hpp"
#include "cstr/number_text.hpp"

namespace {

using cstr::tooling::ExitCode;

std::string seconds(double s) { return cstr::significant(s); }

int exitCodeFor(cstr::msg::ReplyCode reply_code) {
  switch (reply_code) {
    case cstr::msg::REPLY_OK: return static_cast<int>(ExitCode::Ok);
    case cstr::msg::REPLY_REFUSED: return static_cast<int>(ExitCode::Failure);
    case cstr::msg::REPLY_BAD_REQUEST: return static_cast<int>(ExitCode::BadArguments);
    case cstr::msg::REPLY_TIMEOUT: return static_cast<int>(ExitCode::Timeout);
  }
  return static_cast<int>(ExitCode::Internal);  // a code from a newer supervisor
}

/// With --json, stdout holds exactly one document, whatever happens: {ok, code, message, body},
/// where code is the exit code cstrctl returns.
std::string jsonError(ExitCode code, const std::string& message) {
  return nlohmann::json{{"ok", false}, {"code", static_cast<int>(code)}, {"message", message}, {"body", nullptr}}.dump(
             2, ' ', false, nlohmann::json::error_handler_t::replace) +
         '\n';
}

void printJsonError(ExitCode code, const std::string& message) { std::cout << jsonError(code, message); }

bool wantsJson(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string_view(argv[i]) == "--json") return true;
  return false;
}

/// A key that tells events apart across polls (the supervisor keeps the newest 1000).
std::string eventKey(const nlohmann::json& e) {
  return e.value("source", "") + '\n' + std::to_string(e.value("seq", uint64_t{0})) + '\n' +
         std::to_string(e.value("wall_time_ns", int64_t{0}));
}

/// cstrctl events --follow: the newest `last` events, then every new one as it arrives.
int followEvents(cstr::cli::SupervisorClient& client, const cstr::msg::RequestArgs& args, nlohmann::json body,
                 bool as_json, int last, std::chrono::milliseconds timeout) {
  cstr::tooling::installShutdownHandlers();
  std::set<std::string> seen;
  bool first = true;
  while (!cstr::tooling::stopRequested()) {
    nlohmann::json fresh = nlohmann::json::array();
    const auto& list = body.contains("events") ? body["events"] : nlohmann::json::array();
    const std::size_t from = first && list.size() > static_cast<std::size_t>(last) ? list.size() - last : 0;
    // Only the keys of this reply are kept: the supervisor answers with its newest events, so an
    // event that has dropped out of a reply never comes back, and `seen` stays bounded.
    std::set<std::string> now_seen;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string key = eventKey(list[i]);
      now_seen.insert(key);
      if (seen.count(key) != 0 || i < from) continue;
      fresh.push_back(list[i]);
    }
    seen = std::move(now_seen);
    first = false;
    if (as_json) {
      for (const auto& e : fresh) std::cout << e.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << '\n';
    } else if (!fresh.empty()) {
      std::cout << cstr::cli::formatReply("events", "", nlohmann::json{{"events", fresh}});
    }
    std::cout.flush();
    for (int i = 0; i < 5 && !cstr::tooling::stopRequested(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (cstr::tooling::stopRequested()) break;
    const auto reply = client.call(args, timeout, std::chrono::steady_clock::now() + timeout);
    if (!reply || !reply->ok()) {
      std::cerr << "cstrctl: events --follow: "
                << (reply ? reply->message() : std::string("no reply from the supervisor")) << '\n';
      return static_cast<int>(reply ? ExitCode::Failure : ExitCode::Timeout);
    }
    body = nlohmann::json::parse(reply->body_json(), nullptr, false);
    if (body.is_discarded()) body = nlohmann::json::object();
  }
  return static_cast<int>(ExitCode::Ok);
}

/// Every option of every command: one struct, since only one command is parsed.
struct CommandLine {
  cstr::tooling::ServiceOptions so;
  std::string loop = "R1";
  double timeout_s = 5.0;
  bool as_json = false;
  std::string user;
  int last = 50;
  std::string severity, code_prefix;
  bool follow = false;
  std::string ack_id, swap_id, setpoint_text, caf_text, tune_id;
  std::vector<std::string> tune_params;
  bool tune_force = false;
  cstr::cli::WatchOptions watch_options;
  CLI::App* disturb = nullptr;
};

void declareOptions(CLI::App& app, CommandLine& c) {
  app.fallthrough();  // global options also after the subcommand (set before adding subcommands)
  app.require_subcommand(1);
  c.so.log_level = "warn";
  cstr::tooling::addServiceOptions(app, c.so);
  app.add_option("--loop", c.loop, "Loop id")->capture_default_str();
  app.add_option("--timeout", c.timeout_s, "Seconds to find the supervisor, and again for its answer")
      ->check(CLI::Range(0.1, 600.0))
      ->capture_default_str();
  app.add_flag("--json", c.as_json, "Print the reply as JSON {ok, code, message, body}");
  app.add_option("--user", c.user,
                 "The person the requests name (recorded as claimed under cstrctl's certificate); default: the "
                 "name of this process's uid");
}

void declareCommands(CLI::App& app, CommandLine& c) {
  app.add_subcommand("status", "Plant state, setpoint, active controller, standbys and their health, alarms");
  app.add_subcommand("controllers", "Every controller of the loop with role, liveliness and parameters");
  auto* events = app.add_subcommand("events", "The newest events (alarms and audit trail) of the loop");
  events->add_option("--last", c.last, "How many")->check(CLI::Range(1, 1000))->capture_default_str();
  events->add_option("--severity", c.severity, "Only events at or above this severity")
      ->check(CLI::IsMember({"info", "warning", "alarm", "critical"}));
  events->add_option("--code", c.code_prefix,
                     "Only events whose code starts with this (e.g. alarm. or failsafe.enter)");
  events->add_flag("--follow", c.follow,
                   "Keep printing new events until Ctrl-C (with --json: one JSON object per line)");
  app.add_subcommand("alarms", "Standing alarms: active or cleared, acknowledged or not (ISA-18.2 states)");
  auto* ack = app.add_subcommand("ack", "Acknowledge a standing alarm; the event names you");
  ack->add_option("ID", c.ack_id, "The alarm's id (cstrctl alarms) or its code")->required();
  auto* swap = app.add_subcommand("swap", "Put another controller in charge; returns when the plant applies it");
  swap->add_option("ID", c.swap_id, "Controller id")->required();
  auto* setpoint = app.add_subcommand("setpoint", "Change the C_B setpoint [mol/L] (refused if unreachable)");
  setpoint->add_option("VALUE", c.setpoint_text, "C_B setpoint [mol/L]")->required();
  c.disturb = app.add_subcommand("disturb", "Change the feed concentration C_Af [mol/L]");
  // Positional like setpoint's VALUE (cstrctl disturb 11); --caf 11 as before.
  auto* caf_value = c.disturb->add_option("VALUE", c.caf_text, "C_Af, in " + cstr::feedConcentrationRange());
  c.disturb->add_option("--caf", c.caf_text, "The same, as an option")->excludes(caf_value);
  auto* tune = app.add_subcommand("tune", "Change controller parameters live (validated by the controller)");
  tune->add_option("ID", c.tune_id, "Controller id")->required();
  tune->add_option("PARAMS", c.tune_params, "key=value ... (a number, or a word for a choice)")->required();
  tune->add_flag("--force", c.tune_force,
                 "Apply even if the result is unstable on the linearised loop or below the minimum gain or phase "
                 "margin (the refusal names the bound); recorded as forced in the event and the audit");
  tune->footer("Keys, by algorithm (the controller checks each value and refuses the whole set if one is wrong):\n" +
               cstr::parameterKeysHelp(true) +
               "The reply shows each changed parameter's old and new value. Example: cstrctl tune hybrid "
               "switching=sat phi=0.3");
  auto* watch = app.add_subcommand("watch",
                                   "Live view of the loop until Ctrl-C: C_B and setpoint, D, C_Af, mode, "
                                   "controllers, alarms, and their trend");
  watch->add_option("--window", c.watch_options.window_s, "Trend span [wall s]")
      ->check(CLI::Range(10.0, 3600.0))
      ->capture_default_str();
  watch->add_option("--rate", c.watch_options.rate_hz, "Screen refreshes per second")
      ->check(CLI::Range(2.0, 30.0))
      ->capture_default_str();
}

/// CLI11 reports a mistyped command as "A subcommand is required"; name it instead, since the
/// command is what operators type first (after options or not: cstrctl --domain 7 stauts).
std::optional<int> refuseUnknownCommand(const CLI::App& app, int argc, char** argv) {
  const std::string word = cstr::tooling::firstWord(app, argc, argv);
  if (word.empty()) return std::nullopt;
  std::string known;
  bool found = false;
  for (const auto* sub : app.get_subcommands({})) {
    known += (known.empty() ? "" : ", ") + sub->get_name();
    found = found || sub->get_name() == word;
  }
  if (found) return std::nullopt;
  const std::string message = "unknown command '" + word + "'; the commands are " + known + " (cstrctl --help)";
  std::cerr << "cstrctl: " << message << '\n';
  if (wantsJson(argc, argv)) printJsonError(ExitCode::BadArguments, message);
  return static_cast<int>(ExitCode::BadArguments);
}

/// The typed request, checked here first: a value that cannot be a number never leaves.
cstr::msg::RequestArgs requestArguments(const CommandLine& c, const std::string& command) {
  namespace rq = cstr::requests;
  if (command == "status") return rq::status();
  if (command == "controllers") return rq::controllers();
  if (command == "alarms") return rq::alarms();
  if (command == "events")
    return rq::events(static_cast<uint32_t>(c.follow ? 1000 : c.last),
                      c.severity.empty() ? cstr::msg::SEVERITY_INFO : *rq::severityFromName(c.severity), c.code_prefix);
  if (command == "ack") return rq::ack(c.ack_id);
  if (command == "swap") {
    cstr::requireIdentifier("swap ID", c.swap_id);
    return rq::swap(c.swap_id);
  }
  if (command == "setpoint") {
    // A concentration below zero is not a setpoint at all (exit 2); whether a C_B >= 0 is
    // reachable depends on the plant's state, which only the supervisor knows (exit 1).
    return rq::setpoint(cstr::parseFiniteNumber(
        "setpoint VALUE", c.setpoint_text,
        {0.0, std::numeric_limits<double>::infinity(), "mol/L", "(and reachable, which the supervisor checks)"}));
  }
  if (command == "disturb") {
    if (c.caf_text.empty())
      throw cstr::ParameterError("disturb needs C_Af: cstrctl disturb VALUE (or --caf VALUE), in " +
                                 cstr::feedConcentrationRange());
    const char* field = c.disturb->get_option("--caf")->count() > 0 ? "--caf" : "disturb VALUE";
    return rq::disturb(cstr::parseFiniteNumber(
        field, c.caf_text, {cstr::kFeedConcentrationMin, cstr::kFeedConcentrationMax, "mol/L", ""}));
  }
  if (command == "tune") {
    cstr::requireIdentifier("tune ID", c.tune_id);
    std::vector<cstr::msg::Parameter> parameters;
    for (const auto& kv : c.tune_params) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos || eq == 0)
        throw cstr::ParameterError("tune parameter '" + kv + "' is not key=value");
      // A choice (switching=sign) is a word the controller checks; every other value a number.
      const std::string key = kv.substr(0, eq);
      const std::string value = kv.substr(eq + 1);
      parameters.push_back(cstr::takesChoice(key) ? rq::parameter(key, 0.0, value)
                                                  : rq::parameter(key, cstr::parseFiniteNumber("tune " + key, value)));
    }
    return rq::tune(c.tune_id, std::move(parameters), c.tune_force);
  }
  return rq::status();  // watch: polls the status itself
}

/// A loop nobody serves is answered by nobody: say which loops the supervisors do serve. Up to
/// 2 s for a new reader to match on a busy host; it returns 0.2 s after the first announcement.
std::string servedText(cstr::cli::SupervisorClient& client, const CommandLine& c) {
  const auto loops = client.servedLoops(std::chrono::seconds(2));
  std::string list;
  for (const auto& l : loops) list += (list.empty() ? "" : ", ") + l;
  if (loops.empty())
    return "; no supervisor on domain " + std::to_string(c.so.domain) +
           " has put a controller in charge of any loop yet";
  if (std::find(loops.begin(), loops.end(), c.loop) != loops.end()) return std::string();
  return "; loop " + c.loop + " is not served here: the supervisors on domain " + std::to_string(c.so.domain) +
         " serve " + list + " (cstrctl --loop ID)";
}

/// The reply as the operator reads it; returns the exit code.
int printReply(const CommandLine& c, const std::string& command, const cstr::msg::Reply& reply,
               const nlohmann::json& body) {
  const auto refused = [&reply] { return reply.code() == cstr::msg::REPLY_REFUSED ? "refused: " : ""; };
  if (c.as_json) {
    // The one-line message for people goes to stderr as well (docs/operations.md): stdout is the document.
    std::cerr << "cstrctl: " << refused() << reply.message() << '\n';
    std::cout << nlohmann::json{{"ok", reply.ok()},
                                {"code", exitCodeFor(reply.code())},
                                {"message", reply.message()},
                                {"body", body}}
                     .dump(2, ' ', false, nlohmann::json::error_handler_t::replace)
              << '\n';
  } else if (reply.ok()) {
    std::cout << cstr::cli::formatReply(command, reply.message(), body);
  } else {
    std::cerr << "cstrctl: " << refused() << reply.message() << '\n';
  }
  return exitCodeFor(reply.code());
}

/// Connects, asks and prints; returns the exit code.
int runCommand(const CLI::App& app, CommandLine& c) {
  cstr::tooling::setupLogging("cstrctl", c.so.log_level);
  cstr::tooling::validateLoopId(c.loop);
  cstr::dds::quietDdsLog();  // stdout is the --json document

  const std::string command = app.get_subcommands().front()->get_name();
  const cstr::msg::RequestArgs args = requestArguments(c, command);
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(c.timeout_s * 1000.0));
  auto fail = [&](const std::string& message) {
    if (c.as_json) printJsonError(ExitCode::Timeout, message);
    std::cerr << "cstrctl: " << message << '\n';
    return static_cast<int>(ExitCode::Timeout);
  };

  cstr::dds::ParticipantOptions po{c.so.domain, "cstrctl", c.so.qos_file, c.so.security_dir};
  if (!c.user.empty()) cstr::requireUserName("--user", c.user);  // before any DDS: exit 2
  // Declared before the connection, so that it still watches while the connection closes.
  cstr::tooling::StuckGuard guard("cstrctl");
  // Finding the supervisor (--timeout), its answer (--timeout + 1 s) and the served loops
  // (2 s each) with room for a loaded host; past that the call is stuck, not slow.
  const std::string stuck = "stuck inside Fast DDS for 15 s past twice --timeout (" + seconds(c.timeout_s) +
                            " s), without an answer: gave up (docs/reliability.md, \"A key exchange that "
                            "never completes\")";
  guard.arm(std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int64_t>(2000.0 * c.timeout_s)) +
                std::chrono::seconds(15),
            "error: " + stuck, static_cast<int>(ExitCode::Timeout),
            c.as_json ? jsonError(ExitCode::Timeout, stuck) : std::string());
  // Once the answer is out, a teardown that blocks must not take it away: exit with it.
  const auto closing = [&guard](int code) {
    std::cout.flush();
    guard.arm(
        std::chrono::steady_clock::now() + std::chrono::seconds(5),
        "warning: closing the DDS participant blocked for 5 s; exiting with the answer's code " + std::to_string(code),
        code);
    return code;
  };
  std::optional<cstr::cli::SupervisorClient> connection;
  try {
    connection.emplace(po, c.loop);
  } catch (const cstr::cli::NotPermitted& e) {
    // A certificate that may not ask (a viewer's): refused, like a refused request.
    if (c.as_json) printJsonError(ExitCode::Failure, e.what());
    std::cerr << "cstrctl: refused: " << e.what() << '\n';
    return static_cast<int>(ExitCode::Failure);
  }
  cstr::cli::SupervisorClient& client = *connection;
  if (!c.user.empty()) client.user(c.user);
  if (command == "watch") {
    // No supervisor needed to start: the trend comes from the plant, and the view says when
    // the supervisor does not answer.
    if (c.as_json) throw cstr::ParameterError("watch draws a screen; it has no --json form");
    c.watch_options.domain = c.so.domain;
    guard.disarm();  // runs until the operator ends it
    return closing(cstr::cli::watchLoop(client, c.watch_options));
  }
  const std::string where = "loop " + c.loop + " on domain " + std::to_string(c.so.domain);
  if (!client.connect(std::chrono::steady_clock::now() + timeout))
    return closing(fail("no supervisor on domain " + std::to_string(c.so.domain) + " loop " + c.loop + " within " +
                        seconds(c.timeout_s) + " s (" + client.connectionState() + ")" + servedText(client, c)));
  // One extra second past the supervisor's own deadline, so its timeout answer (code 3, with
  // the reason) arrives before we give up on our own.
  const auto reply = client.call(args, timeout, std::chrono::steady_clock::now() + timeout + std::chrono::seconds(1));
  if (!reply)
    return closing(fail("no reply from the supervisor of " + where + " within " + seconds(c.timeout_s) +
                        " s (--timeout)" + servedText(client, c) + "; " + client.connectionState()));

  nlohmann::json body = nlohmann::json::parse(reply->body_json(), nullptr, false);
  if (body.is_discarded()) body = reply->body_json();
  if (command == "events" && c.follow && reply->ok()) {
    guard.disarm();  // follows until the operator ends it
    return closing(followEvents(client, args, body, c.as_json, c.last, timeout));
  }
  return closing(printReply(c, command, *reply, body));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstrctl: operator command line of the CSTR supervisor", "cstrctl"};
  CommandLine c;
  declareOptions(app, c);
  declareCommands(app, c);
  if (const auto refused = refuseUnknownCommand(app, argc, argv)) return *refused;
  return cstr::tooling::runMain(
      app, argc, argv, [&]() -> int { return runCommand(app, c); },
      [&](ExitCode code, const std::string& message) {
        // A refusal before any request (a bad argument, a bad command line) is still one JSON
        // document on stdout: the flag may not have been parsed yet, so look for it in argv.
        if (wantsJson(argc, argv)) printJsonError(code, message);
      });
}
