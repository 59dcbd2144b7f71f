#include "dds/recorder.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>
#include <variant>
#include <nlohmann/json.hpp>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/event_log.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/number_text.hpp"
#include "cstr/silence_watch.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/tooling/telemetry.hpp"
#include "cstr/validation.hpp"
#include "cstr/version.hpp"
#include "store/gap_tracker.hpp"
#include "dds/topic_codec.hpp"

namespace cstr::historian {

using Clock = std::chrono::steady_clock;

void RecorderConfig::validate() const {
  store.validate();
  requireInRange("period [min]", period, 1e-4, 10.0);
  requireInRange("time_scale [model min per wall s]", time_scale, 1e-3, 1e4);
  requireInRange("deadline_periods", deadline_periods, 1.0, 1000.0);
  requireNonNegative("duration [s]", duration_s);
  requireInRange("anchor_interval [s]", anchor_interval_s, 0.1, 86400.0);
  requireInRange("fault_stall_taker_after [s]", fault_stall_taker_after_s, 0.0, 86400.0);
}

namespace {

struct GuidKey {
  std::array<uint8_t, 16> bytes{};
  bool operator==(const GuidKey&) const = default;
};
struct GuidHash {
  std::size_t operator()(const GuidKey& k) const noexcept {
    uint64_t a = 0;
    uint64_t b = 0;
    std::memcpy(&a, k.bytes.data(), 8);
    std::memcpy(&b, k.bytes.data() + 8, 8);
    return std::hash<uint64_t>()(a * 0x9E3779B97F4A7C15ULL ^ b);
  }
};

struct WriterInfo {
  std::string guid_hex;
  std::string dds_key;  // progress key
  const char* topic = "";
  int64_t rid = 0;
  uint64_t generation = UINT64_MAX;
  SequenceState dds;
  int64_t first_pending_rid = 0;  // first row stored since the last settle (0: none)
  std::string last_loop;          // loop of the latest sample, for the gap event
  bool dirty = false;
  struct Source {
    SequenceState state;
    bool dirty = false;
  };
  std::map<std::string, Source> sources;  // Event.seq per source
};

// Owner changes per loop on the command topic, as seen by the historian's exclusive reader.
struct Ownership {
  const void* writer = nullptr;
  uint64_t changes = 0;
};

}  // namespace

namespace {
// What the taker thread hands to the database thread: a sample with the identity DDS gave it,
// or a marker saying that tap's reader was drained empty (its writers may be settled).
using AnySample = std::variant<std::monostate, cstr::msg::Measurement, cstr::msg::Command, cstr::msg::Setpoint,
                               cstr::msg::ActiveController, cstr::msg::ControllerStatus, cstr::msg::Tuning,
                               cstr::msg::Disturbance, cstr::msg::Event, cstr::msg::Request, cstr::msg::Reply>;
struct Meta {
  dds::WriterGuid writer{};
  uint64_t seq = 0;
  int64_t src_ns = 0;
  int64_t recv_ns = 0;
};
struct Item {
  std::size_t tap = 0;
  Meta meta;
  AnySample sample;  // monostate: the reader was empty
};

// Bounded hand-over between the two threads: the taker blocks when it is full (the DDS readers
// then hold the samples, up to their own limits), the database thread waits when it is empty.
class ItemQueue {
 public:
  explicit ItemQueue(std::size_t limit) : limit_(limit) {}
  void push(std::vector<Item>& batch, const std::atomic<bool>& stop) {
    if (batch.empty()) return;
    std::unique_lock<std::mutex> l(mutex_);
    space_.wait(l, [&] { return items_.size() < limit_ || stop.load(); });
    for (auto& i : batch) items_.push_back(std::move(i));
    batch.clear();
    l.unlock();
    ready_.notify_one();
  }
  void popAll(std::vector<Item>& out, Clock::time_point until) {
    std::unique_lock<std::mutex> l(mutex_);
    ready_.wait_until(l, until, [&] { return !items_.empty(); });
    out.swap(items_);
    items_.clear();
    l.unlock();
    space_.notify_all();
  }
  void wake() {
    ready_.notify_all();
    space_.notify_all();
  }

