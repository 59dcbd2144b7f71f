#include "http_server.hpp"

#include <openssl/err.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

#include "cstr/validation.hpp"

namespace cstr::hmi {

namespace beast = boost::beast;
namespace http = beast::http;
namespace net = boost::asio;
namespace ssl = net::ssl;
using tcp = net::ip::tcp;
using nlohmann::json;

namespace {

// How often a live view looks for new samples: the plant publishes every 10 ms and the page
// redraws per batch, so 25 ms batches (40 a second at most) cost nothing an operator would see.
constexpr std::chrono::milliseconds kLivePoll{25};
constexpr std::chrono::seconds kLiveKeepAlive{10};  // a comment line finds a client that left
constexpr std::size_t kHeaderLimit = 16 * 1024;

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
    case 429: return "Too Many Requests";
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

std::string responseHead(const Answer& a, bool tls, bool keep_alive) {
  std::string h = "HTTP/1.1 " + std::to_string(a.status) + " " + reason(a.status) +
                  "\r\nContent-Type: " + a.content_type + "\r\nContent-Length: " + std::to_string(a.body.size()) +
                  "\r\nCache-Control: no-store\r\n" + kSecurityHeaders;
  if (tls) h += "Strict-Transport-Security: max-age=31536000\r\n";
  if (a.www_authenticate) h += "WWW-Authenticate: Bearer realm=\"cstr-hmi\"\r\n";
  if (a.retry_after_s > 0) h += "Retry-After: " + std::to_string(a.retry_after_s) + "\r\n";
  h += std::string("Connection: ") + (keep_alive ? "keep-alive" : "close") + "\r\n\r\n";
  return h;
}

Answer jsonAnswer(int status, const json& body) {
  Answer a;
  a.status = status;
  a.body = body.dump(-1, ' ', false, json::error_handler_t::replace);
  return a;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string opensslError() {
  const unsigned long e = ERR_get_error();
  if (e == 0) return "unknown OpenSSL error";
  std::array<char, 256> text{};
  ERR_error_string_n(e, text.data(), text.size());
  return text.data();
}

/// TLS 1.2 and 1.3 only, forward-secret AEAD suites only (Mozilla's "intermediate" TLS 1.2 list;
/// every TLS 1.3 suite is one), no renegotiation, no compression.
ssl::context makeTlsContext(const TlsFiles& files) {
  ssl::context ctx(ssl::context::tls_server);
  ctx.set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                  ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 | ssl::context::no_compression);
  SSL_CTX* h = ctx.native_handle();
  SSL_CTX_set_min_proto_version(h, TLS1_2_VERSION);
  SSL_CTX_set_options(h, SSL_OP_CIPHER_SERVER_PREFERENCE | SSL_OP_NO_RENEGOTIATION);
  if (SSL_CTX_set_cipher_list(h,
                              "ECDHE-ECDSA-AES128-GCM-SHA256:ECDHE-RSA-AES128-GCM-SHA256:"
                              "ECDHE-ECDSA-AES256-GCM-SHA384:ECDHE-RSA-AES256-GCM-SHA384:"
                              "ECDHE-ECDSA-CHACHA20-POLY1305:ECDHE-RSA-CHACHA20-POLY1305") != 1 ||
      SSL_CTX_set_ciphersuites(h, "TLS_AES_128_GCM_SHA256:TLS_AES_256_GCM_SHA384:TLS_CHACHA20_POLY1305_SHA256") != 1)
    throw std::runtime_error("the TLS cipher suites were refused: " + opensslError());
  ERR_clear_error();
  if (SSL_CTX_use_certificate_chain_file(h, files.cert_file.c_str()) != 1)
    throw ParameterError("--tls-cert = '" + files.cert_file + "' is not a readable PEM certificate: " + opensslError());
  if (SSL_CTX_use_PrivateKey_file(h, files.key_file.c_str(), SSL_FILETYPE_PEM) != 1) {
    if (ERR_GET_REASON(ERR_peek_error()) == X509_R_KEY_VALUES_MISMATCH)
      throw ParameterError("--tls-key = '" + files.key_file + "' is not the key of --tls-cert = '" + files.cert_file +
                           "'");
    throw ParameterError("--tls-key = '" + files.key_file + "' is not a readable PEM private key: " + opensslError());
  }
  if (SSL_CTX_check_private_key(h) != 1)
    throw ParameterError("--tls-key = '" + files.key_file + "' is not the key of --tls-cert = '" + files.cert_file +
                         "'");
  return ctx;
}

}  // namespace

class HttpServer::Impl {
 public:
  Impl(const Api& api, HmiService& service, HttpOptions options);
  ~Impl();

