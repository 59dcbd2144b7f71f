// The HTTP decisions of cstr-hmi (services/hmi/api.*, admission.*, users.*, trend.*, history.*), without sockets or
// DDS.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "api.hpp"
#include "cstr/validation.hpp"
#include "history.hpp"
#include "store/store.hpp"
#include "store/time_window.hpp"
#include "trend.hpp"
#include "users.hpp"

namespace cstr::hmi {
namespace {

// Tokens of at least kMinTokenLength characters, as newToken() makes them.
const std::string kOp = "op-token-0123456789abcdef";
const std::string kView = "view-token-0123456789abcdef";
const std::string kEng = "eng-token-0123456789abcdef";

UserTable users() {
  return UserTable::parse("# name role sha256\n\nalice operator " + sha256Hex(kOp) + "\nbob viewer " +
                              sha256Hex(kView) + "\ncarol engineer " + sha256Hex(kEng) + "\n",
                          "users.txt");
}

Api api() {
  Policy p;
  p.allowed_hosts = {"127.0.0.1", "localhost"};
  return Api(users(), {"R1", "R2"}, p);
}

HttpRequest get(const std::string& path, const std::string& token = kOp) {
  HttpRequest r;
  r.method = "GET";
  r.path = path;
  r.host = "127.0.0.1:8080";
  if (!token.empty()) r.authorization = "Bearer " + token;
  return r;
}

HttpRequest post(const std::string& path, std::size_t length = 20, const std::string& token = kOp) {
  HttpRequest r = get(path, token);
  r.method = "POST";
  r.content_type = "application/json";
  r.content_length = static_cast<long long>(length);
  r.origin = "http://127.0.0.1:8080";
  return r;
}

int status(const std::variant<Admitted, Answer>& d) {
  return std::holds_alternative<Answer>(d) ? std::get<Answer>(d).status : 200;
}
std::string error(const std::variant<Admitted, Answer>& d) {
  return nlohmann::json::parse(std::get<Answer>(d).body).at("error").get<std::string>();
}

TEST(HmiSha256, KnownVector) {
  EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(HmiUsers, AuthenticatesByTokenDigest) {
  const auto t = users();
  EXPECT_EQ(t.size(), 3U);
  ASSERT_TRUE(t.authenticate(kOp));
  EXPECT_EQ(t.authenticate(kOp)->name, "alice");
  EXPECT_EQ(t.authenticate(kOp)->role, Role::Operator);
  EXPECT_EQ(t.authenticate(kView)->role, Role::Viewer);
  EXPECT_EQ(t.authenticate(kEng)->role, Role::Engineer);
  EXPECT_FALSE(t.authenticate(kOp + " "));
  EXPECT_FALSE(t.authenticate(""));
  EXPECT_FALSE(t.authenticate(sha256Hex(kOp)));  // the digest is not the token
  // A short token is refused even when listed: its digest could be found by trying.
  const auto weak = UserTable::parse("dave operator " + sha256Hex("abc") + "\n", "u.txt");
  EXPECT_FALSE(weak.authenticate("abc"));
}

TEST(HmiUsers, NewTokensAreLongAndDistinct) {
  const auto a = newToken();
  const auto b = newToken();
  EXPECT_EQ(a.size(), 32U);  // 192 bits
  EXPECT_GE(a.size(), kMinTokenLength);
  EXPECT_NE(a, b);
  EXPECT_EQ(a.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"), std::string::npos);
}

TEST(HmiUsers, BadLinesNameLineFieldAndRange) {
  const std::string d = sha256Hex("x");
  auto refused = [](const std::string& text) {
    try {
      UserTable::parse(text, "u.txt");
    } catch (const ParameterError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(refused("carol admin " + d),
            "u.txt line 1: role = 'admin' is unknown; allowed: viewer, operator, engineer");
  EXPECT_NE(
      refused("\ncarol viewer 1234").find("u.txt line 2: sha256 = '1234' is not a SHA-256 digest; allowed: 64 hex"),
      std::string::npos);
  EXPECT_NE(refused("c/d viewer " + d).find("name = 'c/d' is invalid"), std::string::npos);
  EXPECT_NE(refused("a viewer " + d + "\na operator " + sha256Hex("y")).find("listed twice"), std::string::npos);
  EXPECT_NE(refused("a viewer " + d + " extra").find("'extra' after the digest"), std::string::npos);
}

TEST(HmiApi, FilesNeedNoTokenAndComeFromAFixedList) {
  const auto a = api();
  const auto d = a.admit(get("/", ""));
  ASSERT_EQ(status(d), 200);
  EXPECT_EQ(std::get<Admitted>(d).route.file, "index.html");
  EXPECT_EQ(std::get<Admitted>(d).route.kind, RouteKind::File);
  EXPECT_EQ(std::get<Admitted>(d).route.file, "index.html");
  EXPECT_EQ(status(a.admit(get("/vendor/uPlot.iife.min.js", ""))), 200);
  EXPECT_EQ(status(a.admit(get("/package.json", ""))), 404);
  EXPECT_EQ(status(a.admit(get("/node_modules/uplot/package.json", ""))), 404);
}

TEST(HmiApi, PathTricksAre400) {
  const auto a = api();
  const std::vector<std::string> tricks{"/../etc/passwd", "/api/v1/loops/../../x", "/api//v1/loops",
                                        "/./index.html",  "/api/v1/loops/R1\\..",  std::string("/api/v1/loops/R1\x01"),
                                        "relative"};
  for (const auto& p : tricks) EXPECT_EQ(status(a.admit(get(p))), 400) << p;
  EXPECT_EQ(status(a.admit(get("/" + std::string(300, 'a')))), 400);
}

TEST(HmiApi, TokenIsRequiredOnTheApi) {
  const auto a = api();
  const auto none = a.admit(get("/api/v1/loops", ""));
  EXPECT_EQ(status(none), 401);
  EXPECT_TRUE(std::get<Answer>(none).www_authenticate);
  EXPECT_EQ(status(a.admit(get("/api/v1/loops", "wrong"))), 401);
  auto basic = get("/api/v1/loops", "");
  basic.authorization = "Basic YWxpY2U6eA==";
  EXPECT_EQ(status(a.admit(basic)), 401);
  EXPECT_EQ(status(a.admit(get("/api/v1/loops", kView))), 200);
  // An unknown loop is only named to a user.
  EXPECT_EQ(status(a.admit(get("/api/v1/loops/R9", ""))), 401);
  const auto unknown = a.admit(get("/api/v1/loops/R9"));
  EXPECT_EQ(status(unknown), 404);
  EXPECT_EQ(error(unknown), "loop 'R9' is unknown; known: R1, R2");
}

TEST(HmiApi, RoutesOfALoop) {
  const auto a = api();
  auto kind = [&](const HttpRequest& r) { return std::get<Admitted>(a.admit(r)).route.kind; };
  EXPECT_EQ(kind(get("/api/v1/loops")), RouteKind::Loops);
  EXPECT_EQ(kind(get("/api/v1/loops/R2")), RouteKind::Status);
  EXPECT_EQ(kind(get("/api/v1/loops/R1/trend")), RouteKind::Trend);
  EXPECT_EQ(kind(get("/api/v1/loops/R1/live")), RouteKind::Live);
  EXPECT_EQ(kind(get("/api/v1/loops/R1/history")), RouteKind::History);
  EXPECT_EQ(kind(get("/api/v1/loops/R1/alarms")), RouteKind::Alarms);
  EXPECT_EQ(kind(get("/api/v1/loops/R1/events")), RouteKind::Events);
  EXPECT_EQ(kind(post("/api/v1/loops/R1/swap")), RouteKind::Swap);
  EXPECT_EQ(kind(post("/api/v1/loops/R1/setpoint")), RouteKind::Setpoint);
  EXPECT_EQ(kind(post("/api/v1/loops/R1/disturbance")), RouteKind::Disturbance);
  const auto ack = a.admit(post("/api/v1/loops/R1/alarms/7/ack"));
  EXPECT_EQ(std::get<Admitted>(ack).route.alarm, "7");
  EXPECT_EQ(status(a.admit(post("/api/v1/loops/R1/alarms/a$b/ack"))), 400);
  EXPECT_EQ(status(a.admit(get("/api/v1/loops/R1/nothing"))), 404);
  EXPECT_EQ(status(a.admit(get("/api/v1/loops/R1/swap"))), 405);
  EXPECT_EQ(status(a.admit(post("/api/v1/loops/R1/trend"))), 405);
}

TEST(HmiApi, ViewerMayNotPost) {
  const auto d = api().admit(post("/api/v1/loops/R1/swap", 20, kView));
  EXPECT_EQ(status(d), 403);
  EXPECT_EQ(error(d), "user 'bob' is a viewer; only an operator may change the loop");
}

TEST(HmiApi, OnlyAnEngineerMayTune) {
  const auto a = api();
  const auto op = a.admit(post("/api/v1/loops/R1/tune"));
  EXPECT_EQ(status(op), 403);
  EXPECT_EQ(error(op), "user 'alice' is an operator; only an engineer may tune the loop");
  EXPECT_EQ(error(a.admit(post("/api/v1/loops/R1/tune", 20, kView))),
            "user 'bob' is a viewer; only an engineer may tune the loop");
  const auto eng = a.admit(post("/api/v1/loops/R1/tune", 20, kEng));
  ASSERT_EQ(status(eng), 200);
  EXPECT_EQ(std::get<Admitted>(eng).route.kind, RouteKind::Tune);
  EXPECT_EQ(std::get<Admitted>(eng).user->role, Role::Engineer);
  // An engineer also operates.
  EXPECT_EQ(status(a.admit(post("/api/v1/loops/R1/swap", 20, kEng))), 200);
  EXPECT_EQ(status(a.admit(get("/api/v1/loops/R1/tune", kEng))), 405);
}

TEST(HmiApi, FailedLoginsFromOneAddressAreThrottled) {
  const auto a = api();
  const auto t0 = std::chrono::steady_clock::time_point{} + std::chrono::hours(1);
  auto attempt = [&](const std::string& token, const std::string& peer, std::chrono::seconds at) {
    auto r = get("/api/v1/loops", token);
    r.peer = peer;
    r.received = t0 + at;
    return a.admit(r);
  };
  for (int i = 0; i < 4; ++i) {
    const auto d = attempt("wrong-token-0123456789abcdef", "10.0.0.9", std::chrono::seconds(i));
    EXPECT_EQ(status(d), 401);
    EXPECT_TRUE(std::get<Answer>(d).security_event.empty());
  }
  // The fifth failure in a minute blocks the address, and says so once.
  const auto fifth = attempt("wrong-token-0123456789abcdef", "10.0.0.9", std::chrono::seconds(4));
  EXPECT_EQ(status(fifth), 401);
  EXPECT_NE(std::get<Answer>(fifth).security_event.find("failed logins from 10.0.0.9 reached 5"), std::string::npos);
  // Then even the right token gets 429, and learns nothing; another address is not affected.
  const auto blocked = attempt(kOp, "10.0.0.9", std::chrono::seconds(10));
  EXPECT_EQ(status(blocked), 429);
  EXPECT_EQ(std::get<Answer>(blocked).retry_after_s, 50);
  EXPECT_EQ(error(blocked), "too many failed logins from 10.0.0.9; allowed: 5 per minute; try again in 50 s");
  EXPECT_EQ(status(attempt(kOp, "10.0.0.10", std::chrono::seconds(10))), 200);
  // A request without a token is a page that has not asked yet, not a try.
  for (int i = 0; i < 10; ++i) EXPECT_EQ(status(attempt("", "10.0.0.11", std::chrono::seconds(i))), 401);
  EXPECT_EQ(status(attempt(kOp, "10.0.0.11", std::chrono::seconds(11))), 200);
  // When the oldest failure leaves the window, the address may try again.
  EXPECT_EQ(status(attempt(kOp, "10.0.0.9", std::chrono::seconds(60))), 200);
}

TEST(HmiAdmission, ConnectionsPerAddressAndInTotal) {
  AdmissionLimits l;
  l.connections_per_address = 2;
  l.connections_total = 3;
  ConnectionBudget b(l);
  EXPECT_TRUE(b.openConnection("a"));
  EXPECT_TRUE(b.openConnection("a"));
  EXPECT_FALSE(b.openConnection("a"));
  EXPECT_TRUE(b.openConnection("b"));
  EXPECT_FALSE(b.openConnection("c"));  // the total
  EXPECT_EQ(b.connections(), 3U);
  b.closeConnection("a");
  EXPECT_TRUE(b.openConnection("c"));
  b.closeConnection("nobody");  // not held: nothing changes
  EXPECT_EQ(b.connections(), 3U);
}

TEST(HmiAdmission, LiveStreamsPerUserAndInTotal) {
  AdmissionLimits l;
  l.streams_per_user = 2;
  l.streams_total = 3;
  ConnectionBudget b(l);
  EXPECT_FALSE(b.openStream("bob"));
  EXPECT_FALSE(b.openStream("bob"));
  const auto third = b.openStream("bob");
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 429);
  EXPECT_EQ(third->message, "user 'bob' has 2 live views open; allowed: at most 2 per user (close one)");
  EXPECT_FALSE(b.openStream("alice"));
  const auto full = b.openStream("carol");
  ASSERT_TRUE(full);
  EXPECT_EQ(full->status, 503);
  b.closeStream("bob");
  EXPECT_FALSE(b.openStream("carol"));
  EXPECT_EQ(b.streams(), 3U);
}

TEST(HmiApi, PercentDecodingOfPathsAndQueries) {
  bool bad = true;
  EXPECT_EQ(percentDecoded("/a%2e%2E/b+c", false, &bad), "/a../b+c");  // a path: '+' is a plus
  EXPECT_FALSE(bad);
  EXPECT_EQ(percentDecoded("%2B10+s", true), "+10 s");  // a query's form encoding
  EXPECT_EQ(percentDecoded("x%2", false, &bad), "x%2");
  EXPECT_TRUE(bad);
  EXPECT_EQ(percentDecoded("%zz%41", true, &bad), "%zzA");
  EXPECT_TRUE(bad);
}

TEST(HmiApi, ListenLoopback) {
  EXPECT_TRUE(parseListen("127.0.0.1:8080").loopback());
  EXPECT_TRUE(parseListen("127.0.0.5:0").loopback());
  EXPECT_TRUE(parseListen("[::1]:8080").loopback());
  EXPECT_FALSE(parseListen("0.0.0.0:8443").loopback());
  EXPECT_FALSE(parseListen("192.168.1.4:8443").loopback());
}

TEST(HmiApi, CrossOriginAndForeignHostAreRefused) {
  const auto a = api();
  auto r = post("/api/v1/loops/R1/swap");
  r.origin = "http://evil.example";
  EXPECT_EQ(status(a.admit(r)), 403);
  EXPECT_EQ(error(a.admit(r)),
            "cross-origin request from 'http://evil.example' refused; allowed: http://127.0.0.1:8080");
  r = get("/api/v1/loops");
  r.origin = "http://127.0.0.1:9999";  // another port is another origin
  EXPECT_EQ(status(a.admit(r)), 403);
  r = get("/api/v1/loops");
  r.sec_fetch_site = "cross-site";
  EXPECT_EQ(status(a.admit(r)), 403);
  r = get("/api/v1/loops");
  r.host = "rebound.example:8080";  // DNS rebinding
  EXPECT_EQ(status(a.admit(r)), 403);
  r.host = "localhost:8080";
  EXPECT_EQ(status(a.admit(r)), 200);
}

TEST(HmiApi, PostNeedsJsonTypeAndABoundedLength) {
  const auto a = api();
  auto r = post("/api/v1/loops/R1/setpoint");
  r.content_type = "text/plain";
  EXPECT_EQ(status(a.admit(r)), 415);
  r.content_type = "application/x-www-form-urlencoded";
  EXPECT_EQ(status(a.admit(r)), 415);
  r.content_type = "application/json; charset=utf-8";
  EXPECT_EQ(status(a.admit(r)), 200);
  r.content_length = -1;
  EXPECT_EQ(status(a.admit(r)), 411);
  r.content_length = 1 << 20;
  EXPECT_EQ(status(a.admit(r)), 413);
  EXPECT_EQ(error(a.admit(r)), "body of 1048576 bytes is too large; allowed: 0..4096 bytes");
}

Route route(RouteKind k) {
  Route r;
  r.kind = k;
  r.loop = "R1";
  r.alarm = "3";
  return r;
}
std::string actionError(RouteKind k, const std::string& body) {
  const auto v = Api::parseAction(route(k), body);
  if (!std::holds_alternative<Answer>(v)) return "accepted";
  EXPECT_EQ(std::get<Answer>(v).status, 400);
  return nlohmann::json::parse(std::get<Answer>(v).body).at("error").get<std::string>();
}

TEST(HmiApi, ActionBodiesBecomeSupervisorRequests) {
  auto s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Swap), R"({"controller": "hybrid"})"));
  ASSERT_EQ(s.args._d(), cstr::msg::REQUEST_SWAP);
  EXPECT_EQ(s.args.swap().controller(), "hybrid");
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Setpoint), R"({"c_b": 1.2})"));
  ASSERT_EQ(s.args._d(), cstr::msg::REQUEST_SETPOINT);
  EXPECT_DOUBLE_EQ(s.args.setpoint().value(), 1.2);
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Disturbance), R"({"c_af": 11})"));
  ASSERT_EQ(s.args._d(), cstr::msg::REQUEST_DISTURB);
  EXPECT_DOUBLE_EQ(s.args.disturb().c_af(), 11.0);
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Ack), ""));
  ASSERT_EQ(s.args._d(), cstr::msg::REQUEST_ACK);
  EXPECT_EQ(s.args.ack().alarm(), "3");
}

