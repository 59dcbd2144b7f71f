#include "store/database.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "store/schema.hpp"

namespace cstr::historian {

namespace fs = std::filesystem;

void fail(sqlite3* db, int rc, std::string_view what) {
  std::string msg = std::string(what) + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
  if (rc == SQLITE_CORRUPT || rc == SQLITE_NOTADB) msg += " (the file is corrupt or not a database)";
  throw DatabaseError(msg, rc & 0xff);
}

bool DatabaseError::storageUnavailable() const noexcept {
  return code_ == SQLITE_FULL || code_ == SQLITE_IOERR || code_ == SQLITE_READONLY || code_ == SQLITE_CANTOPEN;
}

// ---------------------------------------------------------------------------------------------
Statement::Statement(sqlite3* db, std::string_view sql) : db_(db) {
  const int rc =
      sqlite3_prepare_v3(db, sql.data(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT, &stmt_, nullptr);
  check(db, rc, "prepare '" + std::string(sql.substr(0, 60)) + "'");
}
Statement::~Statement() { sqlite3_finalize(stmt_); }
Statement::Statement(Statement&& o) noexcept : db_(o.db_), stmt_(o.stmt_) { o.stmt_ = nullptr; }
Statement& Statement::operator=(Statement&& o) noexcept {
  if (this != &o) {
    sqlite3_finalize(stmt_);
    db_ = o.db_;
    stmt_ = o.stmt_;
    o.stmt_ = nullptr;
  }
  return *this;
}
void Statement::bind(int index, int64_t v) { check(db_, sqlite3_bind_int64(stmt_, index, v), "bind"); }
void Statement::bind(int index, double v) {
  check(db_, std::isnan(v) ? sqlite3_bind_null(stmt_, index) : sqlite3_bind_double(stmt_, index, v), "bind");
}
void Statement::bind(int index, std::string_view v) {
  check(db_, sqlite3_bind_text(stmt_, index, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT), "bind");
}
void Statement::bindBlob(int index, std::span<const uint8_t> v) {
  check(db_, sqlite3_bind_blob(stmt_, index, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT), "bind");
}
void Statement::bindNull(int index) { check(db_, sqlite3_bind_null(stmt_, index), "bind"); }
bool Statement::step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  check(db_, rc, "step");
  return false;
}
void Statement::reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}
int Statement::columnType(int col) const { return sqlite3_column_type(stmt_, col); }
int64_t Statement::i64(int col) const { return sqlite3_column_int64(stmt_, col); }
double Statement::real(int col) const {
  return columnType(col) == SQLITE_NULL ? std::nan("") : sqlite3_column_double(stmt_, col);
}
std::string_view Statement::text(int col) const {
  const auto* p = sqlite3_column_text(stmt_, col);
  const int n = sqlite3_column_bytes(stmt_, col);
  return p ? std::string_view(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n)) : std::string_view();
}
std::span<const uint8_t> Statement::blob(int col) const {
  const auto* p = static_cast<const uint8_t*>(sqlite3_column_blob(stmt_, col));
  const int n = sqlite3_column_bytes(stmt_, col);
  return p ? std::span<const uint8_t>(p, static_cast<std::size_t>(n)) : std::span<const uint8_t>();
}

// ---------------------------------------------------------------------------------------------
std::string_view toString(Synchronous s) noexcept { return s == Synchronous::Full ? "FULL" : "NORMAL"; }

void checkFile(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw DatabaseError(path + ": no such file");
  if (!fs::is_regular_file(path, ec)) throw DatabaseError(path + ": not a regular file");
  if (fs::file_size(path, ec) == 0)
    throw DatabaseError(path + ": empty file, not a " + std::string(kFormatName) + " database");
  std::ifstream f(path, std::ios::binary);
  std::array<unsigned char, 100> h{};
  f.read(reinterpret_cast<char*>(h.data()), h.size());
  if (!f || std::string_view(reinterpret_cast<const char*>(h.data()), 16) != std::string_view("SQLite format 3\0", 16))
    throw DatabaseError(path + ": not an SQLite database (foreign or corrupt file); nothing was changed");
  const uint32_t app = (uint32_t{h[68]} << 24) | (uint32_t{h[69]} << 16) | (uint32_t{h[70]} << 8) | uint32_t{h[71]};
  if (app != static_cast<uint32_t>(kApplicationId)) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%08x", app);
    throw DatabaseError(path + ": SQLite database of another application (application_id " + buf +
                        ", expected 0x43535452 'CSTR'); nothing was changed");
  }
}