 private:
  std::size_t limit_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::condition_variable space_;
  std::vector<Item> items_;
};

constexpr std::size_t kMeasurementTap = 0;  // the first tap the recorder opens

struct TapBase {
  virtual ~TapBase() = default;
  /// Taker thread: takes up to `max` samples into `out`; true if the reader is empty afterwards.
  virtual bool drain(std::vector<Item>& out, std::size_t max) = 0;
  /// Database thread: stores one sample.
  virtual void process(RecorderImpl& r, const Item& item) = 0;
  [[nodiscard]] virtual const char* topic() const = 0;
  [[nodiscard]] virtual int matchedWriters() const = 0;
  std::size_t index = 0;
  std::vector<WriterInfo*> touched;  // database thread: writers received since the last settle
};
}  // namespace

struct RecorderImpl {
  RecorderConfig config;
  dds::Wakeup wakeup;
  std::unique_ptr<Store> store;  // first: destroyed after every DDS entity
  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<dds::EventLog> events;
  std::vector<std::unique_ptr<TapBase>> taps;
  ItemQueue queue{1'000'000};
  std::atomic<bool> taker_stop{false};
  std::atomic<int> taker_in_tap{-1};                 // the tap being drained (-1: none)
  std::atomic<Clock::duration::rep> taker_round{0};  // the end of its last round
  std::mutex taker_mutex;
  std::condition_variable taker_finished;
  bool taker_done = false;
  bool taker_stuck_reported = false;
  std::thread taker;
  std::unordered_map<GuidKey, WriterInfo, GuidHash> writers;
  std::unordered_map<std::string, Ownership> command_owner;  // loop -> owner of its last command
  RecorderSummary summary;
  Clock::time_point gap_event_window{};
  int gap_events_in_window = 0;
  // Metrics (docs/operations.md): series looked up once; rows and gaps are added once per pass.
  prometheus::Counter* rows_total = nullptr;
  prometheus::Counter* gaps_total = nullptr;
  prometheus::Histogram* commit_seconds = nullptr;
  prometheus::Gauge* database_bytes = nullptr;
  prometheus::Gauge* storage_gauge = nullptr;
  uint64_t rows_counted = 0;
  uint64_t gaps_counted = 0;
  Clock::time_point last_storage_event{};
  // Measurements that stop while the recorder runs (docs/reliability.md, "A recorder that stopped
  // hearing"): "0 lost" counts only what it saw, so the silence itself is reported.
  SilenceWatch measurement_silence;
  const Clock::time_point started = Clock::now();
  bool overflow_logged = false;
  uint64_t left_out_at_hold = 0;

  ~RecorderImpl() {
    stopTaker();
    if (store) store->setBeforeCommit({});
    if (store) store->setAfterCommit({});
    if (store) store->setOnStorageChange({});
  }
  void setUpMetrics() {
    auto& t = tooling::telemetry();
    rows_total = &t.counter("cstr_historian_rows_total", "Rows appended to the record (every table)");
    gaps_total = &t.counter("cstr_historian_gaps_total", "Sequence gaps detected (rows of table gap)");
    commit_seconds = &t.histogram("cstr_historian_commit_duration_seconds", "Time one SQLite commit took",
                                  {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5});
    storage_gauge = &t.gauge("cstr_historian_storage_refused",
                             "1 while the disk refuses writes and rows are held in memory (historian.disk_full)");
    database_bytes = &t.gauge("cstr_historian_database_size_bytes",
                              "Size of the segment being written (its pages, committed rows not yet "
                              "checkpointed included)");
    // Pages, not the file: the file lags the write-ahead log until a checkpoint, and the log's
    // file keeps its size after one. Set now and after every commit.
    auto measure = [this] {
      const auto& db = store->database();
      database_bytes->Set(static_cast<double>(db.queryInt("PRAGMA page_count") * db.queryInt("PRAGMA page_size")));
    };
    measure();
    store->setAfterCommit([this, measure](double seconds) {
      commit_seconds->Observe(seconds);
      measure();
    });
    store->setOnStorageChange([this](const StorageChange& c) { onStorage(c); });
    t.watchEndpoints(participant->endpointTotals());
  }
  void countMetrics() {
    const uint64_t rows = store->stats().rows;
    rows_total->Increment(static_cast<double>(rows - rows_counted));
    gaps_total->Increment(static_cast<double>(summary.gaps - gaps_counted));
    rows_counted = rows;
    gaps_counted = summary.gaps;
  }

