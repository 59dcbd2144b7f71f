// cstr-hmi: the operator's web page and JSON API for the loops, over HTTPS (or HTTP on loopback);
// one more DDS participant that reads the loop and acts only through the supervisor's
// request/reply.
#include <sys/resource.h>
#include <sys/stat.h>

#include <spdlog/spdlog.h>

#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "api.hpp"
#include "cstr/dds/data_dir.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/scheduling.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"
#include "hmi_service.hpp"
#include "history.hpp"
#include "http_server.hpp"
#include "users.hpp"

namespace {

/// The file's modification time (ns), 0 when it cannot be read.
int64_t modified(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return 0;
  return static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
}

/// --tls-cert and --tls-key come together or not at all.
std::optional<cstr::hmi::TlsFiles> tlsFiles(const std::string& cert, const std::string& key) {
  if (cert.empty() && key.empty()) return std::nullopt;
  if (cert.empty() || key.empty())
    throw cstr::ParameterError(std::string(cert.empty() ? "--tls-key" : "--tls-cert") + " is given without " +
                               (cert.empty() ? "--tls-cert" : "--tls-key") + "; allowed: both, or neither");
  return cstr::hmi::TlsFiles{cert, key};
}

/// Every connection is a descriptor: make room for the caps, within the hard limit.
void raiseFileLimit(const cstr::hmi::AdmissionLimits& limits) {
  rlimit r{};
  if (getrlimit(RLIMIT_NOFILE, &r) != 0) return;
  const rlim_t want = static_cast<rlim_t>(limits.connections_total + 256);
  if (r.rlim_cur >= want) return;
  r.rlim_cur = std::min(want, r.rlim_max);
  setrlimit(RLIMIT_NOFILE, &r);
}

/// --issue-token NAME:ROLE: the token on stdout's first line, the --users line on the second.
int issueToken(const std::string& spec) {
  const auto colon = spec.find(':');
  const std::string name = spec.substr(0, colon);
  const std::string role = colon == std::string::npos ? "" : spec.substr(colon + 1);
  const std::string token = cstr::hmi::newToken();
  // Checked by the same parser as the file, so a line printed here is always accepted.
  const std::string line = name + " " + role + " " + cstr::hmi::sha256Hex(token);
  (void)cstr::hmi::UserTable::parse(line + "\n", "--issue-token = '" + spec + "'");
  std::cout << token << "\n" << line << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-hmi: the operator's web page and JSON API (docs/hmi.md); acts through the supervisor", "cstr-hmi"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  std::string listen = "127.0.0.1:8080";
  std::string users_file;
  std::string loops = "R1";
  std::string web_root = (cstr::dds::dataDir() / "web").string();
  double request_timeout_s = 5.0;
  std::string historian_db;
  std::string tls_cert;
  std::string tls_key;
  bool insecure_http = false;
  std::string issue_token;
  cstr::hmi::AdmissionLimits limits;
  app.add_option("--listen", listen, "ADDR:PORT to serve on (port 0: any free one, printed at start)")
      ->capture_default_str();
  app.add_option("--users", users_file,
                 "File of users, one per line: name role sha256-of-token (role viewer|operator|engineer)");
  app.add_option("--issue-token", issue_token,
                 "NAME:ROLE: print a new random token and its --users line, and exit (docs/operations.md)");
  app.add_option("--tls-cert", tls_cert, "PEM certificate (chain) of this server: serve HTTPS (TLS 1.2/1.3 only)");
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert");
  app.add_flag("--insecure-http", insecure_http,
               "Serve plain HTTP on a non-loopback --listen (tokens cross the network in clear text)");
  app.add_option("--loop", loops, "Loop id (or a comma-separated list of ids)")->capture_default_str();
  app.add_option("--web-root", web_root, "Directory of the page's files (share/cstr/web beside the executable's bin/)")
      ->capture_default_str();
  app.add_option("--request-timeout", request_timeout_s, "Seconds an operator action may take to show in the plant")
      ->check(CLI::Range(0.5, 60.0))
      ->capture_default_str();
  app.add_option("--max-connections-per-address", limits.connections_per_address,
                 "Open connections one client address may hold")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--max-streams-per-user", limits.streams_per_user, "Live views one user may hold open")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--max-streams", limits.streams_total, "Live views open in total")
      ->check(CLI::Range(1, 4000))
      ->capture_default_str();
  app.add_option("--historian-db", historian_db,
                 "cstr-historian database FILE (opened read-only) for the review view, /api/v1/loops/{id}/history");

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    if (!issue_token.empty()) return issueToken(issue_token);
    if (users_file.empty()) throw cstr::ParameterError("--users is required (or --issue-token NAME:ROLE)");
    cstr::tooling::setupLogging("cstr-hmi", so.log_level);
    cstr::tooling::installShutdownHandlers();
    cstr::tooling::checkSocketBuffers("cstr-hmi");
    const auto address = cstr::hmi::parseListen(listen);
    const auto tls = tlsFiles(tls_cert, tls_key);
    if (!tls && !address.loopback() && !insecure_http)
      throw cstr::ParameterError("--listen = " + listen +
                                 " is not loopback, and plain HTTP there sends every token in clear text; allowed: "
                                 "--tls-cert FILE --tls-key FILE (HTTPS), or --insecure-http to serve HTTP anyway");
    raiseFileLimit(limits);
    cstr::hmi::ServiceConfig config;
    config.loops.clear();
    std::stringstream ss(loops);
    for (std::string id; std::getline(ss, id, ',');) {
      cstr::tooling::validateLoopId(id);
      config.loops.push_back(id);
    }
    config.request_timeout = std::chrono::milliseconds(static_cast<int64_t>(request_timeout_s * 1000.0));
    struct stat st {};
    if (stat((web_root + "/index.html").c_str(), &st) != 0)
      throw cstr::ParameterError("--web-root = '" + web_root + "' has no index.html");
    if (stat((web_root + "/node_modules/uplot/dist/uPlot.iife.min.js").c_str(), &st) != 0)
      throw cstr::ParameterError("--web-root = '" + web_root +
                                 "' lacks node_modules/uplot (run scripts/setup.sh, which runs npm ci there)");
    auto users = cstr::hmi::UserTable::load(users_file);
    if (users.size() == 0) throw cstr::ParameterError("--users = '" + users_file + "' lists no user");