Database Database::openExisting(const std::string& path, bool writable, bool integrity_check) {
  checkFile(path);
  sqlite3* raw = nullptr;
  const int flags = (writable ? SQLITE_OPEN_READWRITE : SQLITE_OPEN_READONLY) | SQLITE_OPEN_NOMUTEX;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags, nullptr);
  Database db(raw, path);
  check(raw, rc, path + ": open");
  sqlite3_busy_timeout(raw, 5000);
  try {
    const int64_t app = db.queryInt("PRAGMA application_id");
    if (app != kApplicationId) throw DatabaseError(path + ": application_id is not 'CSTR'; not a historian database");
    const int64_t version = db.queryInt("PRAGMA user_version");
    if (version > kSchemaVersion)
      throw DatabaseError(path + ": schema version " + std::to_string(version) +
                          " was written by a newer cstr-historian; this one reads up to " +
                          std::to_string(kSchemaVersion));
    if (version < 1) throw DatabaseError(path + ": schema version " + std::to_string(version) + " is not valid");
    const auto format = db.meta("format");
    if (!format || *format != kFormatName)
      throw DatabaseError(path + ": meta.format is missing or not '" + std::string(kFormatName) + "'");
    if (integrity_check) {
      Statement s = db.prepare("PRAGMA quick_check");
      if (s.step() && s.text(0) != "ok")
        throw DatabaseError(path + ": corrupt (quick_check: " + std::string(s.text(0)) + "); nothing was changed");
    }
  } catch (const DatabaseError& e) {
    const std::string what = e.what();
    throw DatabaseError(what.rfind(path, 0) == 0 ? what : path + ": " + what, e.code());
  }
  return db;
}

Database Database::create(const std::string& path) {
  std::error_code ec;
  if (fs::exists(path, ec) || fs::exists(path + "-wal", ec))
    throw DatabaseError(path + ": exists; refusing to create a database over it");
  if (const auto dir = fs::path(path).parent_path(); !dir.empty() && !fs::is_directory(dir, ec))
    throw DatabaseError(path + ": directory " + dir.string() + " does not exist");
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  Database db(raw, path);
  check(raw, rc, path + ": create");
  sqlite3_busy_timeout(raw, 5000);  // a reader polling the new file must not fail the creation
  // Created in rollback-journal mode, in one transaction: the application_id is in the main file's
  // header from the first byte on disk, so even a crash right after creation leaves a file that
  // checkFile() recognises. configureForRecording() switches to WAL afterwards.
  db.exec("BEGIN");
  db.exec("PRAGMA application_id = " + std::to_string(kApplicationId));
  db.exec("PRAGMA user_version = " + std::to_string(kSchemaVersion));
  db.exec(createSql());
  db.setMeta("format", kFormatName);
  db.setMeta("schema_version", std::to_string(kSchemaVersion));
  db.exec("COMMIT");
  return db;
}

Database::~Database() { close(); }
Database::Database(Database&& o) noexcept : db_(o.db_), path_(std::move(o.path_)) { o.db_ = nullptr; }
Database& Database::operator=(Database&& o) noexcept {
  if (this != &o) {
    close();
    db_ = o.db_;
    path_ = std::move(o.path_);
    o.db_ = nullptr;
  }
  return *this;
}

void Database::close() {
  if (db_ == nullptr) return;
  sqlite3_close_v2(db_);
  db_ = nullptr;
}

void Database::exec(std::string_view sql) {
  char* err = nullptr;
  const std::string s(sql);
  const int rc = sqlite3_exec(db_, s.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = path_ + ": " + (err ? err : sqlite3_errstr(rc));
    sqlite3_free(err);
    if (rc == SQLITE_CORRUPT || rc == SQLITE_NOTADB) msg += " (the file is corrupt)";
    throw DatabaseError(msg, rc & 0xff);
  }
}

Statement Database::prepare(std::string_view sql) const { return Statement(db_, sql); }

std::optional<std::string> Database::meta(std::string_view key) const {
  Statement s = prepare("SELECT value FROM meta WHERE key = ?1");
  s.bind(1, key);
  if (s.step()) return std::string(s.text(0));
  return std::nullopt;
}

void Database::setMeta(std::string_view key, std::string_view value) {
  Statement s = prepare("INSERT INTO meta (key, value) VALUES (?1, ?2) ON CONFLICT(key) DO UPDATE SET value = ?2");
  s.bind(1, key);
  s.bind(2, value);
  s.step();
}

int64_t Database::queryInt(std::string_view sql) const {
  Statement s = prepare(sql);
  if (!s.step()) throw DatabaseError(path_ + ": no result for " + std::string(sql));
  return s.i64(0);
}

void Database::configureForRecording(Synchronous s) {
  // WAL: readers (verify, export, audit) never block the recorder, and a commit is an append;
  // after kill -9 the next open rolls back the incomplete tail of the WAL and nothing else.
  Statement wal = prepare("PRAGMA journal_mode = WAL");
  if (!wal.step() || wal.text(0) != "wal") throw DatabaseError(path_ + ": could not switch to WAL mode");
  // NORMAL in WAL mode: a commit is durable against a process crash (kill -9) at once, and
  // against power loss from the next checkpoint on; FULL fsyncs the WAL at every commit.
  exec("PRAGMA synchronous = " + std::string(toString(s)));
  // 32 MB of page cache: the WAL checkpoint finds the pages it copies in memory.
  exec("PRAGMA cache_size = -32768");
  sqlite3_busy_timeout(db_, 5000);
}

}  // namespace cstr::historian