  // The taker thread: keeps every DDS reader's history near empty (Fast DDS's per-sample work
  // grows with it), whatever the database thread is doing (a commit, a checkpoint, a rotation).
  void takeLoop() {
    std::vector<Item> batch;
    auto round = [&] {
      for (auto& t : taps) {
        taker_in_tap = static_cast<int>(t->index);  // where it is, should Fast DDS not return
        if (t->index == kMeasurementTap && config.fault_stall_taker_after_s > 0.0 &&
            secondsNow() > config.fault_stall_taker_after_s)
          for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));  // the test fault: it never returns
        const bool empty = t->drain(batch, 20000);
        taker_in_tap = -1;
        if (empty) batch.push_back(Item{t->index, {}, std::monostate{}});
        queue.push(batch, taker_stop);
      }
      taker_round = Clock::now().time_since_epoch().count();
    };
    while (!taker_stop.load()) {
      wakeup.waitFor(std::chrono::milliseconds(20));
      round();
    }
    round();  // what arrived up to the stop
    std::lock_guard<std::mutex> l(taker_mutex);
    taker_done = true;
    taker_finished.notify_all();
  }
  // Bounded: a taker stuck inside Fast DDS must not keep the record from being closed. False
  // when it did not finish within `bound` (it is then left running: dds_stuck).
  bool stopTaker(std::chrono::seconds bound = std::chrono::seconds(10)) {
    if (!taker.joinable()) return true;
    taker_stop = true;
    wakeup.notify();
    queue.wake();
    std::unique_lock<std::mutex> l(taker_mutex);
    if (!taker_finished.wait_for(l, bound, [&] { return taker_done; })) {
      taker.detach();
      summary.dds_stuck = true;
      return false;
    }
    l.unlock();
    taker.join();
    return true;
  }
  // The taker's rounds take milliseconds; one that has not ended for 5 s is inside a Fast DDS call
  // that does not return (docs/reliability.md, "A recorder that stopped hearing"): said once, with
  // the topic, as the evidence a silence needs.
  void checkTaker() {
    const int tap = taker_in_tap.load();
    const auto since = Clock::time_point(Clock::duration(taker_round.load()));
    if (tap < 0 || taker_stuck_reported || since == Clock::time_point{} ||
        Clock::now() - since < std::chrono::seconds(5))
      return;
    taker_stuck_reported = true;
    const std::string text = std::string("the taker thread has been inside Fast DDS's take() on ") +
                             taps[tap]->topic() + " for " +
                             significant(std::chrono::duration<double>(Clock::now() - since).count(), 3) +
                             " s: nothing is recorded until it returns";
    spdlog::error("historian: {}", text);
    events->raise("", cstr::msg::SEVERITY_ALARM, "historian.stuck", text, 0.0);
  }
  void process(std::vector<Item>& items) {
    for (const auto& item : items) {
      TapBase& t = *taps[item.tap];
      if (item.tap == kMeasurementTap && !std::holds_alternative<std::monostate>(item.sample))
        measurement_silence.heard(secondsNow());
      if (std::holds_alternative<std::monostate>(item.sample)) settle(t.touched);
      else if (store->accepting()) t.process(*this, item);
      else leaveOut(item);
    }
    items.clear();
  }

  [[nodiscard]] double secondsNow() const { return std::chrono::duration<double>(Clock::now() - started).count(); }

  // While it lasts, every 2 s: an alarm-severity event when a measurement writer is still matched
  // (this recorder should hear it), a warning when none is (the plant stopped, or it lost the
  // plant); the supervisor, which hears the plant itself, decides whether it is an alarm.
  void checkSilence() {
    const auto r = measurement_silence.update(secondsNow());
    if (!r) return;
    const std::string silent = significant(r->silent_s, 3) + " s";
    if (r->kind == SilenceReport::Kind::Ended) {
      spdlog::warn("historian: measurements recorded again after {} of silence", silent);
      events->raise("", cstr::msg::SEVERITY_INFO, "historian.heard_again",
                    "measurements recorded again after " + silent + " of silence (what it missed is in the gap rows)",
                    r->silent_s);
      return;
    }
    const int matched = taps[kMeasurementTap]->matchedWriters();
    const std::string text =
        "no measurement recorded for " + silent +
        (matched > 0 ? " while " + std::to_string(matched) +
                           " measurement writer(s) are matched: this recorder should hear them"
                     : " and no measurement writer is matched (the plant stopped, or this recorder lost it)");
    if (matched > 0) spdlog::error("historian: {}", text);
    else spdlog::warn("historian: {}", text);
    events->raise("", matched > 0 ? cstr::msg::SEVERITY_ALARM : cstr::msg::SEVERITY_WARNING, "historian.silent", text,
                  r->silent_s);
  }

  // The disk refuses writes and the hold bound is reached: the sample is not stored, and the
  // hole it leaves is recorded as an outage once the disk takes rows again.
  void leaveOut(const Item& item) {
    ++summary.left_out;
    GuidKey k;
    std::memcpy(k.bytes.data(), item.meta.writer.data(), item.meta.writer.size());
    auto it = writers.find(k);
    if (it == writers.end()) return;  // never stored: its first stored sample shows the hole as a join
    it->second.dds.markOutage();
    if (const auto* e = std::get_if<cstr::msg::Event>(&item.sample))
      sourceOf(it->second, e->source()).state.markOutage();
  }

  // The disk's refusals as the operator sees them: an alarm-severity event at the first refusal
  // and again every 2 s while it lasts (the supervisor keeps the alarm standing while they come),
  // and one event when the held rows are written.
  void onStorage(const StorageChange& c) {
    const auto now = Clock::now();
    const auto& o = config.store;
    const auto mb = [](std::size_t bytes) { return significant(static_cast<double>(bytes) / 1048576.0, 3); };
    const std::string held = std::to_string(c.held_rows) + " rows (" + mb(c.held_bytes) + " MB) held in memory for " +
                             significant(c.held_s, 3) + " s (bound " + mb(o.hold_max_bytes) + " MB, " +
                             std::to_string(o.hold_max_age.count()) + " s)";
    switch (c.kind) {
      case StorageChange::Kind::Refused:
        spdlog::error("historian: the disk refuses the record ({}); {}; retrying every {} ms", c.error, held,
                      o.retry_interval.count());
        break;
      case StorageChange::Kind::StillRefused:
        if (now - last_storage_event < std::chrono::seconds(2)) return;
        if (!store->accepting() && !overflow_logged) {
          overflow_logged = true;
          spdlog::error(
              "historian: the hold bound is reached; samples from now on are left out and recorded as an "
              "outage gap once the disk takes rows again");
        }
        break;
      case StorageChange::Kind::Resumed:
        spdlog::warn(
            "historian: the disk takes the record again: {} held rows written after {:.1f} s; {} samples were "
            "left out",
            c.held_rows, c.held_s, summary.left_out - left_out_at_hold);
        events->raise("", cstr::msg::SEVERITY_INFO, "historian.disk_recovered",
                      std::to_string(c.held_rows) + " held rows written to " + store->path() + " after " +
                          significant(c.held_s, 3) + " s; " + std::to_string(summary.left_out - left_out_at_hold) +
                          " samples were left out (recorded as outage gaps)",
                      static_cast<double>(c.held_rows));
        left_out_at_hold = summary.left_out;
        overflow_logged = false;
        storage_gauge->Set(0);
        return;
    }
    last_storage_event = now;
    storage_gauge->Set(1);
    events->raise("", cstr::msg::SEVERITY_ALARM, "historian.disk_full",
                  "the record cannot be written to " + store->path() + " (" + c.error + "); " + held +
                      (store->accepting() ? "" : "; the bound is reached and new samples are left out"),
                  static_cast<double>(c.held_rows));
  }

  void initWriter(WriterInfo& w, std::string guid_hex, const char* topic) {
    w.guid_hex = std::move(guid_hex);
    w.dds_key = "dds/" + w.guid_hex;
    w.topic = topic;
    if (auto p = store->progress().find(w.dds_key); p != store->progress().end())
      w.dds = SequenceState::restored(p->second);
  }

  WriterInfo::Source& sourceOf(WriterInfo& w, const std::string& source) {
    auto [it, inserted] = w.sources.try_emplace(source);
    if (inserted)
      if (auto p = store->progress().find(sourceKey(w, source)); p != store->progress().end())
        it->second.state = SequenceState::restored(p->second);
    return it->second;
  }

  WriterInfo& writerOf(const dds::WriterGuid& guid, const char* topic, int64_t recv_ns) {
    GuidKey k;
    std::memcpy(k.bytes.data(), guid.data(), guid.size());
    auto [it, inserted] = writers.try_emplace(k);
    WriterInfo& w = it->second;
    if (inserted) {
      std::string hex = toHex(std::span<const uint8_t>(k.bytes.data(), 12)) + "." +
                        toHex(std::span<const uint8_t>(k.bytes.data() + 12, 4));
      if (auto t = tail_writers.find(hex); t != tail_writers.end()) {
        w = std::move(t->second);  // rows of the previous run, still to be settled
        tail_writers.erase(t);
      } else {
        initWriter(w, std::move(hex), topic);
      }
    }
    if (w.generation != store->generation()) {
      w.rid = store->writer(w.guid_hex, topic, recv_ns);
      w.generation = store->generation();
    }
    return w;
  }

  void recordGap(const char* topic, const std::string& loop, const WriterInfo& w, std::string_view basis,
                 const std::string& source, const SequenceGap& g) {
    RowBuilder& b = store->row(Table::Gap);
    b.i(store->session())
        .i(wallNs())
        .t(topic)
        .i(w.rid)
        .t(basis)
        .t(source)
        .u(g.first_missing)
        .u(g.last_missing)
        .u(g.count())
        .t(toString(g.kind));
    b.finish();
    ++summary.gaps;
    const bool lost = g.kind == GapKind::Loss || g.kind == GapKind::Outage;
    if (lost) summary.lost += g.count();
    // One event per gap, at most 20 a second (the rows are always written).
    const auto now = Clock::now();
    if (now - gap_event_window > std::chrono::seconds(1)) {
      gap_event_window = now;
      gap_events_in_window = 0;
    }
    if (++gap_events_in_window > 20) return;
    const std::string who = basis == "dds" ? "writer " + w.guid_hex : "source '" + source + "'";
    events->raise(loop, lost ? cstr::msg::SEVERITY_WARNING : cstr::msg::SEVERITY_INFO, "historian.gap",
                  std::string(topic) + ", " + who + ": " + std::to_string(g.count()) + " sample(s) not recorded (seq " +
                      std::to_string(g.first_missing) + ".." + std::to_string(g.last_missing) + ", " +
                      std::string(toString(g.kind)) + ")",
                  static_cast<double>(g.count()));
  }

  template <class T>
  void onSample(const char* topic, Table table, const T& s, const Meta& meta, std::vector<WriterInfo*>& touched) {
    const int64_t recv = meta.recv_ns > 0 ? meta.recv_ns : wallNs();
    WriterInfo& w = writerOf(meta.writer, topic, recv);
    const uint64_t seq = meta.seq;
    uint64_t owner_tag = 0;
    if constexpr (std::is_same_v<T, cstr::msg::Command>) {
      auto& o = command_owner[s.loop_id()];
      if (o.writer != &w) {
        if (o.writer != nullptr) ++o.changes;
        o.writer = &w;
      }
      owner_tag = o.changes;
    }
    if (!w.dds.receive(seq, owner_tag)) {
      ++summary.duplicates;
      return;
    }
    if (w.first_pending_rid == 0) {
      w.first_pending_rid = store->lastRid() + 1;
      touched.push_back(&w);
    }
    w.last_loop = s.loop_id();
    w.dirty = true;
    if constexpr (std::is_same_v<T, cstr::msg::Event>) {
      auto& src = sourceOf(w, s.source());
      src.state.receive(s.seq());
      src.dirty = true;
    }
    RowBuilder& b = store->row(table);
    b.i(store->session()).i(recv).i(meta.src_ns).i(w.rid).u(seq).t(s.loop_id());
    encode(b, s);
    b.finish();
    ++summary.samples;
  }

  // The reader these writers publish to is empty: every hole in their sequences is final.
  void settle(std::vector<WriterInfo*>& touched) {
    for (WriterInfo* w : touched) {
      for (const auto& g : w->dds.settle()) recordGap(w->topic, w->last_loop, *w, "dds", "", g);
      for (auto& [src, state] : w->sources)
        if (state.state.pending())
          for (const auto& g : state.state.settle()) recordGap(w->topic, w->last_loop, *w, "event_seq", src, g);
      w->first_pending_rid = 0;
    }
    touched.clear();
  }

  /// Rows stored since the last settle of their writer (a restart re-reads them, see restoreTail).
  [[nodiscard]] int64_t settledRid() const {
    int64_t r = store->lastRid();
    for (const auto& [k, w] : writers)
      if (w.first_pending_rid != 0) r = std::min(r, w.first_pending_rid - 1);
    return r;
  }

  // After a restart: rows committed by the previous run after its last settle (only under
  // overload) are pending again, so the first settle neither reports them missing nor skips them.
  void restoreTail() {
    const auto it = store->progress().find("settled_rid");
    if (it == store->progress().end()) return;
    const auto settled = static_cast<int64_t>(it->second);
    for (const auto& t : allTables()) {
      if (!t.dds_sample) continue;
      const bool event = t.id == Table::Event;
      Statement q = store->database().prepare(
          "SELECT w.guid, s.dds_seq" + std::string(event ? ", s.source, s.seq" : "") + " FROM " + std::string(t.name) +
          " s JOIN writer w ON w.rid = s.writer WHERE s.rid > ?1 ORDER BY s.rid");
      q.bind(1, settled);
      while (q.step()) {
        WriterInfo& w = tail_writers[std::string(q.text(0))];
        if (w.guid_hex.empty()) initWriter(w, std::string(q.text(0)), t.topic.data());
        w.dds.receive(static_cast<uint64_t>(q.i64(1)), 0, false);
        if (event) sourceOf(w, std::string(q.text(2))).state.receive(static_cast<uint64_t>(q.i64(3)), 0, false);
      }
    }
  }
  std::unordered_map<std::string, WriterInfo> tail_writers;  // by GUID text, until first seen again

  static std::string sourceKey(const WriterInfo& w, const std::string& source) {
    return "event/" + w.guid_hex + "/" + source;
  }

  // Before every commit: the frontiers, and the rid up to which they account for every row.
  void flushProgress() {
    for (auto& [k, w] : writers) {
      if (w.dirty && w.dds.frontier()) store->setProgress(w.dds_key, *w.dds.frontier());
      w.dirty = false;
      for (auto& [src, s] : w.sources) {
        if (s.dirty && s.state.frontier()) store->setProgress(sourceKey(w, src), *s.state.frontier());
        s.dirty = false;
      }
    }
    store->setProgress("settled_rid", static_cast<uint64_t>(settledRid()));
  }

  void publishHead(std::string_view why) {
    events->raise("", cstr::msg::SEVERITY_INFO, "historian.chain_head",
                  std::string(why) + ": rid " + std::to_string(store->lastRid()) + " sha256 " + toHex(store->head()) +
                      " in " + store->path(),
                  static_cast<double>(store->lastRid()));
  }
};

