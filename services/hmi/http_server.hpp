#pragma once
// The thin civetweb adapter: copies each request into an HttpRequest, asks Api what to do,
// and writes the Answer (or the live stream) back. No decision is taken here.
#include <memory>
#include <string>

#include "api.hpp"
#include "hmi_service.hpp"
#include "history.hpp"

struct mg_context;
struct mg_connection;

namespace cstr::hmi {

struct HttpOptions {
  std::string address = "127.0.0.1";
  int port = 8080;                   // 0: any free port (the one chosen is port())
  std::string web_root;              // services/hmi/web
  int threads = 64;                  // each live client holds one
  const History* history = nullptr;  // --historian-db; none: /history answers 404
};

class HttpServer {
 public:
  HttpServer(const Api& api, HmiService& service, HttpOptions options);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  [[nodiscard]] int port() const noexcept { return port_; }
  [[nodiscard]] std::string url() const;

 private:
  static int onRequest(mg_connection* conn, void* self);
  int handle(mg_connection* conn);
  void stream(mg_connection* conn, const std::string& loop, uint64_t after);

  const Api& api_;
  HmiService& service_;
  HttpOptions options_;
  mg_context* context_ = nullptr;
  int port_ = 0;
  std::atomic<bool> stopping_{false};
};

}  // namespace cstr::hmi