TEST(HmiApi, TuneBodiesAreCstrctlsTuneRequest) {
  auto s = std::get<SupervisorRequest>(Api::parseAction(
      route(RouteKind::Tune), R"({"controller": "hybrid", "parameters": {"phi": 0.5, "switching": "sat"}})"));
  ASSERT_EQ(s.args._d(), cstr::msg::REQUEST_TUNE);
  EXPECT_EQ(s.args.tune().controller(), "hybrid");
  ASSERT_EQ(s.args.tune().parameters().size(), 2U);
  EXPECT_EQ(s.args.tune().parameters()[0].name(), "phi");
  EXPECT_DOUBLE_EQ(s.args.tune().parameters()[0].value(), 0.5);
  EXPECT_EQ(s.args.tune().parameters()[1].text(), "sat");
  EXPECT_FALSE(s.args.tune().force());
  EXPECT_EQ(s.summary, "tune hybrid phi=0.5 switching=sat");
  s = std::get<SupervisorRequest>(
      Api::parseAction(route(RouteKind::Tune), R"({"controller": "pid", "parameters": {"kc": 2}, "force": true})"));
  EXPECT_TRUE(s.args.tune().force());
  EXPECT_EQ(s.summary, "tune pid kc=2 (forced)");

  EXPECT_EQ(actionError(RouteKind::Tune, R"({"parameters": {"kc": 2}})"),
            "field 'controller' is missing; allowed: a controller id");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid"})"),
            "field 'parameters' is missing; allowed: an object of 1..63 name: number or word");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid", "parameters": {}})"),
            "field 'parameters' is invalid; allowed: an object of 1..63 name: number or word");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid", "parameters": {"kc": true}})"),
            "parameter 'kc' = true is invalid; allowed: a finite number, or a word of letters, digits, '-', '_'");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid", "parameters": {"k c": 1}})"),
            "parameter 'k c' is invalid; allowed: 1..32 letters, digits, '-', '_'");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid", "parameters": {"kc": 1}, "force": 1})"),
            "field 'force' = 1 is invalid; allowed: true or false");
  EXPECT_EQ(actionError(RouteKind::Tune, R"({"controller": "pid", "parameters": {"kc": 1}, "forse": true})"),
            "field 'forse' is unknown; allowed: controller, parameters, force");
}