namespace {
template <class T>
struct Tap final : TapBase {
  Tap(dds::Participant& p, const char* topic_name, Table t, const std::string& profile, dds::Wakeup* wake,
      const dds::EndpointQos& edit = {})
      : reader(p, topic_name, profile, wake, edit), name(topic_name), table(t) {}
  bool drain(std::vector<Item>& out, std::size_t max) override {
    for (std::size_t n = 0; n < max; ++n) {
      if (!reader.take(sample, &info)) return true;
      Meta m{info.writer, info.writer_seq, info.source_ns, info.reception_ns};
      out.push_back(Item{index, m, AnySample(std::in_place_type<T>, std::move(sample))});
    }
    return false;
  }
  void process(RecorderImpl& r, const Item& item) override {
    r.onSample(name, table, std::get<T>(item.sample), item.meta, touched);
  }
  [[nodiscard]] const char* topic() const override { return name; }
  [[nodiscard]] int matchedWriters() const override { return reader.status().matched.load(); }
  dds::Reader<T> reader;
  const char* name;
  Table table;
  T sample;
  dds::SampleMeta info;
};

std::string hostName() {
  char buf[256] = {};
  gethostname(buf, sizeof buf - 1);
  return buf;
}
}  // namespace

Recorder::Recorder(const dds::ParticipantOptions& o, RecorderConfig config) : impl_(std::make_unique<RecorderImpl>()) {
  config.validate();
  auto& m = *impl_;
  m.config = std::move(config);
  const auto& c = m.config;
  SessionInfo si;
  si.domain = o.domain;
  si.host = hostName();
  si.pid = getpid();
  si.version = kVersion;
  si.config_json = nlohmann::json{{"domain", o.domain},
                                  {"participant", o.name},
                                  {"qos_file", o.qos_file},
                                  {"security", !o.security_dir.empty()},
                                  {"synchronous", std::string(toString(c.store.synchronous))},
                                  {"batch_rows", c.store.max_batch_rows},
                                  {"commit_ms", c.store.max_commit_latency.count()},
                                  {"rotate_bytes", c.store.rotate_bytes},
                                  {"rotate_daily", c.store.rotate_daily},
                                  {"retain_segments", c.store.retention.keep_segments},
                                  {"retain_days", c.store.retention.keep_days}}
                       .dump();
  // A bad QoS file or security directory is refused before the database is created; then the
  // database, so that a foreign or corrupt file is refused before DDS starts.
  o.validate();
  dds::loadQosProfiles(o.qos_file);
  m.store = std::make_unique<Store>(c.store, si);
  m.store->setBeforeCommit([&m] { m.flushProgress(); });
  m.restoreTail();
  m.participant = std::make_unique<dds::Participant>(o);
  m.events = std::make_unique<dds::EventLog>(*m.participant, o.name);
  const double deadline = c.period / c.time_scale * c.deadline_periods;
  auto& p = *m.participant;
  using namespace cstr::msg;
  namespace t = dds::topic;
  const std::string vol = "historian_volatile_reader";
  const std::string state = "historian_state_reader";
  m.taps.push_back(std::make_unique<Tap<Measurement>>(p, t::kMeasurement, Table::Measurement, vol, &m.wakeup));
  // (kMeasurementTap: the first)
  m.taps.push_back(std::make_unique<Tap<Command>>(p, t::kCommand, Table::Command, "historian_command_reader", &m.wakeup,
                                                  dds::EndpointQos{.deadline_s = deadline, .lease_s = deadline}));
  m.taps.push_back(std::make_unique<Tap<Setpoint>>(p, t::kSetpoint, Table::Setpoint, state, &m.wakeup));
  m.taps.push_back(
      std::make_unique<Tap<ActiveController>>(p, t::kActiveController, Table::ActiveController, state, &m.wakeup));
  m.taps.push_back(
      std::make_unique<Tap<ControllerStatus>>(p, t::kControllerStatus, Table::ControllerStatus, state, &m.wakeup));
  m.taps.push_back(std::make_unique<Tap<Tuning>>(p, t::kTuning, Table::Tuning, vol, &m.wakeup));
  m.taps.push_back(std::make_unique<Tap<Disturbance>>(p, t::kDisturbance, Table::Disturbance, state, &m.wakeup));
  m.taps.push_back(std::make_unique<Tap<Event>>(p, t::kEvent, Table::Event, state, &m.wakeup));
  m.taps.push_back(std::make_unique<Tap<Request>>(p, t::kRequest, Table::Request, vol, &m.wakeup));
  m.taps.push_back(std::make_unique<Tap<Reply>>(p, t::kReply, Table::Reply, vol, &m.wakeup));
  for (std::size_t i = 0; i < m.taps.size(); ++i) m.taps[i]->index = i;
  m.setUpMetrics();
}

