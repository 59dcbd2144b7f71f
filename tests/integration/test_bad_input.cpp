// Bad input of every kind, each refused with an error that names the field, none reaching the
// reactor, and counted (docs/reliability.md):
//  - a rogue DDS writer on cstr/command (NaN, infinities, out of range, foreign and hostile loop
//    ids, stale and future sample numbers, an unpaced burst) and on cstr/setpoint;
//  - malformed command lines of every executable;
//  - broken and hostile QoS files (garbage, empty, binary, missing, huge, a directory, deeply
//    nested, valid XML without our profiles) and security directories.
// test_control_loop.cpp has the first rogue-command test; this one counts every kind exactly.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <regex>
#include <sstream>

#include "harness.hpp"
#include "probe.hpp"

using namespace std::chrono_literals;
using cstr::test::Probe;
using cstr::test::Process;
namespace fs = std::filesystem;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using CommandWriter = cstr::dds::Writer<cstr::msg::Command>;
using SetpointWriter = cstr::dds::Writer<cstr::msg::Setpoint>;

class BadInput : public cstr::test::ServiceFixture {};

// The refusal count the plant reports in an event text: "... (N since last report)".
uint64_t reportedCount(const cstr::msg::Event& e) {
  static const std::regex re(R"(\((\d+) since last report\))");
  std::smatch m;
  const std::string& t = e.text();
  return std::regex_search(t, m, re) ? std::stoull(m[1]) : 0;
}

struct Tally {
  uint64_t sent = 0;
  uint64_t flush = 0;  // one-per-100 ms samples that make the plant report what it holds
};

}  // namespace