TEST(HmiApi, BadBodiesNameTheFieldAndTheRange) {
  EXPECT_EQ(actionError(RouteKind::Setpoint, "{\"c_b\": "), "body is not JSON (byte 9); allowed: a JSON object");
  EXPECT_EQ(actionError(RouteKind::Setpoint, "[1]"), "body is a JSON array; allowed: a JSON object");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": "1.2"})"),
            "field 'c_b' = \"1.2\" is not a number; allowed: a number in [0, reachable] mol/L");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": true})"),
            "field 'c_b' = true is not a number; allowed: a number in [0, reachable] mol/L");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": NaN})"), "body is not JSON (byte 9); allowed: a JSON object");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": 1e999})"),
            "body has a number beyond the range of a double; allowed: finite numbers");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": -1})"),
            "field 'c_b' = -1 is out of range; allowed: >= 0 mol/L (and reachable)");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({})"),
            "field 'c_b' is missing; allowed: a number in [0, reachable] mol/L");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": 1, "cb": 2})"), "field 'cb' is unknown; allowed: c_b");
  EXPECT_EQ(actionError(RouteKind::Disturbance, R"({"c_af": 101})"),
            "field 'c_af' = 101 is out of range; allowed: [0, 100] mol/L");
  EXPECT_EQ(actionError(RouteKind::Swap, R"({"controller": 5})"),
            "field 'controller' = 5 is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_'");
  EXPECT_EQ(actionError(RouteKind::Swap, R"({"controller": "../x"})"),
            "field 'controller' = \"../x\" is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_'");
  EXPECT_EQ(actionError(RouteKind::Ack, R"({"why": 1})"), "field 'why' is unknown; allowed: none");
}

