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
  if (hold_max_bytes < 1024 * 1024 || hold_max_bytes > (std::size_t{64} << 30))
    throw ParameterError(formatRangeError("hold-mb [bytes]", static_cast<double>(hold_max_bytes), "[1 MiB, 64 GiB]"));
  if (hold_max_age.count() < 1 || hold_max_age.count() > 86400)
    throw ParameterError(formatRangeError("hold-seconds", static_cast<double>(hold_max_age.count()), "[1, 86400]"));
  if (retry_interval.count() < 10 || retry_interval.count() > 60'000)
    throw ParameterError(formatRangeError("retry_ms", static_cast<double>(retry_interval.count()), "[10, 60000]"));
  if (rotate_bytes != 0 && rotate_bytes < 64 * 1024)
    throw ParameterError(formatRangeError("rotate size [bytes]", static_cast<double>(rotate_bytes), ">= 65536"));
  if (retention.keep_segments < 0) throw ParameterError("retain-segments must be >= 0");
  requireNonNegative("retain-days", retention.keep_days);
}

// ---------------------------------------------------------------------------------------------
std::size_t HeldRow::bytes() const noexcept {
  std::size_t n = sizeof(HeldRow) + values.capacity() * sizeof(values[0]);
  for (const auto& v : values)
    if (const auto* t = std::get_if<std::string>(&v)) n += t->capacity();
  return n;
}

RowBuilder& RowBuilder::i(int64_t v) {
  row_.values.emplace_back(v);
  store_->canon_.integer(v);
  return *this;
}
RowBuilder& RowBuilder::r(double v) {
  row_.values.emplace_back(v);
  store_->canon_.real(v);
  return *this;
}
RowBuilder& RowBuilder::t(std::string_view v) {
  row_.values.emplace_back(std::string(v));
  store_->canon_.text(v);
  return *this;
}
int64_t RowBuilder::finish() {
  const auto& s = spec(row_.table);
  if (row_.values.size() != s.columns.size())
    throw std::logic_error("row for table " + std::string(s.name) + " has " + std::to_string(row_.values.size()) +
                           " values, expected " + std::to_string(s.columns.size()));
  row_.hash = store_->chain_.append(store_->canon_.bytes());
  const int64_t rid = row_.rid;
  store_->append(std::move(row_));
  return rid;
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
    committed_rid_ = last_rid_;
    committed_head_ = d;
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
    committed_rid_ = 0;
    committed_head_ = chain_.head();
  }
  // From the committed head, not the chain in memory: rows held while the disk refused the new
  // file already extend that, and are written into this file after its meta.
  db_.setMeta("series_id", series_id_);
  db_.setMeta("segment_index", std::to_string(segment_index_));
  db_.setMeta("created_ns", std::to_string(now));
  db_.setMeta("chain_first_rid", std::to_string(committed_rid_ + 1));
  db_.setMeta("chain_prev_hash", toHex(committed_head_));
  db_.setMeta("hash", "sha256");
  {
    Statement h = db_.prepare("INSERT INTO chain_head (id, last_rid, last_hash, rows) VALUES (1, ?1, ?2, 0)");
    h.bind(1, committed_rid_);
    h.bindBlob(2, committed_head_);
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
}

RowBuilder& Store::row(Table t) {
  if (unsaved_.empty()) txn_started_ = Clock::now();
  builder_.store_ = this;
  builder_.row_ = HeldRow{};
  builder_.row_.table = t;
  builder_.row_.rid = ++last_rid_;
  builder_.row_.values.reserve(spec(t).columns.size());
  canon_.begin(spec(t).name, builder_.row_.rid);
  return builder_;
}

namespace {
// Steps a statement once and makes it ready for new bindings, also when the step throws.
void stepOnce(Statement& s) {
  struct Rearm {
    Statement& s;
    ~Rearm() { s.rearm(); }
  } rearm{s};
  s.step();
}
}  // namespace

void Store::writeRow(const HeldRow& r) {
  Statement& s = *insert_[static_cast<std::size_t>(r.table)];
  int p = 1;
  s.bind(p++, r.rid);
  for (const auto& v : r.values) std::visit([&](const auto& x) { s.bind(p++, x); }, v);
  s.bindBlob(p, r.hash);
  stepOnce(s);
}

void Store::append(HeldRow&& r) {
  ++stats_.rows;
  unsaved_bytes_ += r.bytes();
  unsaved_.push_back(std::move(r));
  if (holding_) return;  // the next retry writes it, after every row held before it
  try {
    if (!in_txn_) begin();
    writeRow(unsaved_.back());
  } catch (const DatabaseError& e) {
    if (!e.storageUnavailable()) throw;
    hold(e);
  }
}

void Store::commit() {
  if (holding_ || unsaved_.empty()) return;
  try {
    commitOpen();
  } catch (const DatabaseError& e) {
    if (!e.storageUnavailable()) throw;
    hold(e);
  }
}

