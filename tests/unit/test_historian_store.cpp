// The historian's pure parts, no process and no participant: sequence tracking and its gaps, the
// canonical row and the hash chain, the store through a full disk and a rotation, the status
// codec, and the re-execution of hand-made loops (services/historian/store, audit, dds/topic_codec).
// The historian as a process is tests/integration/test_historian.cpp.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/mount.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "audit/reexecution.hpp"
#include "cstr/control_session.hpp"
#include "cstr/dds/requests.hpp"
#include "cstr/scenario.hpp"
#include "dds/topic_codec.hpp"
#include "harness.hpp"
#include "sql_file.hpp"
#include "store/database.hpp"
#include "store/gap_tracker.hpp"
#include "store/hash_chain.hpp"
#include "store/schema.hpp"
#include "store/store.hpp"
#include "store/verify.hpp"

namespace fs = std::filesystem;
namespace h = cstr::historian;
using cstr::test::queryInt;
using cstr::test::Sql;

TEST(HistorianCore, SequenceStateClassifiesEveryKindOfGap) {
  h::SequenceState s;
  // A reader hands out one writer's samples loop by loop: order proves nothing until settle().
  for (uint64_t seq : {7u, 5u, 9u, 6u}) EXPECT_TRUE(s.receive(seq));
  EXPECT_FALSE(s.receive(9));  // duplicate
  auto g = s.settle();
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].kind, h::GapKind::Join);  // 1..4: before the first sample ever received
  EXPECT_EQ(g[0].first_missing, 1u);
  EXPECT_EQ(g[0].last_missing, 4u);
  EXPECT_EQ(g[1].kind, h::GapKind::Loss);  // 8: lost while recording
  EXPECT_EQ(g[1].count(), 1u);
  EXPECT_EQ(s.frontier(), 9u);
  EXPECT_FALSE(s.receive(3));  // below the frontier: already accounted for
  s.receive(12, 1);            // the instance's owner changed meanwhile (command topic)
  g = s.settle();
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].kind, h::GapKind::NotOwner);

  auto r = h::SequenceState::restored(20);  // after a restart
  EXPECT_FALSE(r.receive(15));              // durability redelivers what is stored
  r.receive(25);
  r.receive(27);
  g = r.settle();
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].kind, h::GapKind::Outage);
  EXPECT_EQ(g[0].first_missing, 21u);
  EXPECT_EQ(g[0].last_missing, 24u);
  EXPECT_EQ(g[1].kind, h::GapKind::Loss);
  EXPECT_TRUE(r.settle().empty());

  auto t = h::SequenceState::restored(10);  // rows the killed run stored but had not settled
  t.receive(12, 0, false);
  t.receive(14, 0, true);
  g = t.settle();
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].kind, h::GapKind::Outage);
  EXPECT_EQ(g[1].kind, h::GapKind::Outage);
}

