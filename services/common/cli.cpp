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
    app.set_config("--config", "",
                   "TOML config file: key = value per long option ([subcommand] tables for "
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

namespace {

/// Whether `token` is an option of `app` that takes a value in the next token (not --x=v).
bool takesValue(const CLI::App& app, const std::string& token) {
  if (token.size() < 2 || token[0] != '-' || token.find('=') != std::string::npos) return false;
  const CLI::Option* o = app.get_option_no_throw(token);
  // A flag is expected(0), not type_size(0): both say whether a value follows.
  return o != nullptr && o->get_type_size() != 0 && o->get_expected_max() != 0;
}

std::string optionName(const std::string& token) { return token.substr(0, token.find('=')); }

/// The keys a config file may hold for `app`: its long option names, without --config itself.
std::string configKeys(const CLI::App& app) {
  std::string keys;
  for (const CLI::Option* o : app.get_options()) {
    if (o == app.get_config_ptr() || o->get_lnames().empty() || !o->get_configurable()) continue;
    const std::string& k = o->get_lnames().front();
    if (k == "help" || k == "version" || k == "config") continue;
    keys += (keys.empty() ? "" : ", ") + k;
  }
  return keys;
}

/// CLI11 says "INI was not able to parse KEY" of a TOML file's unknown key: name the file, the
/// key and the keys it may hold instead.
std::string configErrorMessage(const CLI::App& app, const CLI::ConfigError& e) {
  static const std::string prefix = "INI was not able to parse ";
  const std::string what = e.what();
  if (what.rfind(prefix, 0) != 0) return what;
  const std::string key = what.substr(prefix.size());
  const CLI::Option* config = app.get_config_ptr();
  const std::string file = config != nullptr && !config->results().empty() ? config->results().front() : "";
  const CLI::App* section = &app;
  std::string where = "at the top level";
  if (const auto dot = key.find('.'); dot != std::string::npos) {
    for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
      if (s->get_name() == key.substr(0, dot)) {
        section = s;
        where = "in [" + s->get_name() + "]";
      }
  }
  std::string subs;
  for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
    subs += (subs.empty() ? "" : ", ") + ("[" + s->get_name() + "]");
  return "config file '" + file + "': key '" + key + "' is unknown; allowed " + where + ": " + configKeys(*section) +
         (subs.empty() || section != &app ? "" : "; tables: " + subs);
}

}  // namespace

std::vector<std::string> subcommandOptionsAnywhere(const CLI::App& app, int argc, const char* const* argv) {
  std::vector<std::string> in(argv, argv + argc);
  const CLI::App* sub = nullptr;
  std::size_t at = 0;
  for (std::size_t i = 1; i < in.size() && sub == nullptr; ++i) {
    for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
      if (s->get_name() == in[i]) {
        sub = s;
        at = i;
      }
    if (sub != nullptr) break;
    bool value_follows = takesValue(app, in[i]);
    for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
      value_follows = value_follows || takesValue(*s, in[i]);
    if (value_follows) ++i;
  }
  if (sub == nullptr) return in;
  std::vector<std::string> top{in[0]}, rest{in[at]};
  for (std::size_t i = 1; i < in.size(); ++i) {
    if (i == at) continue;
    const std::string name = optionName(in[i]);
    const bool top_only = name.size() > 1 && name[0] == '-' && app.get_option_no_throw(name) != nullptr &&
                          sub->get_option_no_throw(name) == nullptr;
    auto& to = top_only ? top : rest;
    to.push_back(in[i]);
    if ((top_only ? takesValue(app, in[i]) : takesValue(*sub, in[i])) && i + 1 < in.size() && i + 1 != at)
      to.push_back(in[++i]);
  }
  top.insert(top.end(), rest.begin(), rest.end());
  return top;
}

std::string firstWord(const CLI::App& app, int argc, const char* const* argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string token = argv[i];
    if (token.size() < 2 || token[0] != '-') return token;
    bool value_follows = takesValue(app, token);
    for (const CLI::App* s : app.get_subcommands([](const CLI::App*) { return true; }))
      value_follows = value_follows || takesValue(*s, token);
    if (value_follows) ++i;
  }
  return {};
}

int runMain(CLI::App& app, int argc, char** argv, const std::function<int()>& body, const ErrorReporter& also_report) {
  auto report = [&](ExitCode code, const std::string& prefix, const std::string& message, const char* hint) {
    std::cerr << app.get_name() << ": " << prefix << message << hint;
    if (also_report) also_report(code, message);
    return static_cast<int>(code);
  };
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ConfigError& e) {
    return report(ExitCode::BadArguments, "error: ", configErrorMessage(app, e), "\n");
  } catch (const CLI::ParseError& e) {
    return report(ExitCode::BadArguments, "error: ", e.what(), "\n(run with --help for usage)\n");
  }
  try {
    return body();
  } catch (const ParameterError& e) {
    return report(ExitCode::BadArguments, "error: ", e.what(), "\n");
  } catch (const std::exception& e) {
    return report(ExitCode::Internal, "fatal: ", e.what(), "\n");
  }
}

}  // namespace cstr::tooling