void Store::commitOpen() {
  if (before_commit_) before_commit_();
  const auto t0 = Clock::now();
  if (!in_txn_) begin();
  head_stmt_->bind(1, last_rid_);
  head_stmt_->bindBlob(2, chain_.head());
  head_stmt_->bind(3, static_cast<int64_t>(unsaved_.size()));
  stepOnce(*head_stmt_);
  for (const auto& [k, v] : dirty_progress_) {
    progress_stmt_->bind(1, k);
    progress_stmt_->bind(2, static_cast<int64_t>(v));
    stepOnce(*progress_stmt_);
  }
  db_.exec("COMMIT");
  in_txn_ = false;
  dirty_progress_.clear();
  unsaved_.clear();
  unsaved_bytes_ = 0;
  committed_rid_ = last_rid_;
  committed_head_ = chain_.head();
  ++stats_.commits;
  const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  stats_.max_commit_ms = std::max(stats_.max_commit_ms, took_s * 1e3);
  if (after_commit_) after_commit_(took_s);
}

void Store::hold(const DatabaseError& e) {
  // Whatever SQLite kept of the transaction goes: the held rows are written again as a whole.
  if (in_txn_ && db_.raw() != nullptr && sqlite3_get_autocommit(db_.raw()) == 0) {
    try {
      db_.exec("ROLLBACK");
    } catch (const DatabaseError&) {  // the disk refuses that too; closing the file discards it
    }
  }
  in_txn_ = false;
  const auto now = Clock::now();
  const bool first = !holding_;
  if (first) {
    holding_ = true;
    hold_since_ = now;
    ++stats_.holds;
  }
  hold_code_ = e.code();
  // A read-only or failing filesystem: let go of the file at once, so that an operator can
  // unmount, check and mount it again. A full one keeps it: space may come back any moment.
  if (hold_code_ != SQLITE_FULL) release();
  next_retry_ = now + options_.retry_interval;
  if (on_storage_)
    on_storage_(StorageChange{first ? StorageChange::Kind::Refused : StorageChange::Kind::StillRefused, e.what(),
                              unsaved_.size(), unsaved_bytes_,
                              std::chrono::duration<double>(now - hold_since_).count()});
}

bool Store::accepting() const {
  return !holding_ || (unsaved_bytes_ < options_.hold_max_bytes && Clock::now() - txn_started_ < options_.hold_max_age);
}

void Store::finalizeStatements() {
  insert_ = {};
  head_stmt_.reset();
  progress_stmt_.reset();
}

void Store::release() {
  finalizeStatements();
  in_txn_ = false;
  db_.close();
}

void Store::reopen() {
  db_ = Database::openExisting(options_.path, true);
  if (sqlite3_db_readonly(db_.raw(), "main") == 1) {  // SQLite opens a read-only filesystem read-only
    release();
    throw DatabaseError(options_.path + ": the filesystem is still read-only", SQLITE_READONLY);
  }
  db_.configureForRecording(options_.synchronous);
  Statement h = db_.prepare("SELECT last_rid, last_hash FROM chain_head WHERE id = 1");
  const bool same = h.step() && h.i64(0) == committed_rid_ && h.blob(1).size() == committed_head_.size() &&
                    std::equal(committed_head_.begin(), committed_head_.end(), h.blob(1).begin());
  if (!same)
    throw DatabaseError(options_.path + ": its chain head is no longer rid " + std::to_string(committed_rid_) +
                        ", which this historian committed (the filesystem lost committed rows); it is left as it is");
  prepareStatements();
}

void Store::reclaimWal() {
  // A full disk may be full of our own WAL: committed frames that SQLite folds into the file
  // only every 1000 pages. Folded and truncated now, they give back their space; a fold the
  // disk refuses leaves the WAL whole, to be tried again at the next retry.
  try {
    Statement c = db_.prepare("PRAGMA wal_checkpoint(TRUNCATE)");
    (void)c.step();
  } catch (const DatabaseError&) {
  }
}

void Store::tryResume() {
  const std::size_t rows = unsaved_.size();
  const double held_s = std::chrono::duration<double>(Clock::now() - hold_since_).count();
  try {
    // Full: the same file takes the rows once there is space. Read-only or failing: the handle
    // is dead, and the file is opened again once the filesystem is back.
    if (segment_pending_) {
      openNewSegment();
      segment_pending_ = false;
    } else if (db_.raw() == nullptr) {
      reopen();
    } else if (hold_code_ == SQLITE_FULL) {
      reclaimWal();
    }
    begin();
    for (const auto& r : unsaved_) writeRow(r);
    commitOpen();
  } catch (const DatabaseError& e) {
    hold(e);  // any failure while the disk is back in doubt leaves the file as it is
    return;
  }
  holding_ = false;
  if (on_storage_) on_storage_(StorageChange{StorageChange::Kind::Resumed, {}, rows, 0, held_s});
}

