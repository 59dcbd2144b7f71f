// decode(): a row of the historian's database back into a DDS sample, as replay and audit read
// it. The database is a file anyone with access can edit, so a row may hold anything: every
// column gets a value of any SQLite type (NULL, integer, real incl. NaN and infinities, text with
// any bytes, blob). Tables are created without types or constraints, as an edited file may have
// them. Properties: no crash, no sanitizer report, no exception other than DatabaseError.
#include <sqlite3.h>

#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "store/database.hpp"
#include "input_bytes.hpp"
#include "store/schema.hpp"
#include "dds/topic_codec.hpp"

namespace h = cstr::historian;

namespace {

sqlite3* database() {
  static sqlite3* db = [] {
    sqlite3* d = nullptr;
    if (sqlite3_open(":memory:", &d) != SQLITE_OK) std::abort();
    for (const auto& t : h::allTables()) {
      if (t.topic.empty()) continue;
      std::string sql = "CREATE TABLE " + std::string(t.name) + " (rid";
      for (const auto& c : t.columns) sql += ", " + std::string(c.name);
      sql += ", hash)";
      if (sqlite3_exec(d, sql.c_str(), nullptr, nullptr, nullptr) != SQLITE_OK) std::abort();
    }
    return d;
  }();
  return db;
}

template <class T>
void decodeAll(const h::Statement& s) {
  T sample;
  h::decode(s, sample);
}

void decodeRow(h::Table t, const h::Statement& s) {
  using namespace cstr::msg;
  switch (t) {
    case h::Table::Measurement: return decodeAll<Measurement>(s);
    case h::Table::Command: return decodeAll<Command>(s);
    case h::Table::Setpoint: return decodeAll<Setpoint>(s);
    case h::Table::ActiveController: return decodeAll<ActiveController>(s);
    case h::Table::ControllerStatus: return decodeAll<ControllerStatus>(s);
    case h::Table::Tuning: return decodeAll<Tuning>(s);
    case h::Table::Disturbance: return decodeAll<Disturbance>(s);
    case h::Table::Event: return decodeAll<Event>(s);
    case h::Table::Request: return decodeAll<Request>(s);
    case h::Table::Reply: return decodeAll<Reply>(s);
    default: return;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cstr::fuzz::InputBytes in(data, size);
  std::vector<h::Table> topics;
  for (const auto& t : h::allTables())
    if (!t.topic.empty()) topics.push_back(t.id);
  const h::Table table = topics[in.byte() % topics.size()];
  const auto& spec = h::spec(table);
  sqlite3* db = database();
  const std::string name(spec.name);
  sqlite3_exec(db, ("DELETE FROM " + name).c_str(), nullptr, nullptr, nullptr);
  const int ncols = static_cast<int>(spec.columns.size()) + 2;
  std::string sql = "INSERT INTO " + name + " VALUES (?";
  for (int i = 1; i < ncols; ++i) sql += ", ?";
  sql += ")";
  try {
    h::Statement insert(db, sql);
    for (int i = 1; i <= ncols; ++i) {
      switch (in.byte() % 5) {
        case 0: insert.bindNull(i); break;
        case 1: insert.bind(i, in.value<int64_t>()); break;
        case 2: sqlite3_bind_double(insert.raw(), i, in.value<double>()); break;  // NaN and inf too
        case 3: insert.bind(i, std::string_view(in.text(300))); break;
        default: {
          const std::string b = in.text(300);
          insert.bindBlob(i, {reinterpret_cast<const uint8_t*>(b.data()), b.size()});
        }
      }
    }
    insert.step();
    h::Statement select(db, h::selectSql(table));
    while (select.step()) decodeRow(table, select);
  } catch (const h::DatabaseError&) {
  }
  return 0;
}