TEST(HmiApi, QueriesAreChecked) {
  EXPECT_DOUBLE_EQ(std::get<double>(Api::parseTrendQuery("")), 60.0);
  EXPECT_DOUBLE_EQ(std::get<double>(Api::parseTrendQuery("seconds=600")), 600.0);
  EXPECT_EQ(std::get<Answer>(Api::parseTrendQuery("seconds=0")).status, 400);
  EXPECT_EQ(std::get<Answer>(Api::parseTrendQuery("seconds=nan")).status, 400);
  EXPECT_EQ(std::get<Answer>(Api::parseTrendQuery("seconds=1801")).status, 400);
  EXPECT_EQ(std::get<Answer>(Api::parseTrendQuery("secs=5")).status, 400);
  EXPECT_EQ(std::get<uint64_t>(Api::parseLiveQuery("after=42")), 42U);
  EXPECT_EQ(std::get<Answer>(Api::parseLiveQuery("after=-1")).status, 400);
  EXPECT_EQ(std::get<Answer>(Api::parseLiveQuery("after=99999999999999999999")).status, 400);
}

TEST(HmiApi, ReplyCodesBecomeStatuses) {
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, cstr::msg::REPLY_OK), 200);
  EXPECT_EQ(Api::statusFor(RouteKind::Setpoint, cstr::msg::REPLY_REFUSED), 422);  // unreachable
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, cstr::msg::REPLY_REFUSED), 409);
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, cstr::msg::REPLY_BAD_REQUEST), 400);
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, cstr::msg::REPLY_TIMEOUT), 504);
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, static_cast<cstr::msg::ReplyCode>(7)), 502);  // a newer supervisor
}

