// cstr-historian with real processes: recording a live run through kill -9 and restart (gaps
// reported exactly), tamper detection, replay of the exact values at the requested rate, audit
// metrics equal to common/'s and re-execution that flags an altered command, and missing,
// corrupt or foreign files refused untouched. The pure parts are in tests/unit/test_historian_store.cpp.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/mount.h>
#include <sys/wait.h>

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include "cstr/control_session.hpp"
#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/metrics.hpp"
#include "cstr/scenario.hpp"
#include "cstr/dds/requests.hpp"
#include "dds/topic_codec.hpp"
#include "store/database.hpp"
#include "store/gap_tracker.hpp"
#include "store/schema.hpp"
#include "harness.hpp"
#include "sql_file.hpp"
#include "store/hash_chain.hpp"
#include "audit/reexecution.hpp"
#include "store/store.hpp"
#include "store/verify.hpp"

using namespace std::chrono_literals;
using cstr::test::Process;
using cstr::test::RunResult;
namespace fs = std::filesystem;
namespace h = cstr::historian;

using cstr::test::queryInt;
using cstr::test::Sql;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

int64_t countRows(const std::string& db, const std::string& table) {
  return queryInt(db, "SELECT count(*) FROM " + table);
}
int64_t lastSeq(const std::string& db) { return queryInt(db, "SELECT max(seq) FROM measurement"); }

// ---- DDS readers inside the test ------------------------------------------------------------
template <class T>
struct Collected {
  T sample;
  int64_t recv_ns;  // DDS reception timestamp at the test's reader
};

template <class T>
class Subscriber {
 public:
  Subscriber(cstr::dds::Participant& p, const char* topic, const std::string& profile,
             const cstr::dds::EndpointQos& edit = {})
      : reader_(p, topic, profile, nullptr, edit) {}
  // Takes what arrived; returns everything so far.
  const std::vector<Collected<T>>& poll() {
    T s;
    cstr::dds::SampleMeta info;
    while (reader_.take(s, &info)) got_.push_back({s, info.reception_ns});
    return got_;
  }
  cstr::dds::Reader<T>& reader() { return reader_; }

 private:
  cstr::dds::Reader<T> reader_;
  std::vector<Collected<T>> got_;
};
using MeasurementSub = Subscriber<cstr::msg::Measurement>;

const cstr::dds::EndpointQos kNoDeadline{.deadline_s = cstr::dds::EndpointQos::kForever, .keep_all = true};

bool controllerAvailable() { return fs::exists(cstr::test::bin("cstr-controller")); }

class Historian : public cstr::test::ServiceFixture {
 protected:
  void SetUp() override {
    ServiceFixture::SetUp();
    dir_ = cstr::test::tempDir();
  }
  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  // cstr-historian record: the subcommand comes before its options.
  std::vector<std::string> record(std::vector<std::string> extra) const {
    auto a = on(domain_, std::move(extra));
    a.insert(a.begin(), "record");
    return a;
  }

  // Records plant (+ pid controller when built) for `minutes` model minutes (= wall seconds).
  void recordRun(const std::string& db, double minutes) {
    Process historian("cstr-historian", record({"--db", db, "--commit-ms", "100"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "session") >= 1; }, 20s)) << historian.log();
    std::optional<Process> controller;
    if (controllerAvailable())
      controller.emplace("cstr-controller", on(domain_, {"--id", "pid", "--algorithm", "pid"}));
    Process plant("cstr-plant", on(domain_, {"--duration", std::to_string(minutes)}));
    ASSERT_EQ(plant.wait(std::chrono::milliseconds(static_cast<int>(minutes * 1000) + 30000)), 0) << plant.log();
    // The plant's last sample is committed within the commit latency bound.
    const auto last = std::llround(minutes / 0.01);
    ASSERT_TRUE(cstr::test::waitFor([&] { return lastSeq(db) >= last; }, 5s)) << historian.log();
    if (controller) controller->stop();
    EXPECT_EQ(historian.stop(10s), 0) << historian.log();
  }

  std::string dir_;
};

RunResult historian(const std::vector<std::string>& args) { return cstr::test::run("cstr-historian", args, 60s); }

}  // namespace

// ---- the executable -------------------------------------------------------------------------

TEST_F(Historian, EverySubcommandAnswersHelpAndVersion) {
  for (const std::string sub : {"record", "verify", "replay", "export", "audit", "schema", "bench"}) {
    const auto help = historian({sub, "--help"});
    EXPECT_EQ(help.exit_code, 0) << sub;
    EXPECT_NE(help.output.find("Usage"), std::string::npos) << sub;
    const auto version = historian({sub, "--version"});
    EXPECT_EQ(version.exit_code, 0) << sub;
    EXPECT_NE(version.output.find("cstr-historian "), std::string::npos) << sub << ": " << version.output;
  }
  EXPECT_EQ(historian({"--version"}).exit_code, 0);
  EXPECT_EQ(historian({"no-such-subcommand"}).exit_code, 2);
  EXPECT_EQ(historian({"verify"}).exit_code, 2);  // --db is required
}

TEST_F(Historian, KillNineMidRunThenRestartKeepsTheDatabaseAndReportsTheGapExactly) {
  const std::string db = path("live.db");
  cstr::dds::Participant me(cstr::dds::ParticipantOptions{domain_, "test", "", ""});
  MeasurementSub truth(me, cstr::dds::topic::kMeasurement, "measurement_reader", kNoDeadline);
  cstr::dds::Writer<cstr::msg::Setpoint> setpoints(me, cstr::dds::topic::kSetpoint, "state_writer");
  auto first = std::make_unique<Process>("cstr-historian", record({"--db", db, "--commit-ms", "50"}));
  ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "session") >= 1; }, 20s)) << first->log();
  std::optional<Process> controller;
  if (controllerAvailable()) controller.emplace("cstr-controller", on(domain_, {"--id", "pid", "--algorithm", "pid"}));
  Process plant("cstr-plant", on(domain_, {"--duration", "12"}));

  ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "measurement") >= 200; }, 30s)) << first->log();
  first->kill9();  // at whatever point of a batch it happens to be
  const auto seen_at_kill = truth.poll().size();
  // While it is down: a setpoint change (the plant raises setpoint.applied), and a second of samples.
  cstr::msg::Setpoint sp;
  sp.loop_id("R1");
  sp.value(1.15);
  sp.requested_by("test");
  sp.request_id(42);
  setpoints.write(sp);
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        const auto& got = truth.poll();
        return got.size() >= seen_at_kill + 100 && got.back().sample.setpoint() == 1.15;
      },
      20s));
  Process second("cstr-historian", record({"--db", db, "--commit-ms", "50"}));
  ASSERT_EQ(plant.wait(40s), 0) << plant.log();
  ASSERT_TRUE(cstr::test::waitFor([&] { return lastSeq(db) >= 1200; }, 10s)) << second.log();
  if (controller) controller->stop();
  ASSERT_EQ(second.stop(10s), 0) << second.log();

  // The file opens cleanly and its chain is intact, kill -9 notwithstanding.
  const auto verify = historian({"verify", "--db", db});
  EXPECT_EQ(verify.exit_code, 0) << verify.output << verify.error;

  Sql s(db);
  EXPECT_EQ(s.integer("SELECT count(*) FROM session"), 2);
  // No sample lost while the historian ran; every gap is an outage (the kill) or a join.
  EXPECT_EQ(s.integer("SELECT count(*) FROM gap WHERE kind IN ('loss', 'not_owner')"), 0);
  // The plant's measurements: exactly one outage gap, and it is exactly the missing seqs.
  const auto gaps = s.rows(
      "SELECT g.first_missing, g.last_missing, g.kind FROM gap g JOIN writer w ON w.rid = g.writer "
      "WHERE g.topic = 'cstr/measurement' AND g.basis = 'dds' ORDER BY g.rid");
  std::vector<std::pair<uint64_t, uint64_t>> outages;
  std::vector<std::pair<uint64_t, uint64_t>> joins;
  for (const auto& g : gaps) (g[2] == "outage" ? outages : joins).emplace_back(std::stoull(g[0]), std::stoull(g[1]));
  ASSERT_EQ(outages.size(), 1u) << "gaps: " << gaps.size();
  std::vector<uint64_t> seqs;
  for (const auto& r : s.rows("SELECT seq FROM measurement WHERE loop_id = 'R1' ORDER BY rid"))
    seqs.push_back(std::stoull(r[0]));
  ASSERT_GE(seqs.size(), 500u);
  std::vector<uint64_t> missing;
  for (std::size_t i = 1; i < seqs.size(); ++i) {
    ASSERT_GT(seqs[i], seqs[i - 1]) << "a sample stored twice or out of order";
    for (uint64_t k = seqs[i - 1] + 1; k < seqs[i]; ++k) missing.push_back(k);
  }
  ASSERT_FALSE(missing.empty());
  // One loop on one writer: DDS sequence number = Measurement.seq + 1.
  EXPECT_EQ(missing.front() + 1, outages[0].first);
  EXPECT_EQ(missing.back() + 1, outages[0].second);
  EXPECT_EQ(missing.size(), outages[0].second - outages[0].first + 1);
  if (joins.empty()) EXPECT_EQ(seqs.front(), 0u);
  else EXPECT_EQ(joins[0].second, seqs.front());  // everything before the first stored sample
  // ... and those samples were published: the test's own reader saw every one of them.
  std::set<uint64_t> seen;
  for (const auto& c : truth.poll()) seen.insert(c.sample.seq());
  for (uint64_t k : missing) EXPECT_TRUE(seen.count(k)) << "sample " << k << " reported missing but never published";
  EXPECT_EQ(seqs.back(), 1200u);

  // Durability gave back what the writers still held: the setpoint sent during the outage and
  // the plant's event about it, with no gap in the plant's event sequence.
  EXPECT_EQ(s.integer("SELECT count(*) FROM setpoint WHERE value = 1.15 AND request_id = 42"), 1);
  EXPECT_GE(s.integer("SELECT count(*) FROM event WHERE code = 'setpoint.applied' AND source = 'plant'"), 1);
  EXPECT_EQ(s.integer("SELECT count(*) FROM gap WHERE topic = 'cstr/event'"), 0);
  // The gap is also an event (historian.gap), recorded like any other.
  EXPECT_GE(s.integer("SELECT count(*) FROM event WHERE code = 'historian.gap' AND text LIKE '%outage%'"), 1);
}

