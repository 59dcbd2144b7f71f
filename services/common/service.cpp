#include "cstr/tooling/service.hpp"

#include <spdlog/spdlog.h>

#include <csignal>
#include <fstream>

#include "cstr/tooling/cli.hpp"
#include "cstr/identifiers.hpp"

namespace cstr::tooling {

namespace {
std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop.store(true); }
}  // namespace

void addServiceOptions(CLI::App& app, ServiceOptions& o) {
  addCommonOptions(app, o.log_level);
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("--qos", o.qos_file,
                 "Fast DDS XML QoS profiles file (default: $FASTRTPS_DEFAULT_PROFILES_FILE or "
                 "deploy/qos/cstr_qos.xml)")
      ->check(CLI::ExistingFile);
  app.add_option("--security", o.security_dir,
                 "Directory with this service's DDS Security certificates and permissions (turns security on)")
      ->check(CLI::ExistingDirectory);
}

void installShutdownHandlers() {
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

void checkSocketBuffers(const std::string& who) {
  constexpr long kWanted = 4L << 20;  // deploy/qos/cstr_qos.xml, receiveBufferSize / sendBufferSize
  for (const char* key : {"rmem_max", "wmem_max"}) {
    std::ifstream in(std::string("/proc/sys/net/core/") + key);
    long value = 0;
    if (!(in >> value) || value >= kWanted) continue;
    spdlog::warn(
        "{}: net.core.{} = {} bytes caps the UDP socket buffers below the {} the QoS profiles ask for; "
        "under load the record may lose samples (sysctl -w net.core.rmem_max={} net.core.wmem_max={}, "
        "or deploy/sysctl/90-cstr.conf)",
        who, key, value, kWanted, kWanted, kWanted);
  }
}

bool stopRequested() noexcept { return g_stop.load(); }
void requestStop() noexcept { g_stop.store(true); }

void validateLoopId(const std::string& id) { validateIdentifier("loop", id); }

void validateIdentifier(const std::string& field, const std::string& id) { requireIdentifier(field, id); }

}  // namespace cstr::tooling