TEST(HmiApi, ListenAddress) {
  const auto l = parseListen("127.0.0.1:0");
  EXPECT_EQ(l.address, "127.0.0.1");
  EXPECT_EQ(l.port, 0);
  EXPECT_EQ(l.hostNames(), (std::vector<std::string>{"127.0.0.1", "localhost"}));
  EXPECT_TRUE(parseListen("0.0.0.0:80").hostNames().empty());
  EXPECT_EQ(parseListen("[::1]:8080").address, "[::1]");
  EXPECT_THROW(parseListen("localhost:8080"), ParameterError);
  EXPECT_THROW(parseListen("127.0.0.1:65536"), ParameterError);
  EXPECT_THROW(parseListen("127.0.0.1"), ParameterError);
}

TEST(HmiTrend, WindowAfterAndRestart) {
  Trend t(10.0, 1000);
  for (uint64_t k = 1; k <= 30; ++k)
    t.add({k, static_cast<int64_t>(k) * 1000000000, 0.0, 0, 1.0 + static_cast<double>(k), 10, 1, 0.5, 0, "pid"});
  EXPECT_EQ(t.size(), 11U);  // 20 s .. 30 s: the span is 10 s
  EXPECT_EQ(t.window(5.0)["seq"].size(), 6U);
  EXPECT_DOUBLE_EQ(t.window(5.0)["c_b"].back().get<double>(), 31.0);
  uint64_t last = 0;
  const auto a = t.after(27, &last);
  EXPECT_EQ(a["seq"], nlohmann::json({28, 29, 30}));
  EXPECT_EQ(last, 30U);
  t.add({5, 31000000000, 0, 0, 0, 0, 0, 0, 1, ""});  // a restarted plant
  EXPECT_EQ(t.size(), 1U);
  EXPECT_EQ(t.generation(), 1U);
  EXPECT_EQ(t.window(10.0)["mode"], nlohmann::json({"failsafe"}));
}

