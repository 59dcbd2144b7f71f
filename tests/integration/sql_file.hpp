// A SQLite file read through the sqlite3 C API, as the tests read what the historian wrote and
// tamper with it: the store's own classes are what is under test, so the tests do not use them.
#pragma once

#include <sqlite3.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace cstr::test {

class Sql {
 public:
  explicit Sql(const std::string& path, bool writable = false) {
    const int rc =
        sqlite3_open_v2(path.c_str(), &db_, writable ? SQLITE_OPEN_READWRITE : SQLITE_OPEN_READONLY, nullptr);
    if (rc != SQLITE_OK) {
      // sqlite3_open_v2 allocates the handle even when it fails (the tests poll until the
      // historian has created the file): close it, or every failed poll leaks one.
      const std::string msg = "open " + path + ": " + sqlite3_errmsg(db_);
      sqlite3_close_v2(db_);
      throw std::runtime_error(msg);
    }
    sqlite3_busy_timeout(db_, 5000);
  }
  ~Sql() { sqlite3_close_v2(db_); }
  Sql(const Sql&) = delete;
  Sql& operator=(const Sql&) = delete;
  void exec(const std::string& sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err ? err : "?";
      sqlite3_free(err);
      throw std::runtime_error(sql + ": " + msg);
    }
  }
  // Every row as text (NULL as ""); doubles printed with 17 digits, so they round-trip.
  std::vector<std::vector<std::string>> rows(const std::string& sql) {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK)
      throw std::runtime_error(sql + ": " + sqlite3_errmsg(db_));
    std::vector<std::vector<std::string>> out;
    while (sqlite3_step(st) == SQLITE_ROW) {
      std::vector<std::string> r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        if (sqlite3_column_type(st, i) == SQLITE_FLOAT) {
          char buf[40];
          std::snprintf(buf, sizeof buf, "%.17g", sqlite3_column_double(st, i));
          r.emplace_back(buf);
        } else {
          const auto* t = sqlite3_column_text(st, i);
          r.emplace_back(t ? reinterpret_cast<const char*>(t) : "");
        }
      }
      out.push_back(std::move(r));
    }
    sqlite3_finalize(st);
    return out;
  }
  int64_t integer(const std::string& sql) {
    const auto r = rows(sql);
    return r.empty() || r[0].empty() || r[0][0].empty() ? 0 : std::stoll(r[0][0]);
  }
  std::vector<double> reals(const std::string& sql) {
    std::vector<double> v;
    for (const auto& r : rows(sql)) v.push_back(r[0].empty() ? std::nan("") : std::stod(r[0]));
    return v;
  }

 private:
  sqlite3* db_ = nullptr;
};

/// One integer from the file at `db`; -1 while it cannot be opened (not created yet).
inline int64_t queryInt(const std::string& db, const std::string& sql) {
  try {
    Sql s(db);
    return s.integer(sql);
  } catch (const std::exception&) {
    return -1;  // not created yet
  }
}

}  // namespace cstr::test
