#pragma once
// Every alarm of the record, as the supervisor's AlarmBook announced it (common/core
// alarm_book.hpp, services/supervisor announce()): alarm.raised opens an alarm, alarm.repeated
// counts a return while it still stood, alarm.cleared and alarm.acknowledged close it. All four
// carry the book's alarm id in Event.value, so they pair by (loop, source, id) in record order.
// Also the annunciation rate against ISA-18.2 / EEMUA 191. docs/historian.md, "Audit". No DDS.
#include <cstdint>
#include <string>
#include <vector>

#include "audit/audit_data.hpp"

namespace cstr::historian {

struct AlarmRecord {
  std::string loop, source, code, severity, text;  // code: the book's ("plant.failsafe"), text: the raise's
  uint64_t id = 0;                                 // the book's id (per supervisor run)
  int64_t raised_ns = 0;
  uint64_t sample = 0;          // the plant sample at the raise
  uint64_t repeats = 0;         // alarm.repeated while it stood
  int64_t acknowledged_ns = 0;  // 0: never acknowledged in the record
  std::string acknowledged_by;  // the identity as recorded (CheckedIdentity::text())
  int64_t cleared_ns = 0;       // the condition's last return to normal; 0: not announced
  int64_t removed_ns = 0;       // cleared and acknowledged: no longer standing; 0: still standing
  bool open_at_end = false;     // still standing at the end of the record
  bool superseded = false;      // its id raised anew (a restarted supervisor): its end is not recorded
  bool joined = false;          // raised before recording began: its raise arrived on joining
};

/// The alarms of every loop, in order of their raise.
std::vector<AlarmRecord> alarmTable(const AuditData& d);

/// Annunciations (alarm.raised and alarm.repeated) per 10 minutes. EEMUA 191 / ISA-18.2: at most
/// 1 per 10 min in steady operation is acceptable; more than 10 per 10 min is a flood.
struct AlarmRate {
  static constexpr int64_t kWindowNs = 600'000'000'000;
  static constexpr uint64_t kSteadyMax = 1;  // per window
  static constexpr uint64_t kFloodAbove = 10;
  uint64_t annunciations = 0;
  uint64_t peak = 0;  // most annunciations in any 10-minute window (sliding)
  int64_t peak_from_ns = 0;
  struct Flood {
    int64_t first_ns = 0, last_ns = 0;  // first and last annunciation of the flood
    uint64_t annunciations = 0;
  };
  std::vector<Flood> floods;                   // maximal periods in which a 10-minute window held more than kFloodAbove
  [[nodiscard]] std::string guidance() const;  // "within ...", "above ...", "flood ..."
};

/// times: the annunciation times [ns], any order.
AlarmRate alarmRate(std::vector<int64_t> times);
/// The annunciation times of a record (alarm.raised and alarm.repeated, every loop), recorded
/// live: one received on joining was announced before the recording, outside its time.
std::vector<int64_t> annunciationTimes(const AuditData& d);

/// "alarm 3 active.dead (plant) acknowledged by X; cleared" -> "X": the acknowledger as recorded
/// by the supervisor's announce(); "" if the text is not of that form.
std::string acknowledgedBy(const std::string& text);

}  // namespace cstr::historian