TEST(HmiTrend, LongWindowsAreThinnedKeepingTheNewestAndModeChanges) {
  Trend t(1800.0, 1000000);
  for (uint64_t k = 1; k <= 10000; ++k)
    t.add({k, static_cast<int64_t>(k) * 10000000, 0, 0, 0, 0, 0, 0, k == 5001 ? 1 : 0, ""});
  const auto w = t.window(1800.0, 1000);
  EXPECT_LE(w["seq"].size(), 1003U);
  EXPECT_GE(w["seq"].size(), 1000U);
  EXPECT_EQ(w["seq"].back(), 10000);
  const auto& seq = w["seq"];
  EXPECT_NE(std::find(seq.begin(), seq.end(), 5001), seq.end());
  EXPECT_NE(std::find(seq.begin(), seq.end(), 5002), seq.end());
}

TEST(HmiHistory, DecimatorKeepsEvenlySpacedSamplesInBoundedMemory) {
  EvenDecimator d(10);
  for (uint64_t k = 1; k <= 1000; ++k) {
    TrendPoint p;
    p.seq = k;
    d.add(p);
  }
  const auto pts = d.points();
  EXPECT_EQ(d.seen(), 1000u);
  ASSERT_LE(pts.size(), 21u);
  ASSERT_GE(pts.size(), 10u);
  EXPECT_EQ(pts.front().seq, 1u);
  EXPECT_EQ(pts.back().seq, 1000u);  // the newest, always
  for (std::size_t i = 1; i + 1 < pts.size(); ++i) EXPECT_EQ(pts[i].seq - pts[i - 1].seq, d.stride());
  EvenDecimator few(10);
  for (uint64_t k = 1; k <= 5; ++k) {
    TrendPoint p;
    p.seq = k;
    few.add(p);
  }
  EXPECT_EQ(few.points().size(), 5u);
  EXPECT_EQ(few.stride(), 1u);
}