  /// The answer to an admitted request that waits on nobody (files, the cached supervisor state).
  Answer now(const Admitted& admitted);
  /// The answer to one that waits (the supervisor, SQLite) or takes long (a trend): on the pool.
  Answer blocking(const HttpRequest& r, const Admitted& admitted, const std::string& body);
  /// What cannot be answered at once: actions and historian reads wait, and a trend of up to
  /// 30 min is 180,000 samples of JSON; none of them may hold a thread that serves connections.
  static bool blocks(RouteKind kind) {
    return kind != RouteKind::File && kind != RouteKind::Loops && kind != RouteKind::Status &&
           kind != RouteKind::Alarms && kind != RouteKind::Events;
  }

  // Declared first, destroyed last: sessions still queued in io_ give their budget back.
  ConnectionBudget budget;
  const Api& api;
  HmiService& service;
  HttpOptions options;
  std::atomic<bool> stopping{false};
  net::io_context io;
  std::optional<ssl::context> tls;
  tcp::acceptor acceptor{io};
  net::steady_timer accept_retry{io};
  net::thread_pool pool;
  std::vector<std::thread> threads;
  int port = 0;

 private:
  void accept();
};

namespace {

/// One connection: requests in turn (keep-alive), or one live stream. `Stream` is a
/// beast::tcp_stream or a beast::ssl_stream over one; everything else is the same.
template <class Stream>
class Session : public std::enable_shared_from_this<Session<Stream>> {
 public:
  static constexpr bool kTls = !std::is_same_v<Stream, beast::tcp_stream>;

  Session(HttpServer::Impl& server, Stream stream, std::string peer)
      : server_(server), stream_(std::move(stream)), peer_(std::move(peer)), timer_(stream_.get_executor()) {}
  ~Session() {
    if (stream_user_) server_.budget.closeStream(*stream_user_);
    server_.budget.closeConnection(peer_);
  }
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  void start() {
    if constexpr (kTls) {
      // A client that never finishes its handshake is a slow client like any other.
      lowest().expires_after(server_.options.timeouts.header);
      stream_.async_handshake(ssl::stream_base::server, [self = this->shared_from_this()](beast::error_code ec) {
        if (ec) {
          spdlog::debug("TLS handshake with {} failed: {}", self->peer_, ec.message());
          return;
        }
        self->readHeader();
      });
    } else {
      readHeader();
    }
  }

 private:
  beast::tcp_stream& lowest() { return beast::get_lowest_layer(stream_); }

  void readHeader() {
    parser_.emplace();
    parser_->header_limit(kHeaderLimit);
    // Beast would refuse a large Content-Length with the headers; Api answers that (413) instead.
    parser_->body_limit(std::numeric_limits<std::uint64_t>::max());
    // The whole request line and headers within the timeout, not one byte per timeout: a client
    // that sends a header line every few seconds loses its connection, not an operator's turn.
    lowest().expires_after(first_ ? server_.options.timeouts.header : server_.options.timeouts.idle);
    first_ = false;
    http::async_read_header(
        stream_, buffer_, *parser_,
        [self = this->shared_from_this()](beast::error_code ec, std::size_t) { self->onHeader(ec); });
  }

