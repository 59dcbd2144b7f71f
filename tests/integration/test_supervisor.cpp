// cstr-supervisor and cstrctl against the real plant and controllers over DDS on loopback:
// refusals with their exit codes and messages, status contents, live swaps with bump and
// sample-sequence checks, tuning, failover, and a kill -9 restart of the supervisor.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/requests.hpp"
#include "cstr/dds/topics.hpp"
#include "harness.hpp"

namespace cstr::test {
namespace {

using json = nlohmann::json;
using namespace std::chrono_literals;

/// Every measurement the plant publishes, recorded by a reader of our own: the judge of
/// "the plant never stops" and "no control period without a command".
class MeasurementRecorder {
 public:
  struct Sample {
    uint64_t seq;
    double u_applied;
    std::string applied_controller;
    cstr::msg::PlantMode mode;
    int64_t wall_ns;  // the plant's publication stamp
    double c_b;
    double setpoint;  // the setpoint in force, as the plant integrated with it
  };
  explicit MeasurementRecorder(int domain)
      : participant_(dds::ParticipantOptions{domain, "test-recorder", "", ""}),
        // Deep history: a descheduled recorder thread must not be what loses a sample.
        reader_(participant_, dds::topic::kMeasurement, "measurement_reader", &wake_,
                dds::EndpointQos{.keep_last = 5000,
                                 .limits = dds::ResourceLimits{.max_samples = 20000,
                                                               .max_instances = 4,
                                                               .max_samples_per_instance = 5000,
                                                               .allocated_samples = 100}}),
        thread_([this] { loop(); }) {}
  ~MeasurementRecorder() {
    stop_ = true;
    wake_.notify();
    thread_.join();
  }
  MeasurementRecorder(const MeasurementRecorder&) = delete;
  MeasurementRecorder& operator=(const MeasurementRecorder&) = delete;

  std::vector<Sample> samples() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return samples_;
  }
  std::size_t size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return samples_.size();
  }
  /// The last sample seen, if any.
  std::optional<Sample> last() const {
    std::lock_guard<std::mutex> lock(mutex_);
    if (samples_.empty()) return std::nullopt;
    return samples_.back();
  }

 private:
  void loop() {
    cstr::msg::Measurement m;
    while (!stop_) {
      wake_.waitFor(20ms);
      while (reader_.take(m)) {
        std::lock_guard<std::mutex> lock(mutex_);
        samples_.push_back(
            {m.seq(), m.u_applied(), m.applied_controller(), m.mode(), m.wall_time_ns(), m.c_b(), m.setpoint()});
      }
    }
  }
  dds::Participant participant_;
  dds::Wakeup wake_;
  dds::Reader<cstr::msg::Measurement> reader_;
  mutable std::mutex mutex_;
  std::vector<Sample> samples_;
  std::atomic<bool> stop_{false};
  std::thread thread_;  // last: started after, joined before everything it uses
};

using Samples = std::vector<MeasurementRecorder::Sample>;

/// A run of consecutive samples the plant published in fail-safe (no fresh command).
struct FailSafeEpisode {
  std::size_t first = 0;  // indices into the samples
  std::size_t last = 0;
  bool plant_stalled = false;  // the plant itself published late just before or during it
};

/// The plant judges a command fresh by wall time since it arrived (3 periods = 30 ms), so when the
/// plant's own thread is descheduled for that long (a loaded 2-core test machine), it holds its
/// input for a few samples with every controller answering on time. Such episodes are told apart
/// from missing commands by the plant's publication stamps: an interval above 1.5 periods within
/// the 4 samples before the episode or inside it.
std::vector<FailSafeEpisode> failSafeEpisodes(const Samples& s) {
  constexpr int64_t kLate = 15'000'000;  // [ns] 1.5 periods of 10 ms
  std::vector<FailSafeEpisode> out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const bool held = s[i].mode != cstr::msg::PLANT_NORMAL || s[i].applied_controller.empty();
    if (!held) continue;
    if (!out.empty() && out.back().last + 1 == i) {
      out.back().last = i;
    } else {
      out.push_back({i, i, false});
    }
  }
  for (auto& e : out)
    for (std::size_t k = e.first >= 4 ? e.first - 4 : 1; k <= e.last && k < s.size(); ++k)
      if (k > 0 && s[k].wall_ns - s[k - 1].wall_ns > kLate) e.plant_stalled = true;
  return out;
}

/// The plant never stopped: seq consecutive. Fail-safe samples not explained by a stall of the
/// plant itself (see failSafeEpisodes) are held to `max_unexplained`; all are reported.
void expectUnbroken(const Samples& s, std::size_t max_unexplained = 0) {
  ASSERT_GT(s.size(), 10u) << "too few measurements recorded";
  std::size_t gaps = 0;
  for (std::size_t i = 1; i < s.size(); ++i)
    if (s[i].seq != s[i - 1].seq + 1) {
      ++gaps;
      ADD_FAILURE() << "sample sequence broken: " << s[i - 1].seq << " -> " << s[i].seq;
    }
  EXPECT_EQ(gaps, 0u);
  std::size_t held = 0;
  std::size_t unexplained = 0;
  std::string where;
  for (const auto& e : failSafeEpisodes(s)) {
    const std::size_t n = e.last - e.first + 1;
    held += n;
    if (!e.plant_stalled) unexplained += n;
    where += " " + std::to_string(s[e.first].seq) + "+" + std::to_string(n) + (e.plant_stalled ? "(plant late)" : "");
  }
  EXPECT_LE(unexplained, max_unexplained) << "fail-safe samples with the plant on time:" << where;
  int64_t longest = 0;
  uint64_t longest_at = 0;
  for (std::size_t i = 1; i < s.size(); ++i)
    if (s[i].wall_ns - s[i - 1].wall_ns > longest) {
      longest = s[i].wall_ns - s[i - 1].wall_ns;
      longest_at = s[i].seq;
    }
  std::cout << "[ measured ] " << s.size() << " samples from " << s.front().seq << ", " << gaps << " gap(s), " << held
            << " in fail-safe (" << unexplained << " with the plant on time)" << where
            << "; longest publication interval " << static_cast<double>(longest) / 1e6 << " ms before sample "
            << longest_at << "\n";
}

/// A swap never costs a control period: no fail-safe episode with the plant on time within
/// `radius` samples of each sample where a swap took effect (as the supervisor reported it).
void expectCommandedAround(const Samples& s, const std::vector<uint64_t>& swap_samples, std::size_t radius = 10) {
  const auto episodes = failSafeEpisodes(s);
  for (const uint64_t at : swap_samples) {
    bool seen = false;
    for (const auto& x : s) seen = seen || x.seq == at;
    EXPECT_TRUE(seen) << "swap sample " << at << " was not recorded";
    for (const auto& e : episodes)
      if (!e.plant_stalled && s[e.last].seq + radius >= at && s[e.first].seq <= at + radius)
        ADD_FAILURE() << "fail-safe at samples " << s[e.first].seq << ".." << s[e.last].seq
                      << " with the plant on time, next to the swap at sample " << at;
  }
}

/// The sample number in "swap to X applied at sample N, ..." (cstrctl's human output).
uint64_t sampleOf(const std::string& text) {
  const auto at = text.find("at sample ");
  return at == std::string::npos ? 0 : std::stoull(text.substr(at + 10));
}

/// Fail-safe samples with the plant on time allowed anywhere in a run: on a 2-core machine shared
/// with parallel builds the controllers' threads are descheduled for 30 ms now and then too. The
/// plant's own fail-safe behaviour is tested in test_control_loop.cpp; here only the samples next
/// to a supervisor action are held to zero (expectCommandedAround). 2 % of the run, at least 3.
std::size_t hiccupAllowance(const Samples& s) { return std::max<std::size_t>(3, s.size() / 50); }

