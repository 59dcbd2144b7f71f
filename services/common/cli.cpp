#include "cstr/tooling/cli.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

#include "cstr/validation.hpp"
#include "cstr/version.hpp"

namespace cstr::tooling {

void addCommonOptions(CLI::App& app, std::string& log_level) {
  app.set_version_flag("--version", std::string(app.get_name()) + " " + kVersion);
  // One config file per service (TOML; keys are the long option names, see deploy/config/).
  // CLI11 reads it with the same validators as the flags, and flags given on the command line
  // override it; unknown keys are errors, so a typo in a config file is never silently ignored.
  // CLI11 reads config files at the top level only: a subcommand's own --config would be
  // accepted and silently ignored, so subcommands take their keys from a [subcommand] table.
  if (app.get_parent() == nullptr) {
    app.set_config("--config", "", "TOML config file: key = value per long option ([subcommand] tables for "
                                   "subcommands); command-line flags override it");
    app.allow_config_extras(false);
  }
  app.add_option("--log-level", log_level, "Log level")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
}

void setupLogging(const std::string& program, const std::string& level) {
  auto logger = spdlog::stderr_color_mt(program);
  logger->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ [%n] %v");
  logger->set_level(spdlog::level::from_str(level));
  spdlog::set_default_logger(logger);
}

int runMain(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << app.get_name() << ": error: " << e.what() << "\n(run with --help for usage)\n";
    return static_cast<int>(ExitCode::BadArguments);
  }
  try {
    return body();
  } catch (const ParameterError& e) {
    std::cerr << app.get_name() << ": error: " << e.what() << "\n";
    return static_cast<int>(ExitCode::BadArguments);
  } catch (const std::exception& e) {
    std::cerr << app.get_name() << ": fatal: " << e.what() << "\n";
    return static_cast<int>(ExitCode::Internal);
  }
}

}  // namespace cstr::tooling
