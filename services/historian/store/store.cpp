#include "store/store.hpp"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <stdexcept>
#include <thread>

#include "cstr/validation.hpp"

namespace cstr::historian {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int64_t wallNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

namespace {
int64_t utcDay(int64_t ns) { return ns / (86400LL * 1'000'000'000LL); }
}  // namespace

void StoreOptions::validate() const {
  if (path.empty()) throw ParameterError("db: a database path is needed");
  if (max_batch_rows < 1 || max_batch_rows > 10'000'000)
    throw ParameterError(formatRangeError("batch_rows", static_cast<double>(max_batch_rows), "[1, 1e7]"));
  if (max_commit_latency.count() < 1 || max_commit_latency.count() > 60'000)
    throw ParameterError(formatRangeError("commit_ms", static_cast<double>(max_commit_latency.count()), "[1, 60000]"));
  if (rotate_bytes != 0 && rotate_bytes < 64 * 1024)
    throw ParameterError(formatRangeError("rotate size [bytes]", static_cast<double>(rotate_bytes), ">= 65536"));
  if (retention.keep_segments < 0) throw ParameterError("retain-segments must be >= 0");
  requireNonNegative("retain-days", retention.keep_days);
}

// ---------------------------------------------------------------------------------------------
RowBuilder& RowBuilder::i(int64_t v) {
  stmt_->bind(++param_, v);
  store_->canon_.integer(v);
  return *this;
}
RowBuilder& RowBuilder::r(double v) {
  stmt_->bind(++param_, v);
  store_->canon_.real(v);
  return *this;
}
RowBuilder& RowBuilder::t(std::string_view v) {
  stmt_->bind(++param_, v);
  store_->canon_.text(v);
  return *this;
}
int64_t RowBuilder::finish() {
  const auto& s = spec(table_);
  if (param_ != static_cast<int>(s.columns.size()) + 1)
    throw std::logic_error("row for table " + std::string(s.name) + " has " + std::to_string(param_ - 1) +
                           " values, expected " + std::to_string(s.columns.size()));
  const Digest& h = store_->chain_.append(store_->canon_.bytes());
  stmt_->bindBlob(param_ + 1, h);
  stmt_->step();
  stmt_->rearm();
  ++store_->rows_in_txn_;
  ++store_->stats_.rows;
  return rid_;
}

// ---------------------------------------------------------------------------------------------
Store::Store(StoreOptions o, SessionInfo s) : options_(std::move(o)), info_(std::move(s)) {
  options_.validate();
  std::error_code ec;
  if (fs::exists(options_.path, ec)) {
    // Check read-only first (header, application_id, schema version, every page): a foreign or
    // corrupt file is refused before a single byte of it could change.
    { Database probe = Database::openExisting(options_.path, false, true); }
    db_ = Database::openExisting(options_.path, true);
    if (db_.meta("sealed").value_or("0") == "1") {
      // Killed between sealing and renaming: finish the rotation now.
      openActive(false);
      rotate();
    } else {
      openActive(false);
    }
  } else {
    db_ = Database::create(options_.path);
    beginSegment(true);
    openActive(true);
  }
  startSession("start");
}

Store::~Store() {
  try {
    close("shutdown");
  } catch (...) {  // nothing sensible left to do in a destructor; the WAL keeps what was committed
  }
}

void Store::openActive(bool /*fresh_series*/) {
  db_.configureForRecording(options_.synchronous);
  segment_index_ = std::stoll(db_.meta("segment_index").value_or("1"));
  segment_started_ns_ = std::stoll(db_.meta("created_ns").value_or("0"));
  series_id_ = db_.meta("series_id").value_or("");
  {
    Statement h = db_.prepare("SELECT last_rid, last_hash FROM chain_head WHERE id = 1");
    if (!h.step()) throw DatabaseError(options_.path + ": chain_head is empty; run `cstr-historian verify`");
    last_rid_ = h.i64(0);
    const auto b = h.blob(1);
    if (b.size() != 32) throw DatabaseError(options_.path + ": chain_head.last_hash is not 32 bytes");
    Digest d{};
    std::copy(b.begin(), b.end(), d.begin());
    chain_.reset(d);
  }
  // Refuse to extend a chain whose head does not match the rows (tampered or damaged file).
  int64_t max_rid = 0;
  for (const auto& t : allTables())
    max_rid = std::max(max_rid, db_.queryInt("SELECT coalesce(max(rid), 0) FROM " + std::string(t.name)));
  if (max_rid != last_rid_ && max_rid != 0)
    throw DatabaseError(options_.path + ": the chain head (rid " + std::to_string(last_rid_) +
                        ") does not match the last row (rid " + std::to_string(max_rid) +
                        "); run `cstr-historian verify`; nothing was changed");
  progress_.clear();
  {
    Statement p = db_.prepare("SELECT key, last_seq FROM progress");
    while (p.step()) progress_[std::string(p.text(0))] = static_cast<uint64_t>(p.i64(1));
  }
  writers_.clear();
  {
    Statement w = db_.prepare("SELECT rid, guid FROM writer");
    while (w.step()) writers_[std::string(w.text(1))] = w.i64(0);
  }
  prepareStatements();
}

void Store::beginSegment(bool fresh_series) {
  // Meta of a new active file; the chain continues from the previous segment's head, or from the
  // genesis value of a new series.
  const int64_t now = wallNs();
  db_.exec("BEGIN");
  if (fresh_series) {
    series_id_ = randomId();
    chain_.reset(HashChain::genesis(series_id_));
    last_rid_ = 0;
    segment_index_ = 1;
  }
  db_.setMeta("series_id", series_id_);
  db_.setMeta("segment_index", std::to_string(segment_index_));
  db_.setMeta("created_ns", std::to_string(now));
  db_.setMeta("chain_first_rid", std::to_string(last_rid_ + 1));
  db_.setMeta("chain_prev_hash", toHex(chain_.head()));
  db_.setMeta("hash", "sha256");
  {
    Statement h = db_.prepare("INSERT INTO chain_head (id, last_rid, last_hash, rows) VALUES (1, ?1, ?2, 0)");
    h.bind(1, last_rid_);
    h.bindBlob(2, chain_.head());
    h.step();
  }
  {
    Statement p = db_.prepare("INSERT INTO progress (key, last_seq) VALUES (?1, ?2)");
    for (const auto& [k, v] : progress_) {
      p.bind(1, k);
      p.bind(2, static_cast<int64_t>(v));
      p.step();
      p.reset();
    }
  }
  db_.exec("COMMIT");
  segment_started_ns_ = now;
}

void Store::prepareStatements() {
  for (const auto& t : allTables())
    insert_[static_cast<std::size_t>(t.id)] = std::make_unique<Statement>(db_.prepare(insertSql(t.id)));
  head_stmt_ = std::make_unique<Statement>(
      db_.prepare("UPDATE chain_head SET last_rid = ?1, last_hash = ?2, rows = rows + ?3 WHERE id = 1"));
  progress_stmt_ = std::make_unique<Statement>(
      db_.prepare("INSERT INTO progress (key, last_seq) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET last_seq = ?2"));
}

void Store::startSession(std::string_view reason) {
  RowBuilder& r = row(Table::Session);
  r.i(wallNs()).i(info_.domain).t(info_.host).i(info_.pid).t(info_.version).t(info_.config_json).t(reason);
  session_rid_ = r.finish();
  commit();
}

void Store::begin() {
  db_.exec("BEGIN");
  in_txn_ = true;
  rows_in_txn_ = 0;
  txn_started_ = Clock::now();
}

RowBuilder& Store::row(Table t) {
  if (!in_txn_) begin();
  builder_.store_ = this;
  builder_.table_ = t;
  builder_.stmt_ = insert_[static_cast<std::size_t>(t)].get();
  builder_.param_ = 1;
  builder_.rid_ = ++last_rid_;
  builder_.stmt_->bind(1, builder_.rid_);
  canon_.begin(spec(t).name, builder_.rid_);
  return builder_;
}

void Store::commit() {
  if (!in_txn_) return;
  if (before_commit_) before_commit_();
  const auto t0 = Clock::now();
  head_stmt_->bind(1, last_rid_);
  head_stmt_->bindBlob(2, chain_.head());
  head_stmt_->bind(3, static_cast<int64_t>(rows_in_txn_));
  head_stmt_->step();
  head_stmt_->reset();
  for (const auto& [k, v] : dirty_progress_) {
    progress_stmt_->bind(1, k);
    progress_stmt_->bind(2, static_cast<int64_t>(v));
    progress_stmt_->step();
    progress_stmt_->reset();
  }
  dirty_progress_.clear();
  db_.exec("COMMIT");
  in_txn_ = false;
  rows_in_txn_ = 0;
  ++stats_.commits;
  const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  stats_.max_commit_ms = std::max(stats_.max_commit_ms, took_s * 1e3);
  if (after_commit_) after_commit_(took_s);
}

std::chrono::steady_clock::duration Store::commitIfDue() {
  if (!in_txn_) return std::chrono::hours(1);
  const auto now = Clock::now();
  const auto due = txn_started_ + options_.max_commit_latency;
  if (rows_in_txn_ >= options_.max_batch_rows || now >= due) {
    commit();
    return options_.max_commit_latency;
  }
  return due - now;
}

void Store::setProgress(const std::string& key, uint64_t last_seq) {
  progress_[key] = last_seq;
  dirty_progress_[key] = last_seq;
}

int64_t Store::writer(const std::string& guid, std::string_view topic, int64_t recv_ns) {
  if (auto it = writers_.find(guid); it != writers_.end()) return it->second;
  RowBuilder& r = row(Table::Writer);
  r.i(session_rid_).i(recv_ns).t(guid).t(topic);
  const int64_t rid = r.finish();
  writers_.emplace(guid, rid);
  return rid;
}

bool Store::rotateIfDue(int64_t now_wall_ns) {
  bool due = options_.rotate_daily && utcDay(now_wall_ns) != utcDay(segment_started_ns_);
  if (!due && options_.rotate_bytes > 0) {
    const auto bytes = db_.queryInt("PRAGMA page_count") * db_.queryInt("PRAGMA page_size");
    due = static_cast<uint64_t>(bytes) >= options_.rotate_bytes;
  }
  if (!due) return false;
  rotate();
  return true;
}

void Store::rotate() {
  commit();
  const std::string sealed_path = segmentPath(options_.path, segment_index_);
  std::error_code ec;
  if (fs::exists(sealed_path, ec))
    throw DatabaseError(sealed_path + ": exists; cannot seal " + options_.path + " under that name");
  if (db_.meta("sealed").value_or("0") != "1") {
    RowBuilder& r = row(Table::Log);
    r.i(session_rid_)
        .i(wallNs())
        .t("segment.sealed")
        .t(nlohmann::json{{"segment", segment_index_}, {"file", fs::path(sealed_path).filename().string()}}.dump());
    r.finish();
    commit();
    db_.setMeta("sealed", "1");  // a crash from here on finishes the rotation at the next start
  }
  // Fold the WAL into the main file before the rename, so the sealed file stands alone.
  insert_ = {};
  head_stmt_.reset();
  progress_stmt_.reset();
  for (int attempt = 0; attempt < 50; ++attempt) {
    Statement c = db_.prepare("PRAGMA wal_checkpoint(TRUNCATE)");
    if (c.step() && c.i64(0) == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a reader holds a snapshot
  }
  try {
    db_.exec("PRAGMA journal_mode = DELETE");
  } catch (const DatabaseError&) {  // another connection is open: the checkpoint above suffices
  }
  db_.close();
  fs::rename(options_.path, sealed_path);
  const std::string previous = fs::path(sealed_path).filename().string();

  ++segment_index_;
  db_ = Database::create(options_.path);
  beginSegment(false);
  db_.setMeta("previous_segment", previous);
  openActive(false);
  ++generation_;
  ++stats_.rotations;
  startSession("rotation");
  RowBuilder& r = row(Table::Log);
  r.i(session_rid_)
      .i(wallNs())
      .t("segment.opened")
      .t(nlohmann::json{{"segment", segment_index_}, {"previous", previous}}.dump());
  r.finish();
  for (const auto& removed : applyRetention(options_.path, options_.retention)) {
    RowBuilder& d = row(Table::Log);
    d.i(session_rid_)
        .i(wallNs())
        .t("segment.removed")
        .t(nlohmann::json{{"file", fs::path(removed).filename().string()}, {"why", "retention"}}.dump());
    d.finish();
  }
  commit();
}

void Store::close(std::string_view why) {
  if (db_.raw() == nullptr) return;
  RowBuilder& r = row(Table::Log);
  r.i(session_rid_)
      .i(wallNs())
      .t("session.stopped")
      .t(nlohmann::json{{"why", why}, {"rows", stats_.rows}, {"commits", stats_.commits}}.dump());
  r.finish();
  commit();
  insert_ = {};
  head_stmt_.reset();
  progress_stmt_.reset();
  db_.close();
}

}  // namespace cstr::historian