TEST_F(BadInput, RogueCommandsOfEveryKindAreRefusedAndCounted) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  auto last = [&] {
    cstr::msg::Measurement m;
    probe.lastMeasurement(m);
    return m;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return last().applied_controller() == "pid"; }, 30s)) << plant.log();
  ASSERT_TRUE(cstr::test::waitFor([&] { return last().seq() > 200; }, 30s));
  // Stronger than every controller: exclusive ownership hands the plant the rogue's samples
  // (a weaker rogue's samples are dropped by DDS before the plant's gate ever sees them).
  // cstr::dds::Participant's type support (KeyGuard) writes loop ids of any length, as any other
  // DDS implementation could.
  CommandWriter rogue(probe.participant(), cstr::dds::topic::kCommand, "command_writer",
                      cstr::dds::EndpointQos{.strength = 5000});
  ASSERT_TRUE(rogue.waitForMatched(1, 10000ms));
  std::string who = "rogue";
  auto send = [&](const std::string& loop, double u, uint64_t answers) {
    cstr::msg::Command c;
    c.loop_id(loop);
    c.controller_id(who);
    c.u(u);
    c.answers_seq(answers);
    c.active(true);
    c.epoch(1'000'000);
    c.wall_time_ns(cstr::dds::wallNowNs());
    return rogue.write(c);
  };
  auto paced = [](auto f) {
    f();
    std::this_thread::sleep_for(2ms);  // pacing below the plant's reader depth, not a synchronisation
  };
  const std::string long_id(5000, 'L');  // beyond the generated types' 255-character bound
  std::map<std::string, Tally> tally;    // event code -> what we sent
  const uint64_t now_seq = last().seq();
  const size_t events_before = probe.events().size();
  const size_t samples_before = probe.measurements().size();
  constexpr int kEach = 50;
  for (int i = 0; i < kEach; ++i) {
    for (double u : {std::nan(""), kInf, -kInf}) {
      paced([&] { send("R1", u, now_seq); });
      ++tally["command.refused.not-finite"].sent;
    }
    for (double u : {-1e-9, 5.000001, 1e308, -1e308}) {
      paced([&] { send("R1", u, now_seq); });
      ++tally["command.refused.out-of-range"].sent;
    }
    for (uint64_t a : {uint64_t{0}, uint64_t{1}, now_seq + 100000}) {  // stale, stale, not yet published
      paced([&] { send("R1", 1.0, a); });
      ++tally["command.refused.stale"].sent;
    }
    for (const std::string& l : {std::string("R9"), std::string(""), long_id}) {
      paced([&] { send(l, 1.0, now_seq); });
      ++tally["command.refused.wrong-loop"].sent;
    }
  }
  // A controller id of 5000 characters (the plant quotes it in its events and would echo an
  // applied one in every measurement) and one with control characters.
  for (const std::string& w : {std::string(5000, 'W'), std::string("ro\ngue\x01\x7f")}) {
    who = w;
    for (int i = 0; i < kEach; ++i) {
      paced([&] { send("R1", 1.0, now_seq); });  // a plausible value: only the id is wrong
      ++tally["command.refused.bad-source"].sent;
      paced([&] { send("R9", 1.0, now_seq); });
      ++tally["command.refused.wrong-loop"].sent;
    }
  }
  who = "rogue";
  // Many distinct foreign loop ids: each is a new DDS instance and a new entry in the plant.
  constexpr int kForeignIds = 200;
  for (int i = 0; i < kForeignIds; ++i) {
    paced([&] { send("Z" + std::to_string(i), 1.0, now_seq); });
    ++tally["command.refused.wrong-loop"].sent;
  }
  // The plant reports each kind at most once a second with the count since its last report.
  const size_t events_mark = probe.eventCount();
  for (const auto& [code, value, answers, id] : {std::tuple<std::string, double, uint64_t, std::string>{
                                                     "command.refused.not-finite", std::nan(""), now_seq, "rogue"},
                                                 {"command.refused.out-of-range", 50.0, now_seq, "rogue"},
                                                 {"command.refused.stale", 1.0, 0, "rogue"},
                                                 {"command.refused.bad-source", 1.0, now_seq, "bad id"}}) {
    auto& t = tally[code];
    t.flush = probe.sendUntilReported(code, events_mark, [&] {
      who = id;
      send("R1", value, answers);
      who = "rogue";
    });
    ASSERT_GT(t.flush, 0u) << code << "\n" << plant.log().substr(0, 6000);
  }
  // Events still on their way: wait until the counts stop changing for one probe cycle.
  auto reported = [&] {
    std::map<std::string, uint64_t> r;
    std::map<std::string, uint64_t> events;
    const auto es = probe.events();
    for (size_t i = events_before; i < es.size(); ++i) {
      r[es[i].code()] += reportedCount(es[i]);
      ++events[es[i].code()];
    }
    return std::make_pair(r, events);
  };
  // Paced at 2 ms, every sample normally reaches the gate and is counted exactly. The plant's
  // reader keeps the last 10 per loop (shared with the pid's commands), so a plant thread late
  // by 20 ms on a loaded host (ctest -j2) drops a few unread: allow 3 %, never more than sent.
  auto atLeast = [](const Tally& t) { return (97 * (t.sent + t.flush) + 99) / 100; };
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        const auto a = reported().first;
        for (const auto& [code, t] : tally)
          if (code != "command.refused.wrong-loop" && a.count(code) && a.at(code) < atLeast(t)) return false;
        return true;
      },
      10s));
  const auto [counts, events] = reported();

  // Phase 2: an unpaced burst of NaN; the reader's history (KEEP_LAST 10) may drop some before
  // the gate, which refuses the rest: none is applied either way.
  const uint64_t before_burst =
      counts.count("command.refused.not-finite") ? counts.at("command.refused.not-finite") : 0;
  constexpr int kBurst = 2000;
  for (int i = 0; i < kBurst; ++i) send("R1", std::nan(""), now_seq);
  const uint64_t burst_flush = probe.sendUntilReported("command.refused.not-finite", probe.eventCount(),
                                                       [&] { send("R1", std::nan(""), now_seq); });
  ASSERT_GT(burst_flush, 0u);
  const uint64_t burst_refused = reported().first["command.refused.not-finite"] - before_burst - burst_flush;

  // The rogue stops; its liveliness lapses and the genuine controller owns the loop again.
  const int64_t t_quiet = cstr::dds::wallNowNs();
  ASSERT_TRUE(
      cstr::test::waitFor([&] { return last().applied_controller() == "pid" && last().wall_time_ns() > t_quiet; }, 10s))
      << plant.log();

  std::printf("rogue command writer (strength 5000 > every controller):\n");
  std::printf("  %-30s %8s %8s %8s %8s\n", "kind", "sent", "flush", "refused", "events");
  for (const auto& [code, t] : tally) {
    const uint64_t refused = counts.count(code) ? counts.at(code) : 0;
    const uint64_t n_events = events.count(code) ? events.at(code) : 0;
    std::printf("  %-30s %8llu %8llu %8llu %8llu\n", code.c_str(), static_cast<unsigned long long>(t.sent),
                static_cast<unsigned long long>(t.flush), static_cast<unsigned long long>(refused),
                static_cast<unsigned long long>(n_events));
    if (code == "command.refused.wrong-loop") {
      // One event per foreign loop id, up to the plant's bound; the rest only counted.
      EXPECT_GE(n_events, 3u) << code;
      EXPECT_LE(n_events, 70u) << "the plant raises an event for every new foreign loop id: unbounded";
    } else {
      // Paced below the reader's depth: every sample that reached the gate was refused.
      EXPECT_GE(refused, atLeast(t)) << code << ": more than 3 % of the paced samples not counted";
      EXPECT_LE(refused, t.sent + t.flush) << code << ": counted more than were sent";
    }
  }
  std::printf("  unpaced burst of %d NaN: %llu refused by the gate, %llu dropped by the reader history\n", kBurst,
              static_cast<unsigned long long>(burst_refused),
              static_cast<unsigned long long>(kBurst - std::min<uint64_t>(burst_refused, kBurst)));
  // None reached the reactor.
  const auto ms = probe.measurements();
  size_t held = 0;
  for (size_t i = samples_before; i < ms.size(); ++i) {
    ASSERT_TRUE(ms[i].applied_controller() == "pid" || ms[i].applied_controller().empty())
        << "sample " << ms[i].seq() << " applied '" << ms[i].applied_controller().substr(0, 40) << "'";
    ASSERT_TRUE(std::isfinite(ms[i].u_applied()));
    ASSERT_GE(ms[i].u_applied(), 0.0);
    ASSERT_LE(ms[i].u_applied(), 5.0);
    held += ms[i].mode() == cstr::msg::PLANT_FAILSAFE;
  }
  // While the stronger rogue writes, DDS gives the plant nothing else: it holds (fail-safe). Safe,
  // but control is suspended: DDS Security is what keeps such a writer out (test_security.cpp).
  std::printf("  fail-safe hold while the rogue wrote: %zu of %zu samples\n", held, ms.size() - samples_before);
  EXPECT_TRUE(plant.running());
}