TEST(HistorianCore, CanonicalFormIsStableAndFollowsSqliteTypes) {
  h::CanonicalRow a;
  a.begin("measurement", 7);
  a.integer(-1);
  a.real(-0.0);
  a.real(std::nan(""));
  a.text("R1");
  h::CanonicalRow b;
  b.begin("measurement", 7);
  b.integer(-1);
  b.real(0.0);  // SQLite reads -0.0 back as +0.0
  b.null();     // and stores NaN as NULL
  b.text("R1");
  ASSERT_EQ(std::vector<uint8_t>(a.bytes().begin(), a.bytes().end()),
            std::vector<uint8_t>(b.bytes().begin(), b.bytes().end()));
  // Length-prefixed table name, big-endian rid, typed values (docs/historian.md).
  const std::vector<uint8_t> expected{11, 'm', 'e', 'a', 's', 'u',  'r',  'e',  'm',  'e',  'n',  't',  0,    0,   0, 0,
                                      0,  0,   0,   7,   'I', 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 'R', 0, 0,
                                      0,  0,   0,   0,   0,   0,    'N',  'T',  0,    0,    0,    2,    'R',  '1'};
  EXPECT_EQ(std::vector<uint8_t>(a.bytes().begin(), a.bytes().end()), expected);
  h::HashChain chain(h::HashChain::genesis("test"));
  const h::Digest first = chain.append(a.bytes());
  h::HashChain again(h::HashChain::genesis("test"));
  EXPECT_EQ(again.append(b.bytes()), first);
  EXPECT_NE(h::HashChain::genesis("test"), h::HashChain::genesis("other"));
  // SHA-256 of the empty string, through our EVP wrapper.
  h::Sha256 sha;
  EXPECT_EQ(h::toHex(sha({})), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

// A record of a PID whose answers reach the plant two samples late, made by the ControlSession
// that cstr-controller runs (align only when the applied input is not its own), then
// re-executed: every command is explained exactly. Re-execution that re-aligned on every
// applied input, as both once did, explains none of those after the setpoint step.
// Irregular samples (both made the re-execution of a demo's mpc diverge by 1e-8 before the rule
// of each): a plant that skips sample indices itself, publishing nothing for them (a Modbus
// device that did not answer), and a controller that never takes some recorded samples (it
// reads only the newest). Neither leaves anything missing from the record.
// Its timing: the controller declares its session's period and deadline in its status, and the
// re-execution runs them; a record from before that (Undeclared) gets the defaults. A controller
// run with --deadline-periods 6 rides out a plant silent for 6 samples without re-activating:
// re-executed with the default 3 instead (as before the declaration), it re-activates and none
// of its later commands is explained.
namespace {
enum class Irregular { None, PlantSkipsIndices, ControllerMissesSamples, PlantSilentUnderALongDeadline, Undeclared };

void reexecuteADelayedLoop(cstr::Algorithm algorithm, Irregular irregular = Irregular::None) {
  const std::string id(cstr::toString(algorithm));
  cstr::ScenarioOptions o;
  o.setpoint = 1.15;
  const cstr::ScenarioDefinition s = cstr::makeScenario("step-up", o);
  cstr::ControllerConfig cfg;
  cfg.algorithm = algorithm;
  cfg.set("preset", "derived");
  cfg.model = o.model;
  cfg.limits = s.limits;
  // Guarded as cstr-controller runs it: the re-execution applies the same PeakGuard.
  const double deadline_periods = irregular == Irregular::PlantSilentUnderALongDeadline ? 6.0 : 3.0;
  cstr::ControlSession session(cstr::SessionConfig{id, s.spec.dt, deadline_periods}, cstr::makeController(cfg),
                               cstr::reactorGuard(cfg));
  auto plant = cstr::makePlant(s, o);
  h::LoopData loop;
  const int64_t plant_writer = 1, command_writer = 2, status_writer = 3;
  const std::map<int64_t, std::string> guids{
      {plant_writer, "01.0.0.0.1"}, {command_writer, "02.0.0.0.3"}, {status_writer, "02.0.0.0.4"}};
  std::deque<std::pair<uint64_t, double>> in_flight;  // (answers_seq, u), two samples of delay
  double u = s.spec.u_initial;
  uint64_t applied_seq = 0;
  std::string applied_by;  // nobody commanded yet: the plant starts in STARTING
  int64_t rid = 0;
  uint64_t measurement_dds_seq = 0, command_dds_seq = 0, answered = 0;
  const auto irregularAt = [&](uint64_t k, Irregular kind) {
    const uint64_t skipped = kind == Irregular::PlantSilentUnderALongDeadline ? 6 : 3;
    return irregular == kind && k >= 200 && k < 200 + skipped;
  };
  for (uint64_t k = 0; k < 400; ++k) {
    const double t = static_cast<double>(k) * s.spec.dt;
    if (irregularAt(k, Irregular::PlantSkipsIndices) ||
        irregularAt(k, Irregular::PlantSilentUnderALongDeadline)) {  // held input, nothing published
      plant->step(u, o.model.caf_s, s.spec.dt);
      continue;
    }
    h::MeasurementRow m;
    m.rid = ++rid;
    m.writer = plant_writer;
    m.dds_seq = ++measurement_dds_seq;
    m.seq = k;
    m.model_time = t;
    m.c_a = plant->state().ca;
    m.c_b = plant->output();
    m.c_af = o.model.caf_s;
    m.setpoint = s.spec.setpoint.at(t);
    m.u_applied = u;
    m.applied_command_seq = applied_seq;
    m.applied_controller = applied_by;
    m.mode = applied_by.empty() ? cstr::PlantMode::Starting : cstr::PlantMode::Normal;
    loop.measurements.push_back(m);
    if (irregularAt(k, Irregular::ControllerMissesSamples)) {
      plant->step(u, o.model.caf_s, s.spec.dt);
      continue;
    }
    const cstr::Answer a = session.onSample(cstr::Sample{m.seq, t, m.setpoint, m.c_b, m.c_a, m.u_applied, applied_seq,
                                                         applied_by, m.mode == cstr::PlantMode::Normal, m.c_af});
    ASSERT_TRUE(a.command) << "sample " << k;
    h::CommandRow c;
    c.rid = ++rid;
    c.writer = command_writer;
    c.dds_seq = ++command_dds_seq;
    ++answered;
    c.answers_seq = k;
    c.u = a.u;
    c.controller_id = id;
    c.active = true;
    loop.commands.push_back(c);
    in_flight.emplace_back(k, c.u);
    if (in_flight.size() > 2) {  // the answer to k - 2 arrives: the plant applies it from now on
      std::tie(applied_seq, u) = in_flight.front();
      in_flight.pop_front();
      applied_by = id;
    }
    // Its status after the first answer, as the controller's heartbeat gives one (where the
    // re-execution finds the run's start), and after the last.
    if (k == 0 || k == 399) {
      h::StatusRow st;
      st.rid = ++rid;
      st.writer = status_writer;
      st.controller_id = id;
      st.algorithm = id;
      st.role = cstr::ControlRole::Active;
      st.last_answered_seq = k;
      st.commands_sent = answered;
      st.parameters = session.controller().parameters();
      if (irregular != Irregular::Undeclared)
        st.timing = h::SessionTiming{session.config().period, session.config().deadline_periods};
      loop.statuses.push_back(st);
    }
    plant->step(u, o.model.caf_s, s.spec.dt);
  }

  const auto runs = h::reexecute(loop, guids, {}, h::ReexecOptions{});
  ASSERT_EQ(runs.size(), 1u);
  const auto& r = runs.front();
  EXPECT_TRUE(r.error.empty()) << r.error;
  EXPECT_EQ(r.start.rfind("exact", 0), 0u) << r.start;
  EXPECT_EQ(r.commands, answered);
  EXPECT_EQ(r.compared, answered);
  EXPECT_EQ(r.explained, answered) << "first unexplained answers sample "
                                   << (r.unexplained.empty() ? 0 : r.unexplained.front().answers_seq);
  EXPECT_EQ(r.not_seen, irregular == Irregular::ControllerMissesSamples ? 3u : 0u);
  EXPECT_EQ(r.max_abs_diff, 0.0);
  EXPECT_EQ(r.timing_declared, irregular != Irregular::Undeclared);
  if (irregular == Irregular::Undeclared) EXPECT_NEAR(r.period, s.spec.dt, 1e-12);  // measured from the model times
  else EXPECT_EQ(r.period, s.spec.dt);
  EXPECT_EQ(r.deadline_periods, deadline_periods);
  // Labelled: the first run of this id, its writers, its span, the epoch it held, what was compared.
  EXPECT_EQ(r.run, 1);
  EXPECT_EQ(r.writers, (std::vector<std::string>{"02.0.0.0.3", "02.0.0.0.4"}));
  EXPECT_EQ(r.epochs, (std::vector<uint64_t>{0}));
  EXPECT_EQ(r.first_compared_seq, 0u);
  EXPECT_EQ(r.last_compared_seq, 399u);
}

}  // namespace

TEST(HistorianCore, ReexecutionExplainsADelayedLoopExactly) { reexecuteADelayedLoop(cstr::Algorithm::Pid); }

// cascade-smc answers C_A as well as C_B: re-execution feeds the recorded C_A, so its commands
// are explained exactly too (docs/sliding-mode-design.md, section 0).
TEST(HistorianCore, ReexecutionExplainsACascadeSmcLoopExactly) { reexecuteADelayedLoop(cstr::Algorithm::CascadeSmc); }

// mpc is stateful beyond an integrator (two observers, the previous plan) and solves a QP per
// sample: the re-execution runs the same ControlSession and law, so every command must still be
// reproduced to the bit (docs/mpc.md, "Determinism").
TEST(HistorianCore, ReexecutionExplainsAnMpcLoopExactly) { reexecuteADelayedLoop(cstr::Algorithm::Mpc); }

TEST(HistorianCore, ReexecutionOfMpcFollowsAPlantThatSkippedSampleIndices) {
  reexecuteADelayedLoop(cstr::Algorithm::Mpc, Irregular::PlantSkipsIndices);
}

TEST(HistorianCore, ReexecutionOfMpcLeavesOutSamplesTheControllerNeverTook) {
  reexecuteADelayedLoop(cstr::Algorithm::Mpc, Irregular::ControllerMissesSamples);
}

TEST(HistorianCore, ReexecutionRunsTheDeclaredDeadlineThroughAPlantSilence) {
  reexecuteADelayedLoop(cstr::Algorithm::Pid, Irregular::PlantSilentUnderALongDeadline);
}

TEST(HistorianCore, ReexecutionOfAnUndeclaredTimingAssumesTheDefaultsAndSaysSo) {
  reexecuteADelayedLoop(cstr::Algorithm::Pid, Irregular::Undeclared);
}

TEST(HistorianCore, StoreChainsEveryRowAndVerifyAcceptsIt) {
  const std::string db = cstr::test::tempDir() + "/store.db";
  fs::remove(db);
  {
    h::StoreOptions o;
    o.path = db;
    h::Store store(o, h::SessionInfo{});
    const int64_t w = store.writer("00.01", "cstr/setpoint", 1);
    for (int i = 0; i < 100; ++i) {
      auto& r = store.row(h::Table::Setpoint);
      r.i(store.session()).i(i).i(i).i(w).i(i + 1).t("R1").r(1.0 + i).t("test").u(static_cast<uint64_t>(i));
      r.finish();
    }
    store.close("test");
  }
  const auto v = h::verifyFiles({db});
  EXPECT_TRUE(v.ok()) << v.summary();
  EXPECT_EQ(v.segments.at(0).rows, 103u);  // session, writer, 100 setpoints, session.stopped
}

TEST(HistorianCore, AStatusRowGivesBackItsTargetForecastAndTimingAndParametersWithoutThem) {
  // The target and the forecast are recorded beside the parameters ("_target", "_forecast":
  // schema 1 keeps its columns); the replayer's decode gives the status back as it was, and a NaN
  // target or an empty forecast (none) stays out.
  const std::string db = cstr::test::tempDir() + "/status.db";
  fs::remove(db);
  cstr::msg::ControllerStatus with, without;
  for (auto* m : {&with, &without}) {
    m->loop_id("R1");
    m->controller_id("mpc");
    m->algorithm("mpc");
    m->parameters({cstr::requests::parameter("max_yield", m == &with ? 1.0 : 0.0)});
  }
  with.target_c_b(1.2657475722528184);
  without.target_c_b(std::nan(""));
  with.forecast_seq(4711);
  with.forecast_from(47.11);
  with.forecast_step(0.05);
  with.forecast_c_b({1.2101234567890123, 1.2202, 1.2658000000000001});
  with.period(0.01);  // its session's timing ("_timing"); `without` is a status from before it
  with.deadline_periods(4.5);
  {
    h::StoreOptions o;
    o.path = db;
    h::Store store(o, h::SessionInfo{});
    const int64_t w = store.writer("00.02", "cstr/controller_status", 1);
    int64_t k = 0;
    for (const auto* m : {&with, &without}) {
      auto& r = store.row(h::Table::ControllerStatus);
      r.i(store.session()).i(k).i(k).i(w).i(k + 1).t("R1");
      h::encode(r, *m);
      r.finish();
      ++k;
    }
    store.close("test");
  }
  const auto file = h::Database::openExisting(db, false, false);
  auto rows = file.prepare(h::selectSql(h::Table::ControllerStatus) + " ORDER BY rid");
  std::vector<cstr::msg::ControllerStatus> back;
  while (rows.step()) h::decode(rows, back.emplace_back());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].target_c_b(), with.target_c_b());  // the same bits
  EXPECT_TRUE(std::isnan(back[1].target_c_b()));
  EXPECT_EQ(back[0].forecast_seq(), 4711u);
  EXPECT_EQ(back[0].forecast_from(), 47.11);
  EXPECT_EQ(back[0].forecast_step(), 0.05);
  EXPECT_EQ(back[0].forecast_c_b(), with.forecast_c_b());  // the same bits
  EXPECT_TRUE(back[1].forecast_c_b().empty());
  EXPECT_EQ(back[0].period(), 0.01);
  EXPECT_EQ(back[0].deadline_periods(), 4.5);
  EXPECT_EQ(back[1].period(), 0.0) << "no timing recorded: none given back";
  for (const auto& m : back) {
    ASSERT_EQ(m.parameters().size(), 1u) << "no '_target' or '_forecast' among the parameters";
    EXPECT_EQ(m.parameters()[0].name(), "max_yield");
  }
  EXPECT_EQ(queryInt(db, "SELECT count(*) FROM controller_status WHERE parameters LIKE '%_target%'"), 1);
  EXPECT_EQ(queryInt(db, "SELECT count(*) FROM controller_status WHERE parameters LIKE '%_forecast%'"), 1);
  EXPECT_EQ(queryInt(db, "SELECT count(*) FROM controller_status WHERE parameters LIKE '%_timing%'"), 1);
}