// One recorded run shared by the verify, export and replay tests.
class RecordedRun : public Historian {
 protected:
  static void SetUpTestSuite() { db_.clear(); }
  void SetUp() override {
    Historian::SetUp();
    if (db_.empty()) {
      const std::string db = path("run.db");
      recordRun(db, 3.0);
      db_ = db;
      recorded_domain_ = domain_;
    }
    ASSERT_TRUE(fs::exists(db_));
  }
  std::string copyOf(const std::string& name) {
    const std::string p = path(name);
    fs::copy_file(db_, p, fs::copy_options::overwrite_existing);
    return p;
  }
  static std::string db_;
  static int recorded_domain_;
};
std::string RecordedRun::db_;
int RecordedRun::recorded_domain_ = -1;

TEST_F(RecordedRun, VerifyNamesAlteredDeletedAndInsertedRows) {
  const auto ok = historian({"verify", "--db", db_});
  ASSERT_EQ(ok.exit_code, 0) << ok.output << ok.error;
  EXPECT_NE(ok.output.find("OK:"), std::string::npos);
  // A wrong anchor: one verdict, FAILED, never OK beside it; exit 1.
  const auto anchored = historian({"verify", "--db", db_, "--expect-head", std::string(64, '0')});
  EXPECT_EQ(anchored.exit_code, 1) << anchored.output;
  EXPECT_EQ(anchored.output.find("OK"), std::string::npos) << anchored.output;
  EXPECT_EQ(anchored.output.rfind("FAILED: the chain does not match the anchor 000", 0), 0U) << anchored.output;
  EXPECT_NE(anchored.output.find("chain intact"), std::string::npos) << anchored.output;

  auto first = [](const RunResult& r) {
    const auto j = nlohmann::json::parse(r.output);
    return std::make_tuple(j["first_problem"]["kind"].get<std::string>(), j["first_problem"]["rid"].get<int64_t>(),
                           j["first_problem"]["table"].get<std::string>());
  };
  Sql orig(db_);
  const int64_t mid = orig.integer("SELECT rid FROM measurement ORDER BY rid LIMIT 1 OFFSET 100");
  const int64_t event_rid = orig.integer("SELECT rid FROM event ORDER BY rid LIMIT 1");
  ASSERT_GT(mid, 0);

  {  // altered value
    const std::string db = copyOf("altered.db");
    Sql(db, true).exec("UPDATE measurement SET c_b = c_b + 1e-9 WHERE rid = " + std::to_string(mid));
    const auto r = historian({"verify", "--db", db, "--json"});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(first(r), std::make_tuple(std::string("altered"), mid, std::string("measurement"))) << r.output;
    EXPECT_NE(historian({"verify", "--db", db}).output.find("rid " + std::to_string(mid)), std::string::npos);
  }
  {  // deleted row
    const std::string db = copyOf("deleted.db");
    Sql(db, true).exec("DELETE FROM measurement WHERE rid = " + std::to_string(mid));
    const auto r = historian({"verify", "--db", db, "--json"});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(first(r), std::make_tuple(std::string("deleted"), mid, std::string(""))) << r.output;
  }
  {  // inserted row, taking the record id of an existing event row
    const std::string db = copyOf("inserted.db");
    Sql(db, true).exec(
        "INSERT INTO measurement SELECT " + std::to_string(event_rid) +
        ", session, recv_ns, src_ns, writer, dds_seq, loop_id, seq, model_time, wall_ns, c_a, c_b + 0.5, "
        "c_af, setpoint, u_applied, applied_controller, applied_command_seq, mode, hash FROM measurement "
        "WHERE rid = " +
        std::to_string(mid));
    const auto r = historian({"verify", "--db", db, "--json"});
    EXPECT_EQ(r.exit_code, 1);
    EXPECT_EQ(first(r), std::make_tuple(std::string("inserted"), event_rid, std::string("measurement"))) << r.output;
  }
  {  // inserted row appended with a fresh record id
    const std::string db = copyOf("appended.db");
    Sql w(db, true);
    w.exec(
        "INSERT INTO measurement (session, recv_ns, src_ns, writer, dds_seq, loop_id, seq, model_time, wall_ns, c_a, "
        "c_b, c_af, setpoint, u_applied, applied_controller, applied_command_seq, mode, hash) SELECT session, recv_ns, "
        "src_ns, writer, dds_seq, loop_id, seq, model_time, wall_ns, c_a, c_b, c_af, setpoint, u_applied, "
        "applied_controller, applied_command_seq, mode, hash FROM measurement WHERE rid = " +
        std::to_string(mid));
    const int64_t added = w.integer("SELECT max(rid) FROM measurement");
    const auto r = historian({"verify", "--db", db, "--json"});
    EXPECT_EQ(r.exit_code, 1);
    const auto [kind, rid, table] = first(r);
    EXPECT_EQ(kind, "inserted") << r.output;
    EXPECT_EQ(rid, added);
    EXPECT_EQ(table, "measurement");
  }
  // The audit carries the verification result.
  const auto out = path("audit-altered");
  const auto a = historian({"audit", "--db", path("altered.db"), "--out", out, "--no-png"});
  EXPECT_EQ(a.exit_code, 1);
  EXPECT_FALSE(nlohmann::json::parse(slurp(out + "/audit.json"))["summary"]["chain_ok"].get<bool>());
}