std::chrono::steady_clock::duration Store::commitIfDue() {
  const auto now = Clock::now();
  if (holding_) {
    if (now < next_retry_) return next_retry_ - now;
    tryResume();
    return holding_ ? options_.retry_interval : options_.max_commit_latency;
  }
  if (unsaved_.empty()) return std::chrono::hours(1);
  const auto due = txn_started_ + options_.max_commit_latency;
  if (unsaved_.size() >= options_.max_batch_rows || now >= due) {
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
  if (holding_) return false;
  bool due = options_.rotate_daily && utcDay(now_wall_ns) != utcDay(segment_started_ns_);
  if (!due && options_.rotate_bytes > 0) {
    const auto bytes = db_.queryInt("PRAGMA page_count") * db_.queryInt("PRAGMA page_size");
    due = static_cast<uint64_t>(bytes) >= options_.rotate_bytes;
  }
  if (!due) return false;
  rotate();
  return !holding_;
}

void Store::rotate() {
  commit();
  if (holding_) return;  // the disk refuses writes: rotate once it takes them again
  const std::string sealed_path = segmentPath(options_.path, segment_index_);
  std::error_code ec;
  if (fs::exists(sealed_path, ec))
    throw DatabaseError(sealed_path + ": exists; cannot seal " + options_.path + " under that name");
  bool finalized = false;
  try {
    if (db_.meta("sealed").value_or("0") != "1") {
      if (seal_logged_for_ != segment_index_) {  // a retry after a refusal logs the seal once
        RowBuilder& r = row(Table::Log);
        r.i(session_rid_)
            .i(wallNs())
            .t("segment.sealed")
            .t(nlohmann::json{{"segment", segment_index_}, {"file", fs::path(sealed_path).filename().string()}}.dump());
        r.finish();
        seal_logged_for_ = segment_index_;
      }
      commit();
      if (holding_) return;
      db_.setMeta("sealed", "1");  // a crash from here on finishes the rotation at the next start
    }
    // Fold the WAL into the main file before the rename, so the sealed file stands alone.
    finalizeStatements();
    finalized = true;
    for (int attempt = 0; attempt < 50; ++attempt) {
      Statement c = db_.prepare("PRAGMA wal_checkpoint(TRUNCATE)");
      if (c.step() && c.i64(0) == 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a reader holds a snapshot
    }
  } catch (const DatabaseError& e) {
    // A disk that took the last commit but not the seal or the checkpoint: the rotation is
    // tried again once it takes writes (rotateIfDue is refused while holding).
    if (!e.storageUnavailable()) throw;
    if (finalized && db_.raw() != nullptr) prepareStatements();  // a full disk keeps the file open
    hold(e);
    return;
  }
  try {
    db_.exec("PRAGMA journal_mode = DELETE");
  } catch (const DatabaseError&) {  // another connection is open: the checkpoint above suffices
  }
  db_.close();
  fs::rename(options_.path, sealed_path);
  previous_segment_ = fs::path(sealed_path).filename().string();

  // From here every row belongs to the new segment (its writer rows too), made now or, if the
  // disk refuses the new file, by the retry that writes the held rows.
  ++segment_index_;
  writers_.clear();
  ++generation_;
  ++stats_.rotations;
  try {
    openNewSegment();
  } catch (const DatabaseError& e) {
    if (!e.storageUnavailable()) throw;
    segment_pending_ = true;
    hold(e);
  }
  startSession("rotation");
  RowBuilder& r = row(Table::Log);
  r.i(session_rid_)
      .i(wallNs())
      .t("segment.opened")
      .t(nlohmann::json{{"segment", segment_index_}, {"previous", previous_segment_}}.dump());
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

void Store::openNewSegment() {
  try {
    db_ = Database::create(options_.path);
    beginSegment(false);
    db_.setMeta("previous_segment", previous_segment_);
    db_.configureForRecording(options_.synchronous);
    prepareStatements();
  } catch (const DatabaseError&) {
    // A half-made file would be taken for the active segment at the next start and refused: gone.
    finalizeStatements();
    db_.close();
    std::error_code ec;
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) fs::remove(options_.path + suffix, ec);
    throw;
  }
}

void Store::close(std::string_view why) {
  if (holding_) tryResume();  // a last try: what is still refused now is lost
  if (holding_) {
    stats_.unwritten_rows = unsaved_.size();
    unsaved_.clear();
    release();
    return;
  }
  if (db_.raw() == nullptr) return;
  RowBuilder& r = row(Table::Log);
  r.i(session_rid_)
      .i(wallNs())
      .t("session.stopped")
      .t(nlohmann::json{{"why", why}, {"rows", stats_.rows}, {"commits", stats_.commits}}.dump());
  r.finish();
  commit();
  if (holding_) stats_.unwritten_rows = unsaved_.size();
  release();
}

}  // namespace cstr::historian
