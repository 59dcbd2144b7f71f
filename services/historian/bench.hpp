#pragma once
// `cstr-historian bench` (not a test): ingest throughput of the batched, chained Store on
// synthetic measurement rows, and the baselines of scripts/bench_historian.sh on the very same
// rows: one INSERT per transaction into a plain table, and a CSV for the sqlite3 CLI's .import.
#include <cstdint>
#include <string>

#include "store/database.hpp"

namespace cstr::historian {

enum class BenchMode { Batched, PerInsert, Csv };

struct BenchOptions {
  std::string path;  // database (or CSV file for Csv) to create; must not exist
  BenchMode mode = BenchMode::Batched;
  uint64_t rows = 1'000'000;
  int loops = 100;  // rows cycle over this many loop ids, as a many-loop plant's would
  Synchronous synchronous = Synchronous::Normal;
  std::size_t batch_rows = 20000;
  int commit_ms = 200;
  bool commands = false;  // batched: also the command answering each sample, 2 ms later (a
                          // loop's full record, for scripts/bench_mcap.sh)
};

struct BenchResult {
  uint64_t rows = 0;
  double seconds = 0.0;      // wall
  double cpu_seconds = 0.0;  // this process, user + system
  [[nodiscard]] double rowsPerSecond() const { return seconds > 0 ? static_cast<double>(rows) / seconds : 0.0; }
};

BenchResult benchIngest(const BenchOptions& o);

/// SQL of the plain table the baselines fill (the measurement columns, no chain).
std::string plainMeasurementTableSql();

}  // namespace cstr::historian
