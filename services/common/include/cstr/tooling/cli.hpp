#pragma once
// Conventions every executable shares: --version, --log-level, exit codes, and mapping
// exceptions at the boundary of main() to a clear message and a non-zero exit.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace cstr::tooling {

enum class ExitCode : int {
  Ok = 0,
  Failure = 1,       // the command ran and failed (timeout, refused request, verification failed)
  BadArguments = 2,  // the command line or a config file is wrong
  Internal = 3,      // an unexpected exception
  Timeout = 4,       // no answer within --timeout
  // The command ran and its result holds findings a person must read, none of them a failure
  // (cstr-historian audit: PASS WITH FINDINGS). Not 3, which is already an internal error.
  Findings = 5,
};

/// Adds --version and --log-level (trace|debug|info|warn|error|off) to app.
void addCommonOptions(CLI::App& app, std::string& log_level);

/// Sets spdlog's level and a pattern with timestamp and process name; logs go to stderr.
void setupLogging(const std::string& program, const std::string& level);

/// Options in any position, as cstrctl takes them: CLI11 binds an option to the command it
/// follows, so `tool --db x verify` would be refused. Returns argv with the tokens that precede
/// the subcommand's name moved after it, and the top-level-only options (--config FILE) moved
/// before it, wherever they were given. Without a subcommand, argv is returned unchanged.
std::vector<std::string> subcommandOptionsAnywhere(const CLI::App& app, int argc, const char* const* argv);

/// The first token of argv that is neither an option (of app or a subcommand) nor an option's
/// value: the subcommand as typed, wherever the options stand, so a mistyped one can be named.
/// Empty if there is none.
std::string firstWord(const CLI::App& app, int argc, const char* const* argv);

/// Called with the exit code and the message of an error runMain maps, before it returns, so a
/// tool can also report it in its own format (cstrctl --json).
using ErrorReporter = std::function<void(ExitCode, const std::string& message)>;

/// Runs body() with CLI and parameter errors mapped to exit codes and printed as one line.
int runMain(CLI::App& app, int argc, char** argv, const std::function<int()>& body,
            const ErrorReporter& also_report = {});

}  // namespace cstr::tooling
