#pragma once
// The batched, chained writer: rows are appended to an open transaction (each with its global
// record id and chain hash) and committed when the batch is full or its oldest row has waited
// the commit latency bound; the chain head and the gap-detection progress are written in the
// same transaction, so they always agree with the rows, after kill -9 too. Rotation by size or
// UTC day seals the file and continues the chain in a new one. No DDS.
#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "store/database.hpp"
#include "store/hash_chain.hpp"
#include "store/schema.hpp"
#include "store/segments.hpp"

namespace cstr::historian {

struct StoreOptions {
  std::string path;
  Synchronous synchronous = Synchronous::Normal;
  std::size_t max_batch_rows = 20000;                 // commit at least this often [rows]
  std::chrono::milliseconds max_commit_latency{200};  // and at least this often [wall ms]
  uint64_t rotate_bytes = 0;                          // 0 = no size rotation
  bool rotate_daily = false;                          // seal at each UTC midnight
  RetentionPolicy retention;
  void validate() const;
};

struct SessionInfo {
  int domain = -1;  // -1: not a DDS recording (benchmark, tests)
  std::string host;
  int64_t pid = 0;
  std::string version;
  std::string config_json = "{}";
};

class Store;

/// One row being appended: values in the column order of spec(table).columns, then finish().
class RowBuilder {
 public:
  RowBuilder& i(int64_t v);
  RowBuilder& u(uint64_t v) { return i(static_cast<int64_t>(v)); }  // stored as its int64 bits
  RowBuilder& r(double v);
  RowBuilder& t(std::string_view v);
  RowBuilder& b(bool v) { return i(v ? 1 : 0); }
  /// Inserts the row into the open transaction; returns its rid.
  int64_t finish();

 private:
  friend class Store;
  Store* store_ = nullptr;
  Table table_ = Table::Log;
  Statement* stmt_ = nullptr;
  int param_ = 0;
  int64_t rid_ = 0;
};

struct StoreStats {
  uint64_t rows = 0;
  uint64_t commits = 0;
  double max_commit_ms = 0.0;
  uint64_t rotations = 0;
};

class Store {
 public:
  /// Opens `o.path` (or creates it), checks it is an intact historian file, and starts a session.
  Store(StoreOptions o, SessionInfo s);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  RowBuilder& row(Table t);
  void commit();
  /// Commits if due; returns the time until the next commit falls due (1 h if nothing pending).
  std::chrono::steady_clock::duration commitIfDue();
  /// Commits everything, logs why the session ended and closes the file.
  void close(std::string_view why);

  [[nodiscard]] int64_t session() const noexcept { return session_rid_; }
  [[nodiscard]] int64_t lastRid() const noexcept { return last_rid_; }
  [[nodiscard]] const Digest& head() const noexcept { return chain_.head(); }
  [[nodiscard]] const StoreStats& stats() const noexcept { return stats_; }
  [[nodiscard]] std::size_t pendingRows() const noexcept { return rows_in_txn_; }
  [[nodiscard]] const std::string& path() const noexcept { return options_.path; }
  [[nodiscard]] const Database& database() const noexcept { return db_; }

  /// Last sequence numbers stored by earlier runs (gap detection resumes from them).
  [[nodiscard]] const std::map<std::string, uint64_t>& progress() const noexcept { return progress_; }
  void setProgress(const std::string& key, uint64_t last_seq);

  /// rid of the writer row of `guid` in the current segment (inserted when first seen there).
  int64_t writer(const std::string& guid, std::string_view topic, int64_t recv_ns);
  /// Changes at every rotation: callers caching writer rids resolve them again.
  [[nodiscard]] uint64_t generation() const noexcept { return generation_; }

  /// Called at every commit before the bookkeeping is written (the recorder hands over its
  /// sequence-number progress there).
  void setBeforeCommit(std::function<void()> f) { before_commit_ = std::move(f); }
  /// Called after every commit with how long it took [s] (the recorder's metrics).
  void setAfterCommit(std::function<void(double seconds)> f) { after_commit_ = std::move(f); }

  /// Rotates if the size or day limit is reached; true if it did (call after commit()).
  bool rotateIfDue(int64_t now_wall_ns);

 private:
  friend class RowBuilder;
  void openActive(bool fresh_series);
  void beginSegment(bool fresh_series);
  void prepareStatements();
  void startSession(std::string_view reason);
  void rotate();
  void begin();

  StoreOptions options_;
  SessionInfo info_;
  Database db_;
  std::array<std::unique_ptr<Statement>, kTableCount> insert_;
  std::unique_ptr<Statement> head_stmt_;
  std::unique_ptr<Statement> progress_stmt_;
  HashChain chain_{Digest{}};
  CanonicalRow canon_;
  RowBuilder builder_;
  int64_t last_rid_ = 0;
  int64_t session_rid_ = 0;
  int64_t segment_index_ = 1;
  int64_t segment_started_ns_ = 0;
  std::string series_id_;
  bool in_txn_ = false;
  std::size_t rows_in_txn_ = 0;
  std::chrono::steady_clock::time_point txn_started_{};
  std::map<std::string, uint64_t> progress_;
  std::map<std::string, uint64_t> dirty_progress_;
  std::unordered_map<std::string, int64_t> writers_;
  uint64_t generation_ = 0;
  StoreStats stats_;
  std::function<void()> before_commit_;
  std::function<void(double)> after_commit_;
};

/// Wall clock (CLOCK_REALTIME) in ns.
int64_t wallNs();

}  // namespace cstr::historian