TEST(HistorianCore, ADiskThatRefusesWritesLosesNothingWithinTheHoldBoundAndTheChainVerifies) {
  const std::string db = cstr::test::tempDir() + "/held.db";
  fs::remove(db);
  std::vector<h::StorageChange::Kind> changes;
  {
    h::StoreOptions o;
    o.path = db;
    o.retry_interval = std::chrono::milliseconds(10);
    h::Store store(o, h::SessionInfo{});
    store.setOnStorageChange([&](const h::StorageChange& c) { changes.push_back(c.kind); });
    const int64_t w = store.writer("00.01", "cstr/setpoint", 1);
    auto add = [&](int i) {
      auto& r = store.row(h::Table::Setpoint);
      r.i(store.session()).i(i).i(i).i(w).i(i + 1).t("R1").r(1.0 + i).t(std::string(200, 'x')).u(0);
      r.finish();
    };
    for (int i = 0; i < 10; ++i) add(i);
    store.commit();
    // The file may not grow any more: SQLite answers SQLITE_FULL, as on a full disk.
    const int64_t pages = store.database().queryInt("PRAGMA page_count");
    sqlite3_exec(store.database().raw(), ("PRAGMA max_page_count = " + std::to_string(pages)).c_str(), nullptr, nullptr,
                 nullptr);
    for (int i = 10; i < 400; ++i) add(i);
    store.commit();
    ASSERT_TRUE(store.holding());
    EXPECT_TRUE(store.accepting()) << "far below the hold bound";
    EXPECT_GE(store.pendingRows(), 390u);
    EXPECT_LE(store.commitIfDue(), o.retry_interval);  // not due yet: nothing tried
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    (void)store.commitIfDue();  // still full
    EXPECT_TRUE(store.holding());
    sqlite3_exec(store.database().raw(), "PRAGMA max_page_count = 1073741823", nullptr, nullptr, nullptr);
    for (int i = 400; i < 410; ++i) add(i);  // kept behind the held rows
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    (void)store.commitIfDue();
    EXPECT_FALSE(store.holding());
    EXPECT_EQ(store.pendingRows(), 0u);
    EXPECT_EQ(store.stats().holds, 1u);
    store.close("test");
    EXPECT_EQ(store.stats().unwritten_rows, 0u);
  }
  ASSERT_GE(changes.size(), 3u);
  EXPECT_EQ(changes.front(), h::StorageChange::Kind::Refused);
  EXPECT_EQ(changes[1], h::StorageChange::Kind::StillRefused);
  EXPECT_EQ(changes.back(), h::StorageChange::Kind::Resumed);
  const auto v = h::verifyFiles({db});
  EXPECT_TRUE(v.ok()) << v.summary();
  EXPECT_EQ(v.segments.at(0).rows, 413u);  // session, writer, 410 setpoints, session.stopped
  Sql q(db);
  EXPECT_EQ(q.integer("SELECT count(*) FROM setpoint"), 410);
  EXPECT_EQ(q.integer("SELECT max(dds_seq) - min(dds_seq) + 1 FROM setpoint"), 410) << "in order, none twice";
}