  void onHeader(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout || ec == net::error::operation_aborted ||
        ec == net::error::eof || ec == net::error::connection_reset || ec == ssl::error::stream_truncated)
      return close();
    if (ec) return respond(errorAnswer(400, "malformed request: " + ec.message()), false, false);
    request_ = copy(parser_->get());
    if (!request_) return respond(errorAnswer(400, "the path has a '%' not followed by two hex digits"), false, false);
    const bool head = request_->method == "HEAD";
    auto decision = server_.api.admit(*request_);
    if (auto* refused = std::get_if<Answer>(&decision)) {
      if (!refused->security_event.empty())
        net::post(server_.pool,
                  [&service = server_.service, text = refused->security_event] { service.securityEvent(text); });
      return respond(std::move(*refused), head, bodyless());
    }
    admitted_ = std::get<Admitted>(std::move(decision));
    const RouteKind kind = admitted_.route.kind;
    if (kind == RouteKind::Live) return startLive();
    if (!HttpServer::Impl::blocks(kind)) return respondOrFail(head, [&] { return server_.now(admitted_); });
    if (request_->method != "POST") return runBlocking(head, bodyless(), std::string());
    parser_->body_limit(server_.api.maxBody());
    lowest().expires_after(server_.options.timeouts.body);
    http::async_read(stream_, buffer_, *parser_, [self = this->shared_from_this()](beast::error_code e, std::size_t) {
      if (e) {
        if (e == beast::error::timeout || e == net::error::eof || e == http::error::partial_message)
          return self->close();
        return self->respond(errorAnswer(400, "the body could not be read: " + e.message()), false, false);
      }
      self->runBlocking(false, true, std::move(self->parser_->get().body()));
    });
  }

  /// The request as Api sees it; nullopt for a path that cannot be decoded.
  std::optional<HttpRequest> copy(const http::request<http::string_body>& req) const {
    HttpRequest r;
    r.method = std::string(req.method_string());
    const std::string_view target(req.target().data(), req.target().size());
    const auto q = target.find('?');
    bool malformed = false;
    r.path = percentDecoded(target.substr(0, q), false, &malformed);
    if (malformed) return std::nullopt;
    if (q != std::string_view::npos) r.query = std::string(target.substr(q + 1));
    auto field = [&](http::field f) { return std::string(req[f]); };
    r.host = field(http::field::host);
    r.origin = field(http::field::origin);
    r.sec_fetch_site = std::string(req["Sec-Fetch-Site"]);
    r.content_type = field(http::field::content_type);
    r.authorization = field(http::field::authorization);
    const auto length = parser_->content_length();
    r.content_length = length ? static_cast<long long>(*length) : -1;
    r.tls = kTls;
    r.peer = peer_;
    r.received = std::chrono::steady_clock::now();
    return r;
  }

  /// No body follows the headers (or it was read): the connection may carry the next request.
  bool bodyless() const { return !parser_->chunked() && parser_->content_length().value_or(0) == 0; }

  template <class F>
  void respondOrFail(bool head, F&& answer) {
    try {
      const bool keep = bodyless();
      respond(answer(), head, keep);
    } catch (const std::exception& e) {
      // Never let one request take the server down; say what went wrong.
      spdlog::error("request failed: {}", e.what());
      respond(errorAnswer(500, std::string("internal error: ") + e.what()), false, false);
    }
  }

  void runBlocking(bool head, bool keep, std::string body) {
    net::post(server_.pool, [self = this->shared_from_this(), head, keep, body = std::move(body)]() {
      Answer a;
      try {
        a = self->server_.blocking(*self->request_, self->admitted_, body);
      } catch (const std::exception& e) {
        spdlog::error("request failed: {}", e.what());
        a = errorAnswer(500, std::string("internal error: ") + e.what());
      }
      net::post(self->stream_.get_executor(),
                [self, head, keep, a = std::move(a)]() mutable { self->respond(std::move(a), head, keep); });
    });
  }

  void respond(Answer a, bool head, bool may_keep_alive) {
    // An error other than 401/404 ends the connection: the client may be confused or hostile.
    const bool keep = may_keep_alive && parser_ && parser_->is_header_done() && parser_->get().keep_alive() &&
                      (a.status < 400 || a.status == 401 || a.status == 404) && !server_.stopping.load();
    out_ = responseHead(a, kTls, keep);
    if (!head) out_ += a.body;
    lowest().expires_after(server_.options.timeouts.write);
    net::async_write(stream_, net::buffer(out_),
                     [self = this->shared_from_this(), keep](beast::error_code ec, std::size_t) {
                       if (ec) return;
                       if (keep) return self->readHeader();
                       self->close();
                     });
  }

