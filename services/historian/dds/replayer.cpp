#include "dds/replayer.hpp"

#include <spdlog/spdlog.h>

#include <memory>
#include <thread>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/topics.hpp"
#include "cstr/tooling/service.hpp"
#include "cstr/validation.hpp"
#include "store/database.hpp"
#include "dds/topic_codec.hpp"

namespace cstr::historian {

using Clock = std::chrono::steady_clock;

void ReplayConfig::validate() const {
  if (files.empty()) throw ParameterError("replay: no database file");
  if (!max_rate) requireInRange("rate", rate, 1e-3, 1e4);
  if (tables.empty()) throw ParameterError("replay: no topic selected");
  for (Table t : tables)
    if (spec(t).topic.empty()) throw ParameterError("replay: table '" + std::string(spec(t).name) + "' is not a topic");
  requireInRange("probe [s]", probe_s, 0.0, 60.0);
  requireInRange("wait-readers", wait_readers, 0, 1000);
  requireInRange("wait-timeout [s]", wait_timeout_s, 0.0, 3600.0);
}

std::vector<Table> defaultReplayTables() {
  return {Table::Measurement,      Table::Command,     Table::Setpoint, Table::ActiveController,
          Table::ControllerStatus, Table::Disturbance, Table::Event};
}

namespace {

// Replay writers take the live writers' profile (so any reader that matches a live writer matches
// the replay) and change only the history. Nothing may be dropped, even as fast as possible, yet a
// KEEP_ALL writer with many unacknowledged samples is slow in Fast DDS 2.9 (its per-reader change
// list grows one element at a time). So: KEEP_LAST with a depth of kAckWindow, no instance limits,
// and the replayer waits for every reader's acknowledgement after each kAckWindow samples: no
// unacknowledged sample can ever be pushed out of the history. Frequent heartbeats keep the
// acknowledgements flowing.
constexpr int kAckWindow = 2000;
const dds::EndpointQos kReplayQos{
    .heartbeat_s = 0.01, .keep_last = kAckWindow, .limits = dds::ResourceLimits{.allocated_samples = kAckWindow}};

std::string writerProfile(Table t) {
  switch (t) {
    case Table::Measurement: return "measurement_writer";
    case Table::Command: return "command_writer";
    case Table::ControllerStatus: return "status_writer";
    case Table::Event: return "event_writer";
    case Table::Tuning:
    case Table::Request:
    case Table::Reply: return "request_writer";
    default: return "state_writer";
  }
}

struct OutBase {
  virtual ~OutBase() = default;
  virtual void open(const Database& db, const ReplayConfig& c) = 0;
  virtual void close() = 0;
  virtual void advance() = 0;
  virtual bool publish(bool original_timestamp) = 0;
  virtual int matched() const = 0;
  virtual void waitForAcks(std::chrono::seconds t) = 0;
  [[nodiscard]] virtual bool valid() const = 0;
  [[nodiscard]] virtual int64_t src() const = 0;
  [[nodiscard]] virtual int64_t rid() const = 0;
  uint64_t published = 0;
};

template <class T>
struct Out final : OutBase {
  Out(dds::Participant& p, Table t) : table(t), writer(p, std::string(spec(t).topic), writerProfile(t), kReplayQos) {}
  void open(const Database& db, const ReplayConfig& c) override {
    std::string sql = selectSql(table) + " WHERE src_ns >= ?1 AND src_ns <= ?2";
    if (!c.loops.empty()) {
      sql += " AND loop_id IN (";
      for (std::size_t i = 0; i < c.loops.size(); ++i) sql += (i ? ", ?" : "?") + std::to_string(i + 3);
      sql += ")";
    }
    sql += " ORDER BY src_ns, rid";
    stmt = std::make_unique<Statement>(db.prepare(sql));
    stmt->bind(1, c.window.from_ns);
    stmt->bind(2, c.window.to_ns);
    int i = 3;
    for (const auto& l : c.loops) stmt->bind(i++, std::string_view(l));
    advance();
  }
  void close() override {
    stmt.reset();
    has_row = false;
  }
  void advance() override { has_row = stmt && stmt->step(); }
  bool publish(bool original_timestamp) override {
    decode(*stmt, sample);
    // A full KEEP_ALL history makes write() block up to max_blocking_time, then fail: retry (the
    // readers are acknowledging), give up only on shutdown.
    while (!tooling::stopRequested()) {
      bool ok = false;
      if (original_timestamp) {
        ok = writer.writeAt(sample, stmt->i64(3));
      } else {
        ok = writer.write(sample);
      }
      if (ok) {
        ++published;
        if (++unacked >= kAckWindow) waitForAcks(std::chrono::seconds(10));
        return true;
      }
    }
    return false;
  }
  int matched() const override { return writer.status().matched.load(); }
  void waitForAcks(std::chrono::seconds t) override {
    // A reader that vanished does not hold the replay up: matching ends, and so does the wait.
    writer.flush(t);
    unacked = 0;
  }
  [[nodiscard]] bool valid() const override { return has_row; }
  [[nodiscard]] int64_t src() const override { return stmt->i64(3); }
  [[nodiscard]] int64_t rid() const override { return stmt->i64(0); }