Recorder::~Recorder() = default;

RecorderSummary Recorder::run() {
  auto& m = *impl_;
  const auto& c = m.config;
  spdlog::info("historian: recording into {} (session rid {}, chain at rid {})", m.store->path(), m.store->session(),
               m.store->lastRid());
  m.events->raise("", cstr::msg::SEVERITY_INFO, "historian.started",
                  "recording into " + m.store->path() + ", session rid " + std::to_string(m.store->session()));
  const auto start = Clock::now();
  const auto end =
      c.duration_s > 0
          ? start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(c.duration_s))
          : Clock::time_point::max();
  const auto anchor_every =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(c.anchor_interval_s));
  auto next_anchor = start + anchor_every;
  Clock::duration until_commit = std::chrono::milliseconds(50);
  m.taker = std::thread([&m] { m.takeLoop(); });
  std::vector<Item> items;
  while (!tooling::stopRequested() && Clock::now() < end) {
    tooling::telemetry().alive();  // READY=1, watchdog, health file: a stuck loop stops them
    m.queue.popAll(items, Clock::now() + std::min<Clock::duration>(until_commit, std::chrono::milliseconds(50)));
    m.process(items);
    m.checkSilence();
    m.checkTaker();
    until_commit = m.store->commitIfDue();
    m.countMetrics();
    if (m.store->pendingRows() == 0 && m.store->rotateIfDue(wallNs())) {
      spdlog::info("historian: rotated; now writing {} (chain at rid {})", m.store->path(), m.store->lastRid());
      m.publishHead("segment rotated");
    }
    if (Clock::now() >= next_anchor) {
      m.store->commit();
      if (!m.store->holding()) m.publishHead("periodic anchor");  // a head not on disk anchors nothing
      next_anchor += anchor_every;
    }
  }
  if (!m.stopTaker())  // its last round takes what arrived up to now
    spdlog::error(
        "historian: the taker thread did not return from Fast DDS within 10 s of the stop; the record "
        "is closed without what it still holds");
  m.queue.popAll(items, Clock::now());
  m.process(items);
  m.store->commit();
  m.summary.store = m.store->stats();
  m.store->close(tooling::stopRequested() ? "signal" : "duration reached");
  m.summary.store = m.store->stats();
  if (m.summary.store.unwritten_rows > 0)
    spdlog::error("historian: the disk still refused the record at the stop: {} held rows are lost",
                  m.summary.store.unwritten_rows);
  else m.publishHead("stopped");  // the final head, after the session.stopped row
  spdlog::info(
      "historian: stopped: {} samples, {} duplicates skipped, {} gap(s) ({} samples lost), {} commits "
      "(longest {:.1f} ms), {} disk refusal(s), {} samples left out",
      m.summary.samples, m.summary.duplicates, m.summary.gaps, m.summary.lost, m.summary.store.commits,
      m.summary.store.max_commit_ms, m.summary.store.holds, m.summary.left_out);
  return m.summary;
}

}  // namespace cstr::historian
