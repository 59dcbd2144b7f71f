#pragma once
// `cstr-historian export --mcap`: every recorded DDS topic over a time window (and loops) as an
// MCAP file, one channel per topic, jsonschema schemas and json messages (docs/historian.md,
// "MCAP export", says why JSON and not CDR). log_time = the historian's receive time (recv_ns),
// publish_time = the writer's source stamp (src_ns). No DDS.
#include <cstdint>
#include <map>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "audit/mcap_writer.hpp"
#include "store/schema.hpp"
#include "store/time_window.hpp"

namespace cstr::historian {

struct McapExportOptions {
  std::vector<std::string> files;  // segments, oldest first
  std::vector<Table> tables;       // DDS topic tables; empty = every topic
  TimeWindow window;               // on src_ns, as export --csv and replay
  std::set<std::string> loops;     // empty = all
  McapWriterOptions writer;
};

struct McapExportResult {
  uint64_t messages = 0;
  uint32_t chunks = 0;
  std::map<std::string, uint64_t> per_topic;  // DDS topic -> messages
  int64_t first_src_ns = 0;                   // source time span of the messages (0, 0 if none)
  int64_t last_src_ns = 0;
};

/// JSON Schema (draft 2020-12) of one topic table's rows as exported: rid and every column,
/// all required; REAL columns may be null (NaN is stored as NULL).
[[nodiscard]] std::string mcapJsonSchema(Table t);

/// Messages in record-id order (the order the historian received them) over all files.
/// Throws std::invalid_argument for a table that is not a DDS topic.
McapExportResult exportMcap(const McapExportOptions& o, std::ostream& out);

}  // namespace cstr::historian