TEST_F(RecordedRun, ExportWritesTheWindowAsCsvAndNeverOverwrites) {
  const std::string csv = path("m.csv");
  fs::remove(csv);
  const auto r =
      historian({"export", "--db", db_, "--topic", "measurement", "--from", "+0.5", "--to", "+1.5", "--csv", csv});
  ASSERT_EQ(r.exit_code, 0) << r.error;
  std::ifstream f(csv);
  std::string header;
  std::getline(f, header);
  EXPECT_EQ(header.rfind("src_utc,rid,session,recv_ns,src_ns,writer,dds_seq,loop_id,seq,model_time", 0), 0u) << header;
  int lines = 0;
  for (std::string l; std::getline(f, l);) ++lines;
  Sql s(db_);
  // "+S" counts from the first recorded measurement, not from older durable rows of other topics.
  const int64_t t0 = s.integer("SELECT min(src_ns) FROM measurement");
  const int64_t expected =
      s.integer("SELECT count(*) FROM measurement WHERE src_ns >= " + std::to_string(t0 + 500000000) +
                " AND src_ns <= " + std::to_string(t0 + 1500000000));
  EXPECT_EQ(lines, expected);
  EXPECT_GT(lines, 50);
  const auto again = historian({"export", "--db", db_, "--topic", "measurement", "--csv", csv});
  EXPECT_EQ(again.exit_code, 2) << "an existing CSV must not be replaced without --overwrite";
}

// Every topic's count in the window [from, to] of src_ns, and in [a, b] of recv_ns (a seek).
// `only`: those tables (empty = every topic).
nlohmann::json mcapExpectation(const std::string& db, int64_t from, int64_t to, int64_t a, int64_t b,
                               const std::set<std::string>& only = {}) {
  Sql s(db);
  nlohmann::json counts = nlohmann::json::object(), seek = nlohmann::json::object();
  for (const auto& t : h::allTables()) {
    if (!t.dds_sample || (!only.empty() && !only.count(std::string(t.name)))) continue;
    const std::string in = " FROM " + std::string(t.name) + " WHERE src_ns >= " + std::to_string(from) +
                           " AND src_ns <= " + std::to_string(to);
    if (const auto n = s.integer("SELECT count(*)" + in)) counts[std::string(t.topic)] = n;
    if (const auto n = s.integer("SELECT count(*)" + in + " AND recv_ns >= " + std::to_string(a) +
                                 " AND recv_ns <= " + std::to_string(b)))
      seek[std::string(t.topic)] = n;
  }
  return {{"counts", counts},
          {"seek", {{"start_ns", std::to_string(a)}, {"end_ns", std::to_string(b)}, {"counts", seek}}}};
}

