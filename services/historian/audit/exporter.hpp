#pragma once
// `cstr-historian export --csv`: one table (topic) over a time window as RFC 4180 CSV for
// spreadsheets. No DDS.
#include <cstdint>
#include <functional>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "store/schema.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

struct ExportOptions {
  std::vector<std::string> files;  // segments, oldest first
  Table table = Table::Measurement;
  TimeWindow window;
  std::set<std::string> loops;  // sample tables only; empty = all
  bool with_hash = false;       // append the chain hash (hex) of every row
  bool check_integrity = true;  // PRAGMA quick_check of every file first (reads every page)
};

/// Column the window applies to: src_ns for topic tables, the row's own time otherwise.
[[nodiscard]] std::string_view timeColumn(Table t);

class Statement;

/// Calls `row` for every row of o.table in o.window (and o.loops), file by file in rid order,
/// the statement positioned on it: columns as in selectSql() (rid first, hash last). Every file
/// is checked intact before the first row. The CSV export and cstr-hmi's review read through it.
void readRows(const ExportOptions& o, const std::function<void(const Statement&)>& row);

struct CsvExportResult {
  uint64_t rows = 0;
  int64_t first_ns = 0;  // span of the time column (timeColumn) over the rows (0, 0 if none)
  int64_t last_ns = 0;
};

/// Writes a header line (src_utc or time_utc, rid, the columns) and one line per row.
CsvExportResult exportCsv(const ExportOptions& o, std::ostream& out);

}  // namespace cstr::historian
