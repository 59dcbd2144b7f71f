#include "http_server.hpp"

#include <civetweb.h>
#include <spdlog/spdlog.h>

#include <array>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "cstr/validation.hpp"

namespace cstr::hmi {

namespace {

using nlohmann::json;

std::string header(mg_connection* c, const char* name) {
  const char* v = mg_get_header(c, name);
  return v == nullptr ? std::string() : std::string(v);
}

const char* reason(int status) {
  switch (status) {
    case 200: return "OK";
    case 400: return "Bad Request";
    case 401: return "Unauthorized";
    case 403: return "Forbidden";
    case 404: return "Not Found";
    case 405: return "Method Not Allowed";
    case 409: return "Conflict";
    case 411: return "Length Required";
    case 413: return "Payload Too Large";
    case 415: return "Unsupported Media Type";
    case 422: return "Unprocessable Entity";
    case 500: return "Internal Server Error";
    case 502: return "Bad Gateway";
    case 503: return "Service Unavailable";
    case 504: return "Gateway Timeout";
    default: return "Status";
  }
}

// The page loads nothing from elsewhere, and no other site may frame it.
constexpr const char* kSecurityHeaders =
    "X-Content-Type-Options: nosniff\r\n"
    "X-Frame-Options: DENY\r\n"
    "Referrer-Policy: no-referrer\r\n"
    "Content-Security-Policy: default-src 'self'; style-src 'self' 'unsafe-inline'; frame-ancestors 'none'\r\n";

void send(mg_connection* c, const Answer& a, bool head = false) {
  mg_printf(c,
            "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n%s%s"
            "Connection: %s\r\n\r\n",
            a.status, reason(a.status), a.content_type.c_str(), a.body.size(), kSecurityHeaders,
            a.www_authenticate ? "WWW-Authenticate: Bearer realm=\"cstr-hmi\"\r\n" : "",
            a.status >= 400 && a.status != 401 && a.status != 404 ? "close" : "keep-alive");
  if (!head) mg_write(c, a.body.data(), a.body.size());
}

Answer jsonAnswer(int status, const json& body) {
  return {status, body.dump(-1, ' ', false, json::error_handler_t::replace), "application/json", false};
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

HttpServer::HttpServer(const Api& api, HmiService& service, HttpOptions options)
    : api_(api), service_(service), options_(std::move(options)) {
  // Plain HTTP only: Debian 12's civetweb 1.15 crashed (a worker calling a null function) on
  // the first HTTPS request when we tried its OpenSSL support (docs/hmi.md, "TLS").
  mg_init_library(0);
  const std::string ports = options_.address + ":" + std::to_string(options_.port);
  const std::string threads = std::to_string(options_.threads);
  std::vector<const char*> config{"listening_ports", ports.c_str(), "num_threads", threads.c_str(),
                                  // A client that sends its request slowly, or reads a reply
                                  // slowly, loses its connection after 10 s instead of a thread.
                                  "request_timeout_ms", "10000", "enable_keep_alive", "yes", "keep_alive_timeout_ms",
                                  "5000"};
  config.push_back(nullptr);
  mg_callbacks callbacks{};
  std::array<char, 256> error_text{};
  unsigned error_code = 0;
  mg_error_data error{&error_code, error_text.data(), error_text.size()};
  mg_init_data init{&callbacks, this, config.data()};
  context_ = mg_start2(&init, &error);
  if (context_ == nullptr)
    throw ParameterError("--listen = " + options_.address + ":" + std::to_string(options_.port) +
                         ": cannot serve there: " + error_text.data());
  mg_set_request_handler(context_, "/", &HttpServer::onRequest, this);
  std::array<mg_server_port, 4> bound{};
  const int n = mg_get_server_ports(context_, static_cast<int>(bound.size()), bound.data());
  port_ = n > 0 ? bound[0].port : options_.port;
}

HttpServer::~HttpServer() {
  stopping_ = true;
  service_.stop();  // wakes every live stream, so mg_stop's join does not wait on them
  if (context_ != nullptr) mg_stop(context_);
  mg_exit_library();
}

std::string HttpServer::url() const { return "http://" + options_.address + ":" + std::to_string(port_) + "/"; }

int HttpServer::onRequest(mg_connection* conn, void* self) {
  try {
    return static_cast<HttpServer*>(self)->handle(conn);
  } catch (const std::exception& e) {
    // Never let one request take the server down; say what went wrong.
    spdlog::error("request failed: {}", e.what());
    send(conn, errorAnswer(500, std::string("internal error: ") + e.what()));
    return 500;
  }
}

int HttpServer::handle(mg_connection* conn) {
  const mg_request_info* info = mg_get_request_info(conn);
  HttpRequest r;
  r.method = info->request_method != nullptr ? info->request_method : "";
  r.path = info->local_uri_raw != nullptr ? info->local_uri_raw : "";
  r.query = info->query_string != nullptr ? info->query_string : "";
  r.host = header(conn, "Host");
  r.origin = header(conn, "Origin");
  r.sec_fetch_site = header(conn, "Sec-Fetch-Site");
  r.content_type = header(conn, "Content-Type");
  r.authorization = header(conn, "Authorization");
  r.content_length = info->content_length;
  r.tls = info->is_ssl != 0;

  auto decision = api_.admit(r);
  if (auto* a = std::get_if<Answer>(&decision)) {
    send(conn, *a);
    return a->status;
  }
  const auto& admitted = std::get<Admitted>(decision);
  const Route& route = admitted.route;
  const bool head = r.method == "HEAD";
  Answer out;
  switch (route.kind) {
    case RouteKind::File: out = {200, readFile(options_.web_root + "/" + route.file), route.content_type, false}; break;
    case RouteKind::Loops: out = jsonAnswer(200, service_.loops()); break;
    case RouteKind::Status:
    case RouteKind::Alarms:
    case RouteKind::Events: {
      const auto res = service_.cached(route.loop, route.kind == RouteKind::Status   ? "status"
                                                   : route.kind == RouteKind::Alarms ? "alarms"
                                                                                     : "events");
      out = jsonAnswer(res.status, res.body);
      break;
    }
    case RouteKind::Trend: {
      const auto q = Api::parseTrendQuery(r.query);
      out = std::holds_alternative<Answer>(q) ? std::get<Answer>(q)
                                              : jsonAnswer(200, service_.trend(route.loop, std::get<double>(q)));
      break;
    }
    case RouteKind::History: {
      if (options_.history == nullptr) {
        out = errorAnswer(404, "no historian database: start cstr-hmi with --historian-db FILE for the review view");
        break;
      }
      const auto q = parseHistoryQuery(r.query);
      if (const auto* a = std::get_if<Answer>(&q)) {
        out = *a;
        break;
      }
      auto res = options_.history->read(route.loop, std::get<HistoryQuery>(q));
      out =
          std::holds_alternative<Answer>(res) ? std::get<Answer>(res) : jsonAnswer(200, std::get<nlohmann::json>(res));
      break;
    }
    case RouteKind::Live: {
      const auto q = Api::parseLiveQuery(r.query);
      if (std::holds_alternative<Answer>(q)) {
        out = std::get<Answer>(q);
        break;
      }
      stream(conn, route.loop, std::get<uint64_t>(q));
      return 200;
    }
    default: {
      // Admitted POSTs have a Content-Length within the policy's bound.
      std::string body(static_cast<std::size_t>(r.content_length), '\0');
      std::size_t got = 0;
      while (got < body.size()) {
        const int n = mg_read(conn, body.data() + got, body.size() - got);
        if (n <= 0) break;
        got += static_cast<std::size_t>(n);
      }
      if (got < body.size()) {
        out = errorAnswer(400,
                          "body ended after " + std::to_string(got) + " of " + std::to_string(body.size()) + " bytes");
        break;
      }
      const auto action = Api::parseAction(route, body);
      if (const auto* e = std::get_if<Answer>(&action)) {
        out = *e;
        break;
      }
      const auto res = service_.act(route.loop, *admitted.user, route.kind, std::get<SupervisorRequest>(action));
      out = jsonAnswer(res.status, res.body);
      spdlog::info("{} {} by {}: {}", r.method, r.path, admitted.user->name, res.status);
    }
  }
  send(conn, out, head);
  return out.status;
}

void HttpServer::stream(mg_connection* conn, const std::string& loop, uint64_t after) {
  // Server-sent events: one "data:" line of JSON columns per batch of new samples, as soon as
  // they arrive; a comment every 10 s finds a client that went away.
  mg_printf(conn,
            "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n%s"
            "Connection: close\r\n\r\n: cstr-hmi live %s\n\n",
            kSecurityHeaders, loop.c_str());
  uint64_t generation = service_.trend(loop, 0.0).value("generation", uint64_t{0});
  auto quiet_since = std::chrono::steady_clock::now();
  while (!stopping_.load()) {
    const auto batch = service_.live(loop, after, generation, std::chrono::milliseconds(500));
    std::string text;
    if (batch) {
      text = "data: " + batch->dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n";
      quiet_since = std::chrono::steady_clock::now();
    } else if (std::chrono::steady_clock::now() - quiet_since > std::chrono::seconds(10)) {
      text = ": keep-alive\n\n";
      quiet_since = std::chrono::steady_clock::now();
    }
    if (!text.empty() && mg_write(conn, text.data(), text.size()) <= 0) return;  // the client left
  }
}

}  // namespace cstr::hmi
