#include "audit/alarm_table.hpp"

#include <algorithm>
#include <map>
#include <tuple>

namespace cstr::historian {

namespace {

bool endsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// The book's code at the start of an announcement's text: "plant.failsafe: ...",
// "plant.failsafe (2 times ...)", "plant.failsafe; awaits ...", "plant.failsafe (alarm 3) ...".
std::string leadingCode(const std::string& text) {
  return text.substr(0, std::min(text.find_first_of(" :;"), text.size()));
}

using Key = std::tuple<std::string, std::string, uint64_t>;  // loop, source, alarm id

class Pairing {
 public:
  void onEvent(const EventRow& e) {
    const Key key{e.loop_id, e.source, static_cast<uint64_t>(e.value)};
    if (e.code == "alarm.raised") {
      // An id raised again while we hold it open: the supervisor restarted and counts from 1.
      if (auto it = open_.find(key); it != open_.end()) {
        out_[it->second].superseded = true;
        open_.erase(it);
      }
      AlarmRecord& a = start(key, e);
      a.raised_ns = e.src_ns;
      a.sample = e.sample;
      a.severity = recordText(e.severity);
      a.joined = e.joined;
      const auto colon = e.text.find(": ");
      a.text = colon == std::string::npos ? e.text : e.text.substr(colon + 2);
      return;
    }
    if (e.code != "alarm.repeated" && e.code != "alarm.cleared" && e.code != "alarm.acknowledged") return;
    AlarmRecord& a = find(key, e);
    if (e.code == "alarm.repeated") {
      ++a.repeats;
      a.cleared_ns = 0;  // active again; only a cleared, unacknowledged alarm repeats
    } else if (e.code == "alarm.cleared") {
      a.cleared_ns = e.src_ns;
      // Without "awaits acknowledgement" it was acknowledged before: cleared means removed.
      if (!endsWith(e.text, "; awaits acknowledgement")) close(key, e.src_ns);
    } else {
      a.acknowledged_ns = e.src_ns;
      a.acknowledged_by = acknowledgedBy(e.text);
      if (endsWith(e.text, "; cleared")) close(key, e.src_ns);
    }
  }

  std::vector<AlarmRecord> finish() {
    for (const auto& [key, index] : open_) out_[index].open_at_end = true;
    open_.clear();
    std::stable_sort(out_.begin(), out_.end(),
                     [](const AlarmRecord& a, const AlarmRecord& b) { return a.raised_ns < b.raised_ns; });
    return std::move(out_);
  }

 private:
  AlarmRecord& start(const Key& key, const EventRow& e) {
    AlarmRecord a;
    std::tie(a.loop, a.source, a.id) = key;
    a.code = leadingCode(e.text);
    open_[key] = out_.size();
    out_.push_back(std::move(a));
    return out_.back();
  }
  // An alarm raised before the record began: known from its later announcements only.
  AlarmRecord& find(const Key& key, const EventRow& e) {
    auto it = open_.find(key);
    return it != open_.end() ? out_[it->second] : start(key, e);
  }
  void close(const Key& key, int64_t t_ns) {
    auto it = open_.find(key);
    if (it == open_.end()) return;
    out_[it->second].removed_ns = t_ns;
    open_.erase(it);
  }

  std::vector<AlarmRecord> out_;
  std::map<Key, std::size_t> open_;  // standing alarms -> index into out_
};

}  // namespace

std::string acknowledgedBy(const std::string& text) {
  const std::string mark = " acknowledged by ";
  const auto at = text.find(mark);
  if (at == std::string::npos) return "";
  std::string by = text.substr(at + mark.size());
  for (const std::string tail : {"; the condition still holds", "; cleared"})
    if (endsWith(by, tail)) return by.substr(0, by.size() - tail.size());
  return by;
}

std::vector<AlarmRecord> alarmTable(const AuditData& d) {
  std::vector<const EventRow*> events;
  for (const auto& [loop, ld] : d.loops)
    for (const auto& e : ld.events) events.push_back(&e);
  for (const auto& e : d.global_events) events.push_back(&e);
  // Record order: the order the supervisor announced them in (one writer, one sequence).
  std::stable_sort(events.begin(), events.end(), [](const EventRow* a, const EventRow* b) { return a->rid < b->rid; });
  Pairing p;
  for (const auto* e : events) p.onEvent(*e);
  return p.finish();
}

std::vector<int64_t> annunciationTimes(const AuditData& d) {
  std::vector<int64_t> t;
  auto add = [&](const std::vector<EventRow>& es) {
    for (const auto& e : es)
      if ((e.code == "alarm.raised" || e.code == "alarm.repeated") && !e.joined) t.push_back(e.src_ns);
  };
  for (const auto& [loop, ld] : d.loops) add(ld.events);
  add(d.global_events);
  return t;
}

AlarmRate alarmRate(std::vector<int64_t> times) {
  AlarmRate r;
  std::sort(times.begin(), times.end());
  r.annunciations = times.size();
  // Sliding window [t_i, t_i + 10 min): the count of every window that starts at an
  // annunciation, which is where the count can rise.
  for (std::size_t i = 0, j = 0; i < times.size(); ++i) {
    while (j < times.size() && times[j] < times[i] + AlarmRate::kWindowNs) ++j;
    const uint64_t n = j - i;
    if (n > r.peak) {
      r.peak = n;
      r.peak_from_ns = times[i];
    }
    if (n <= AlarmRate::kFloodAbove) continue;
    if (!r.floods.empty() && times[i] <= r.floods.back().last_ns) {
      r.floods.back().last_ns = std::max(r.floods.back().last_ns, times[j - 1]);
    } else {
      r.floods.push_back({times[i], times[j - 1], 0});
    }
  }
  for (auto& f : r.floods)
    f.annunciations = static_cast<uint64_t>(std::upper_bound(times.begin(), times.end(), f.last_ns) -
                                            std::lower_bound(times.begin(), times.end(), f.first_ns));
  return r;
}

std::string AlarmRate::guidance() const {
  if (annunciations == 0) return "no alarm announced";
  if (!floods.empty())
    return "alarm flood: more than " + std::to_string(kFloodAbove) + " per 10 min in " + std::to_string(floods.size()) +
           " period(s)";
  if (peak > kSteadyMax)
    return "above the steady-operation guidance of at most " + std::to_string(kSteadyMax) +
           " per 10 min, below a flood (more than " + std::to_string(kFloodAbove) + ")";
  return "within the steady-operation guidance of at most " + std::to_string(kSteadyMax) + " per 10 min";
}

}  // namespace cstr::historian