TEST_F(RecordedRun, ExportMcapIsReadByAnIndependentReaderWithEveryTopicCountAndSeek) {
  // @mcap/core under node, installed by scripts/setup.sh into tests/mcap/node_modules.
  const std::string checker = std::string(CSTR_SOURCE_DIR) + "/tests/mcap";
  if (!fs::exists(checker + "/node_modules/@mcap/core") || std::system("node --version >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "SKIPPED: no independent MCAP reader: " << checker
                 << "/node_modules/@mcap/core or node is missing; run scripts/setup.sh";
  Sql s(db_);
  const int64_t lo = s.integer("SELECT min(recv_ns) FROM measurement");
  const int64_t hi = s.integer("SELECT max(recv_ns) FROM measurement");
  const auto check = [&](const std::vector<std::string>& window, const nlohmann::json& expected) {
    const std::string mcap = path("run.mcap"), exp = path("run.expected.json");
    std::ofstream(exp) << expected.dump();
    std::vector<std::string> args{"export", "--db", db_, "--mcap", mcap, "--overwrite", "--json"};
    args.insert(args.end(), window.begin(), window.end());
    const auto r = historian(args);
    ASSERT_EQ(r.exit_code, 0) << r.output << r.error;
    const auto out = nlohmann::json::parse(r.output);
    EXPECT_TRUE(out["verified"].get<bool>());
    EXPECT_EQ(out["per_topic"], expected["counts"]) << r.output;
    // node from PATH (the harness runs only our own executables); paths without quotes inside.
    const std::string log = path("node.log");
    const int rc = std::system(
        ("timeout 120 node '" + checker + "/check_mcap.mjs' '" + mcap + "' '" + exp + "' > '" + log + "' 2>&1")
            .c_str());
    EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << slurp(log);
    EXPECT_NE(slurp(log).find("mcap ok"), std::string::npos) << slurp(log);
  };
  // The whole record: every topic a channel (at least measurement, event, controller status).
  const auto all = mcapExpectation(db_, INT64_MIN, INT64_MAX, lo + (hi - lo) / 3, lo + 2 * (hi - lo) / 3);
  EXPECT_GE(all["counts"].size(), 3u) << all.dump();
  check({}, all);
  // A window of source time: the same counts as the database has there.
  // Whole milliseconds: the ISO-8601 instants of --from/--to (isoUtc) carry no finer digits.
  const int64_t t0 = s.integer("SELECT min(src_ns) FROM measurement") / 1'000'000 * 1'000'000;
  const auto part = mcapExpectation(db_, t0 + 500'000'000, t0 + 1'500'000'000, lo, lo + (hi - lo) / 2);
  check({"--from", h::isoUtc(t0 + 500'000'000), "--to", h::isoUtc(t0 + 1'500'000'000)}, part);
  // --topic narrows the channels to those topics.
  const auto two = mcapExpectation(db_, INT64_MIN, INT64_MAX, lo, hi, {"measurement", "event"});
  ASSERT_EQ(two["counts"].size(), 2u) << two.dump();
  check({"--topic", "measurement,cstr/event"}, two);
}

TEST_F(RecordedRun, ExportMcapRefusesAnAlteredDatabaseUnlessUnverified) {
  const std::string db = copyOf("altered-mcap.db");
  Sql orig(db_);
  const int64_t mid = orig.integer("SELECT rid FROM measurement ORDER BY rid LIMIT 1 OFFSET 50");
  Sql(db, true).exec("UPDATE measurement SET c_b = c_b + 1e-9 WHERE rid = " + std::to_string(mid));
  const std::string mcap = path("altered.mcap");
  fs::remove(mcap);
  const auto r = historian({"export", "--db", db, "--mcap", mcap});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.error.find("fails verification (altered at rid " + std::to_string(mid)), std::string::npos) << r.error;
  EXPECT_FALSE(fs::exists(mcap)) << "nothing written for a file that fails verification";
  EXPECT_FALSE(fs::exists(mcap + ".partial"));

  const auto u = historian({"export", "--db", db, "--mcap", mcap, "--unverified", "--json"});
  ASSERT_EQ(u.exit_code, 0) << u.error;
  EXPECT_FALSE(nlohmann::json::parse(u.output)["verified"].get<bool>());
  EXPECT_EQ(nlohmann::json::parse(u.output)["per_topic"]["cstr/measurement"].get<int64_t>(),
            orig.integer("SELECT count(*) FROM measurement"));
  // The intact original exports; an existing file is not replaced without --overwrite.
  EXPECT_EQ(historian({"export", "--db", db_, "--mcap", mcap}).exit_code, 2);
  EXPECT_EQ(historian({"export", "--db", db_, "--mcap", mcap, "--overwrite"}).exit_code, 0);
  // --csv and --mcap together, or CSV without a topic: refused as bad arguments.
  EXPECT_EQ(historian({"export", "--db", db_, "--mcap", mcap, "--csv", path("x.csv")}).exit_code, 2);
  EXPECT_EQ(historian({"export", "--db", db_, "--csv", path("x.csv")}).exit_code, 2);
  EXPECT_EQ(historian({"export", "--db", db_, "--mcap", mcap, "--overwrite", "--topic", "gap"}).exit_code, 2);
}

TEST_F(RecordedRun, ReplayRepublishesTheExactValuesAtTheRequestedRate) {
  const int replay_domain = cstr::test::uniqueDomain();
  // Refused on the recorded domain, with a clear reason.
  const auto refused = historian({"replay", "--db", db_, "--domain", std::to_string(recorded_domain_), "--probe", "0"});
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_NE(refused.error.find("recorded"), std::string::npos) << refused.error;

  Sql s(db_);
  const auto recorded = s.rows(
      "SELECT seq, model_time, c_a, c_b, c_af, setpoint, u_applied, applied_controller, mode, "
      "src_ns FROM measurement WHERE loop_id = 'R1' ORDER BY src_ns, rid");
  ASSERT_GT(recorded.size(), 200u);
  auto check = [&](const std::string& rate, double factor) {
    cstr::dds::Participant me(cstr::dds::ParticipantOptions{replay_domain, "watcher", "", ""});
    MeasurementSub watcher(me, cstr::dds::topic::kMeasurement, "measurement_reader", kNoDeadline);
    const auto r =
        historian({"replay", "--db", db_, "--domain", std::to_string(replay_domain), "--rate", rate, "--topic",
                   "measurement", "--loop", "R1", "--wait-readers", "1", "--probe", "0.5", "--json"});
    ASSERT_EQ(r.exit_code, 0) << r.error;
    ASSERT_TRUE(cstr::test::waitFor([&] { return watcher.poll().size() >= recorded.size(); }, 10s));
    const auto& got = watcher.poll();
    ASSERT_EQ(got.size(), recorded.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      const auto& m = got[i].sample;
      const auto& row = recorded[i];
      ASSERT_EQ(m.seq(), std::stoull(row[0])) << i;
      EXPECT_EQ(m.model_time(), std::stod(row[1])) << i;
      EXPECT_EQ(m.c_a(), std::stod(row[2])) << i;
      EXPECT_EQ(m.c_b(), std::stod(row[3])) << i;
      EXPECT_EQ(m.c_af(), std::stod(row[4])) << i;
      EXPECT_EQ(m.setpoint(), std::stod(row[5])) << i;
      EXPECT_EQ(m.u_applied(), std::stod(row[6])) << i;
      EXPECT_EQ(m.applied_controller(), row[7]) << i;
      EXPECT_EQ(m.loop_id(), "R1");
    }
    const double recorded_span = static_cast<double>(std::stoll(recorded.back()[9]) - std::stoll(recorded.front()[9]));
    const double replay_span = static_cast<double>(got.back().recv_ns - got.front().recv_ns);
    const auto summary = nlohmann::json::parse(r.output);
    if (factor > 0) {
      // Paced by source time: the replay takes recorded_span / rate, within 10 %.
      EXPECT_NEAR(replay_span / (recorded_span / factor), 1.0, 0.10) << rate << ": " << r.output;
    } else {
      EXPECT_GT(summary["speed"].get<double>(), 5.0) << r.output;
    }
    std::printf("[ replay %s ] %zu samples, recorded %.3f s, replayed in %.3f s (reader clock): %.2f x; replayer: %s\n",
                rate.c_str(), got.size(), recorded_span * 1e-9, replay_span * 1e-9, recorded_span / replay_span,
                r.output.c_str());
  };
  check("1", 1.0);
  check("4x", 4.0);
  check("max", 0.0);

  // Inside a partition (what --force on the recorded domain implies): a reader in the default
  // partition never matches, so the replayer waits for it in vain (exit 4) and it receives nothing.
  {
    cstr::dds::Participant me(cstr::dds::ParticipantOptions{replay_domain, "outsider", "", ""});
    MeasurementSub outsider(me, cstr::dds::topic::kMeasurement, "measurement_reader", kNoDeadline);
    const auto r = historian({"replay", "--db", db_, "--domain", std::to_string(replay_domain), "--rate", "max",
                              "--topic", "measurement", "--partition", "audit", "--wait-readers", "1", "--wait-timeout",
                              "2", "--probe", "0"});
    EXPECT_EQ(r.exit_code, 4) << r.error;
    EXPECT_TRUE(outsider.poll().empty());
  }

  // A live plant on the target domain: refused.
  const int live_domain = cstr::test::uniqueDomain();
  Process plant("cstr-plant", on(live_domain, {"--duration", "30"}));
  const auto live = historian({"replay", "--db", db_, "--domain", std::to_string(live_domain), "--probe", "5"});
  EXPECT_EQ(live.exit_code, 2);
  EXPECT_NE(live.error.find("live"), std::string::npos) << live.error;
}

TEST_F(Historian, AuditMetricsEqualCommonsAndReexecutionFlagsAnAlteredCommand) {
  if (!controllerAvailable()) GTEST_SKIP() << "cstr-controller is not built";
  const std::string db = path("audit.db");
  cstr::dds::Participant me(cstr::dds::ParticipantOptions{domain_, "test", "", ""});
  MeasurementSub truth(me, cstr::dds::topic::kMeasurement, "measurement_reader", kNoDeadline);
  cstr::dds::Writer<cstr::msg::Setpoint> setpoints(me, cstr::dds::topic::kSetpoint, "state_writer");
  {
    Process rec("cstr-historian", record({"--db", db, "--commit-ms", "100"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "session") >= 1; }, 20s)) << rec.log();
    Process controller("cstr-controller", on(domain_, {"--id", "pid", "--algorithm", "pid"}));
    Process plant("cstr-plant", on(domain_, {"--duration", "8"}));
    // Step the setpoint once the controller is in charge.
    ASSERT_TRUE(cstr::test::waitFor(
        [&] {
          const auto& g = truth.poll();
          return !g.empty() && g.back().sample.applied_controller() == "pid" && g.back().sample.seq() > 100;
        },
        30s));
    cstr::msg::Setpoint sp;
    sp.loop_id("R1");
    sp.value(1.2);
    sp.requested_by("test");
    sp.request_id(7);
    setpoints.write(sp);
    ASSERT_EQ(plant.wait(40s), 0) << plant.log();
    ASSERT_TRUE(cstr::test::waitFor([&] { return lastSeq(db) >= 800; }, 5s)) << rec.log();
    controller.stop();
    ASSERT_EQ(rec.stop(10s), 0) << rec.log();
  }
  const std::string out = path("audit");
  const auto a = historian({"audit", "--db", db, "--out", out});
  // The test's setpoint names no authenticated identity: its one finding (exit 5, PASS WITH FINDINGS).
  ASSERT_EQ(a.exit_code, 5) << a.output << a.error;
  ASSERT_TRUE(fs::exists(out + "/audit.md"));
  ASSERT_TRUE(fs::exists(out + "/audit-R1.png"));
  EXPECT_FALSE(fs::exists(out + "/audit-R1.png.dat"));
  EXPECT_FALSE(fs::exists(out + "/audit-R1.png.gp"));
  const auto j = nlohmann::json::parse(slurp(out + "/audit.json"));
  EXPECT_TRUE(j["summary"]["chain_ok"].get<bool>());
  EXPECT_EQ(j["summary"]["verdict"], "PASS WITH FINDINGS");
  for (const auto& f : j["findings"]["items"]) EXPECT_EQ(f["kind"], "identity.unauthenticated") << f.dump();

  // The step segment's metrics against cstr::stepMetrics on the same rows.
  const nlohmann::json* step = nullptr;
  for (const auto& seg : j["loops"]["R1"]["segments"])
    if (seg["kind"] == "setpoint step") step = &seg;
  ASSERT_NE(step, nullptr) << j["loops"]["R1"]["segments"].dump();
  EXPECT_EQ((*step)["metrics_kind"], "step");
  Sql s(db);
  const std::string where =
      " FROM measurement WHERE loop_id = 'R1' AND rid >= " + std::to_string((*step)["first_rid"].get<int64_t>()) +
      " AND rid <= " + std::to_string((*step)["last_rid"].get<int64_t>()) + " ORDER BY rid";
  const auto t = s.reals("SELECT model_time" + where);
  const auto y = s.reals("SELECT c_b" + where);
  const auto r = s.reals("SELECT setpoint" + where);
  const auto u = s.reals("SELECT u_applied" + where);
  ASSERT_GT(t.size(), 200u);
  const auto m = cstr::stepMetrics(t, y, r, u, cstr::StepWindow{t.front(), y.front(), r.front()});
  const auto& jm = (*step)["metrics"];
  auto same = [&](const char* key, double expected) {
    if (std::isnan(expected)) EXPECT_TRUE(jm[key].is_null()) << key;
    else EXPECT_DOUBLE_EQ(jm[key].get<double>(), expected) << key;
  };
  same("rise_time", m.rise_time);
  same("settling_time", m.settling_time);
  same("overshoot_pct", m.overshoot_pct);
  same("peak_time", m.peak_time);
  same("iae", m.iae);
  same("ise", m.ise);
  same("itae", m.itae);
  same("u_total_variation", m.u_total_variation);
  EXPECT_GT(m.iae, 0.0);

  // Re-execution explains every recorded command of the pid controller.
  const auto& runs = j["loops"]["R1"]["reexecution"];
  ASSERT_EQ(runs.size(), 1u) << runs.dump();
  EXPECT_EQ(runs[0]["controller"], "pid");
  EXPECT_GT(runs[0]["compared"].get<uint64_t>(), 400u) << runs.dump();
  EXPECT_EQ(runs[0]["unexplained_count"].get<uint64_t>(), 0u) << runs.dump();

  // Alter one command: exactly that one is flagged (and the chain no longer verifies).
  const std::string altered = path("audit-altered.db");
  fs::copy_file(db, altered);
  const int64_t victim = s.integer("SELECT rid FROM command ORDER BY rid LIMIT 1 OFFSET 200");
  Sql(altered, true).exec("UPDATE command SET u = u + 0.001 WHERE rid = " + std::to_string(victim));
  const std::string out2 = path("audit2");
  const auto b = historian({"audit", "--db", altered, "--out", out2, "--no-png"});
  EXPECT_EQ(b.exit_code, 1);
  const auto j2 = nlohmann::json::parse(slurp(out2 + "/audit.json"));
  const auto& un = j2["loops"]["R1"]["reexecution"][0]["unexplained"];
  ASSERT_EQ(un.size(), 1u) << un.dump();
  EXPECT_EQ(un[0]["rid"].get<int64_t>(), victim);
  EXPECT_NEAR(un[0]["difference"].get<double>(), 0.001, 1e-12);
  EXPECT_FALSE(j2["summary"]["chain_ok"].get<bool>());

  // Replayed to a supervisor that decided before the step is replayed: it must stand for the
  // replayed 1.2, as the replayed plant shows, not the 1.117 it took from the first measurement.
  const int replay_domain = cstr::test::uniqueDomain();
  const std::string rd = std::to_string(replay_domain);
  Process supervisor("cstr-supervisor", {"--domain", rd, "--log-level", "info"});
  std::this_thread::sleep_for(2s);  // past its recovery window: it decides on the first measurement
  const auto rep = historian({"replay", "--db", db, "--domain", rd, "--rate", "1", "--probe", "0.5"});
  ASSERT_EQ(rep.exit_code, 0) << rep.error;
  nlohmann::json body;
  ASSERT_TRUE(cstr::test::waitFor(
      [&] {
        const auto st = cstr::test::run("cstrctl", {"--domain", rd, "--json", "status", "--timeout", "3"}, 30s);
        const auto js = nlohmann::json::parse(st.output, nullptr, false);
        if (js.is_discarded() || !js.contains("body") || !js["body"]["plant"].is_object()) return false;
        body = js["body"];
        return body["plant"]["setpoint"] == 1.2;
      },
      20s))
      << supervisor.log();
  EXPECT_EQ(body["setpoint"], 1.2) << body.dump() << "\n" << supervisor.log();
  EXPECT_NE(supervisor.log().find("setpoint.adopted"), std::string::npos) << supervisor.log();
}

// The service part of issue 26's "the audit explains every command": a live run with pid and mpc
// behind the supervisor, swapped pid -> mpc -> pid, with a setpoint step and an unmeasured feed
// step (C_Af 10 -> 11) while mpc is in charge, recorded twice: from before the controllers started
// (an exact start) and by a historian that joins during the setpoint step's transient (a warm
// start, as after a historian's restart). The re-execution feeds each record through the same
// ControlSession and law as cstr-controller: every compared command of both controllers must be
// reproduced within the audit's tolerance (1e-9 + 1e-9 |u|), nothing of their declarations ignored.
TEST_F(Historian, AuditReexecutesEveryCommandOfALiveMpcRunWithSwapsAndAFeedStep) {
  if (!controllerAvailable()) GTEST_SKIP() << "cstr-controller is not built";
  const std::string db = path("mpc.db"), joined = path("mpc-joined.db");
  auto ctl = [&](std::vector<std::string> a) { return cstr::test::run("cstrctl", on(domain_, std::move(a)), 30s); };
  auto appliedBy = [&](const std::string& id) {
    const auto st = ctl({"--json", "status", "--timeout", "3"});
    const auto js = nlohmann::json::parse(st.output, nullptr, false);
    return !js.is_discarded() && js.value("ok", false) && js["body"]["plant"].is_object() &&
           js["body"]["plant"]["applied_controller"] == id && js["body"]["active"]["id"] == id;
  };
  // The sample where the plant first applied `id`, from the supervisor's reply (0: refused).
  auto swapTo = [&](const std::string& id) -> int64_t {
    const auto r = ctl({"--json", "swap", id});
    const auto js = nlohmann::json::parse(r.output, nullptr, false);
    if (r.exit_code != 0 || js.is_discarded() || !js.value("ok", false)) return 0;
    return js["body"]["sample"].get<int64_t>();
  };
  // Model time, as the record has it: the historian's newest committed sample.
  auto recordedUpTo = [&](int64_t seq) { return cstr::test::waitFor([&] { return lastSeq(db) >= seq; }, 60s); };
  int64_t to_mpc = 0, to_pid = 0;
  {
    Process rec("cstr-historian", record({"--db", db, "--commit-ms", "100"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "session") >= 1; }, 20s)) << rec.log();
    Process plant("cstr-plant", on(domain_, {"--log-level", "warn"}));
    // The controllers start once the record holds the plant's samples: it holds their first one.
    ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "measurement") >= 5; }, 20s)) << rec.log();
    Process pid("cstr-controller", on(domain_, {"--id", "pid", "--algorithm", "pid", "--priority", "10"}));
    Process mpc("cstr-controller", on(domain_, {"--id", "mpc", "--algorithm", "mpc", "--priority", "5"}));
    Process sup("cstr-supervisor", on(domain_, {"--initial-controller", "pid"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return appliedBy("pid"); }, 30s)) << sup.log();
    to_mpc = swapTo("mpc");
    ASSERT_GT(to_mpc, 0);
    ASSERT_EQ(ctl({"setpoint", "1.2"}).exit_code, 0);
    Process late("cstr-historian", record({"--db", joined, "--commit-ms", "100"}));
    ASSERT_TRUE(recordedUpTo(lastSeq(db) + 300));
    ASSERT_EQ(ctl({"disturb", "--caf", "11"}).exit_code, 0);
    ASSERT_TRUE(recordedUpTo(lastSeq(db) + 400));
    to_pid = swapTo("pid");
    ASSERT_GT(to_pid, to_mpc);
    ASSERT_TRUE(recordedUpTo(to_pid + 100));
    const int64_t joined_last = lastSeq(db);
    ASSERT_TRUE(cstr::test::waitFor([&] { return lastSeq(joined) >= joined_last; }, 5s));
    ASSERT_EQ(late.stop(10s), 0) << late.log();
    // mpc once more, in the economic mode tuned in live, in the complete record only: its statuses
    // carry the target beside the parameters ("_target"), which the re-execution must not take
    // for one (ignored_parameters below). Not in the joined record: a warm re-execution of the
    // economic mode differs by up to 5e-8 1/min (docs/mpc.md, "Maximum yield").
    ASSERT_GT(swapTo("mpc"), to_pid);
    ASSERT_EQ(ctl({"tune", "mpc", "max_yield=1"}).exit_code, 0);
    ASSERT_TRUE(recordedUpTo(lastSeq(db) + 300));
    EXPECT_GT(queryInt(db,
                       "SELECT count(*) FROM controller_status WHERE controller_id = 'mpc' AND "
                       "json_extract(parameters, '$._target') BETWEEN 1.30 AND 1.37"),
              0)
        << "the most C_B left of the peak at C_Af = 11: 1.3646 (docs/mpc.md)";
    const int64_t back_to_pid = swapTo("pid");
    ASSERT_GT(back_to_pid, to_pid);
    ASSERT_TRUE(recordedUpTo(back_to_pid + 100));
    EXPECT_EQ(plant.stop(10s), 0) << plant.log();
    const int64_t last = lastSeq(db);
    ASSERT_TRUE(cstr::test::waitFor([&] { return lastSeq(db) == last; }, 5s));
    sup.stop();
    pid.stop();
    mpc.stop();
    ASSERT_EQ(rec.stop(10s), 0) << rec.log();
  }
  for (const auto& [file, start, least] :
       {std::tuple{db, std::string("exact"), static_cast<uint64_t>(to_pid - to_mpc) * 95 / 100},
        std::tuple{joined, std::string("warm"), uint64_t{100}}}) {
    SCOPED_TRACE(file);
    const std::string out = file + ".audit";
    const auto a = historian({"audit", "--db", file, "--out", out, "--no-png"});
    // cstrctl's requests name no authenticated identity, and a busy host may leave a short
    // fail-safe (4 samples in a CI run): those are its only findings (exit 5). The re-execution
    // explains the commands around one (the plant holds its input; the law is fed what it applied).
    ASSERT_EQ(a.exit_code, 5) << a.output << a.error;
    const auto j = nlohmann::json::parse(slurp(out + "/audit.json"));
    EXPECT_TRUE(j["summary"]["chain_ok"].get<bool>());
    for (const auto& f : j["findings"]["items"]) {
      const std::string kind = f["kind"].get<std::string>();
      EXPECT_TRUE(kind == "identity.unauthenticated" || (kind == "failsafe" && f["count"].get<uint64_t>() <= 20))
          << f.dump();
    }
    const auto& runs = j["loops"]["R1"]["reexecution"];
    ASSERT_EQ(runs.size(), 2u) << runs.dump(1);
    for (const auto& r : runs) {
      const std::string id = r["controller"].get<std::string>();
      SCOPED_TRACE(id);
      EXPECT_EQ(r["algorithm"], id);
      EXPECT_TRUE(r["error"].get<std::string>().empty()) << r["error"];
      EXPECT_EQ(r["start"].get<std::string>().rfind(start, 0), 0u) << r["start"];
      EXPECT_TRUE(r["ignored_parameters"].empty()) << r["ignored_parameters"].dump();
      // Re-executed with the timing each controller's status declared (its defaults here).
      EXPECT_EQ(r["timing"], "declared");
      EXPECT_EQ(r["period_min"].get<double>(), 0.01);
      EXPECT_EQ(r["deadline_periods"].get<double>(), 3.0);
      // The record holds the owner's commands only (exclusive ownership): mpc's from the swap to it
      // to the swap back, pid's before and after. Not checked: the few the historian received before
      // the measurement they answer (its readers' order), as for every law.
      if (id == "mpc") EXPECT_GE(r["compared"].get<uint64_t>(), least) << r.dump(1);
      else EXPECT_GE(r["compared"].get<uint64_t>(), uint64_t{90}) << r.dump(1);
      EXPECT_EQ(r["explained"], r["compared"]);
      EXPECT_EQ(r["unexplained_count"].get<uint64_t>(), 0u) << r["unexplained"].dump(1);
      EXPECT_LE(r["max_abs_difference"].get<double>(), 1e-9);
      std::cout << "[ measured ] " << start << " record, re-execution of " << id << ": " << r["commands"]
                << " commands, " << r["compared"] << " compared (samples " << r["first_compared_sample"] << " to "
                << r["last_compared_sample"] << "), " << r["explained"] << " explained, " << r["not_checked"]
                << " not checked, max |difference| " << r["max_abs_difference"] << " 1/min; mpc in charge from sample "
                << to_mpc << " to " << to_pid << "\n";
    }
  }
}

