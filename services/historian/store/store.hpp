#pragma once
// The batched, chained writer: rows are appended to an open transaction (each with its global
// record id and chain hash) and committed when the batch is full or its oldest row has waited
// the commit latency bound; the chain head and the gap-detection progress are written in the
// same transaction, so they always agree with the rows, after kill -9 too. Rotation by size or
// UTC day seals the file and continues the chain in a new one. A disk that refuses a write
// (full, read-only, failing) does not stop the record: the uncommitted rows are held in memory,
// up to a bound in bytes and seconds, and written in order once the disk takes them. No DDS.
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
#include <variant>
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
  // While the disk refuses writes: rows held in memory at most this much and this long; a write
  // is tried again this often.
  std::size_t hold_max_bytes = 64u << 20;
  std::chrono::seconds hold_max_age{600};
  std::chrono::milliseconds retry_interval{1000};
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

/// A chained row appended but not yet committed: kept until its transaction commits, so that
/// rows a refusing disk rolled back can be written again, with the same rid and hash.
struct HeldRow {
  Table table = Table::Log;
  int64_t rid = 0;
  std::vector<std::variant<int64_t, double, std::string>> values;  // spec(table).columns' order
  Digest hash{};
  [[nodiscard]] std::size_t bytes() const noexcept;
};

/// One row being appended: values in the column order of spec(table).columns, then finish().
class RowBuilder {
 public:
  RowBuilder& i(int64_t v);
  RowBuilder& u(uint64_t v) { return i(static_cast<int64_t>(v)); }  // stored as its int64 bits
  RowBuilder& r(double v);
  RowBuilder& t(std::string_view v);
  RowBuilder& b(bool v) { return i(v ? 1 : 0); }
  /// Appends the row to the open transaction (or to the held rows); returns its rid.
  int64_t finish();

 private:
  friend class Store;
  Store* store_ = nullptr;
  HeldRow row_;
};

struct StoreStats {
  uint64_t rows = 0;
  uint64_t commits = 0;
  double max_commit_ms = 0.0;
  uint64_t rotations = 0;
  uint64_t holds = 0;           // times the disk refused a write and rows were held in memory
  uint64_t unwritten_rows = 0;  // held rows still refused when the store closed (lost)
};

/// What the disk did, for the caller's alarm and log.
struct StorageChange {
  enum class Kind { Refused, StillRefused, Resumed };
  Kind kind = Kind::Refused;
  std::string error;          // SQLite's message of the last refusal
  std::size_t held_rows = 0;  // rows held in memory now (Resumed: rows just written)
  std::size_t held_bytes = 0;
  double held_s = 0.0;  // since the first refusal [wall s]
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
  /// Commits if due (while holding: tries the disk again if due); returns the time until then
  /// (1 h if nothing pending).
  std::chrono::steady_clock::duration commitIfDue();
  /// The disk refused a write: rows are held in memory until it takes them again.
  [[nodiscard]] bool holding() const noexcept { return holding_; }
  /// false while holding and the hold bound (bytes or age) is reached: add no more samples (the
  /// caller records what it left out as a gap); the store's own rows are still kept.
  [[nodiscard]] bool accepting() const;
  /// Called when the disk refuses a write, at every refused retry, and when it takes them again.
  void setOnStorageChange(std::function<void(const StorageChange&)> f) { on_storage_ = std::move(f); }
  /// Commits everything, logs why the session ended and closes the file.
  void close(std::string_view why);

  [[nodiscard]] int64_t session() const noexcept { return session_rid_; }
  [[nodiscard]] int64_t lastRid() const noexcept { return last_rid_; }
  [[nodiscard]] const Digest& head() const noexcept { return chain_.head(); }
  [[nodiscard]] const StoreStats& stats() const noexcept { return stats_; }
  [[nodiscard]] std::size_t pendingRows() const noexcept { return unsaved_.size(); }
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
  void append(HeldRow&& r);
  void writeRow(const HeldRow& r);
  void commitOpen();
  void hold(const DatabaseError& e);
  void tryResume();
  void finalizeStatements();  // before the connection closes (rotation, release)
  void release();             // closes the file (statements first); the held rows stay
  void reopen();
  void reclaimWal();      // a full disk: fold the WAL into the file and truncate it
  void openNewSegment();  // the active file after a rotation; on failure no half-made file is left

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
  std::vector<HeldRow> unsaved_;  // appended since the last commit, in rid order
  std::size_t unsaved_bytes_ = 0;
  std::chrono::steady_clock::time_point txn_started_{};  // when the oldest unsaved row came
  int64_t committed_rid_ = 0;                            // the file's chain head, as of the last commit
  Digest committed_head_{};
  bool holding_ = false;
  bool segment_pending_ = false;  // sealed and renamed, but the disk refused the new active file
  std::string previous_segment_;  // the sealed file's name, for the new one's meta
  int64_t seal_logged_for_ = 0;   // the segment whose segment.sealed row is appended
  int hold_code_ = 0;
  std::chrono::steady_clock::time_point hold_since_{};
  std::chrono::steady_clock::time_point next_retry_{};
  std::function<void(const StorageChange&)> on_storage_;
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