    // Checked before any participant starts, so a wrong path fails fast with exit 2.
    std::optional<cstr::hmi::History> history;
    if (!historian_db.empty()) history.emplace(historian_db);

    cstr::hmi::Policy policy;
    policy.allowed_hosts = address.hostNames();
    const cstr::hmi::Api api(std::move(users), config.loops, policy, limits);
    // Its io threads build large JSON answers (a 30-minute trend) concurrently; in one arena the
    // space they free is reused (cstr/tooling/scheduling.hpp).
    cstr::tooling::oneMallocArena();
    cstr::dds::ParticipantOptions po{so.domain, "cstr-hmi", so.qos_file, so.security_dir};
    cstr::hmi::HmiService service(po, config);
    cstr::hmi::HttpOptions http;
    http.address = address.address;
    http.port = address.port;
    http.web_root = web_root;
    http.tls = tls;
    http.limits = limits;
    http.history = history ? &*history : nullptr;
    cstr::hmi::HttpServer server(api, service, http);
    // On stdout, one line, so scripts (demo, tests) can find the port chosen for --listen ...:0.
    std::cout << "cstr-hmi: serving " << server.url() << " for loop(s) " << loops << std::endl;
    // The users file is read again when it changes: adding or revoking an operator needs no
    // restart. A file that no longer parses keeps the last good table, and says why.
    auto users_changed = modified(users_file);
    for (int tick = 0; !cstr::tooling::stopRequested(); ++tick) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (tick % 10 != 0) continue;
      const auto now_modified = modified(users_file);
      if (now_modified == users_changed) continue;
      users_changed = now_modified;
      try {
        auto table = cstr::hmi::UserTable::load(users_file);
        const auto n = table.size();
        api.replaceUsers(std::move(table));
        spdlog::info("--users = '{}' read again: {} user(s)", users_file, n);
      } catch (const std::exception& e) {
        spdlog::error("--users = '{}' changed but is refused, the previous users stay: {}", users_file, e.what());
      }
    }
    return 0;
  });
}
