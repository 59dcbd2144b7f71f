#include "audit/exporter.hpp"

#include <algorithm>
#include <cstdio>

#include "store/database.hpp"
#include "store/hash_chain.hpp"

namespace cstr::historian {

std::string_view timeColumn(Table t) {
  if (spec(t).dds_sample) return "src_ns";
  switch (t) {
    case Table::Session: return "started_ns";
    case Table::Writer: return "recv_ns";
    case Table::Gap: return "detected_ns";
    default: return "ts_ns";
  }
}

namespace {
void csvText(std::ostream& out, std::string_view v) {
  if (v.find_first_of(",\"\r\n") == std::string_view::npos) {
    out << v;
    return;
  }
  out << '"';
  for (char c : v) {
    if (c == '"') out << '"';
    out << c;
  }
  out << '"';
}
}  // namespace

void readRows(const ExportOptions& o, const std::function<void(const Statement&)>& row) {
  const auto& s = spec(o.table);
  const std::string tcol(timeColumn(o.table));
  for (const auto& f : o.files)
    (void)Database::openExisting(f, false, o.check_integrity);  // all intact, before a row is read
  for (const auto& f : o.files) {
    Database db = Database::openExisting(f, false);
    std::string sql = selectSql(o.table) + " WHERE " + tcol + " >= ?1 AND " + tcol + " <= ?2";
    if (s.dds_sample && !o.loops.empty()) {
      sql += " AND loop_id IN (";
      for (std::size_t i = 0; i < o.loops.size(); ++i) sql += (i ? ", ?" : "?") + std::to_string(i + 3);
      sql += ")";
    }
    sql += " ORDER BY rid";
    Statement st = db.prepare(sql);
    st.bind(1, o.window.from_ns);
    st.bind(2, o.window.to_ns);
    int i = 3;
    for (const auto& l : o.loops) st.bind(i++, std::string_view(l));
    while (st.step()) row(st);
  }
}

CsvExportResult exportCsv(const ExportOptions& o, std::ostream& out) {
  const auto& s = spec(o.table);
  const std::string tcol(timeColumn(o.table));
  const int ncols = static_cast<int>(s.columns.size());
  const int tindex = columnIndex(o.table, tcol) + 1;  // in selectSql(): rid first
  out << (s.dds_sample ? "src_utc" : "time_utc") << ",rid";
  for (const auto& c : s.columns) out << ',' << c.name;
  if (o.with_hash) out << ",hash";
  out << '\n';
  CsvExportResult r;
  char num[40];
  readRows(o, [&](const Statement& st) {
    const int64_t t = st.i64(tindex);
    r.first_ns = r.rows == 0 ? t : std::min(r.first_ns, t);
    r.last_ns = r.rows == 0 ? t : std::max(r.last_ns, t);
    out << isoUtc(t);
    for (int c = 0; c <= ncols; ++c) {
      out << ',';
      switch (st.columnType(c)) {
        case SQLITE_INTEGER: out << st.i64(c); break;
        case SQLITE_FLOAT:
          std::snprintf(num, sizeof num, "%.17g", st.real(c));
          out << num;
          break;
        case SQLITE_TEXT: csvText(out, st.text(c)); break;
        case SQLITE_BLOB: out << toHex(st.blob(c)); break;
        default: break;  // NULL: empty field
      }
    }
    if (o.with_hash) out << ',' << toHex(st.blob(ncols + 1));
    out << '\n';
    ++r.rows;
  });
  return r;
}

}  // namespace cstr::historian