  Table table;
  dds::Writer<T> writer;
  std::unique_ptr<Statement> stmt;
  T sample;
  bool has_row = false;
  int unacked = 0;  // written since the last wait for acknowledgements
};

std::unique_ptr<OutBase> makeOut(dds::Participant& p, Table t) {
  using namespace cstr::msg;
  switch (t) {
    case Table::Measurement: return std::make_unique<Out<Measurement>>(p, t);
    case Table::Command: return std::make_unique<Out<Command>>(p, t);
    case Table::Setpoint: return std::make_unique<Out<Setpoint>>(p, t);
    case Table::ActiveController: return std::make_unique<Out<ActiveController>>(p, t);
    case Table::ControllerStatus: return std::make_unique<Out<ControllerStatus>>(p, t);
    case Table::Tuning: return std::make_unique<Out<Tuning>>(p, t);
    case Table::Disturbance: return std::make_unique<Out<Disturbance>>(p, t);
    case Table::Event: return std::make_unique<Out<Event>>(p, t);
    case Table::Request: return std::make_unique<Out<Request>>(p, t);
    case Table::Reply: return std::make_unique<Out<Reply>>(p, t);
    default: throw ParameterError("table '" + std::string(spec(t).name) + "' cannot be replayed");
  }
}

std::set<int64_t> recordedDomains(const std::vector<std::string>& files) {
  std::set<int64_t> out;
  for (const auto& f : files) {
    Database db = Database::openExisting(f, false);
    Statement s = db.prepare("SELECT DISTINCT domain FROM session WHERE domain >= 0");
    while (s.step()) out.insert(s.i64(0));
  }
  return out;
}

}  // namespace

ReplaySummary replay(const dds::ParticipantOptions& o, ReplayConfig c) {
  c.validate();
  // Every file must open cleanly before anything is published.
  for (const auto& f : c.files) (void)Database::openExisting(f, false, true);
  const auto domains = recordedDomains(c.files);
  const bool on_recorded_domain = domains.count(o.domain) > 0;
  if (on_recorded_domain && !c.force)
    throw ParameterError("replay onto domain " + std::to_string(o.domain) +
                         " is refused: the database was recorded on it, and a live plant there would apply replayed "
                         "commands. Choose another --domain (or --force, which publishes there only inside "
                         "partition '" +
                         (c.partition.empty() ? std::string("cstr-replay") : c.partition) + "')");
  if (on_recorded_domain && c.partition.empty()) c.partition = "cstr-replay";

  dds::Participant participant(o);
  if (!c.force && c.probe_s > 0) {
    // A live plant publishes measurements in the default partition: look for one before any
    // replay writer exists (our own writer would match the probe).
    dds::Reader<cstr::msg::Measurement> probe(participant, dds::topic::kMeasurement, "historian_volatile_reader",
                                              nullptr);
    const bool live = probe.waitForMatched(1, std::chrono::milliseconds(static_cast<int64_t>(c.probe_s * 1000)));
    if (live)
      throw ParameterError("replay onto domain " + std::to_string(o.domain) +
                           " is refused: a live measurement publisher (a plant?) is on it. Choose another --domain, or "
                           "--force if you are sure");
  }
  if (!c.partition.empty()) {
    participant.addPublisherPartition(c.partition);
  }
  std::vector<std::unique_ptr<OutBase>> outs;
  for (Table t : c.tables) outs.push_back(makeOut(participant, t));
  if (c.wait_readers > 0) {
    const auto until = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(c.wait_timeout_s * 1000));
    while (outs.front()->matched() < c.wait_readers) {
      if (Clock::now() > until || tooling::stopRequested())
        throw ReplayTimeout("replay: fewer than " + std::to_string(c.wait_readers) + " reader(s) of " +
                            std::string(spec(c.tables.front()).topic) + " matched within " +
                            std::to_string(c.wait_timeout_s) + " s");
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  spdlog::info("replay: {} file(s) onto domain {}{}, {}", c.files.size(), o.domain,
               c.partition.empty() ? std::string() : " partition '" + c.partition + "'",
               c.max_rate ? std::string("as fast as possible") : std::to_string(c.rate) + " x");

  ReplaySummary summary;
  summary.partition = c.partition;
  bool started = false;
  int64_t src0 = 0;
  int64_t src_last = 0;
  Clock::time_point wall0;
  Clock::time_point wall_last;
  for (const auto& f : c.files) {
    Database db = Database::openExisting(f, false);
    for (auto& out : outs) out->open(db, c);
    while (!tooling::stopRequested()) {
      // Merge the topics in source-time order (rid breaks ties: the order of reception).
      OutBase* next = nullptr;
      for (auto& out : outs)
        if (out->valid() &&
            (next == nullptr || out->src() < next->src() || (out->src() == next->src() && out->rid() < next->rid())))
          next = out.get();
      if (next == nullptr) break;
      const int64_t src = next->src();
      if (!started) {
        started = true;
        src0 = src;
        wall0 = Clock::now();
      } else if (!c.max_rate) {
        const auto due = wall0 + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(static_cast<double>(src - src0) * 1e-9 / c.rate));
        while (Clock::now() < due && !tooling::stopRequested())
          std::this_thread::sleep_until(std::min(due, Clock::now() + std::chrono::milliseconds(100)));
      }
      if (!next->publish(c.original_timestamps)) break;
      wall_last = Clock::now();
      src_last = src;
      ++summary.published;
      next->advance();
    }
    for (auto& out : outs) out->close();
  }
  for (auto& out : outs) out->waitForAcks(std::chrono::seconds(10));
  if (started) {
    summary.wall_s = std::chrono::duration<double>(wall_last - wall0).count();
    summary.recorded_s = static_cast<double>(src_last - src0) * 1e-9;
  }
  return summary;
}

}  // namespace cstr::historian
