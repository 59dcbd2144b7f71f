#pragma once
// What the field I/O's executables (cstr-vplc, cstr-field-bench) share: the loop's real-time
// scheduling, the register map from --io-config, and its device port overridden by --port.
#include <CLI/CLI.hpp>
#include <string>

#include "cstr/field_register_map.hpp"
#include "cstr/tooling/scheduling.hpp"

namespace cstr::field_io {

struct FieldToolOptions {
  std::string log_level = "info";
  tooling::SchedulingOptions scheduling;  // default: the loop's priority, as cstr-plant
  std::string map_file;
  int port = 0;  // 0: the map's [device] port
};

/// --version, --log-level, the scheduling options, --io-config (required), and --port unless
/// port_help is empty.
void addFieldToolOptions(CLI::App& app, FieldToolOptions& o, const std::string& port_help);
/// Logging, shutdown handlers, scheduling; the map read and validated, with --port applied.
FieldRegisterMap startFieldTool(const FieldToolOptions& o, const std::string& program);

}  // namespace cstr::field_io