TEST_F(BadInput, RogueSetpointsAreRefused) {
  Probe probe(domain_);
  Process plant("cstr-plant", args({"--setpoint", "1.15"}));
  Process pid("cstr-controller", args({"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
  auto last = [&] {
    cstr::msg::Measurement m;
    probe.lastMeasurement(m);
    return m;
  };
  ASSERT_TRUE(cstr::test::waitFor([&] { return last().applied_controller() == "pid"; }, 30s)) << plant.log();
  SetpointWriter rogue(probe.participant(), cstr::dds::topic::kSetpoint, "state_writer");
  ASSERT_TRUE(rogue.waitForMatched(1, 10000ms));
  // C_B is at most ~1.27 mol/L at any dilution rate in [0, 5] 1/min (the reachable set).
  const double bad[] = {std::nan(""), kInf, -kInf, -1.0, 10.0, 1e300, -0.5};
  const size_t events_before = probe.events().size();
  size_t sent = 0;
  for (double v : bad) {
    cstr::msg::Setpoint s;
    s.loop_id("R1");
    s.value(v);
    s.requested_by("rogue");
    rogue.write(s);
    ++sent;
    // KEEP_LAST 1 on both sides: wait for this one's refusal before the next replaces it.
    ASSERT_TRUE(cstr::test::waitFor(
        [&] {
          const auto es = probe.events();
          size_t n = 0;
          for (size_t i = events_before; i < es.size(); ++i) n += es[i].code() == "setpoint.refused";
          return n >= sent;
        },
        10s))
        << "setpoint " << v << " was not refused\n"
        << plant.log();
  }
  // Another loop's setpoint is not this plant's business: ignored.
  {
    cstr::msg::Setpoint s;
    s.loop_id("R9");
    s.value(1.0);
    rogue.write(s);
  }
  // Positive control: a plausible setpoint from the same writer is applied (without DDS
  // Security anyone may do that: test_security.cpp).
  {
    cstr::msg::Setpoint s;
    s.loop_id("R1");
    s.value(1.12);
    s.requested_by("rogue");
    rogue.write(s);
  }
  ASSERT_TRUE(cstr::test::waitFor([&] { return last().setpoint() == 1.12; }, 10s));
  size_t refused = 0;
  const auto es = probe.events();
  for (size_t i = events_before; i < es.size(); ++i)
    if (es[i].code() == "setpoint.refused") {
      ++refused;
      EXPECT_NE(es[i].text().find("setpoint"), std::string::npos) << es[i].text();
    }
  for (const auto& m : probe.measurements()) {
    ASSERT_TRUE(m.setpoint() == 1.15 || m.setpoint() == 1.12) << "sample " << m.seq() << " setpoint " << m.setpoint();
    ASSERT_TRUE(std::isfinite(m.u_applied()));
  }
  std::printf("rogue setpoints: %zu sent, %zu refused (setpoint.refused), 1 foreign ignored, 1 plausible applied\n",
              sent, refused);
  EXPECT_EQ(refused, sent);
}

// ---------------------------------------------------------------------------------------------
// Command lines, QoS files and security directories
// ---------------------------------------------------------------------------------------------

namespace {

struct Case {
  std::string exe;
  std::vector<std::string> args;
  std::string expect;  // in stderr: names the field
  int exit_code = 2;   // 2 = bad arguments or config file; 1 = a bad database file
};

struct HostileFiles {
  std::string dir;
  std::string garbage, empty, binary, huge, nested, no_profiles, security_empty, security_garbage, db_garbage;
};

HostileFiles makeFiles() {
  HostileFiles f;
  f.dir = cstr::test::tempDir();
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string p = f.dir + "/" + name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  };
  f.garbage = write("garbage.xml", "<dds><profiles><participant profile_name=\"x\"><rtps></profiles>&&&");
  f.empty = write("empty.xml", "");
  std::string bin(4096, '\0');
  for (size_t i = 0; i < bin.size(); ++i) bin[i] = static_cast<char>((i * 131 + 7) & 0xff);
  f.binary = write("binary.xml", bin);
  // 8 MiB: valid XML (one long comment inside <dds>), far larger than any profiles file.
  f.huge = write("huge.xml", "<?xml version=\"1.0\"?><dds><!--" + std::string(8u << 20, 'x') + "--></dds>");
  std::string nested;
  for (int i = 0; i < 100000; ++i) nested += "<a>";
  f.nested = write("nested.xml", "<dds>" + nested + "</dds>");
  f.no_profiles = write("no_profiles.xml",
                        "<?xml version=\"1.0\"?><dds xmlns=\"http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles\">"
                        "<profiles><participant profile_name=\"other\"><rtps/></participant></profiles></dds>");
  f.security_empty = f.dir + "/security-empty";
  fs::create_directories(f.security_empty);
  f.security_garbage = f.dir + "/security-garbage";
  fs::create_directories(f.security_garbage);
  for (const char* n : {"identity_ca.pem", "plant_cert.pem", "plant_key.pem", "permissions_ca.pem", "governance.smime",
                        "plant_permissions.smime"})
    std::ofstream(f.security_garbage + "/" + n) << "-----BEGIN CERTIFICATE-----\nnot a certificate\n";
  f.db_garbage = write("garbage.db", "SQLite format 3\0 but not really" + std::string(4096, 'z'));
  return f;
}

void runCases(const std::vector<Case>& cases, const std::string& title) {
  std::printf("%s\n", title.c_str());
  size_t refused = 0;
  for (const auto& c : cases) {
    const auto r = cstr::test::run(c.exe, c.args, 30000ms);
    std::string line = r.error.substr(0, r.error.find('\n'));
    std::string shown;
    for (const auto& a : c.args) shown += (a.size() > 40 ? a.substr(0, 37) + "..." : a) + " ";
    std::printf("  %-16s %-60s -> %d  %s\n", c.exe.c_str(), shown.c_str(), r.exit_code, line.substr(0, 110).c_str());
    EXPECT_EQ(r.exit_code, c.exit_code) << c.exe << " " << shown << "\nstdout: " << r.output << "\nstderr: " << r.error;
    EXPECT_NE(r.error.find(c.expect), std::string::npos)
        << c.exe << " " << shown << ": the error does not name '" << c.expect << "':\n"
        << r.error;
    refused += r.exit_code == c.exit_code;
  }
  std::printf("  %zu of %zu refused as expected\n", refused, cases.size());
}

}  // namespace

TEST_F(BadInput, MalformedCommandLinesOfEveryExecutable) {
  const std::string d = std::to_string(domain_);
  std::vector<Case> cases = {
      // cstr-plant
      {"cstr-plant", {"--period", "abc"}, "--period"},
      {"cstr-plant", {"--period", "-1"}, "period"},
      {"cstr-plant", {"--period", "nan"}, "period"},
      {"cstr-plant", {"--period", "1e400"}, "period"},
      {"cstr-plant", {"--time-scale", "0"}, "time_scale"},
      {"cstr-plant", {"--domain", "999"}, "--domain"},
      {"cstr-plant", {"--domain", "-1"}, "--domain"},
      {"cstr-plant", {"--loop", "R 1"}, "loop"},
      {"cstr-plant", {"--loop", "R1,,R2"}, "loop"},
      {"cstr-plant", {"--loop", std::string(100, 'R')}, "loop"},
      {"cstr-plant", {"--loops", "0"}, "--loops"},
      // more loops than the default profiles' 10 instances: refused, not served in part
      {"cstr-plant", {"--loops", "20", "--domain", d}, "max_instances"},
      {"cstr-plant", {"--deadline-periods", "0.5"}, "deadline_periods"},
      {"cstr-plant", {"--setpoint", "5"}, "setpoint"},
      {"cstr-plant", {"--failsafe", "explode"}, "--failsafe"},
      {"cstr-plant", {"--safe-input", "9"}, "safe_input"},
      {"cstr-plant", {"--u-min", "3", "--u-max", "1"}, "u_m"},
      {"cstr-plant", {"--rtol", "-1"}, "rtol"},
      {"cstr-plant", {"--period"}, "--period"},
      {"cstr-plant", {"--no-such-option"}, "no-such-option"},
      // cstr-controller
      {"cstr-controller", {"--algorithm", "pid"}, "--id"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--loops", "20", "--domain", d}, "max_instances"},
      {"cstr-controller", {"--id", "pid"}, "--algorithm"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "fuzzy"}, "--algorithm"},
      {"cstr-controller", {"--id", "", "--algorithm", "pid"}, "id"},
      {"cstr-controller", {"--id", "a b", "--algorithm", "pid"}, "id"},
      {"cstr-controller", {"--id", std::string(33, 'x'), "--algorithm", "pid"}, "id"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--priority", "0"}, "priority"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--priority", "1000"}, "priority"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--lambda", "-0.5"}, "lambda"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "kp"}, "kp"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "kp=abc"}, "kp"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "kp=nan"}, "kp"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "kp=-1"}, "kp"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "nope=1"}, "nope"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "=1"}, "parameter"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "hybrid", "--set", "switching=chaos"}, "switching"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--set", "u_min=4", "--set", "u_max=1"}, "u_m"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--loop", "R/1"}, "loop"},
      {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--preset", "magic"}, "--preset"},
      // cstr-supervisor
      {"cstr-supervisor", {"--loop", "R1,bad id"}, "loop"},
      {"cstr-supervisor", {"--u-max", "-1"}, "u_max"},
      {"cstr-supervisor", {"--recovery-window", "nan"}, "recovery"},
      {"cstr-supervisor", {"--stale-status", "-3"}, "stale"},
      {"cstr-supervisor", {"--domain", "abc"}, "--domain"},
      // cstrctl
      {"cstrctl", {}, "subcommand"},
      {"cstrctl", {"explode"}, "explode"},
      {"cstrctl", {"setpoint"}, "VALUE"},
      {"cstrctl", {"setpoint", "abc", "--domain", d}, "setpoint"},
      {"cstrctl", {"setpoint", "nan", "--domain", d}, "setpoint"},
      {"cstrctl", {"setpoint", "1e999", "--domain", d}, "setpoint"},
      {"cstrctl", {"disturb", "--caf", "inf", "--domain", d}, "--caf"},
      {"cstrctl", {"tune", "pid", "kp", "--domain", d}, "kp"},
      {"cstrctl", {"tune", "pid", "kp=oops", "--domain", d}, "kp"},
      {"cstrctl", {"events", "--last", "0"}, "--last"},
      {"cstrctl", {"status", "--timeout", "0"}, "--timeout"},
      {"cstrctl", {"status", "--loop", "R 1", "--domain", d}, "loop"},
      {"cstrctl", {"swap"}, "ID"},
      // cstr-historian
      {"cstr-historian", {}, "subcommand"},
      {"cstr-historian", {"record"}, "--db"},
      {"cstr-historian", {"replay", "--db", "/nonexistent.db"}, "--db"},
      {"cstr-historian", {"export", "--db", "/nonexistent.db", "--topic", "measurement", "--csv", "-"}, "--db"},
      {"cstr-historian", {"record", "--db", "x.db", "--commit-ms", "abc"}, "--commit-ms"},
      {"cstr-historian", {"bench", "--out", "x", "--mode", "turbo"}, "--mode"},
      // cstr-sim
      {"cstr-sim", {"--controller", "fuzzy"}, "fuzzy"},
      {"cstr-sim", {"--dt", "-0.01"}, "dt"},
      {"cstr-sim", {"--lambda", "0"}, "lambda"},
      {"cstr-sim", {"--set", "kp"}, "kp"},
      {"cstr-sim", {"nosuchscenario"}, "nosuchscenario"},
  };
  runCases(cases, "malformed command lines (exit code 2 expected):");
}

TEST_F(BadInput, HostileQosFilesAndSecurityDirectories) {
  const HostileFiles f = makeFiles();
  // A valid historian database, for the historian's argument checks that come after opening it.
  const std::string db = f.dir + "/valid.db";
  fs::remove(db);
  ASSERT_EQ(cstr::test::run("cstr-historian", {"bench", "--out", db, "--rows", "100"}).exit_code, 0);
  const std::string d = std::to_string(domain_);
  std::vector<Case> cases;
  const std::vector<std::pair<std::string, std::vector<std::string>>> services = {
      {"cstr-plant", {}},      {"cstr-controller", {"--id", "pid", "--algorithm", "pid"}}, {"cstr-supervisor", {}},
      {"cstrctl", {"status"}}, {"cstr-historian", {"record", "--db", f.dir + "/rec.db"}},
  };
  for (const auto& [exe, base] : services) {
    auto with = [&](std::vector<std::string> extra) {
      auto a = base;
      a.insert(a.end(), {"--domain", d});
      a.insert(a.end(), extra.begin(), extra.end());
      return a;
    };
    cases.push_back({exe, with({"--qos", "/nonexistent/cstr_qos.xml"}), "--qos"});
    cases.push_back({exe, with({"--qos", f.dir}), "--qos"});  // a directory
    cases.push_back({exe, with({"--qos", f.garbage}), "qos file"});
    cases.push_back({exe, with({"--qos", f.empty}), "qos file"});
    cases.push_back({exe, with({"--qos", f.binary}), "qos file"});
    cases.push_back({exe, with({"--qos", f.huge}), "qos file"});
    cases.push_back({exe, with({"--qos", f.nested}), "qos file"});
    cases.push_back({exe, with({"--qos", f.no_profiles}), "profile"});
    cases.push_back({exe, with({"--security", "/nonexistent"}), "--security"});
    cases.push_back({exe, with({"--security", f.security_empty}), "security file missing"});
  }
  // The historian's own inputs: a file that is not its database (exit 1: a bad database file),
  // a bad time window or rate on a good one.
  cases.push_back(
      {"cstr-historian", {"export", "--db", f.db_garbage, "--topic", "measurement", "--csv", "-"}, f.db_garbage, 1});
  cases.push_back({"cstr-historian", {"verify", "--db", f.db_garbage}, f.db_garbage, 1});
  cases.push_back({"cstr-historian", {"replay", "--db", f.db_garbage, "--domain", d}, f.db_garbage, 1});
  cases.push_back({"cstr-historian",
                   {"export", "--db", db, "--topic", "measurement", "--from", "yesterday", "--csv", "-"},
                   "yesterday"});
  cases.push_back({"cstr-historian", {"export", "--db", db, "--topic", "nosuchtopic", "--csv", "-"}, "nosuchtopic"});
  cases.push_back({"cstr-historian", {"replay", "--db", db, "--domain", d, "--rate", "fast"}, "rate"});
  cases.push_back({"cstr-historian", {"replay", "--db", db, "--domain", d, "--topic", "gap"}, "gap"});
  runCases(cases, "hostile QoS files, security directories and databases:");
  // The same garbage through the environment instead of --qos (children inherit it).
  setenv("FASTRTPS_DEFAULT_PROFILES_FILE", f.garbage.c_str(), 1);
  runCases({{"cstr-plant", {"--domain", d}, "qos file"},
            {"cstr-controller", {"--id", "pid", "--algorithm", "pid", "--domain", d}, "qos file"}},
           "FASTRTPS_DEFAULT_PROFILES_FILE=<garbage>:");
  unsetenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  // The security files exist but are garbage: the participant cannot be created; the error says
  // where to look (Fast DDS itself does not say which file).
  const auto r = cstr::test::run("cstr-plant", {"--domain", d, "--security", f.security_garbage});
  std::printf("  cstr-plant --security <garbage certificates> -> %d  %s\n", r.exit_code,
              r.error.substr(0, r.error.find('\n')).c_str());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.error.find("security"), std::string::npos) << r.error;
}