TEST(HmiHistory, QueryIsDecodedAndUnknownParametersAre400) {
  const auto q = std::get<HistoryQuery>(parseHistoryQuery("from=%2B1.5&to=2026-12-14T06%3A19%3A00Z"));
  EXPECT_EQ(q.from, "+1.5");
  EXPECT_EQ(q.to, "2026-12-14T06:19:00Z");
  EXPECT_TRUE(std::get<HistoryQuery>(parseHistoryQuery("")).from.empty());
  const auto bad = std::get<Answer>(parseHistoryQuery("from=1&seconds=3"));
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(bad.body.find("allowed: from, to"), std::string::npos);
}

namespace hist = cstr::historian;

/// A historian file with `n` measurements of loop R1 (1 per 10 ms from t0) and 3 of loop R2.
std::string recordFile(int n, int64_t t0) {
  const auto path =
      (std::filesystem::temp_directory_path() / ("cstr-hmi-history-" + std::to_string(getpid()) + ".db")).string();
  std::filesystem::remove(path);
  hist::StoreOptions o;
  o.path = path;
  hist::Store store(o, hist::SessionInfo{});
  const int64_t writer = store.writer("01.0f.00.00", "cstr/measurement", t0);
  auto add = [&](const std::string& loop, int k) {
    const int64_t t = t0 + int64_t{k} * 10'000'000;
    store.row(hist::Table::Measurement)
        .i(store.session())
        .i(t)
        .i(t)
        .i(writer)
        .i(k)
        .t(loop)
        .i(k)
        .r(0.01 * k / 60.0)
        .i(t)
        .r(2.0 + k * 1e-4)
        .r(1.0 + k * 1e-3)
        .r(10.0)
        .r(1.1)
        .r(0.5 + k * 1e-5)
        .t(k < 100 ? "" : "pid")
        .i(k)
        .t(k < 100 ? "STARTING" : "NORMAL")
        .finish();
  };
  for (int k = 1; k <= n; ++k) add("R1", k);
  for (int k = 1; k <= 3; ++k) add("R2", k);
  store.close("test");
  return path;
}