class SupervisorTest : public ServiceFixture {
 protected:
  Process startPlant() { return Process("cstr-plant", args({}, "warn")); }
  Process startController(const std::string& id, const std::string& algorithm, int priority,
                          const std::vector<std::string>& extra = {}) {
    std::vector<std::string> a{"--id", id, "--algorithm", algorithm, "--priority", std::to_string(priority)};
    a.insert(a.end(), extra.begin(), extra.end());
    return Process("cstr-controller", args(a, "warn"));
  }
  Process startSupervisor(std::vector<std::string> extra = {}) {
    return Process("cstr-supervisor", args(std::move(extra)));
  }

  RunResult ctl(std::vector<std::string> a) { return run("cstrctl", on(domain_, std::move(a)), 30s); }
  /// cstrctl --json ...: the parsed reply, or null if cstrctl printed no JSON.
  json ctlJson(std::vector<std::string> args, int* exit_code = nullptr) {
    args.insert(args.begin(), "--json");
    const auto r = ctl(args);
    if (exit_code) *exit_code = r.exit_code;
    json j = json::parse(r.output, nullptr, false);
    return j.is_discarded() ? json() : j;
  }
  json status() { return ctlJson({"status", "--timeout", "3"}); }

  /// Waits until status shows `active` in charge, applied by the plant, every listed controller
  /// alive and no alarm active but those listed in `expected_alarms`.
  bool waitForSteady(const std::string& active, const std::vector<std::string>& controllers,
                     std::chrono::milliseconds timeout = 25s, const std::vector<std::string>& expected_alarms = {}) {
    return waitFor(
        [&] {
          try {
            const json s = status();
            if (!s.value("ok", false)) return false;
            const json& b = s.at("body");
            if (b.at("active").at("id") != active || b.at("plant").is_null()) return false;
            if (b.at("plant").at("applied_controller") != active || b.at("plant").at("mode") != "normal") return false;
            auto expected = expected_alarms;
            std::sort(expected.begin(), expected.end());
            if (alarmCodes(b.at("alarms")) != expected) return false;
            for (const auto& id : controllers) {
              bool alive = false;
              for (const auto& c : b.at("controllers"))
                if (c.at("id") == id && c.at("alive") == true) alive = true;
              if (!alive) return false;
            }
            return true;
          } catch (const std::exception&) {
            return false;
          }
        },
        timeout);
  }

  // Out of line: GCC 12 warns of a null dereference inside nlohmann::json when this is inlined.
  [[gnu::noinline]] static std::vector<std::string> alarmCodes(const json& alarms) {
    std::vector<std::string> codes;
    for (const auto& a : alarms) codes.push_back(a.at("code").get<std::string>());
    std::sort(codes.begin(), codes.end());
    return codes;
  }
  [[gnu::noinline]] static std::string field(const json& j, const char* key) { return j.at(key).get<std::string>(); }
  [[gnu::noinline]] static double number(const json& j, const char* key) { return j.at(key).get<double>(); }
  [[gnu::noinline]] static bool flag(const json& j, const char* key) { return j.at(key).get<bool>(); }

  static bool hasEvent(const json& events_reply, const std::string& code) {
    for (const auto& e : events_reply.at("body").at("events"))
      if (e.at("code") == code) return true;
    return false;
  }
};

TEST_F(SupervisorTest, SupervisorCliTimesOutWithoutSupervisor) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = ctl({"--timeout", "1", "status"});
  const auto took = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(r.exit_code, 4) << r.error;
  EXPECT_NE(r.error.find("no supervisor on domain " + d() + " loop R1 within 1 s"), std::string::npos) << r.error;
  EXPECT_LT(took, 10s);
  // Options after the subcommand, and the JSON form of the same failure.
  const auto j = ctl({"status", "--timeout", "0.5", "--json", "--loop", "R7"});
  EXPECT_EQ(j.exit_code, 4);
  const json body = json::parse(j.output, nullptr, false);
  ASSERT_FALSE(body.is_discarded()) << j.output;
  EXPECT_EQ(body["ok"], false);
  EXPECT_NE(body["message"].get<std::string>().find("loop R7"), std::string::npos);
}

