// The HTTP decisions of cstr-hmi (services/hmi/api.*, users.*, trend.*), without civetweb or DDS.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "api.hpp"
#include "cstr/validation.hpp"
#include "trend.hpp"
#include "users.hpp"

namespace cstr::hmi {
namespace {

UserTable users() {
  return UserTable::parse("# name role sha256\n\nalice operator " + sha256Hex("op-token") + "\nbob viewer " +
                              sha256Hex("view-token") + "\n",
                          "users.txt");
}

Api api() {
  Policy p;
  p.allowed_hosts = {"127.0.0.1", "localhost"};
  return Api(users(), {"R1", "R2"}, p);
}

HttpRequest get(const std::string& path, const std::string& token = "op-token") {
  HttpRequest r;
  r.method = "GET";
  r.path = path;
  r.host = "127.0.0.1:8080";
  if (!token.empty()) r.authorization = "Bearer " + token;
  return r;
}

HttpRequest post(const std::string& path, std::size_t length = 20, const std::string& token = "op-token") {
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
  EXPECT_EQ(t.size(), 2U);
  ASSERT_TRUE(t.authenticate("op-token"));
  EXPECT_EQ(t.authenticate("op-token")->name, "alice");
  EXPECT_EQ(t.authenticate("op-token")->role, Role::Operator);
  EXPECT_EQ(t.authenticate("view-token")->role, Role::Viewer);
  EXPECT_FALSE(t.authenticate("op-token "));
  EXPECT_FALSE(t.authenticate(""));
  EXPECT_FALSE(t.authenticate(sha256Hex("op-token")));  // the digest is not the token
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
  EXPECT_EQ(refused("carol admin " + d), "u.txt line 1: role = 'admin' is unknown; allowed: viewer, operator");
  EXPECT_NE(refused("\ncarol viewer 1234").find("u.txt line 2: sha256 = '1234' is not a SHA-256 digest; allowed: 64 hex"),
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
  const std::vector<std::string> tricks{"/../etc/passwd", "/api/v1/loops/../../x", "/api//v1/loops", "/./index.html",
                              "/api/v1/loops/R1\\..", std::string("/api/v1/loops/R1\x01"), "relative"};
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
  EXPECT_EQ(status(a.admit(get("/api/v1/loops", "view-token"))), 200);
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
  const auto d = api().admit(post("/api/v1/loops/R1/swap", 20, "view-token"));
  EXPECT_EQ(status(d), 403);
  EXPECT_EQ(error(d), "user 'bob' is a viewer; only an operator may change the loop");
}

TEST(HmiApi, CrossOriginAndForeignHostAreRefused) {
  const auto a = api();
  auto r = post("/api/v1/loops/R1/swap");
  r.origin = "http://evil.example";
  EXPECT_EQ(status(a.admit(r)), 403);
  EXPECT_EQ(error(a.admit(r)), "cross-origin request from 'http://evil.example' refused; allowed: http://127.0.0.1:8080");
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
  EXPECT_EQ(s.command, "swap");
  EXPECT_EQ(s.args, std::vector<std::string>{"hybrid"});
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Setpoint), R"({"c_b": 1.2})"));
  EXPECT_EQ(s.command, "setpoint");
  EXPECT_DOUBLE_EQ(std::stod(s.args.at(0)), 1.2);
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Disturbance), R"({"c_af": 11})"));
  EXPECT_EQ(s.command, "disturb");
  EXPECT_EQ(s.args, std::vector<std::string>{"caf=11"});
  s = std::get<SupervisorRequest>(Api::parseAction(route(RouteKind::Ack), ""));
  EXPECT_EQ(s.command, "ack");
  EXPECT_EQ(s.args, std::vector<std::string>{"3"});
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
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({})"), "field 'c_b' is missing; allowed: a number in [0, reachable] mol/L");
  EXPECT_EQ(actionError(RouteKind::Setpoint, R"({"c_b": 1, "cb": 2})"), "field 'cb' is unknown; allowed: c_b");
  EXPECT_EQ(actionError(RouteKind::Disturbance, R"({"c_af": 101})"),
            "field 'c_af' = 101 is out of range; allowed: [0, 100] mol/L");
  EXPECT_EQ(actionError(RouteKind::Swap, R"({"controller": 5})"),
            "field 'controller' = 5 is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_', '.'");
  EXPECT_EQ(actionError(RouteKind::Swap, R"({"controller": "../x"})"),
            "field 'controller' = \"../x\" is invalid; allowed: a controller id of 1..32 letters, digits, '-', '_', '.'");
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
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, 0), 200);
  EXPECT_EQ(Api::statusFor(RouteKind::Setpoint, 1), 422);  // unreachable
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, 1), 409);
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, 2), 400);
  EXPECT_EQ(Api::statusFor(RouteKind::Swap, 3), 504);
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
  for (uint64_t k = 1; k <= 30; ++k) t.add({k, static_cast<int64_t>(k) * 1000000000, 0.0, 0, 1.0 + static_cast<double>(k), 10, 1, 0.5, 0, "pid"});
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

}  // namespace
}  // namespace cstr::hmi