TEST(HmiHistory, ReadsTheLoopsRowsOverAWindowAndThinsThem) {
  const int64_t t0 = 1'765'000'000'000'000'000;  // 2025-12-06
  const auto path = recordFile(2000, t0);
  const History h(path);
  // The whole recording, under the cap: every row, values as stored.
  auto all = std::get<nlohmann::json>(h.read("R1", {}, 5000));
  EXPECT_EQ(all["samples"], 2000);
  ASSERT_EQ(all["t"].size(), 2000u);
  EXPECT_FALSE(all["decimated"].get<bool>());
  EXPECT_EQ(all["seq"][0], 1);
  EXPECT_DOUBLE_EQ(all["c_b"][1499].get<double>(), 1.0 + 1500 * 1e-3);
  EXPECT_DOUBLE_EQ(all["d"][1499].get<double>(), 0.5 + 1500 * 1e-5);
  EXPECT_EQ(all["mode"][0], "starting");
  EXPECT_EQ(all["mode"][1999], "normal");
  EXPECT_EQ(all["applied"][1999], "pid");
  EXPECT_NEAR(all["t"][0].get<double>(), static_cast<double>(t0 + 10'000'000) / 1e9, 1e-6);
  // A window of offsets: +5 s .. -5 s of the 20 s recorded leaves samples 500..1500.
  auto mid = std::get<nlohmann::json>(h.read("R1", {"+4.99", "-5"}, 5000));
  EXPECT_EQ(mid["samples"], 1001);
  EXPECT_EQ(mid["seq"][0], 500);
  EXPECT_EQ(mid["seq"].back(), 1500);
  // ISO instants, the other loop's rows never mixed in.
  EXPECT_EQ(std::get<nlohmann::json>(h.read("R2", {hist::isoUtc(t0), ""}, 5000))["samples"], 3);
  // Over the cap: at most max (+ the newest), evenly spaced, said so.
  auto thin = std::get<nlohmann::json>(h.read("R1", {}, 100));
  EXPECT_EQ(thin["samples"], 2000);
  EXPECT_LE(thin["t"].size(), 101u);
  EXPECT_GE(thin["t"].size(), 50u);
  EXPECT_TRUE(thin["decimated"].get<bool>());
  EXPECT_EQ(thin["seq"].back(), 2000);
  // Bad windows name the field and what is allowed.
  const auto bad_from = std::get<Answer>(h.read("R1", {"yesterday", ""}));
  EXPECT_EQ(bad_from.status, 400);
  EXPECT_NE(bad_from.body.find("from: time 'yesterday' is not understood; allowed:"), std::string::npos);
  const auto bad_to = std::get<Answer>(h.read("R1", {"", "+1e12"}));
  EXPECT_NE(bad_to.body.find("to: time '+1e12'"), std::string::npos);
  const auto reversed = std::get<Answer>(h.read("R1", {"-1", "+1"}));
  EXPECT_EQ(reversed.status, 400);
  EXPECT_NE(reversed.body.find("is after to"), std::string::npos);
  std::filesystem::remove(path);
}

TEST(HmiHistory, ABadPathNamesTheOption) {
  try {
    const History h("/nonexistent/cstr.db");
    FAIL() << "no error";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("--historian-db = '/nonexistent/cstr.db'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cstr::hmi
