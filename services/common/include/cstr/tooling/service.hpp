#pragma once
// Options every DDS service and cstrctl share, and clean shutdown on SIGINT/SIGTERM.
#include <CLI/CLI.hpp>
#include <atomic>
#include <string>

namespace cstr::tooling {

struct ServiceOptions {
  int domain = 0;
  std::string qos_file;      // "" = FASTRTPS_DEFAULT_PROFILES_FILE or deploy/qos/cstr_qos.xml
  std::string security_dir;  // "" = DDS Security off
  std::string log_level = "info";
};

/// --domain, --qos, --security, --log-level, --version.
void addServiceOptions(CLI::App& app, ServiceOptions& o);

/// Installs SIGINT/SIGTERM handlers that set the flag returned by stopRequested().
void installShutdownHandlers();
/// Warns (once, naming the sysctl) when the kernel caps UDP socket buffers below the 4 MiB the
/// QoS profiles ask for: a receiver descheduled for 0.2 s then overflows its socket and the
/// record loses samples (docs/reliability.md, "A complete record").
void checkSocketBuffers(const std::string& who);
bool stopRequested() noexcept;
void requestStop() noexcept;

/// Loop ids: cstr::requireIdentifier (cstr/identifiers.hpp), the rule every executable shares.
void validateLoopId(const std::string& id);
/// The same for any identifier (controller ids); the message names `field`.
void validateIdentifier(const std::string& field, const std::string& id);

}  // namespace cstr::tooling
