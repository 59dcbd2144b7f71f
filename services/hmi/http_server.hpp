#pragma once
// The thin HTTP(S) adapter (Boost.Beast on Asio, OpenSSL): copies each request into an
// HttpRequest, asks Api what to do, and writes the Answer (or the live stream) back. No decision
// about a request is taken here; who gets a connection or a stream is ConnectionBudget's.
//
// Why Beast and not civetweb (docs/hmi.md, "The HTTP layer"): civetweb gives every connection a
// worker thread, so 200 idle sockets shut an operator out, and its TLS crashed with Debian 12's
// OpenSSL 3. Here a few threads serve every connection asynchronously, a live view is a timer,
// and only what waits (the supervisor, SQLite) or takes long (a trend) runs on a small pool.
#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "admission.hpp"
#include "api.hpp"
#include "hmi_service.hpp"
#include "history.hpp"

namespace cstr::hmi {

/// PEM files of the server's certificate (chain) and key: HTTPS with TLS 1.2 and 1.3 only.
struct TlsFiles {
  std::string cert_file;
  std::string key_file;
};

struct HttpTimeouts {
  std::chrono::milliseconds header{5000};  // a request's line and headers, all of them (slowloris)
  std::chrono::milliseconds body{5000};    // a POST's body
  std::chrono::milliseconds idle{5000};    // keep-alive: the next request's first byte
  std::chrono::milliseconds write{10000};  // one reply, or one batch of a live stream
};

struct HttpOptions {
  std::string address = "127.0.0.1";
  int port = 8080;                   // 0: any free port (the one chosen is port())
  std::string web_root;              // services/hmi/web
  const History* history = nullptr;  // --historian-db; none: /history answers 404
  std::optional<TlsFiles> tls;       // none: plain HTTP
  AdmissionLimits limits;
  HttpTimeouts timeouts;
  int io_threads = 2;        // serve every connection and stream
  int blocking_threads = 4;  // supervisor requests and historian reads, which wait
};

class HttpServer {
 public:
  /// Binds and starts serving; throws cstr::ParameterError naming the option (--listen,
  /// --tls-cert, --tls-key) when that cannot be done.
  HttpServer(const Api& api, HmiService& service, HttpOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  [[nodiscard]] int port() const noexcept;
  [[nodiscard]] std::string url() const;

  class Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace cstr::hmi