TEST_F(SupervisorTest, SupervisorRefusesBadSetpointsWithExitCodesAndMessages) {
  auto plant = startPlant();
  auto sup = startSupervisor();
  ASSERT_TRUE(waitFor([&] { return status().value("ok", false); }, 20s)) << sup.log();
  const double before = status()["body"]["plant"]["setpoint"].get<double>();

  auto r = ctl({"setpoint", "1.3"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("setpoint C_B = 1.3 mol/L is unreachable"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("allowed: [0, 1.2657] mol/L"), std::string::npos) << r.error;

  r = ctl({"setpoint", "nan"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("'nan' is not a finite number"), std::string::npos) << r.error;
  r = ctl({"setpoint", "abc"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("'abc' is not a number"), std::string::npos) << r.error;
  // Values no plant state could make valid are the client's to refuse: exit 2, naming the range.
  r = ctl({"setpoint", "-0.2"});
  EXPECT_EQ(r.exit_code, 2) << r.error;
  EXPECT_NE(r.error.find("setpoint VALUE = -0.2 mol/L is out of range; allowed: >= 0"), std::string::npos) << r.error;
  r = ctl({"disturb", "--caf", "250"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.error.find("--caf = 250 mol/L is out of range; allowed: [0, 100]"), std::string::npos) << r.error;
  // A loop nobody serves, before any controller was put in charge: the timeout given, and why
  // no loop can be named (3 s: a new participant can match 1 s late on a busy host).
  r = ctl({"--loop", "R9", "--timeout", "3", "status"});
  EXPECT_EQ(r.exit_code, 4) << r.error;
  EXPECT_NE(r.error.find("loop R9 on domain " + d() + " within 3 s (--timeout); no supervisor on domain " + d() +
                         " has put a controller in charge of any loop yet"),
            std::string::npos)
      << r.error;

  // None of it reached the plant; the refusals are on record.
  EXPECT_EQ(status()["body"]["plant"]["setpoint"].get<double>(), before);
  const json ev = ctlJson({"events", "--last", "100"});
  EXPECT_TRUE(hasEvent(ev, "setpoint.refused"));

  // A reachable one is applied, and the reply waits for the plant to echo it.
  int rc = -1;
  const json ok = ctlJson({"setpoint", "1.0", "--user", "bob.smith"}, &rc);
  EXPECT_EQ(rc, 0) << ok.dump();
  EXPECT_EQ(ok["body"]["setpoint"], 1.0);
  EXPECT_EQ(status()["body"]["plant"]["setpoint"].get<double>(), 1.0);
  // Who asked, as cstrctl says: unsecured, nothing can vouch for it, and the record says so.
  bool named = false;
  const json recent = ctlJson({"events", "--last", "100"});
  for (const auto& e : recent["body"]["events"])
    named =
        named || (e["code"] == "setpoint.requested" &&
                  e["text"].get<std::string>().find("by bob.smith via cstrctl (unauthenticated)") != std::string::npos);
  EXPECT_TRUE(named) << recent.dump(1);
  // --user is checked before anything is sent.
  const auto bad_user = ctl({"setpoint", "1.0", "--user", "bob smith"});
  EXPECT_EQ(bad_user.exit_code, 2);
  EXPECT_NE(bad_user.error.find("--user = 'bob smith' is invalid; allowed: 1..32 characters of [A-Za-z0-9_.-]"),
            std::string::npos)
      << bad_user.error;
  EXPECT_EQ(sup.stop(), 0);
}

TEST_F(SupervisorTest, SupervisorAnswersHostileRequestsAsBadRequests) {
  auto plant = startPlant();
  auto sup = startSupervisor();
  ASSERT_TRUE(waitFor([&] { return status().value("ok", false); }, 20s)) << sup.log();

  dds::Participant p(dds::ParticipantOptions{domain_, "test-hostile", "", ""});
  dds::Wakeup wake;
  dds::Writer<cstr::msg::Request> requests(p, dds::topic::kRequest, "request_writer");
  dds::Reader<cstr::msg::Reply> replies(p, dds::topic::kReply, "request_reader", &wake);
  ASSERT_TRUE(requests.waitForMatched(1, 10s));
  ASSERT_TRUE(replies.waitForMatched(1, 10s));

  uint64_t id = 0;
  namespace rq = cstr::requests;
  auto ask = [&](const cstr::msg::RequestArgs& args, uint32_t timeout_ms = 0, const std::string& user = "hostile",
                 const std::string& tool = "test-hostile") -> std::optional<cstr::msg::Reply> {
    cstr::msg::Request r;
    r.loop_id("R1");
    r.client_id("hostile-test");
    r.requester().user(user);
    r.requester().tool(tool);
    r.request_id(++id);
    r.timeout_ms(timeout_ms);
    r.args(args);
    std::optional<cstr::msg::Reply> got;
    // Repeated like cstrctl does: the supervisor answers a repeat from its cache, never twice.
    waitFor(
        [&] {
          requests.write(r);
          cstr::msg::Reply y;
          for (int i = 0; i < 50 && !got; ++i) {
            while (replies.take(y))
              if (y.client_id() == "hostile-test" && y.request_id() == r.request_id()) got = y;
            if (!got) wake.waitFor(10ms);
          }
          return got.has_value();
        },
        10s);
    return got;
  };
  cstr::msg::RequestArgs unknown_kind = rq::status();
  unknown_kind._d() = static_cast<cstr::msg::RequestKind>(42);  // a kind no supervisor knows
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<std::pair<std::string, cstr::msg::RequestArgs>> bad = {
      {"unknown kind", unknown_kind},
      {"setpoint nan", rq::setpoint(nan)},
      {"setpoint inf", rq::setpoint(inf)},
      {"setpoint -inf", rq::setpoint(-inf)},
      {"swap ''", rq::swap("")},
      {"swap bytes", rq::swap(std::string("\xff\xfe pid", 6))},
      {"swap long", rq::swap(std::string(5000, 'x'))},
      {"swap dotted", rq::swap("pid.2")},
      {"tune nan", rq::tune("pid", {rq::parameter("kp", nan)})},
      {"tune none", rq::tune("pid", {})},
      {"tune twice", rq::tune("pid", {rq::parameter("kp", 1.0), rq::parameter("kp", 2.0)})},
      {"tune word for a number", rq::tune("pid", {rq::parameter("kp", 0.0, "abc")})},
      {"tune number for a word", rq::tune("smc", {rq::parameter("switching", 1.0)})},
      {"tune many", rq::tune("pid", std::vector<cstr::msg::Parameter>(1000, rq::parameter("kp", 1.0)))},
      {"disturb nan", rq::disturb(nan)},
      {"events last 0", rq::events(0)},
      {"events last 5000", rq::events(5000)},
      {"events severity 9", rq::events(10, static_cast<cstr::msg::Severity>(9))},
      {"events code", rq::events(10, cstr::msg::SEVERITY_INFO, "a b")},
      {"ack ''", rq::ack("")},
  };
  for (const auto& [what, args] : bad) {
    const auto y = ask(args);
    ASSERT_TRUE(y.has_value()) << "no reply to '" << what << "'\n" << sup.log();
    EXPECT_FALSE(y->ok());
    EXPECT_EQ(y->code(), cstr::msg::REPLY_BAD_REQUEST) << what << ": " << y->message();
    EXPECT_FALSE(y->message().empty());
  }
  // Who asks is checked before what is asked: an identity that is no name is not understood.
  for (const auto& [user, tool, field] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"", "test-hostile", "identity.user = ''"},
           {"al ice", "test-hostile", "identity.user = 'al ice'"},
           {"hostile", "", "identity.tool = ''"},
           {"hostile", std::string(40, 't'), "identity.tool = 'tttt"}}) {
    const auto y = ask(rq::setpoint(1.0), 0, user, tool);
    ASSERT_TRUE(y.has_value()) << "no reply to identity '" << user << "' '" << tool << "'\n" << sup.log();
    EXPECT_EQ(y->code(), cstr::msg::REPLY_BAD_REQUEST) << y->message();
    EXPECT_NE(y->message().find(field), std::string::npos) << y->message();
    EXPECT_NE(y->message().find("allowed: 1..32 characters of"), std::string::npos) << y->message();
  }
  const auto long_wait = ask(rq::setpoint(1.0), 700000);
  ASSERT_TRUE(long_wait.has_value());
  EXPECT_EQ(long_wait->code(), cstr::msg::REPLY_BAD_REQUEST) << long_wait->message();
  EXPECT_NE(long_wait->message().find("timeout_ms = 700000 is out of range"), std::string::npos)
      << long_wait->message();
  // Well-formed but out of range: the supervisor refuses it itself (code 1), naming the range, for
  // clients that do not check first.
  const auto far = ask(rq::disturb(250.0));
  ASSERT_TRUE(far.has_value());
  EXPECT_EQ(far->code(), cstr::msg::REPLY_REFUSED) << far->message();
  EXPECT_NE(far->message().find("allowed: [0, 100] mol/L"), std::string::npos) << far->message();
  // A well-formed one still works, and the plant never saw a bad setpoint.
  const auto s = ask(rq::status());
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->code(), cstr::msg::REPLY_OK);
  const json body = json::parse(s->body_json());
  EXPECT_TRUE(std::isfinite(body["plant"]["setpoint"].get<double>()));
  EXPECT_TRUE(sup.running());
  EXPECT_EQ(sup.stop(), 0);
}

TEST_F(SupervisorTest, SupervisorStatusJsonContents) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5);
  auto sup = startSupervisor({"--initial-controller", "pid"});
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup.log();

  // A loop this supervisor does not serve: the loops that are served.
  // 3 s: a new participant's endpoints matched the supervisor's 1.0 s late on a busy host
  // (cstrctl then says "no supervisor ... within 1 s", its other true message).
  const auto other = ctl({"--loop", "R9", "--timeout", "3", "status"});
  EXPECT_EQ(other.exit_code, 4) << other.error;
  // The timeout named is the one given, not cstrctl's own extra second.
  EXPECT_NE(other.error.find("loop R9 on domain " + d() + " within 3 s (--timeout)"), std::string::npos) << other.error;
  EXPECT_NE(other.error.find("loop R9 is not served here: the supervisors on domain " + d() +
                             " serve R1 (cstrctl --loop ID)"),
            std::string::npos)
      << other.error;

  int rc = -1;
  const json s = ctlJson({"status"}, &rc);
  EXPECT_EQ(rc, 0);
  EXPECT_EQ(s["ok"], true);
  EXPECT_EQ(s["code"], 0);
  const json& b = s["body"];
  EXPECT_EQ(b["loop"], "R1");
  for (const char* k :
       {"seq", "model_time", "c_a", "c_b", "c_af", "setpoint", "u_applied", "applied_controller", "mode"})
    EXPECT_TRUE(b["plant"].contains(k)) << k;
  EXPECT_GT(b["plant"]["seq"].get<uint64_t>(), 0u);
  EXPECT_EQ(b["plant"]["c_af"], 10.0);
  EXPECT_TRUE(b["setpoint"].is_number());
  EXPECT_EQ(b["setpoint"], b["plant"]["setpoint"]);
  EXPECT_EQ(b["active"]["id"], "pid");
  EXPECT_GE(b["active"]["epoch"].get<int>(), 1);
  ASSERT_EQ(b["controllers"].size(), 2u);
  for (const auto& c : b["controllers"]) {
    EXPECT_EQ(c["alive"], true);
    EXPECT_EQ(c["period_min"], 0.01);  // as each declares it: cstr-controller's defaults
    EXPECT_EQ(c["deadline_periods"], 3.0);
    if (c["id"] == "pid") {
      EXPECT_EQ(c["algorithm"], "pid");
      EXPECT_EQ(c["role"], "active");
      EXPECT_EQ(c["strength"].get<int>(), 1000 + 2 * b["active"]["epoch"].get<int>());
      EXPECT_TRUE(c["parameters"].contains("kp"));
    } else {
      EXPECT_EQ(c["id"], "hybrid");
      EXPECT_EQ(c["algorithm"], "hybrid");
      EXPECT_EQ(c["role"], "standby");
      EXPECT_EQ(c["strength"], 5);
    }
  }
  // On a loaded host the plant may be late for a sample or two (plant.failsafe and
  // measurement.silent come and go, late commands are refused as stale: command.refused); the
  // supervisor's judgements about the controllers must be clear.
  ASSERT_TRUE(b["alarms"].is_array());
  for (const auto& a : b["alarms"]) {
    for (const char* k : {"code", "severity", "text", "since_wall_ns", "sample"}) EXPECT_TRUE(a.contains(k)) << k;
    EXPECT_TRUE(a["code"] == "plant.failsafe" || a["code"] == "measurement.silent" || a["code"] == "command.refused")
        << a.dump();
  }

  const json cs = ctlJson({"controllers"});
  EXPECT_EQ(cs["body"]["controllers"].size(), 2u);
  const json ev = ctlJson({"events", "--last", "5"});
  EXPECT_EQ(ev["body"]["events"].size(), 5u);
  const json all = ctlJson({"events", "--last", "1000"});
  EXPECT_TRUE(hasEvent(all, "supervisor.started"));
  EXPECT_TRUE(hasEvent(all, "supervisor.recovered"));
  EXPECT_TRUE(hasEvent(all, "controller.selected"));

  // The human form: a table with both controllers.
  const auto text = ctl({"status"});
  EXPECT_EQ(text.exit_code, 0);
  EXPECT_NE(text.output.find("active: pid (epoch"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("hybrid"), std::string::npos);
  EXPECT_NE(text.output.find("alarms:"), std::string::npos);
}

TEST_F(SupervisorTest, SupervisorSwapsPidHybridPidBumplessWithUnbrokenSamples) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5);
  auto sup = startSupervisor({"--initial-controller", "pid"});
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup.log();
  MeasurementRecorder rec(domain_);
  ASSERT_TRUE(waitFor([&] { return rec.size() > 50; }, 10s));
  const int epoch0 = status()["body"]["active"]["epoch"].get<int>();

  int rc = -1;
  const json to_hybrid = ctlJson({"swap", "hybrid"}, &rc);
  ASSERT_EQ(rc, 0) << to_hybrid.dump();
  const json& h = to_hybrid["body"];
  EXPECT_EQ(h["controller"], "hybrid");
  EXPECT_EQ(h["epoch"].get<int>(), epoch0 + 1);
  EXPECT_LT(std::abs(h["bump"].get<double>()), 0.05) << h.dump();
  EXPECT_NEAR(h["bump"].get<double>(), h["u_after"].get<double>() - h["u_before"].get<double>(), 1e-12);
  EXPECT_LT(h["elapsed_ms"].get<int>(), 1000);
  std::cout << "[ measured ] swap pid->hybrid: " << h["elapsed_ms"] << " ms, bump " << h["bump"] << " 1/min\n";

  // Some time under the hybrid, then back.
  const auto n = rec.size();
  ASSERT_TRUE(waitFor([&] { return rec.size() > n + 100; }, 10s));
  const auto text = ctl({"swap", "pid"});
  ASSERT_EQ(text.exit_code, 0) << text.error;
  EXPECT_NE(text.output.find("swap to pid applied at sample "), std::string::npos) << text.output;
  EXPECT_NE(text.output.find(" 1/min, "), std::string::npos);
  std::cout << "[ measured ] " << text.output;
  const json st = status();
  EXPECT_EQ(st["body"]["active"]["id"], "pid");
  EXPECT_EQ(st["body"]["active"]["epoch"].get<int>(), epoch0 + 2);

  // The reported sample is where the plant's input source changed, as the plant itself saw it.
  const auto m = rec.size();
  ASSERT_TRUE(waitFor([&] { return rec.size() > m + 20; }, 10s));
  const auto samples = rec.samples();
  const auto sample = h["sample"].get<uint64_t>();
  bool checked = false;
  for (std::size_t i = 1; i < samples.size(); ++i)
    if (samples[i].seq == sample) {
      EXPECT_EQ(samples[i].applied_controller, "hybrid");
      EXPECT_EQ(samples[i - 1].applied_controller, "pid");
      EXPECT_NEAR(samples[i].u_applied - samples[i - 1].u_applied, h["bump"].get<double>(), 1e-12);
      checked = true;
    }
  EXPECT_TRUE(checked) << "sample " << sample << " not recorded";
  // Every change between two controllers stays within a controller's own step, and no sample was
  // missed.
  for (std::size_t i = 1; i < samples.size(); ++i) {
    if (samples[i].applied_controller != samples[i - 1].applied_controller && !samples[i].applied_controller.empty() &&
        !samples[i - 1].applied_controller.empty()) {
      EXPECT_LT(std::abs(samples[i].u_applied - samples[i - 1].u_applied), 0.05) << "at sample " << samples[i].seq;
    }
  }
  expectCommandedAround(samples, {sample, sampleOf(text.output)});
  expectUnbroken(samples, hiccupAllowance(samples));

  // Refusals name the known controllers.
  // Swapping to the controller in charge is an explicit no-op, not an error.
  auto r = ctl({"swap", "pid"});
  EXPECT_EQ(r.exit_code, 0) << r.error;
  EXPECT_NE((r.output + r.error).find("already in charge"), std::string::npos) << r.output << r.error;
  r = ctl({"swap", "nosuch"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.error.find("'nosuch' is unknown"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("pid (active)"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("hybrid (standby)"), std::string::npos) << r.error;
  EXPECT_TRUE(plant.running());
}

// mpc behind the same supervisor swap as every other law (issue 26): pid -> mpc -> pid, each swap
// within 1e-3 1/min of the input in force, no control period lost next to it, and mpc holding a
// setpoint step it is given while in charge, within its own slew limit.
// Its own suite, run in the release suite only: the sanitizer step of scripts/check.sh runs
// SupervisorTest.*, and an mpc sample of that Debug build was never measured against the 10 ms period.
class MpcService : public SupervisorTest {};

TEST_F(MpcService, SupervisorSwapsPidMpcPidBumplessAndMpcHoldsASetpointStep) {
  constexpr double kMaxBump = 1e-3;    // [1/min] issue 26: a swap between mpc and pid moves D by at most this
  constexpr double kSetpoint = 1.2;    // [mol/L] from the plant's 1.117
  constexpr uint64_t kHoldFrom = 400;  // [samples] 4 min of model time after the step (mpc settles to 2 % in 2.5)
  constexpr uint64_t kHoldTo = 600;    // [samples] then held for 2 min
  constexpr double kHoldTol = 2e-3;    // [mol/L] |C_B - r| over that window
  constexpr double kSlew = 0.05;       // [1/min per sample] mpc's own slew key (default)
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto mpc = startController("mpc", "mpc", 5);
  auto sup = startSupervisor({"--initial-controller", "pid"});
  ASSERT_TRUE(waitForSteady("pid", {"pid", "mpc"})) << sup.log();
  MeasurementRecorder rec(domain_);
  ASSERT_TRUE(waitFor([&] { return rec.size() > 100; }, 10s));
  const int epoch0 = status()["body"]["active"]["epoch"].get<int>();
  // Waits until the recorder holds sample `seq` (model time, not wall time: the plant may stall).
  auto recordedUpTo = [&](uint64_t seq) {
    return waitFor(
        [&] {
          const auto m = rec.last();
          return m && m->seq >= seq;
        },
        60s);
  };

  // A swap through the supervisor: its reply names the target and the next epoch, and its bump
  // is the change of the plant's input, within kMaxBump. The swap's body, or its whole reply for the
  // message when cstrctl exits non-zero (`rc`).
  const auto swapTo = [&](const std::string& target, int epoch, int& rc) {
    const json reply = ctlJson({"swap", target}, &rc);
    if (rc != 0) return reply;
    const json body = reply["body"];
    EXPECT_EQ(body["controller"], target);
    EXPECT_EQ(body["epoch"].get<int>(), epoch);
    EXPECT_NEAR(body["bump"].get<double>(), body["u_after"].get<double>() - body["u_before"].get<double>(), 1e-12);
    EXPECT_LE(std::abs(body["bump"].get<double>()), kMaxBump) << body.dump();
    return body;
  };

  int rc = -1;
  const json a = swapTo("mpc", epoch0 + 1, rc);
  ASSERT_EQ(rc, 0) << a.dump();
  const auto to_mpc_at = a["sample"].get<uint64_t>();
  ASSERT_TRUE(recordedUpTo(to_mpc_at + 100));

  // A setpoint step under mpc: the reply waits for the plant to integrate with it.
  ASSERT_EQ(ctl({"setpoint", "1.2"}).exit_code, 0);
  uint64_t step_at = 0;
  ASSERT_TRUE(waitFor(
      [&] {
        for (const auto& x : rec.samples())
          if (x.setpoint == kSetpoint) {
            step_at = x.seq;
            return true;
          }
        return false;
      },
      10s));
  ASSERT_TRUE(recordedUpTo(step_at + kHoldTo));

  const json b = swapTo("pid", epoch0 + 2, rc);
  ASSERT_EQ(rc, 0) << b.dump();
  const auto to_pid_at = b["sample"].get<uint64_t>();
  ASSERT_TRUE(recordedUpTo(to_pid_at + 20));

  const auto samples = rec.samples();
  // Each reported sample is where the plant's input source changed, by the reported bump.
  for (const auto& [at, bump, from, to] : {std::tuple{to_mpc_at, a["bump"].get<double>(), "pid", "mpc"},
                                           std::tuple{to_pid_at, b["bump"].get<double>(), "mpc", "pid"}}) {
    bool checked = false;
    for (std::size_t i = 1; i < samples.size(); ++i)
      if (samples[i].seq == at) {
        EXPECT_EQ(samples[i - 1].applied_controller, from) << "at sample " << at;
        EXPECT_EQ(samples[i].applied_controller, to) << "at sample " << at;
        EXPECT_NEAR(samples[i].u_applied - samples[i - 1].u_applied, bump, 1e-12) << "at sample " << at;
        checked = true;
      }
    EXPECT_TRUE(checked) << "sample " << at << " not recorded";
  }
  // Under mpc: D within its slew limit every sample and under the yield peak's guard; C_B held.
  const double u_limit = 0.97 * 1.2921;  // PeakGuard at C_Af = 10 (test_peak_guard.cpp)
  double worst_step = 0.0, worst_hold = 0.0, max_u = 0.0;
  std::size_t held = 0;
  for (std::size_t i = 1; i < samples.size(); ++i) {
    const auto& x = samples[i];
    if (x.applied_controller != "mpc") continue;
    max_u = std::max(max_u, x.u_applied);
    if (samples[i - 1].applied_controller == "mpc")
      worst_step = std::max(worst_step, std::abs(x.u_applied - samples[i - 1].u_applied));
    if (x.seq >= step_at + kHoldFrom && x.seq <= step_at + kHoldTo) {
      worst_hold = std::max(worst_hold, std::abs(x.c_b - kSetpoint));
      ++held;
    }
  }
  EXPECT_LE(worst_step, kSlew + 1e-9) << "1/min per sample";
  EXPECT_LE(max_u, u_limit + 1e-6) << "D crossed the guard's limit";
  EXPECT_GE(held, (kHoldTo - kHoldFrom) * 9 / 10) << "mpc was not in charge over the hold window";
  EXPECT_LE(worst_hold, kHoldTol) << "mol/L from r = 1.2, " << kHoldFrom << ".." << kHoldTo
                                  << " samples after the step";
  expectCommandedAround(samples, {to_mpc_at, to_pid_at});
  expectUnbroken(samples, hiccupAllowance(samples));
  std::cout << "[ measured ] swap pid->mpc at sample " << to_mpc_at << ": bump " << a["bump"] << " 1/min, "
            << a["elapsed_ms"] << " ms; mpc->pid at sample " << to_pid_at << ": bump " << b["bump"] << " 1/min, "
            << b["elapsed_ms"] << " ms; under mpc: largest |dD| " << worst_step << " 1/min per sample, max D " << max_u
            << ", |C_B - 1.2| <= " << worst_hold << " mol/L over " << held << " samples " << kHoldFrom << ".."
            << kHoldTo << " after the step\n";
  EXPECT_TRUE(plant.running());
}

// mpc's economic mode live (issue 26): max_yield = 1 tuned in from cstrctl, the controller's
// status names its target, the loop climbs to the most product left of the peak, and the
// supervisor judges it against that target: no loop.deviation, although C_B is 0.15 mol/L from the
// setpoint in force (1.117) for longer than its hold (4 model minutes).
TEST_F(MpcService, AMaximumYieldMpcPublishesItsTargetAndIsJudgedAgainstIt) {
  auto plant = startPlant();
  auto mpc = startController("mpc", "mpc", 10);
  auto pid = startController("pid", "pid", 5);
  auto sup = startSupervisor({"--initial-controller", "mpc"});
  ASSERT_TRUE(waitForSteady("mpc", {"mpc", "pid"})) << sup.log();
  const auto target = [&]() -> std::optional<double> {
    const json s = status();  // kept: a range-for over a temporary's member dangles
    for (const auto& c : s["body"]["controllers"])
      if (c["id"] == "mpc" && c["target_c_b"].is_number()) return c["target_c_b"].get<double>();
    return std::nullopt;
  };
  EXPECT_FALSE(target().has_value()) << "tracking the setpoint: no target of its own";
  const auto tuned = ctl({"tune", "mpc", "max_yield=1"});
  ASSERT_EQ(tuned.exit_code, 0) << tuned.error;
  ASSERT_TRUE(waitFor([&] { return target().has_value(); }, 10s)) << tuned.output << status().dump(1);
  // The target moves with the observers' estimates (docs/mpc.md): while D climbs they lag, and
  // the first target named was 1.2674 once (a fresh-clone CI run). It is judged settled, below.
  constexpr double kSettledTarget = 1.2658;  // 0.97 D* at C_Af = 10 (docs/mpc.md)
  MeasurementRecorder rec(domain_);
  uint64_t reached = 0;
  ASSERT_TRUE(waitFor(
      [&] {
        const auto m = rec.last();
        if (m && std::abs(m->c_b - kSettledTarget) < 2e-3) reached = m->seq;
        return reached != 0;
      },
      60s));
  // 6 model minutes on: the deviation hold (4 min) is over for a loop judged against 1.117.
  ASSERT_TRUE(waitFor(
      [&] {
        const auto m = rec.last();
        return m && m->seq >= reached + 600;
      },
      60s));
  const json s = status()["body"];
  double r = std::numeric_limits<double>::quiet_NaN();
  for (const auto& c : s["controllers"])
    if (c["id"] == "mpc" && c["target_c_b"].is_number()) r = c["target_c_b"].get<double>();
  EXPECT_NEAR(r, kSettledTarget, 1e-3) << s.dump(1);
  EXPECT_NEAR(s["plant"]["setpoint"].get<double>(), 1.117, 1e-3);
  EXPECT_NEAR(s["plant"]["c_b"].get<double>(), r, 5e-3);
  for (const auto& a : s["alarms"]) EXPECT_NE(a["code"], "loop.deviation") << a.dump();
  // Its forecast (Controller::forecast) rides with the status: the horizon's 30 points from a
  // sample of the last second, settled on the target; pid predicts nothing.
  for (const auto& c : s["controllers"]) {
    if (c["id"] == "pid") {
      EXPECT_TRUE(c["forecast"].is_null()) << c.dump();
    }
    if (c["id"] != "mpc") continue;
    const json& f = c["forecast"];
    ASSERT_TRUE(f.is_object()) << c.dump();
    EXPECT_EQ(f["c_b"].size(), 30u);
    EXPECT_EQ(f["step"].get<double>(), 0.05);
    EXPECT_LE(f["seq"].get<uint64_t>(), s["plant"]["seq"].get<uint64_t>());
    EXPECT_GE(f["seq"].get<uint64_t>() + 100, s["plant"]["seq"].get<uint64_t>());
    EXPECT_NEAR(f["from"].get<double>(), s["plant"]["model_time"].get<double>(), 1.0);
    for (const auto& v : f["c_b"]) EXPECT_NEAR(v.get<double>(), r, 5e-3) << f.dump();
  }
  const auto text = ctl({"controllers"});
  EXPECT_NE(text.output.find("C_B = 1.26"), std::string::npos) << text.output;
  EXPECT_NE(text.output.find("setpoint"), std::string::npos) << "pid regulates to the setpoint: " << text.output;
  EXPECT_TRUE(plant.running());
}

TEST_F(SupervisorTest, SupervisorTuneAcceptedAndRefused) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5);
  auto sup = startSupervisor({"--initial-controller", "pid"});
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup.log();
  auto parametersOf = [&](const std::string& id) {
    const json reply = ctlJson({"controllers"});
    for (const auto& c : reply["body"]["controllers"])
      if (c["id"] == id) return c["parameters"];
    return json();
  };
  const double kp_before = parametersOf("pid")["kp"].get<double>();

  int rc = -1;
  const json ok = ctlJson({"tune", "pid", "kp=0.25", "ki=1.0"}, &rc);
  EXPECT_EQ(rc, 0) << ok.dump();
  EXPECT_EQ(ok["body"]["ok"], true);
  EXPECT_EQ(ok["body"]["parameters"]["kp"], 0.25);
  // The reply shows what changed, old and new.
  EXPECT_DOUBLE_EQ(ok["body"]["changed"]["kp"]["old"].get<double>(), kp_before) << ok.dump();
  EXPECT_EQ(ok["body"]["changed"]["kp"]["new"], 0.25);
  EXPECT_NE(ok["message"].get<std::string>().find("kp "), std::string::npos) << ok["message"];
  EXPECT_EQ(parametersOf("pid")["kp"], 0.25);
  EXPECT_EQ(parametersOf("pid")["ki"], 1.0);

  // A named choice travels as a word, and the controller applies it live.
  ASSERT_EQ(parametersOf("hybrid")["boundary_layer"], 0.0);  // the paper's sgn by default
  const json choice = ctlJson({"tune", "hybrid", "switching=sat", "phi=0.3"}, &rc);
  EXPECT_EQ(rc, 0) << choice.dump();
  EXPECT_EQ(choice["body"]["changed"]["boundary_layer"]["old"], 0.0) << choice.dump();
  EXPECT_EQ(choice["body"]["changed"]["boundary_layer"]["new"], 1.0) << choice.dump();
  EXPECT_EQ(parametersOf("hybrid")["boundary_layer"], 1.0);
  EXPECT_EQ(parametersOf("hybrid")["phi"], 0.3);
  // The core's stability bounds: a boundary layer below the sampled loop's bound is refused with
  // that bound, and applied only when forced, which the controller records as tune.forced.
  auto r = ctl({"tune", "hybrid", "phi=0.05"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("phi = 0.05 is below the sampled-loop bound 0.19"), std::string::npos) << r.error;
  EXPECT_EQ(parametersOf("hybrid")["phi"], 0.3);
  const json forced = ctlJson({"tune", "hybrid", "phi=0.05", "--force"}, &rc);
  EXPECT_EQ(rc, 0) << forced.dump();
  EXPECT_EQ(parametersOf("hybrid")["phi"], 0.05);
  EXPECT_TRUE(hasEvent(ctlJson({"events", "--code", "tune.forced"}), "tune.forced"));
  EXPECT_EQ(ctl({"tune", "hybrid", "phi=0.3"}).exit_code, 0);
  r = ctl({"tune", "hybrid", "switching=bangbang"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("allowed: sign, sat"), std::string::npos) << r.error;
  r = ctl({"tune", "pid", "switching=sat"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("unknown parameter 'switching' for pid"), std::string::npos) << r.error;
  r = ctl({"tune", "pid", "anti_windup=none"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("cannot be changed while the controller runs"), std::string::npos) << r.error;

  // The controller's limits must lie inside the plant's (supervisor --u-max, 5 by default).
  r = ctl({"tune", "pid", "u_max=100"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("u_max = 100 1/min is outside the loop's input range; allowed: (0, 5]"), std::string::npos)
      << r.error;
  EXPECT_EQ(parametersOf("pid")["u_max"], 5.0);

  r = ctl({"tune", "pid", "kp=-1"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("kp"), std::string::npos) << r.error;
  // Only pid's own keys are offered (cstr/controller_factory.hpp's table), not every algorithm's.
  r = ctl({"tune", "pid", "no_such_gain=1"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_NE(r.error.find("unknown parameter 'no_such_gain' for pid; allowed: kp, ki, kd, n, setpoint_weight, u_min, "
                         "u_max"),
            std::string::npos)
      << r.error;
  EXPECT_EQ(r.error.find("lambda"), std::string::npos) << r.error;
  // With --json the document is on stdout and the one-line message on stderr (docs/operations.md).
  r = ctl({"--json", "tune", "pid", "no_such_gain=1"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_EQ(json::parse(r.output, nullptr, false).value("ok", true), false) << r.output;
  EXPECT_NE(r.error.find("cstrctl: refused: "), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("unknown parameter 'no_such_gain' for pid"), std::string::npos) << r.error;
  // lambda is imc-pid's: on pid it used to be taken and reset the gains in force to the defaults.
  r = ctl({"tune", "pid", "lambda=1"});
  EXPECT_EQ(r.exit_code, 1) << r.error;
  EXPECT_EQ(parametersOf("pid")["kp"], 0.25);
  r = ctl({"tune", "ghost", "kp=1"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.error.find("'ghost' is unknown"), std::string::npos) << r.error;
  r = ctl({"tune", "pid", "kp=abc"});
  EXPECT_EQ(r.exit_code, 2);
  r = ctl({"tune", "pid", "kp"});
  EXPECT_EQ(r.exit_code, 2);
  // A refused set changed nothing.
  EXPECT_EQ(parametersOf("pid")["kp"], 0.25);
  const json ev = ctlJson({"events", "--last", "200"});
  EXPECT_TRUE(hasEvent(ev, "tune.forwarded"));
  EXPECT_TRUE(hasEvent(ev, "tune.result"));
}

// The supervisor's side of the lost key exchange (docs/reliability.md, "The controller mends that
// pair itself"): pid hears the supervisor's state, but its first status writer is on a topic the
// supervisor does not read (the test fault), so the supervisor never lists it. pid makes its
// participant anew after the grace, and the supervisor lists it and can swap to it.
TEST_F(SupervisorTest, AControllerTheSupervisorCannotHearMakesItsParticipantAnewAndIsListed) {
  auto plant = startPlant();
  auto hybrid = startController("hybrid", "hybrid", 5);
  auto pid = startController("pid", "pid", 10, {"--fault-unpaired", "status", "--pairing-grace", "4"});
  auto sup = startSupervisor({"--initial-controller", "hybrid"});
  const auto t0 = std::chrono::steady_clock::now();
  auto listed = [&] {
    const json s = status();  // named: a range-for over a temporary's member would dangle
    if (!s.value("ok", false)) return false;
    for (const auto& c : s["body"]["controllers"])
      if (c["id"] == "pid" && c["alive"] == true) return true;
    return false;
  };
  ASSERT_TRUE(waitFor(listed, 40s)) << pid.log() << sup.log();
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(took, 4.0);
  EXPECT_NE(pid.log().find("its status reader has not matched our status writer"), std::string::npos) << pid.log();
  ASSERT_TRUE(waitForSteady("hybrid", {"pid", "hybrid"})) << sup.log();
  int rc = -1;
  const json r = ctlJson({"--timeout", "15", "swap", "pid"}, &rc);
  EXPECT_EQ(rc, 0) << r.dump();
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup.log();
  std::printf("the supervisor listed pid %.2f s after it started (pairing grace 4 s); swap to it: exit %d\n", took, rc);
}

TEST_F(SupervisorTest, SupervisorFailoverAfterKillOfActiveController) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5);
  auto sup = startSupervisor({"--initial-controller", "pid"});
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup.log();
  MeasurementRecorder rec(domain_);
  ASSERT_TRUE(waitFor([&] { return rec.size() > 50; }, 10s));
  const int epoch0 = status()["body"]["active"]["epoch"].get<int>();

  pid.kill9();
  ASSERT_TRUE(waitFor(
      [&] {
        const json s = status();
        return s.value("ok", false) && s["body"]["active"]["id"] == "hybrid";
      },
      15s))
      << sup.log();
  const json s = status();
  EXPECT_EQ(s["body"]["active"]["epoch"].get<int>(), epoch0 + 1);
  const json ev = ctlJson({"events", "--last", "200"});
  ASSERT_TRUE(hasEvent(ev, "failover"));
  for (const auto& e : ev["body"]["events"])
    if (e["code"] == "failover") {
      EXPECT_NE(e["text"].get<std::string>().find("'pid' lost; 'hybrid' took over at sample"), std::string::npos)
          << e["text"];
      EXPECT_EQ(e["severity"], "alarm");
    }
  // With pid dead nobody could take over from the hybrid: redundancy.lost holds, and active.dead
  // stands active, naming the lost controller, for as long as pid stays dead.
  ASSERT_TRUE(waitForSteady("hybrid", {"hybrid"}, 10s, {"redundancy.lost", "active.dead"})) << sup.log();
  const json alarms = ctlJson({"alarms"});
  bool dead_standing = false;
  for (const auto& a : alarms.at("body").at("alarms")) {
    const auto code = field(a, "code");
    const auto state = field(a, "state");
    const auto text = field(a, "text");
    if (code != "active.dead") continue;
    dead_standing = state == "active-unacked" && text.find("'pid' was lost") != std::string::npos;
    EXPECT_EQ(ctl({"ack", std::to_string(a.at("id").get<uint64_t>())}).exit_code, 0);
  }
  EXPECT_TRUE(dead_standing) << alarms.dump(2);
  EXPECT_TRUE(hasEvent(ctlJson({"events", "--code", "alarm.acknowledged"}), "alarm.acknowledged"));
  // pid restarted: the condition is over, and acknowledged already, the alarm is gone.
  auto pid_again = startController("pid", "pid", 10);
  ASSERT_TRUE(waitFor(
      [&] {
        const json now = ctlJson({"alarms"});
        for (const auto& a : now.at("body").at("alarms"))
          if (field(a, "code") == "active.dead") return false;
        return true;
      },
      15s))
      << ctlJson({"alarms"}).dump(2);
  EXPECT_NE(ctl({"ack", "active.dead"}).exit_code, 0) << "no active.dead stands any more";
  // The take-over itself is the plant's and DDS's (command lease and deadline): a sample or
  // two of fail-safe hold may fall into it; the sequence itself must not break.
  const auto samples = rec.samples();
  expectUnbroken(samples, 3 + hiccupAllowance(samples));
}

TEST_F(SupervisorTest, SupervisorKillNineRestartKeepsEpochActiveAndSetpoint) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5);
  std::optional<Process> sup;
  sup.emplace(startSupervisor({"--initial-controller", "pid"}));
  ASSERT_TRUE(waitForSteady("pid", {"pid", "hybrid"})) << sup->log();
  ASSERT_EQ(ctl({"swap", "hybrid"}).exit_code, 0);
  ASSERT_EQ(ctl({"setpoint", "1.05"}).exit_code, 0);
  MeasurementRecorder rec(domain_);
  ASSERT_TRUE(waitForSteady("hybrid", {"pid", "hybrid"}));
  const json before = status()["body"];

  // Twice: once as deployed, once deciding before anything was heard (--recovery-window 0), the
  // case of discovery slower than the window on a loaded host. Both times with the original
  // --initial-controller, which must not win over what the others hold.
  for (const std::string window : {"1", "0"}) {
    SCOPED_TRACE("--recovery-window " + window);
    sup->kill9();
    cleanSharedMemory();
    // The plant and the controllers carry on without it.
    EXPECT_EQ(ctl({"--timeout", "0.5", "status"}).exit_code, 4);
    sup.emplace(startSupervisor({"--initial-controller", "pid", "--recovery-window", window}));
    ASSERT_TRUE(waitForSteady("hybrid", {"pid", "hybrid"})) << sup->log();
    const json after = status()["body"];
    EXPECT_EQ(after["active"]["id"], before["active"]["id"]);
    EXPECT_EQ(after["active"]["epoch"], before["active"]["epoch"]);
    EXPECT_EQ(after["setpoint"], 1.05);
    EXPECT_EQ(after["plant"]["setpoint"], 1.05);
    EXPECT_EQ(after["controllers"].size(), 2u);
    const json ev = ctlJson({"events", "--last", "1000"});
    EXPECT_TRUE(hasEvent(ev, "supervisor.recovered"));
    EXPECT_FALSE(hasEvent(ev, "controller.selected")) << "the restarted supervisor made a start-up choice";
    for (const auto& e : ev["body"]["events"])
      if (e["source"] == "supervisor" &&
          (e["code"] == "supervisor.recovered" || e["code"] == "active.adopted" || e["code"] == "setpoint.recovered"))
        std::cout << "[ recovered ] " << e["code"].get<std::string>() << ": " << e["text"].get<std::string>() << "\n";
  }

  // The epoch continues from where it was: the next swap is before + 1.
  const json sw = ctlJson({"swap", "pid"});
  EXPECT_EQ(sw["code"], 0) << sw.dump();
  EXPECT_EQ(sw["body"]["epoch"].get<int>(), before["active"]["epoch"].get<int>() + 1);
  const auto samples = rec.samples();
  expectCommandedAround(samples, {sw["body"]["sample"].get<uint64_t>()});
  expectUnbroken(samples, hiccupAllowance(samples));
}

// The sequence, "The loop protects itself": C_Af 11, setpoint 1.3, C_Af 10 made 1.3
// unreachable, and every shipped controller used to wind D up past the yield peak (D* = 1.292)
// and stay there, C_B = 0.89, with no alarm. Under each of the README's controllers in turn, the
// loop must hold the reachable maximum with setpoint.unreachable standing, never cross the
// guard's limit, and settle at 1.2 once that is asked for, with the alarm cleared.
// Its own suite: a minute of live loop, run in the release suite only (the sanitizer step of
// scripts/check.sh runs SupervisorTest.*; the guard's code runs there through every other test).
class LoopProtection : public SupervisorTest {};

TEST_F(LoopProtection, AnUnreachableSetpointUnderEveryControllerHoldsTheMaximumAndSaysSo) {
  auto plant = startPlant();
  auto pid = startController("pid", "pid", 10);
  auto hybrid = startController("hybrid", "hybrid", 5, {"--set", "switching=sat", "--set", "phi=0.5"});
  auto cascade = startController("cascade", "cascade-smc", 3);
  auto sup = startSupervisor({"--initial-controller", "hybrid"});
  ASSERT_TRUE(waitForSteady("hybrid", {"pid", "hybrid", "cascade"})) << sup.log();
  MeasurementRecorder rec(domain_);
  const double u_limit = 0.97 * 1.2921;  // PeakGuard at C_Af = 10 (test_peak_guard.cpp)
  const double cb_limit = 1.26576;
  auto plantNow = [&] { return status().at("body").at("plant"); };
  auto cb = [&] { return number(plantNow(), "c_b"); };
  auto standing = [&](const std::string& code) {
    const json s = status();
    const auto codes = alarmCodes(s.at("body").at("alarms"));
    return std::find(codes.begin(), codes.end(), code) != codes.end();
  };
  for (const std::string id : {"hybrid", "cascade", "pid"}) {
    SCOPED_TRACE(id);
    ASSERT_EQ(ctl({"swap", id}).exit_code, 0);
    ASSERT_EQ(ctl({"disturb", "--caf", "11"}).exit_code, 0);
    ASSERT_EQ(ctl({"setpoint", "1.3"}).exit_code, 0);
    ASSERT_TRUE(waitFor([&] { return std::abs(cb() - 1.3) < 0.01; }, 60s)) << status().dump(2);
    const std::size_t from = rec.size();
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_EQ(ctl({"disturb", "--caf", "10"}).exit_code, 0);
    // Held at the reachable maximum (not 0.89 past the peak), and said so as a standing alarm.
    ASSERT_TRUE(waitFor([&] { return std::abs(cb() - cb_limit) < 0.01 && standing("setpoint.unreachable"); }, 60s))
        << status().dump(2);
    const double held_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const json p = plantNow().at("peak");
    EXPECT_TRUE(flag(p, "clamped"));
    EXPECT_NEAR(number(p, "setpoint_in_force"), cb_limit, 1e-4);
    EXPECT_DOUBLE_EQ(number(p, "setpoint_requested"), 1.3);
    const auto t1 = std::chrono::steady_clock::now();
    ASSERT_EQ(ctl({"setpoint", "1.2"}).exit_code, 0);
    ASSERT_TRUE(waitFor([&] { return std::abs(cb() - 1.2) < 0.005 && !standing("setpoint.unreachable"); }, 60s))
        << status().dump(2);
    const double settled_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
    double max_u = 0.0;
    const auto samples = rec.samples();
    for (std::size_t i = from; i < samples.size(); ++i) max_u = std::max(max_u, samples[i].u_applied);
    EXPECT_LE(max_u, u_limit + 1e-6) << "D crossed the guard's limit";
    std::cout << "[ measured ] " << id << ": at the reachable maximum " << held_s << " s after C_Af 10, at 1.2 "
              << settled_s << " s after the setpoint; max D " << max_u << " 1/min\n";
  }
  // None of the loop's own alarms stood on the way: an unreachable setpoint is that alarm alone,
  // not saturation, deviation, oscillation, a crossing of the peak or a clipped command.
  const json alarms = ctlJson({"alarms"});
  for (const auto& a : alarms.at("body").at("alarms")) {
    const std::string code = field(a, "code");
    for (const char* loop_alarm :
         {"loop.saturated", "loop.deviation", "loop.oscillating", "loop.past_peak", "command.slew_limited"})
      EXPECT_NE(code, loop_alarm) << a.dump();
  }
  EXPECT_TRUE(plant.running());
}

// Started past the peak: the plant's fail-safe input is D = 5 (C_B -> 0.89, the far branch) when
// a controller takes over. It must steer back to the low branch by itself, without a jump in D,
// with loop.past_peak standing meanwhile and guard.recovering said once.
TEST_F(LoopProtection, AControllerThatTakesOverPastThePeakSteersBackAndSaysSo) {
  Process plant("cstr-plant", args({"--failsafe", "safe", "--safe-input", "5"}, "warn"));
  MeasurementRecorder rec(domain_);
  {
    auto first = startController("first", "pid", 10);
    ASSERT_TRUE(waitFor(
        [&] {
          const auto m = rec.last();
          return m && m->applied_controller == "first";
        },
        30s));
  }  // killed: the plant holds its fail-safe input, D = 5
  ASSERT_TRUE(waitFor(
      [&] {
        const auto m = rec.last();
        return m && m->u_applied == 5.0 && m->c_b < 0.93;
      },
      30s))
      << plant.log();
  const std::size_t from = rec.size();
  auto hybrid = startController("hybrid", "hybrid", 5, {"--set", "switching=sat", "--set", "phi=0.5"});
  auto sup = startSupervisor({"--initial-controller", "hybrid"});
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(waitFor(
      [&] {
        const auto m = rec.last();
        return m && m->applied_controller == "hybrid" && std::abs(m->c_b - 1.117) < 0.005 && m->u_applied < 1.2;
      },
      60s))
      << sup.log();
  const double back_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // No jump on the way back: the cap descends 0.05 1/min a sample, the law adds its own step.
  const auto samples = rec.samples();
  double largest = 0.0;
  for (std::size_t i = from + 1; i < samples.size(); ++i)
    if (samples[i].applied_controller == "hybrid" && samples[i - 1].applied_controller == "hybrid" &&
        samples[i].seq == samples[i - 1].seq + 1)
      largest = std::max(largest, std::abs(samples[i].u_applied - samples[i - 1].u_applied));
  EXPECT_LE(largest, 0.1) << "the way back jumped";
  const json ev = ctlJson({"events", "--last", "300"});
  EXPECT_TRUE(hasEvent(ev, "guard.recovering")) << ev.dump(2);
  bool past_peak_raised = false;
  for (const auto& e : ev.at("body").at("events"))
    past_peak_raised =
        past_peak_raised || (field(e, "code") == "alarm.raised" && field(e, "text").rfind("loop.past_peak", 0) == 0);
  EXPECT_TRUE(past_peak_raised) << ev.dump(2);
  std::cout << "[ measured ] from D = 5 (C_B " << samples[from].c_b << ") back to C_B = 1.117 +- 0.005 in " << back_s
            << " s after the controller started; largest step of D " << largest << " 1/min\n";
}

}  // namespace
}  // namespace cstr::test