// Loop R1's sample k, received when written (at t_ns), 10 ms of model time apart, C_A 2, D 0.714.
void measurementRow(h::Store& store, int64_t writer, uint64_t k, int64_t t_ns, double c_b, double c_af, double setpoint,
                    const std::string& applied, const char* mode) {
  store.row(h::Table::Measurement)
      .i(store.session())
      .i(t_ns)
      .i(t_ns)
      .i(writer)
      .u(k + 1)
      .t("R1")
      .u(k)
      .r(0.01 * static_cast<double>(k))
      .i(t_ns)
      .r(2.0)
      .r(c_b)
      .r(c_af)
      .r(setpoint)
      .r(0.714)
      .t(applied)
      .u(k)
      .t(mode)
      .finish();
}

// A record made row by row (no DDS) of what the auditor got: a setpoint step, then 40
// short fail-safe episodes, each with its plant and supervisor events, then a swap and a feed
// disturbance. The report's first page must answer the audit questions, the flapping must be a
// few grouped lines, and the output directory must hold the report files and nothing else.
TEST_F(Historian, AuditOfAFlappingRecordPutsTheVerdictFirstGroupsRepeatsAndLeavesOnlyItsFiles) {
  const std::string db = path("flapping.db");
  constexpr uint64_t kSamples = 1000;
  constexpr int kEpisodes = 40;
  {
    h::StoreOptions so;
    so.path = db;
    h::Store store(so, h::SessionInfo{});
    const int64_t t0 = h::wallNs();
    const int64_t plant = store.writer("01.02.03.04.05.06.07.08.09.0a.0b.0c.00000102", "cstr/measurement", t0);
    const int64_t sup = store.writer("0a.02.03.04.05.06.07.08.09.0a.0b.0c.00000302", "cstr/setpoint", t0);
    const int64_t ev = store.writer("01.02.03.04.05.06.07.08.09.0a.0b.0c.00000502", "cstr/event", t0);
    uint64_t sup_dds = 0, ev_dds = 0, ev_seq = 0;
    auto ns = [&](uint64_t k) { return t0 + static_cast<int64_t>(k) * 10'000'000; };  // 10 ms a sample
    auto event = [&](uint64_t k, const char* sev, const char* code, const char* source) {
      store.row(h::Table::Event)
          .i(store.session())
          .i(ns(k))
          .i(ns(k))
          .i(ev)
          .u(++ev_dds)
          .t("R1")
          .t(source)
          .u(++ev_seq)
          .i(ns(k))
          .r(0.01 * static_cast<double>(k))
          .u(k)
          .t(sev)
          .t(code)
          .t("test")
          .r(0.0)
          .finish();
    };
    for (uint64_t k = 0; k < kSamples; ++k) {
      const bool failsafe = k >= 300 && k < 300 + 10 * kEpisodes && k % 10 < 3;
      const std::string who = failsafe ? "" : k >= 800 ? "hybrid" : "pid";
      if (k == 100)
        store.row(h::Table::Setpoint)
            .i(store.session())
            .i(ns(k))
            .i(ns(k))
            .i(sup)
            .u(++sup_dds)
            .t("R1")
            .r(1.2)
            .t("operator")
            .u(7)
            .finish();
      if (k == 799)
        store.row(h::Table::ActiveController)
            .i(store.session())
            .i(ns(k))
            .i(ns(k))
            .i(sup)
            .u(++sup_dds)
            .t("R1")
            .t("hybrid")
            .u(2)
            .t("operator")
            .t("swap")
            .i(ns(k))
            .finish();
      if (k == 900)
        store.row(h::Table::Disturbance)
            .i(store.session())
            .i(ns(k))
            .i(ns(k))
            .i(sup)
            .u(++sup_dds)
            .t("R1")
            .r(11.0)
            .t("operator")
            .u(8)
            .finish();
      if (failsafe && k % 10 == 0) {
        event(k, "WARNING", "failsafe.enter", "plant");
        event(k, "ALARM", "plant.failsafe", "supervisor");
      }
      const double t = 0.01 * static_cast<double>(k);
      measurementRow(store, plant, k, ns(k), k > 100 ? 1.117 + 0.083 * (1.0 - std::exp(-(t - 1.0))) : 1.117,
                     k > 900 ? 11.0 : 10.0, k > 100 ? 1.2 : 1.117, who, failsafe ? "FAILSAFE" : "NORMAL");
    }
    store.close("test");
  }
  const std::string out = path("flapping-audit");
  fs::remove_all(out);
  const auto a = historian({"audit", "--db", db, "--out", out});
  ASSERT_EQ(a.exit_code, 5) << a.output << a.error;  // PASS WITH FINDINGS: the fail-safe periods

  // The report and nothing else: no gnuplot data or script beside the PNG.
  std::set<std::string> files;
  for (const auto& e : fs::directory_iterator(out)) files.insert(e.path().filename().string());
  EXPECT_EQ(files, (std::set<std::string>{"audit.md", "audit.json", "audit-R1.png"}));
  // A PNG (signature, IHDR first) of the size drawn: three panels, 1000 x 900.
  const std::string png = slurp(out + "/audit-R1.png");
  ASSERT_GT(png.size(), 10000u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  auto be32 = [&](std::size_t at) {
    return (static_cast<uint32_t>(static_cast<uint8_t>(png[at])) << 24) |
           (static_cast<uint32_t>(static_cast<uint8_t>(png[at + 1])) << 16) |
           (static_cast<uint32_t>(static_cast<uint8_t>(png[at + 2])) << 8) | static_cast<uint8_t>(png[at + 3]);
  };
  EXPECT_EQ(be32(16), 1000u);
  EXPECT_EQ(be32(20), 900u);

  std::vector<std::string> lines;
  {
    std::istringstream md(slurp(out + "/audit.md"));
    for (std::string l; std::getline(md, l);) lines.push_back(l);
  }
  std::string first_page;
  for (std::size_t i = 0; i < lines.size() && i < 60; ++i) first_page += lines[i] + "\n";
  EXPECT_EQ(lines.at(0), "# Historian audit: PASS WITH FINDINGS");
  // The 40 fail-safe periods are findings: 3 on the first page, the other 37 as one row; the
  // operator's unauthenticated setpoint, swap and disturbance one more.
  for (const char* must :
       {"41 finding(s)", "| failsafe | R1 | ", "| failsafe | | ", " | \u00d737 more, listed under \"All findings\" |",
        "| identity.unauthenticated | all | ", "'operator': 3 action(s) (disturbance, setpoint, swap)", "## Alarms",
        "0 alarm(s) of the supervisor's alarm book", "plant.failsafe \u00d740;"})
    EXPECT_NE(first_page.find(must), std::string::npos) << "not on the first page: " << must << "\n" << first_page;
  for (const char* must : {"cstr-historian ", "Command: `", " audit --db ", "## Verdict", "**PASS WITH FINDINGS**",
                           "| hash chain | intact", "| completeness | 0 sample(s) lost", "| re-execution |",
                           "## Who was in charge", "| fail-safe | 40 period(s), 120 sample(s)"})
    EXPECT_NE(first_page.find(must), std::string::npos) << "not on the first page: " << must << "\n" << first_page;
  // Who was in charge: pid (with the 40 interruptions inside), then hybrid by the swap.
  EXPECT_NE(first_page.find("**pid** | in charge at the start of the record | 40 period(s), 120 sample(s)"),
            std::string::npos)
      << first_page;
  EXPECT_NE(first_page.find("**hybrid** | swap, epoch 2, requested by 'operator' (swap)"), std::string::npos)
      << first_page;
  // The flapping, grouped: one line per kind of repeated entry, the requests still one each.
  const std::string md = slurp(out + "/audit.md");
  for (const std::string must :
       {"ALARM plant.failsafe from 'supervisor' \u00d740 between",
        "WARNING failsafe.enter from 'plant' \u00d740 between", "fail-safe period \u00d740 between",
        "'pid' applied again (control resumed after fail-safe) \u00d740 between"})
    EXPECT_NE(md.find(must), std::string::npos) << must << "\n" << md;
  EXPECT_NE(md.find("setpoint 1.2 mol/L requested by 'operator'"), std::string::npos);
  // The segments of the flapping are one row too; the swap to the hybrid keeps its own.
  EXPECT_NE(md.find("| controller change \u00d780 | (none: starting or fail-safe), pid |"), std::string::npos) << md;
  EXPECT_NE(md.find("| controller change | hybrid |"), std::string::npos) << md;
  // Every finding is listed once more in full ("## All findings"): not the timeline's to group.
  std::size_t listed = 0;
  for (const auto& l : lines) listed += l.rfind("| failsafe | R1 | ", 0) == 0;
  EXPECT_EQ(listed, 3u + 40u);  // 3 on the first page, all 40 under "All findings"
  EXPECT_LT(lines.size() - 40, 150u) << "the 160 repeated timeline entries are not grouped";
  // audit.json keeps every entry.
  const auto j = nlohmann::json::parse(slurp(out + "/audit.json"));
  EXPECT_EQ(j["summary"]["verdict"], "PASS WITH FINDINGS");
  EXPECT_EQ(j["findings"]["items"].size(), 41u);
  EXPECT_NE(md.find("## All findings"), std::string::npos);
  std::size_t failsafe_entries = 0;
  for (const auto& e : j["loops"]["R1"]["timeline"]) failsafe_entries += e["kind"] == "failsafe";
  EXPECT_EQ(failsafe_entries, static_cast<std::size_t>(kEpisodes));
  EXPECT_EQ(j["loops"]["R1"]["in_charge"].size(), 2u) << j["loops"]["R1"]["in_charge"].dump();
}

// The historian joined a running loop: the supervisor's setpoint and swap, and an alarm, were
// written an hour before the recording began and arrived as durable history. The record's span is
// the recording's, +S counts from the first recorded measurement, and no delay is computed from
// the old decisions to the first sample.
TEST_F(Historian, AJoinedRecordStartsWithTheRecordingAndMarksDurableHistoryApart) {
  const std::string db = path("joined.db");
  constexpr int64_t kHour = 3'600'000'000'000;
  int64_t started = 0, first_measurement = 0;
  {
    h::StoreOptions so;
    so.path = db;
    const int64_t before = h::wallNs();
    h::Store store(so, h::SessionInfo{});
    started = before;                            // the session's own start, read back below, is a little later
    const int64_t t0 = h::wallNs() + 2'000'000;  // received 2 ms after the start: on joining
    const int64_t plant = store.writer("01.02.03.04.05.06.07.08.09.0a.0b.0c.00000102", "cstr/measurement", t0);
    const int64_t sup = store.writer("0a.02.03.04.05.06.07.08.09.0a.0b.0c.00000302", "cstr/setpoint", t0);
    const int64_t ev = store.writer("01.02.03.04.05.06.07.08.09.0a.0b.0c.00000502", "cstr/event", t0);
    store.row(h::Table::Setpoint)
        .i(store.session())
        .i(t0)
        .i(started - kHour)
        .i(sup)
        .u(1)
        .t("R1")
        .r(1.1)
        .t("operator")
        .u(7)
        .finish();
    store.row(h::Table::ActiveController)
        .i(store.session())
        .i(t0)
        .i(started - kHour + 1'000'000'000)
        .i(sup)
        .u(2)
        .t("R1")
        .t("hybrid")
        .u(3)
        .t("operator")
        .t("swap")
        .i(started - kHour + 1'000'000'000)
        .finish();
    store.row(h::Table::Event)
        .i(store.session())
        .i(t0)
        .i(started - kHour / 2)
        .i(ev)
        .u(1)
        .t("R1")
        .t("supervisor")
        .u(1)
        .i(started - kHour / 2)
        .r(0.0)
        .u(0)
        .t("ALARM")
        .t("loop.stuck")
        .t("old")
        .r(0.0)
        .finish();
    // 300 measurements from 0.5 s after the start, 10 ms apart; a setpoint step live at sample 200.
    first_measurement = started + 500'000'000;
    auto ns = [&](uint64_t k) { return first_measurement + static_cast<int64_t>(k) * 10'000'000; };
    for (uint64_t k = 0; k < 300; ++k) {
      if (k == 200)
        store.row(h::Table::Setpoint)
            .i(store.session())
            .i(ns(k) - 5'000'000)
            .i(ns(k) - 5'000'000)
            .i(sup)
            .u(3)
            .t("R1")
            .r(1.2)
            .t("operator")
            .u(8)
            .finish();
      measurementRow(store, plant, k, ns(k), 1.1, 10.0, k >= 200 ? 1.2 : 1.1, "hybrid", "NORMAL");
    }
    store.close("test");
  }
  const int64_t session_started = Sql(db).integer("SELECT min(started_ns) FROM session");
  ASSERT_GE(session_started, started);
  ASSERT_LT(session_started, first_measurement);
  // The one definition of the span, and an offset through it.
  const auto span = h::recordedSpan({db});
  EXPECT_EQ(span.first_ns, first_measurement);
  EXPECT_EQ(span.last_ns, first_measurement + int64_t{299} * 10'000'000);
  EXPECT_EQ(span.measurements, 300u);
  const auto w = h::resolveWindow("+1", "-0.5", {db});
  EXPECT_EQ(w.from_ns, first_measurement + 1'000'000'000);
  EXPECT_EQ(w.to_ns, span.last_ns - 500'000'000);
  const std::string csv = path("joined.csv");
  fs::remove(csv);
  const auto e =
      historian({"export", "--db", db, "--topic", "measurement", "--from", "+1", "--to", "+2", "--csv", csv});
  ASSERT_EQ(e.exit_code, 0) << e.error;
  int lines = -1;  // the header
  std::ifstream f(csv);
  for (std::string l; std::getline(f, l);) ++lines;
  EXPECT_EQ(lines, 101) << "samples 100..200 lie in [+1 s, +2 s] of the first measurement";

  const std::string out = path("joined-audit");
  fs::remove_all(out);
  const auto a = historian({"audit", "--db", db, "--out", out, "--no-png"});
  ASSERT_NE(a.exit_code, 2) << a.output << a.error;
  const auto j = nlohmann::json::parse(slurp(out + "/audit.json"));
  EXPECT_EQ(j["record"]["recording_started_utc"], h::isoUtc(session_started));
  EXPECT_EQ(j["record"]["first_measurement_utc"], h::isoUtc(first_measurement));
  EXPECT_EQ(j["record"]["rows_received_on_joining"], 3);
  EXPECT_EQ(j["record"]["oldest_received_on_joining_utc"], h::isoUtc(started - kHour));
  int joined = 0, live = 0;
  for (const auto& x : j["loops"]["R1"]["timeline"]) {
    if (x.value("joined", false)) {
      ++joined;
      EXPECT_FALSE(x.contains("delay_ms")) << x.dump();
      EXPECT_EQ(x["text"].get<std::string>().rfind("[before recording] ", 0), 0u) << x.dump();
    } else if (x["kind"] == "setpoint") {
      ++live;
      EXPECT_NEAR(x["delay_ms"].get<double>(), 5.0, 1e-6) << x.dump();
    }
  }
  EXPECT_EQ(joined, 3);
  EXPECT_EQ(live, 1);
  const std::string md = slurp(out + "/audit.md");
  EXPECT_NE(md.find("Record: recorded from " + h::isoUtc(session_started)), std::string::npos) << md.substr(0, 800);
  EXPECT_NE(md.find("3 row(s) received on joining"), std::string::npos) << md.substr(0, 800);
  EXPECT_NE(md.find("in force at the first recorded sample 0"), std::string::npos);
  const auto began = md.find("**recording began**");
  ASSERT_NE(began, std::string::npos) << md;
  EXPECT_GT(began, md.rfind("[before recording]")) << "the durable history is listed apart, before the recording";
}

TEST_F(Historian, RotationBySizeKeepsOneChainAndRetentionBoundsTheSegments) {
  const std::string db = path("rot.db");
  {
    Process rec("cstr-historian",
                record({"--db", db, "--commit-ms", "50", "--rotate-size", "0.07", "--retain-segments", "2"}));
    ASSERT_TRUE(cstr::test::waitFor([&] { return countRows(db, "session") >= 1; }, 20s)) << rec.log();
    // Ten loops: 1000 samples/s, so a 70 kB segment fills in well under a second.
    Process plant("cstr-plant", on(domain_, {"--duration", "5", "--loops", "10"}));
    ASSERT_EQ(plant.wait(40s), 0) << plant.log();
    ASSERT_TRUE(cstr::test::waitFor([&] { return h::sealedSegments(db).size() >= 2; }, 5s));
    ASSERT_EQ(rec.stop(10s), 0) << rec.log();
  }
  const auto sealed = h::sealedSegments(db);
  EXPECT_EQ(sealed.size(), 2u);
  const auto v = historian({"verify", "--db", db, "--all-segments"});
  EXPECT_EQ(v.exit_code, 0) << v.output << v.error;
  Sql s(db);
  EXPECT_GE(s.integer("SELECT count(*) FROM log WHERE kind = 'segment.removed'"), 1);
  EXPECT_GE(s.integer("SELECT value FROM meta WHERE key = 'segment_index'"), 4);
  EXPECT_EQ(s.integer("SELECT count(*) FROM session WHERE reason = 'rotation'"), 1);
  // Every segment's chain starts where the previous one's ends, and ten loops' samples (handed
  // out loop by loop, not in the writer's order) were all stored: no gap but the join.
  const auto files = h::allSegments(db);
  for (const auto& f : files) EXPECT_EQ(Sql(f).integer("SELECT count(*) FROM gap WHERE kind != 'join'"), 0) << f;
  for (std::size_t i = 1; i < files.size(); ++i) {
    Sql a(files[i - 1]);
    Sql b(files[i]);
    EXPECT_EQ(b.integer("SELECT value FROM meta WHERE key = 'chain_first_rid'"),
              a.integer("SELECT last_rid FROM chain_head") + 1);
  }
}

TEST_F(Historian, MissingCorruptOrForeignFilesAreRefusedAndLeftUntouched) {
  // A small valid historian file, made in-process.
  const std::string good = path("good.db");
  {
    h::StoreOptions o;
    o.path = good;
    h::Store store(o, h::SessionInfo{});
    const int64_t w = store.writer("00.01", "cstr/setpoint", 1);
    for (int i = 0; i < 3000; ++i) {
      auto& r = store.row(h::Table::Setpoint);
      r.i(store.session()).i(i).i(i).i(w).i(i + 1).t("R1").r(1.0).t("test-with-some-padding-text").u(uint64_t{1});
      r.finish();
    }
    store.close("test");
  }
  const std::string corrupt = path("corrupt.db");
  fs::copy_file(good, corrupt);
  {
    std::fstream f(corrupt, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(corrupt) / 2));
    const std::string junk(8192, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  const std::string foreign = path("foreign.db");
  {
    sqlite3* raw = nullptr;
    sqlite3_open(foreign.c_str(), &raw);
    sqlite3_exec(raw, "CREATE TABLE invoices (id INTEGER, amount REAL); INSERT INTO invoices VALUES (1, 9.5);", nullptr,
                 nullptr, nullptr);
    sqlite3_close(raw);
  }
  const std::string text = path("notes.txt");
  std::ofstream(text) << "not a database\n";
  const std::string empty = path("empty.db");
  std::ofstream(empty).close();
  const std::string newer = path("newer.db");
  fs::copy_file(good, newer);
  Sql(newer, true).exec("PRAGMA user_version = 99");

  struct Case {
    std::string file;
    std::string message;
  };
  const std::vector<Case> cases{{corrupt, "corrupt"},
                                {foreign, "another application"},
                                {text, "not an SQLite database"},
                                {empty, "empty file"},
                                {newer, "newer"}};
  for (const auto& c : cases) {
    const std::string before = slurp(c.file);
    std::vector<std::vector<std::string>> commands{
        {"verify", "--db", c.file},
        {"export", "--db", c.file, "--topic", "setpoint", "--csv", path("x.csv"), "--overwrite"},
        {"audit", "--db", c.file, "--out", path("x-audit"), "--no-png"},
        {"replay", "--db", c.file, "--domain", std::to_string(domain_), "--probe", "0"},
        {"record", "--db", c.file, "--domain", std::to_string(domain_), "--seconds", "1"}};
    for (const auto& args : commands) {
      const auto r = historian(args);
      EXPECT_NE(r.exit_code, 0) << args[0] << " on " << c.file;
      EXPECT_LT(r.exit_code, 3) << args[0] << " on " << c.file << ": not a crash: " << r.error;
      EXPECT_NE(r.error.find(c.message), std::string::npos) << args[0] << " on " << c.file << ": " << r.error;
      EXPECT_EQ(slurp(c.file), before) << args[0] << " changed " << c.file;
    }
  }
  // Missing: a clear error, and record does not invent a directory.
  const auto missing = historian({"verify", "--db", path("nope.db")});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.error.find("nope.db"), std::string::npos) << missing.error;
  const auto nodir =
      historian({"record", "--db", path("no/such/dir.db"), "--domain", std::to_string(domain_), "--seconds", "1"});
  EXPECT_NE(nodir.exit_code, 0);
  EXPECT_NE(nodir.error.find("does not exist"), std::string::npos) << nodir.error;
  EXPECT_FALSE(fs::exists(path("no")));
  // The good file is still good.
  EXPECT_EQ(historian({"verify", "--db", good}).exit_code, 0);
}