// A disk that fills while the store rotates: it took the last commit, then refused the sealing,
// the checkpoint or the new active file. A real 1 MiB tmpfs, freed 4 KiB at a time, walks the
// rotation into the disk's limit: at least the new active file is refused (its rows held, no
// half-made file left). Nothing is lost and the segments verify as one chain. The store folds
// its own WAL to make room (without that, the WAL alone filled this disk and nothing resumed).
TEST(HistorianCore, ADiskThatFillsDuringARotationLosesNothingAndTheSegmentsVerify) {
  const std::string dir = cstr::test::tempDir() + "/rotation-full";
  fs::create_directories(dir);
  if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, "size=1m") != 0)
    GTEST_SKIP() << "SKIPPED: a tmpfs needs CAP_SYS_ADMIN: " << std::strerror(errno);
  struct Unmount {
    std::string d;
    ~Unmount() { ::umount2(d.c_str(), MNT_DETACH); }
  } unmount{dir};
  const std::string db = dir + "/h.db", filler = dir + "/filler";
  h::StoreOptions o;
  o.path = db;
  o.rotate_bytes = 64 * 1024;
  o.retry_interval = std::chrono::milliseconds(10);
  uint64_t next = 0;  // setpoints are numbered: each must be stored once
  {
    h::Store store(o, h::SessionInfo{});
    const int64_t w = store.writer("00.01", "cstr/setpoint", 1);
    const auto setpoints = [&](int n) {
      for (int i = 0; i < n; ++i, ++next) {
        store.row(h::Table::Setpoint)
            .i(store.session())
            .i(static_cast<int64_t>(next))
            .i(static_cast<int64_t>(next))
            .i(w)
            .u(next + 1)
            .t("R1")
            .r(1.0)
            .t("test")
            .u(next)
            .finish();
      }
      store.commit();
    };
    while (fs::file_size(db) < o.rotate_bytes) {
      setpoints(100);
      Sql(db, true).exec("PRAGMA wal_checkpoint(TRUNCATE)");  // the rows in the main file, the WAL empty
    }
    // Fill the disk, then give back 4 KiB at a time until the rotation is through.
    {
      std::ofstream f(filler, std::ios::binary);
      const std::string block(4096, 'x');
      while (f.write(block.data(), static_cast<std::streamsize>(block.size())) && f.flush()) {
      }
    }
    uint64_t held_during_rotation = 0;
    for (int step = 0; step < 400 && store.stats().rotations == 0; ++step) {
      fs::resize_file(filler, fs::file_size(filler) >= 4096 ? fs::file_size(filler) - 4096 : 0);
      setpoints(1);
      std::this_thread::sleep_for(std::chrono::milliseconds(12));
      (void)store.commitIfDue();
      if (!store.holding()) (void)store.rotateIfDue(h::wallNs());
      if (store.stats().rotations > 0 && store.holding()) {
        ++held_during_rotation;
        EXPECT_FALSE(fs::exists(db)) << "a half-made active file is left behind";
      }
    }
    ASSERT_EQ(store.stats().rotations, 1u);
    fs::remove(filler);
    for (int i = 0; i < 100 && store.holding(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(12));
      (void)store.commitIfDue();
    }
    ASSERT_FALSE(store.holding());
    setpoints(10);
    store.close("test");
    EXPECT_GT(store.stats().holds, 0u) << "the disk never refused: the test did not test";
    RecordProperty("held_during_rotation", std::to_string(held_during_rotation));
    EXPECT_GE(held_during_rotation, 1u) << "the rotation never met the full disk: the test did not test";
  }
  const auto files = h::allSegments(db);
  ASSERT_EQ(files.size(), 2u);
  const auto v = h::verifyFiles(files);
  EXPECT_TRUE(v.ok()) << v.summary();
  int64_t rows = 0;
  for (const auto& f : files) rows += Sql(f).integer("SELECT count(*) FROM setpoint");
  EXPECT_EQ(rows, static_cast<int64_t>(next)) << "every setpoint once, in one of the two files";
  EXPECT_EQ(Sql(files.back()).integer("SELECT count(DISTINCT request_id) FROM setpoint") +
                Sql(files.front()).integer("SELECT count(DISTINCT request_id) FROM setpoint"),
            static_cast<int64_t>(next));
}

TEST(HistorianCore, SamplesLeftOutBeyondTheHoldBoundAreAnOutageGap) {
  h::SequenceState s;
  s.receive(1);
  s.receive(2);
  s.markOutage();  // 3..5 left out: the disk refused and the bound was reached
  s.receive(6);
  auto g = s.settle();
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].kind, h::GapKind::Outage);
  EXPECT_EQ(g[0].first_missing, 3u);
  EXPECT_EQ(g[0].last_missing, 5u);
  s.receive(8);  // the next hole is a loss again
  g = s.settle();
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].kind, h::GapKind::Loss);
}
