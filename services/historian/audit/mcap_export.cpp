#include "audit/mcap_export.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "store/database.hpp"

namespace cstr::historian {

namespace {
using nlohmann::ordered_json;

// JSON text of a string value: RFC 8259 escapes, the text being UTF-8 as recorded.
void jsonString(std::string& out, std::string_view v) {
  out += '"';
  for (char ch : v) {
    const auto c = static_cast<unsigned char>(ch);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += ch;
    } else if (c < 0x20) {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\u%04x", c);
      out += esc;
    } else {
      out += ch;
    }
  }
  out += '"';
}

// One row as a JSON object, written by hand: nlohmann's DOM per row would triple the export time
// of a 360 000-row hour (scripts/bench_mcap.sh).
void rowJson(std::string& out, const TableSpec& s, const Statement& st) {
  char num[40];
  out = "{\"rid\":";
  out += std::to_string(st.i64(0));
  for (std::size_t i = 0; i < s.columns.size(); ++i) {
    const int c = static_cast<int>(i) + 1;
    out += ",\"";
    out += s.columns[i].name;
    out += "\":";
    switch (st.columnType(c)) {
      case SQLITE_INTEGER: out += std::to_string(st.i64(c)); break;
      case SQLITE_FLOAT: {
        const double v = st.real(c);
        if (!std::isfinite(v)) {
          out += "null";
        } else {
          std::snprintf(num, sizeof num, "%.17g", v);
          out += num;
        }
        break;
      }
      case SQLITE_TEXT: jsonString(out, st.text(c)); break;
      default: out += "null"; break;  // NULL (a NaN); no topic table has BLOB columns
    }
  }
  out += '}';
}

// " WHERE ..." of the window and loops, bound by bindWindow().
std::string windowWhere(std::size_t loops) {
  std::string sql = " WHERE src_ns >= ?1 AND src_ns <= ?2";
  if (loops > 0) {
    sql += " AND loop_id IN (";
    for (std::size_t i = 0; i < loops; ++i) sql += (i ? ", ?" : "?") + std::to_string(i + 3);
    sql += ")";
  }
  return sql;
}
void bindWindow(Statement& st, const McapExportOptions& o) {
  st.bind(1, o.window.from_ns);
  st.bind(2, o.window.to_ns);
  int i = 3;
  for (const auto& l : o.loops) st.bind(i++, std::string_view(l));
}
}  // namespace

std::string mcapJsonSchema(Table t) {
  const auto& s = spec(t);
  ordered_json props = ordered_json::object();
  ordered_json required = ordered_json::array();
  props["rid"] = {{"type", "integer"}, {"description", "record id: global, contiguous over all tables and segments"}};
  required.push_back("rid");
  for (const auto& c : s.columns) {
    ordered_json p;
    switch (c.type) {
      case ColumnType::Integer: p["type"] = "integer"; break;
      case ColumnType::Real: p["type"] = ordered_json::array({"number", "null"}); break;
      case ColumnType::Text: p["type"] = "string"; break;
      case ColumnType::Blob: p["type"] = "string"; break;
    }
    p["description"] = c.doc;
    props[std::string(c.name)] = p;
    required.push_back(c.name);
  }
  return ordered_json{{"$schema", "https://json-schema.org/draft/2020-12/schema"},
                      {"title", s.topic},
                      {"description", s.doc},
                      {"type", "object"},
                      {"properties", props},
                      {"required", required}}
      .dump();
}

McapExportResult exportMcap(const McapExportOptions& o, std::ostream& out) {
  std::vector<Table> tables = o.tables;
  if (tables.empty())
    for (const auto& s : allTables())
      if (s.dds_sample) tables.push_back(s.id);
  for (Table t : tables)
    if (!spec(t).dds_sample)
      throw std::invalid_argument("mcap export: '" + std::string(spec(t).name) +
                                  "' is not a DDS topic; allowed: the tables of cstr/* topics");
  for (const auto& f : o.files) (void)Database::openExisting(f, false, true);  // all intact, before a byte is written

  // A channel for every topic with a sample in the window, so a viewer lists only what is there.
  std::vector<Table> present;
  for (Table t : tables) {
    for (const auto& f : o.files) {
      Database db = Database::openExisting(f, false);
      Statement st =
          db.prepare("SELECT 1 FROM " + std::string(spec(t).name) + windowWhere(o.loops.size()) + " LIMIT 1");
      bindWindow(st, o);
      if (st.step()) {
        present.push_back(t);
        break;
      }
    }
  }

  McapWriter w(out, o.writer);
  std::map<Table, uint16_t> channel;
  for (Table t : present) {
    const auto& s = spec(t);
    const uint16_t schema = w.addSchema("cstr_historian." + std::string(s.name), "jsonschema", mcapJsonSchema(t));
    channel[t] = w.addChannel(schema, s.topic, "json", {{"table", std::string(s.name)}});
  }

  const int recv_col = columnIndex(Table::Measurement, "recv_ns") + 1;  // same head in every topic table
  const int src_col = columnIndex(Table::Measurement, "src_ns") + 1;
  const int seq_col = columnIndex(Table::Measurement, "dds_seq") + 1;
  std::string json;
  McapExportResult r;
  for (const auto& f : o.files) {
    Database db = Database::openExisting(f, false);
    // One cursor per topic, merged by rid: messages come out in the order they were received.
    struct Cursor {
      Table table;
      std::unique_ptr<Statement> st;
      bool live;
    };
    std::vector<Cursor> cursors;
    for (Table t : present) {
      auto st = std::make_unique<Statement>(db.prepare(selectSql(t) + windowWhere(o.loops.size()) + " ORDER BY rid"));
      bindWindow(*st, o);
      const bool live = st->step();
      cursors.push_back({t, std::move(st), live});
    }
    for (;;) {
      Cursor* next = nullptr;
      for (auto& c : cursors)
        if (c.live && (!next || c.st->i64(0) < next->st->i64(0))) next = &c;
      if (!next) break;
      const Statement& st = *next->st;
      rowJson(json, spec(next->table), st);
      const int64_t src = st.i64(src_col);
      r.first_src_ns = r.messages == 0 ? src : std::min(r.first_src_ns, src);
      r.last_src_ns = r.messages == 0 ? src : std::max(r.last_src_ns, src);
      ++r.messages;
      w.write(channel.at(next->table), static_cast<uint32_t>(st.i64(seq_col)), static_cast<uint64_t>(st.i64(recv_col)),
              static_cast<uint64_t>(st.i64(src_col)), json);
      next->live = next->st->step();
    }
  }
  w.finish();
  r.messages = w.statistics().messages;
  r.chunks = w.statistics().chunks;
  for (const auto& [t, id] : channel) {
    const auto& pc = w.statistics().per_channel;
    r.per_topic[std::string(spec(t).topic)] = pc.count(id) ? pc.at(id) : 0;
  }
  return r;
}

}  // namespace cstr::historian
