// cstr-hmi: the operator's web page and JSON API for the loops, over HTTP (civetweb); one more
// DDS participant that reads the loop and acts only through the supervisor's request/reply.
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "api.hpp"
#include "cstr/tooling/cli.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"
#include "hmi_service.hpp"
#include "http_server.hpp"
#include "users.hpp"

namespace {

std::string readAll(const std::string& option, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw cstr::ParameterError(option + " = '" + path + "' cannot be read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// civetweb takes the key and the certificate from one PEM file: a private copy of both, removed
/// once the server has read it.
class CombinedPem {
 public:
  CombinedPem(const std::string& cert, const std::string& key) {
    const std::string text = readAll("--tls-key", key) + "\n" + readAll("--tls-cert", cert);
    const char* dir = std::getenv("XDG_RUNTIME_DIR");
    path_ = std::string(dir != nullptr && *dir != 0 ? dir : "/tmp") + "/cstr-hmi-tls-XXXXXX";
    const int fd = mkstemp(path_.data());  // mode 0600
    if (fd < 0) throw std::runtime_error("cannot create " + path_);
    const bool ok = write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
    close(fd);
    if (!ok) throw std::runtime_error("cannot write " + path_);
  }
  ~CombinedPem() { std::remove(path_.c_str()); }
  CombinedPem(const CombinedPem&) = delete;
  CombinedPem& operator=(const CombinedPem&) = delete;
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-hmi: the operator's web page and JSON API (docs/hmi.md); acts through the supervisor",
               "cstr-hmi"};
  cstr::tooling::ServiceOptions so;
  cstr::tooling::addServiceOptions(app, so);
  std::string listen = "127.0.0.1:8080";
  std::string users_file;
  std::string loops = "R1";
  std::string web_root = CSTR_HMI_WEB_ROOT;
  std::string tls_cert, tls_key;
  double request_timeout_s = 5.0;
  int threads = 64;
  app.add_option("--listen", listen, "ADDR:PORT to serve on (port 0: any free one, printed at start)")
      ->capture_default_str();
  app.add_option("--users", users_file, "File of users, one per line: name role sha256-of-token (role viewer|operator)")
      ->required();
  app.add_option("--loop", loops, "Loop id (or a comma-separated list of ids)")->capture_default_str();
  app.add_option("--web-root", web_root, "Directory of the page's files (services/hmi/web)")->capture_default_str();
  app.add_option("--tls-cert", tls_cert, "PEM certificate: serve HTTPS (with --tls-key)");
  app.add_option("--tls-key", tls_key, "PEM private key of --tls-cert");
  app.add_option("--request-timeout", request_timeout_s, "Seconds an operator action may take to show in the plant")
      ->check(CLI::Range(0.5, 60.0))
      ->capture_default_str();
  app.add_option("--threads", threads, "HTTP worker threads (each live view holds one)")
      ->check(CLI::Range(4, 1024))
      ->capture_default_str();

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
    if (tls_cert.empty() != tls_key.empty())
      throw cstr::ParameterError("--tls-cert and --tls-key go together; only one was given");
    struct stat st{};
    if (stat((web_root + "/index.html").c_str(), &st) != 0)
      throw cstr::ParameterError("--web-root = '" + web_root + "' has no index.html");
    if (stat((web_root + "/node_modules/uplot/dist/uPlot.iife.min.js").c_str(), &st) != 0)
      throw cstr::ParameterError("--web-root = '" + web_root +
                                 "' lacks node_modules/uplot (run scripts/setup.sh, which runs npm ci there)");
    auto users = cstr::hmi::UserTable::load(users_file);
    if (users.size() == 0) throw cstr::ParameterError("--users = '" + users_file + "' lists no user");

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
    std::unique_ptr<CombinedPem> pem;
    if (!tls_cert.empty()) {
      pem = std::make_unique<CombinedPem>(tls_cert, tls_key);
      http.tls_pem = pem->path();
    }
    cstr::hmi::HttpServer server(api, service, http);
    pem.reset();  // civetweb has read it
    // On stdout, one line, so scripts (demo, tests) can find the port chosen for --listen ...:0.
    std::cout << "cstr-hmi: serving " << server.url() << " for loop(s) " << loops << std::endl;
    while (!cstr::tooling::stopRequested()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    return 0;
  });
}
