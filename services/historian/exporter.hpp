#pragma once
// `cstr-historian export --csv`: one table (topic) over a time window as RFC 4180 CSV for
// spreadsheets. No DDS.
#include <cstdint>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "schema.hpp"
#include "time_window.hpp"

namespace cstr::historian {

struct ExportOptions {
  std::vector<std::string> files;  // segments, oldest first
  Table table = Table::Measurement;
  TimeWindow window;
  std::set<std::string> loops;     // sample tables only; empty = all
  bool with_hash = false;          // append the chain hash (hex) of every row
};

/// Column the window applies to: src_ns for topic tables, the row's own time otherwise.
[[nodiscard]] std::string_view timeColumn(Table t);

/// Writes a header line (src_utc or time_utc, rid, the columns) and one line per row; returns
/// the number of rows.
uint64_t exportCsv(const ExportOptions& o, std::ostream& out);

}  // namespace cstr::historian
