// cstr-hmi: the operator's web page and JSON API for the loops, over HTTP (civetweb); one more
// DDS participant that reads the loop and acts only through the supervisor's request/reply.
#include <sys/stat.h>

#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "api.hpp"
#include "cstr/dds/data_dir.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"
#include "hmi_service.hpp"
#include "history.hpp"
#include "http_server.hpp"
#include "users.hpp"

int main(int argc, char** argv) {
  CLI::App app{"cstr-hmi: the operator's web page and JSON API (docs/hmi.md); acts through the supervisor", "cstr-hmi"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  std::string listen = "127.0.0.1:8080";
  std::string users_file;
  std::string loops = "R1";
  std::string web_root = (cstr::dds::dataDir() / "web").string();
  double request_timeout_s = 5.0;
  int threads = 64;
  std::string historian_db;
  app.add_option("--listen", listen, "ADDR:PORT to serve on (port 0: any free one, printed at start)")
      ->capture_default_str();
  app.add_option("--users", users_file, "File of users, one per line: name role sha256-of-token (role viewer|operator)")
      ->required();
  app.add_option("--loop", loops, "Loop id (or a comma-separated list of ids)")->capture_default_str();
  app.add_option("--web-root", web_root, "Directory of the page's files (share/cstr/web beside the executable's bin/)")
      ->capture_default_str();
  app.add_option("--request-timeout", request_timeout_s, "Seconds an operator action may take to show in the plant")
      ->check(CLI::Range(0.5, 60.0))
      ->capture_default_str();
  app.add_option("--threads", threads, "HTTP worker threads (each live view holds one)")
      ->check(CLI::Range(4, 1024))
      ->capture_default_str();
  app.add_option("--historian-db", historian_db,
                 "cstr-historian database FILE (opened read-only) for the review view, /api/v1/loops/{id}/history");

  return cstr::tooling::runMain(app, argc, argv, [&]() -> int {
    cstr::tooling::setupLogging("cstr-hmi", so.log_level);
    cstr::tooling::installShutdownHandlers();
    const auto address = cstr::hmi::parseListen(listen);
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
    const cstr::hmi::Api api(std::move(users), config.loops, policy);
    cstr::dds::ParticipantOptions po{so.domain, "cstr-hmi", so.qos_file, so.security_dir};
    cstr::hmi::HmiService service(po, config);
    cstr::hmi::HttpOptions http;
    http.address = address.address;
    http.port = address.port;
    http.web_root = web_root;
    http.threads = threads;
    http.history = history ? &*history : nullptr;
    cstr::hmi::HttpServer server(api, service, http);
    // On stdout, one line, so scripts (demo, tests) can find the port chosen for --listen ...:0.
    std::cout << "cstr-hmi: serving " << server.url() << " for loop(s) " << loops << std::endl;
    while (!cstr::tooling::stopRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    return 0;
  });
}
