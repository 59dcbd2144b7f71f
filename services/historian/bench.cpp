#include "bench.hpp"

#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "cstr/validation.hpp"
#include "store/store.hpp"

namespace cstr::historian {

namespace {
using Clock = std::chrono::steady_clock;

// One synthetic measurement sample: sample i of loop (i mod loops), 10 ms apart per loop.
struct Synthetic {
  int64_t recv_ns, src_ns, dds_seq, seq, wall_ns, applied_command_seq;
  double model_time, c_a, c_b, c_af, setpoint, u_applied;
  std::string loop;
};
void synthesize(uint64_t i, int loops, int64_t t0, Synthetic& s) {
  const auto k = static_cast<int64_t>(i / static_cast<uint64_t>(loops));
  s.loop = "R" + std::to_string(i % static_cast<uint64_t>(loops) + 1);
  s.src_ns = t0 + static_cast<int64_t>(i) * 10'000'000 / loops;
  s.recv_ns = s.src_ns + 150'000;
  s.wall_ns = s.src_ns;
  s.dds_seq = static_cast<int64_t>(i) + 1;
  s.seq = k;
  s.applied_command_seq = k > 0 ? k - 1 : 0;
  s.model_time = 0.01 * static_cast<double>(k);
  s.c_a = 3.0 + 0.1 * std::sin(0.01 * static_cast<double>(i));
  s.c_b = 1.117 + 0.01 * std::cos(0.013 * static_cast<double>(i));
  s.c_af = 10.0;
  s.setpoint = 1.117;
  s.u_applied = 0.5714 + 0.001 * std::sin(0.007 * static_cast<double>(i));
}
constexpr const char* kController = "pid";
constexpr const char* kMode = "NORMAL";
}  // namespace

std::string plainMeasurementTableSql() {
  return "CREATE TABLE measurement_plain (session INTEGER, recv_ns INTEGER, src_ns INTEGER, writer INTEGER, "
         "dds_seq INTEGER, loop_id TEXT, seq INTEGER, model_time REAL, wall_ns INTEGER, c_a REAL, c_b REAL, c_af "
         "REAL, setpoint REAL, u_applied REAL, applied_controller TEXT, applied_command_seq INTEGER, mode TEXT)";
}

BenchResult benchIngest(const BenchOptions& o) {
  if (o.rows == 0) throw ParameterError("bench: rows must be > 0");
  if (o.loops < 1) throw ParameterError("bench: loops must be >= 1");
  if (std::filesystem::exists(o.path)) throw ParameterError("bench: " + o.path + " exists; give a new path");
  const int64_t t0 = 1'700'000'000'000'000'000LL;
  Synthetic s;
  BenchResult r;
  r.rows = o.rows;
  if (o.mode == BenchMode::Csv) {
    // The same rows as CSV, no header, for `sqlite3 db ".mode csv" ".import file measurement_plain"`.
    std::ofstream f(o.path);
    char line[512];
    const auto start = Clock::now();
    const std::clock_t cpu0 = std::clock();
    for (uint64_t i = 0; i < o.rows; ++i) {
      synthesize(i, o.loops, t0, s);
      std::snprintf(
          line, sizeof line, "1,%lld,%lld,1,%lld,%s,%lld,%.17g,%lld,%.17g,%.17g,%.17g,%.17g,%.17g,%s,%lld,%s\n",
          static_cast<long long>(s.recv_ns), static_cast<long long>(s.src_ns), static_cast<long long>(s.dds_seq),
          s.loop.c_str(), static_cast<long long>(s.seq), s.model_time, static_cast<long long>(s.wall_ns), s.c_a, s.c_b,
          s.c_af, s.setpoint, s.u_applied, kController, static_cast<long long>(s.applied_command_seq), kMode);
      f << line;
    }
    r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    r.cpu_seconds = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
    return r;
  }
  if (o.mode == BenchMode::PerInsert) {
    // Baseline: a plain table, one INSERT per transaction (autocommit), the same WAL and
    // synchronous settings as the recorder, no hash chain.
    Database db = Database::create(o.path);
    db.configureForRecording(o.synchronous);
    db.exec(plainMeasurementTableSql());
    Statement ins = db.prepare(
        "INSERT INTO measurement_plain VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, "
        "?13, ?14, ?15, ?16, ?17)");
    const auto start = Clock::now();
    const std::clock_t cpu0 = std::clock();
    for (uint64_t i = 0; i < o.rows; ++i) {
      synthesize(i, o.loops, t0, s);
      int p = 0;
      ins.bind(++p, int64_t{1});
      ins.bind(++p, s.recv_ns);
      ins.bind(++p, s.src_ns);
      ins.bind(++p, int64_t{1});
      ins.bind(++p, s.dds_seq);
      ins.bind(++p, std::string_view(s.loop));
      ins.bind(++p, s.seq);
      ins.bind(++p, s.model_time);
      ins.bind(++p, s.wall_ns);
      ins.bind(++p, s.c_a);
      ins.bind(++p, s.c_b);
      ins.bind(++p, s.c_af);
      ins.bind(++p, s.setpoint);
      ins.bind(++p, s.u_applied);
      ins.bind(++p, std::string_view(kController));
      ins.bind(++p, s.applied_command_seq);
      ins.bind(++p, std::string_view(kMode));
      ins.step();
      ins.rearm();
    }
    r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    r.cpu_seconds = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
    return r;
  }
  // The recorder's own path: chained rows through the Store, batched commits.
  StoreOptions so;
  so.path = o.path;
  so.synchronous = o.synchronous;
  so.max_batch_rows = o.batch_rows;
  so.max_commit_latency = std::chrono::milliseconds(o.commit_ms);
  SessionInfo si;
  si.version = "bench";
  Store store(so, si);
  const int64_t writer = store.writer("00000000000000000000bench.00000102", "cstr/measurement", t0);
  const int64_t command_writer =
      o.commands ? store.writer("00000000000000000000bench.00000202", "cstr/command", t0) : 0;
  const auto start = Clock::now();
  const std::clock_t cpu0 = std::clock();
  for (uint64_t i = 0; i < o.rows; ++i) {
    synthesize(i, o.loops, t0, s);
    RowBuilder& b = store.row(Table::Measurement);
    b.i(store.session()).i(s.recv_ns).i(s.src_ns).i(writer).i(s.dds_seq).t(s.loop);
    b.i(s.seq)
        .r(s.model_time)
        .i(s.wall_ns)
        .r(s.c_a)
        .r(s.c_b)
        .r(s.c_af)
        .r(s.setpoint)
        .r(s.u_applied)
        .t(kController)
        .i(s.applied_command_seq)
        .t(kMode);
    b.finish();
    if (o.commands) {
      // The controller's answer to sample k, 2 ms after it (its own writer and sequence numbers).
      RowBuilder& c = store.row(Table::Command);
      c.i(store.session()).i(s.recv_ns + 2'000'000).i(s.src_ns + 2'000'000).i(command_writer).i(s.dds_seq).t(s.loop);
      c.i(s.seq).r(s.u_applied).t(kController).i(1).i(1).i(s.src_ns + 2'000'000).i(s.wall_ns);
      c.finish();
    }
    if ((i & 1023) == 0) store.commitIfDue();
  }
  store.setProgress("dds/00000000000000000000bench.00000102", o.rows);
  if (o.commands) store.setProgress("dds/00000000000000000000bench.00000202", o.rows);
  store.commit();
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  r.cpu_seconds = static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
  store.close("bench");
  return r;
}

}  // namespace cstr::historian