  void startLive() {
    const auto q = Api::parseLiveQuery(request_->query);
    if (const auto* a = std::get_if<Answer>(&q)) return respond(*a, false, false);
    if (auto refusal = server_.budget.openStream(admitted_.user->name))
      return respond(errorAnswer(refusal->status, refusal->message), false, false);
    stream_user_ = admitted_.user->name;
    after_ = std::get<uint64_t>(q);
    generation_ = server_.service.trend(admitted_.route.loop, 0.0).value("generation", uint64_t{0});
    quiet_since_ = std::chrono::steady_clock::now();
    // Server-sent events: one "data:" line of JSON columns per batch of new samples.
    out_ = std::string("HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\n") +
           kSecurityHeaders + "Connection: close\r\n\r\n: cstr-hmi live " + admitted_.route.loop + "\n\n";
    writeLive();
  }

  void writeLive() {
    lowest().expires_after(server_.options.timeouts.write);
    net::async_write(stream_, net::buffer(out_), [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
      if (!ec) self->waitLive();  // else the client left: the session ends, its stream is freed
    });
  }

  void waitLive() {
    timer_.expires_after(kLivePoll);
    timer_.async_wait([self = this->shared_from_this()](beast::error_code ec) {
      if (ec || self->server_.stopping.load()) return;
      const auto batch = self->server_.service.live(self->admitted_.route.loop, self->after_, self->generation_,
                                                    std::chrono::milliseconds(0));
      const auto now = std::chrono::steady_clock::now();
      if (batch) {
        self->out_ = "data: " + batch->dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n";
      } else if (now - self->quiet_since_ > kLiveKeepAlive) {
        self->out_ = ": keep-alive\n\n";
      } else {
        return self->waitLive();
      }
      self->quiet_since_ = now;
      self->writeLive();
    });
  }

  void close() {
    beast::error_code ec;
    if constexpr (kTls) {
      lowest().expires_after(std::chrono::seconds(1));
      stream_.async_shutdown([self = this->shared_from_this()](beast::error_code) {});
    } else {
      lowest().socket().shutdown(tcp::socket::shutdown_send, ec);
    }
  }

  HttpServer::Impl& server_;
  Stream stream_;
  std::string peer_;
  net::steady_timer timer_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::optional<HttpRequest> request_;
  Admitted admitted_;
  std::string out_;
  bool first_ = true;
  std::optional<std::string> stream_user_;  // holds one of the budget's live streams
  uint64_t after_ = 0;
  uint64_t generation_ = 0;
  std::chrono::steady_clock::time_point quiet_since_{};
};

}  // namespace

HttpServer::Impl::Impl(const Api& api_, HmiService& service_, HttpOptions options_)
    : budget(options_.limits),
      api(api_),
      service(service_),
      options(std::move(options_)),
      pool(static_cast<std::size_t>(options.blocking_threads)) {
  if (options.tls) tls.emplace(makeTlsContext(*options.tls));
  const std::string where = "--listen = " + options.address + ":" + std::to_string(options.port);
  beast::error_code ec;
  std::string bare = options.address;
  if (bare.size() > 2 && bare.front() == '[') bare = bare.substr(1, bare.size() - 2);
  const auto address = net::ip::make_address(bare, ec);
  if (ec) throw ParameterError(where + ": not an address: " + ec.message());
  const tcp::endpoint endpoint(address, static_cast<unsigned short>(options.port));
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (!ec) acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec) throw ParameterError(where + ": cannot serve there: " + ec.message());
  port = acceptor.local_endpoint().port();
  accept();
  for (int i = 0; i < options.io_threads; ++i) threads.emplace_back([this] { io.run(); });
}

HttpServer::Impl::~Impl() {
  stopping = true;
  net::post(io, [this] {
    beast::error_code ec;
    acceptor.close(ec);
  });
  io.stop();
  for (auto& t : threads) t.join();
  pool.join();
}

