#pragma once
// Conventions every executable shares: --version, --log-level, exit codes, and mapping
// exceptions at the boundary of main() to a clear message and a non-zero exit.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace cstr::tooling {

enum class ExitCode : int {
  Ok = 0,
  Failure = 1,      // the command ran and failed (timeout, refused request, verification failed)
  BadArguments = 2, // the command line or a config file is wrong
  Internal = 3,     // an unexpected exception
  Timeout = 4,      // no answer within --timeout
};

/// Adds --version and --log-level (trace|debug|info|warn|error|off) to app.
void addCommonOptions(CLI::App& app, std::string& log_level);

/// Sets spdlog's level and a pattern with timestamp and process name; logs go to stderr.
void setupLogging(const std::string& program, const std::string& level);

/// Runs body() with CLI and parameter errors mapped to exit codes and printed as one line.
int runMain(CLI::App& app, int argc, char** argv, const std::function<int()>& body);

}  // namespace cstr::tooling
