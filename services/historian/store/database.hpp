#pragma once
// RAII owners of an SQLite connection and its prepared statements, and the checks that make a
// missing, corrupt or foreign file fail with a clear message before anything is written to it.
#include <sqlite3.h>

#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

namespace cstr::historian {

/// Any problem with a database file (missing, not ours, corrupt, I/O). Mapped to exit code 1.
class DatabaseError : public std::runtime_error {
 public:
  explicit DatabaseError(const std::string& what, int sqlite_code = 0) : std::runtime_error(what), code_(sqlite_code) {}
  /// SQLite's primary result code (SQLITE_FULL, ...), 0 where the check was ours.
  [[nodiscard]] int code() const noexcept { return code_; }
  /// The storage refuses writes (disk full, read-only, I/O error): the file itself is intact, and
  /// writing may work again once the filesystem does.
  [[nodiscard]] bool storageUnavailable() const noexcept;

 private:
  int code_ = 0;
};

class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(Statement&& o) noexcept;
  Statement& operator=(Statement&& o) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  void bind(int index, int64_t v);
  /// NaN is stored as NULL (SQLite's own rule, made explicit so the hash chain agrees).
  void bind(int index, double v);
  void bind(int index, std::string_view v);
  void bindBlob(int index, std::span<const uint8_t> v);
  void bindNull(int index);
  /// true while a row is available; false when done. Throws DatabaseError on failure.
  bool step();
  void reset();  // and clear the bindings
  /// Ready to run again with new bindings; the old ones stay until rebound (every parameter of
  /// an INSERT is rebound, so clearing them would be wasted work on the hot path).
  void rearm() { sqlite3_reset(stmt_); }

  [[nodiscard]] int columnType(int col) const;  // SQLITE_INTEGER, SQLITE_FLOAT, ...
  [[nodiscard]] int64_t i64(int col) const;
  [[nodiscard]] double real(int col) const;
  [[nodiscard]] std::string_view text(int col) const;
  [[nodiscard]] std::span<const uint8_t> blob(int col) const;
  [[nodiscard]] bool isNull(int col) const { return columnType(col) == SQLITE_NULL; }
  [[nodiscard]] sqlite3_stmt* raw() const noexcept { return stmt_; }

 private:
  sqlite3* db_ = nullptr;
  sqlite3_stmt* stmt_ = nullptr;
};

enum class Synchronous { Normal, Full };
[[nodiscard]] std::string_view toString(Synchronous s) noexcept;

class Database {
 public:
  /// Opens an existing historian file after checkFile(); read-only unless `writable`.
  /// With `integrity_check`, also runs PRAGMA quick_check (reads every page).
  static Database openExisting(const std::string& path, bool writable, bool integrity_check = false);
  /// Creates a new historian file; refuses if anything exists at `path`.
  static Database create(const std::string& path);

  Database() = default;  // empty (closed)
  ~Database();
  Database(Database&& o) noexcept;
  Database& operator=(Database&& o) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  void exec(std::string_view sql);
  [[nodiscard]] Statement prepare(std::string_view sql) const;
  [[nodiscard]] std::optional<std::string> meta(std::string_view key) const;
  void setMeta(std::string_view key, std::string_view value);
  [[nodiscard]] int64_t queryInt(std::string_view sql) const;
  /// WAL mode, the chosen synchronous level, a busy timeout for concurrent readers.
  void configureForRecording(Synchronous s);
  /// Closes the connection (checkpointing the WAL); the object is empty afterwards.
  void close();

  [[nodiscard]] sqlite3* raw() const noexcept { return db_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  Database(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  sqlite3* db_ = nullptr;
  std::string path_;
};

/// Checks `path` without writing to it: exists, is a regular non-empty file, starts with the
/// SQLite header, carries our application_id. Throws DatabaseError naming what is wrong.
void checkFile(const std::string& path);

/// Throws DatabaseError with `what` and SQLite's message.
[[noreturn]] void fail(sqlite3* db, int rc, std::string_view what);
/// Throws DatabaseError with `what` and SQLite's message when rc is an error.
inline void check(sqlite3* db, int rc, std::string_view what) {
  if (rc != SQLITE_OK && rc != SQLITE_ROW && rc != SQLITE_DONE) fail(db, rc, what);
}

}  // namespace cstr::historian
