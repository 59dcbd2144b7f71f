#pragma once
// Wire type <-> table row, both directions in one place (the recorder writes with `encode`, the
// replayer reads back with `decode`), in the column order of schema.cpp.
#include "cstr/dds/topics.hpp"
#include "store/database.hpp"
#include "store/store.hpp"

namespace cstr::historian {

/// Column of the first topic-specific field in a `selectSql()` row: rid + the six sample columns.
inline constexpr int kFirstFieldColumn = 7;
inline constexpr int kLoopIdColumn = 6;

void encode(RowBuilder& b, const cstr::msg::Measurement& m);
void encode(RowBuilder& b, const cstr::msg::Command& m);
void encode(RowBuilder& b, const cstr::msg::Setpoint& m);
void encode(RowBuilder& b, const cstr::msg::ActiveController& m);
void encode(RowBuilder& b, const cstr::msg::ControllerStatus& m);
void encode(RowBuilder& b, const cstr::msg::Tuning& m);
void encode(RowBuilder& b, const cstr::msg::Disturbance& m);
void encode(RowBuilder& b, const cstr::msg::Event& m);
void encode(RowBuilder& b, const cstr::msg::Request& m);
void encode(RowBuilder& b, const cstr::msg::Reply& m);

/// Fills `m` from a row selected with selectSql() of its table.
void decode(const Statement& s, cstr::msg::Measurement& m);
void decode(const Statement& s, cstr::msg::Command& m);
void decode(const Statement& s, cstr::msg::Setpoint& m);
void decode(const Statement& s, cstr::msg::ActiveController& m);
void decode(const Statement& s, cstr::msg::ControllerStatus& m);
void decode(const Statement& s, cstr::msg::Tuning& m);
void decode(const Statement& s, cstr::msg::Disturbance& m);
void decode(const Statement& s, cstr::msg::Event& m);
void decode(const Statement& s, cstr::msg::Request& m);
void decode(const Statement& s, cstr::msg::Reply& m);

}  // namespace cstr::historian
