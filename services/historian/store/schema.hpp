#pragma once
// The historian's database schema, in one place: the DDL, the INSERT statements, the column order
// of the hash chain's canonical form and the CSV export all come from these table specs, so they
// cannot drift apart. Documented (with the SQL) in docs/historian.md. No DDS, no SQLite here.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace cstr::historian {

/// PRAGMA user_version of the files this build writes; files with a higher version are refused.
inline constexpr int kSchemaVersion = 1;
/// PRAGMA application_id: 'CSTR'. A SQLite file without it is not ours and is never touched.
inline constexpr int32_t kApplicationId = 0x43535452;
inline constexpr std::string_view kFormatName = "cstr-historian";

/// Keys the recorder adds to a `parameters` JSON column beside the law's own, so that schema 1
/// keeps its columns: a forced tuning's "_force" (1) and a controller status's "_target" (its
/// economic target C_B [mol/L], Controller::economicTarget). No parameter's name starts with '_'.
inline constexpr std::string_view kForcedKey = "_force";
inline constexpr std::string_view kTargetKey = "_target";
/// A status's forecast (Controller::forecast), an object: {"seq", "from", "step", "c_b": [...]}.
inline constexpr std::string_view kForecastKey = "_forecast";
/// A status's session timing (ControllerStatus.period, .deadline_periods), an object:
/// {"period": [model min], "deadline_periods": [periods]}; absent in older records.
inline constexpr std::string_view kTimingKey = "_timing";
[[nodiscard]] constexpr bool isRecordAnnotation(std::string_view key) noexcept { return key.starts_with('_'); }

enum class ColumnType { Integer, Real, Text, Blob };

struct Column {
  std::string_view name;
  ColumnType type = ColumnType::Blob;
  std::string_view doc;  // unit and meaning, for docs/historian.md and `cstr-historian schema`
};

/// Every chained table: `rid INTEGER PRIMARY KEY` (the global record id, contiguous across all
/// tables and rotated segments), then `columns`, then `hash BLOB` (SHA-256 chain value).
enum class Table : int {
  Session,
  Writer,
  Measurement,
  Command,
  Setpoint,
  ActiveController,
  ControllerStatus,
  Tuning,
  Disturbance,
  Event,
  Request,
  Reply,
  Gap,
  Log,
};
inline constexpr int kTableCount = 14;

struct TableSpec {
  Table id;
  std::string_view name;   // SQL table name
  std::string_view topic;  // DDS topic whose samples it holds ("" for the historian's own tables)
  std::string_view doc;
  std::span<const Column> columns;  // without rid and hash
  bool dds_sample = false;          // starts with the common sample columns (session..loop_id)
};

[[nodiscard]] const TableSpec& spec(Table t);
[[nodiscard]] std::span<const TableSpec> allTables();
[[nodiscard]] std::optional<Table> tableByName(std::string_view name);
/// Accepts the SQL name ("measurement") or the DDS topic ("cstr/measurement").
[[nodiscard]] std::optional<Table> tableByTopic(std::string_view name);

/// The complete DDL of version kSchemaVersion (tables, bookkeeping tables, views).
[[nodiscard]] std::string createSql();
/// "INSERT INTO t (rid, c1, ..., hash) VALUES (?1, ..., ?n)".
[[nodiscard]] std::string insertSql(Table t);
/// "SELECT rid, c1, ..., hash FROM t" (no ORDER BY).
[[nodiscard]] std::string selectSql(Table t);

/// Index of a column in spec(t).columns; throws std::out_of_range if absent.
[[nodiscard]] int columnIndex(Table t, std::string_view column);

}  // namespace cstr::historian