void HttpServer::Impl::accept() {
  acceptor.async_accept(net::make_strand(io), [this](beast::error_code ec, tcp::socket socket) {
    if (ec == net::error::operation_aborted || stopping.load()) return;
    if (ec) {
      // Out of file descriptors, say: try again shortly rather than spin.
      spdlog::warn("accept failed: {}", ec.message());
      accept_retry.expires_after(std::chrono::milliseconds(100));
      accept_retry.async_wait([this](beast::error_code e) {
        if (!e) accept();
      });
      return;
    }
    const auto remote = socket.remote_endpoint(ec);
    const std::string peer = ec ? std::string("?") : remote.address().to_string();
    if (!ec && budget.openConnection(peer)) {
      socket.set_option(tcp::no_delay(true), ec);
      if (tls) {
        std::make_shared<Session<beast::ssl_stream<beast::tcp_stream>>>(
            *this, beast::ssl_stream<beast::tcp_stream>(beast::tcp_stream(std::move(socket)), *tls), peer)
            ->start();
      } else {
        std::make_shared<Session<beast::tcp_stream>>(*this, beast::tcp_stream(std::move(socket)), peer)->start();
      }
    } else {
      spdlog::debug("connection from {} refused: at the cap of {} per address or {} in total", peer,
                    budget.limits().connections_per_address, budget.limits().connections_total);
      socket.close(ec);
    }
    accept();
  });
}

Answer HttpServer::Impl::now(const Admitted& admitted) {
  const Route& route = admitted.route;
  switch (route.kind) {
    case RouteKind::File: {
      Answer a;
      a.body = readFile(options.web_root + "/" + route.file);
      a.content_type = route.content_type;
      return a;
    }
    case RouteKind::Loops: {
      auto body = service.loops();
      body["user"] = {{"name", admitted.user->name}, {"role", roleName(admitted.user->role)}};
      return jsonAnswer(200, body);
    }
    default: {
      const auto res = service.cached(route.loop, route.kind == RouteKind::Status   ? "status"
                                                  : route.kind == RouteKind::Alarms ? "alarms"
                                                                                    : "events");
      return jsonAnswer(res.status, res.body);
    }
  }
}

Answer HttpServer::Impl::blocking(const HttpRequest& r, const Admitted& admitted, const std::string& body) {
  const Route& route = admitted.route;
  if (route.kind == RouteKind::Trend) {
    const auto q = Api::parseTrendQuery(r.query);
    if (const auto* a = std::get_if<Answer>(&q)) return *a;
    return jsonAnswer(200, service.trend(route.loop, std::get<double>(q)));
  }
  if (route.kind == RouteKind::History) {
    if (options.history == nullptr)
      return errorAnswer(404, "no historian database: start cstr-hmi with --historian-db FILE for the review view");
    const auto q = parseHistoryQuery(r.query);
    if (const auto* a = std::get_if<Answer>(&q)) return *a;
    auto res = options.history->read(route.loop, std::get<HistoryQuery>(q));
    if (auto* a = std::get_if<Answer>(&res)) return *a;
    return jsonAnswer(200, std::get<nlohmann::json>(res));
  }
  const auto action = Api::parseAction(route, body);
  if (const auto* e = std::get_if<Answer>(&action)) return *e;
  const auto res = service.act(route.loop, *admitted.user, route.kind, std::get<SupervisorRequest>(action));
  spdlog::info("{} {} by {} from {}: {}", r.method, r.path, admitted.user->name, r.peer, res.status);
  return jsonAnswer(res.status, res.body);
}

HttpServer::HttpServer(const Api& api, HmiService& service, HttpOptions options)
    : impl_(std::make_unique<Impl>(api, service, std::move(options))) {}

HttpServer::~HttpServer() {
  impl_->service.stop();
  impl_.reset();
}

int HttpServer::port() const noexcept { return impl_->port; }

std::string HttpServer::url() const {
  return std::string(impl_->tls ? "https://" : "http://") + impl_->options.address + ":" + std::to_string(impl_->port) +
         "/";
}

}  // namespace cstr::hmi
