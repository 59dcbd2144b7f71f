// cstr-bench-pingpong: the raw Fast DDS baseline of the loop-latency benchmark
// (scripts/bench_latency.sh, docs/performance.md "Loop latency"). Deliberately written against
// the plain Fast DDS API, not cstr_dds, so that it measures the middleware and nothing of ours:
//   ping: writes a Measurement every --period-ms, waits for the Command answering it and records
//         the round trip [us] (steady clock, write() to take());
//   pong: answers every Measurement with a Command.
// Same wire types, same topics, same XML profiles and the same deadline / lease / heartbeat scaling
// (--deadline-periods sample periods, dds::commandLeasePeriods) as cstr-plant and cstr-controller. --dispatch chooses where
// the work runs: in the Fast DDS listener callback (the fastest Fast DDS allows) or on an
// application thread woken by a WaitSet (what our services do: listeners only wake the loop).
#include <fastdds/dds/core/condition/WaitSet.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "Command.h"
#include "CommandPubSubTypes.h"
#include "Measurement.h"
#include "MeasurementPubSubTypes.h"
#include "cstr/dds/topics.hpp"  // the services' lease and heartbeat scaling

namespace {

namespace dds = eprosima::fastdds::dds;
using Clock = std::chrono::steady_clock;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop = true; }

struct Options {
  std::string role;
  std::string dispatch = "waitset";
  int domain = 0;
  std::string qos_file;
  int samples = 10000;
  double period_ms = 1.0;         // wall time between pings, as the plant's sample period
  double deadline_periods = 3.0;  // as cstr-plant / cstr-controller --deadline-periods
  std::string out;                // ping: round trips [us], one per line
  std::string loop_id = "R1";     // the payload's strings, sized as in the service benchmark
  std::string controller_id = "pid";
};

eprosima::fastrtps::Duration_t seconds(double s) {
  const auto sec = static_cast<int32_t>(s);
  return {sec, static_cast<uint32_t>((s - sec) * 1e9)};
}

[[noreturn]] void fail(const std::string& what) {
  std::fprintf(stderr, "cstr-bench-pingpong: %s\n", what.c_str());
  std::exit(1);
}

/// One participant with the two endpoints of a role; deleted in reverse order on destruction.
class Endpoints {
 public:
  Endpoints(const Options& o, dds::DataReaderListener* listener) {
    auto* factory = dds::DomainParticipantFactory::get_instance();
    if (factory->load_XML_profiles_file(o.qos_file) != ReturnCode_t::RETCODE_OK) fail("cannot load " + o.qos_file);
    dds::DomainParticipantQos pq;
    if (factory->get_participant_qos_from_profile("cstr_participant", pq) != ReturnCode_t::RETCODE_OK)
      fail("no participant profile cstr_participant");
    pq.name("pingpong-" + o.role);
    participant_ = factory->create_participant(static_cast<uint32_t>(o.domain), pq);
    if (participant_ == nullptr) fail("create_participant");
    dds::TypeSupport mtype(new cstr::msg::MeasurementPubSubType());  // TypeSupport owns it
    dds::TypeSupport ctype(new cstr::msg::CommandPubSubType());
    mtype.register_type(participant_);
    ctype.register_type(participant_);
    auto* mtopic = participant_->create_topic("cstr/measurement", mtype.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    auto* ctopic = participant_->create_topic("cstr/command", ctype.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
    if (!mtopic || !ctopic || !publisher_ || !subscriber_) fail("create topic/publisher/subscriber");

    const auto deadline = seconds(o.period_ms / 1e3 * o.deadline_periods);
    const auto lease = seconds(o.period_ms / 1e3 * cstr::dds::commandLeasePeriods(o.deadline_periods));
    const bool ping = o.role == "ping";
    dds::DataWriterQos wq;
    dds::DataReaderQos rq;
    publisher_->get_datawriter_qos_from_profile(ping ? "measurement_writer" : "command_writer", wq);
    subscriber_->get_datareader_qos_from_profile(ping ? "command_reader" : "measurement_reader", rq);
    wq.deadline().period = deadline;
    rq.deadline().period = deadline;
    wq.reliable_writer_qos().times.heartbeatPeriod = seconds(cstr::dds::controlHeartbeatSeconds(o.period_ms / 1e3));
    if (!ping) {
      wq.liveliness().lease_duration = lease;
      wq.ownership_strength().value = 10;
    } else {
      rq.liveliness().lease_duration = lease;
    }
    writer_ = publisher_->create_datawriter(ping ? mtopic : ctopic, wq);
    reader_ = subscriber_->create_datareader(ping ? ctopic : mtopic, rq, listener,
                                             listener ? dds::StatusMask::data_available() : dds::StatusMask::none());
    if (!writer_ || !reader_) fail("create_datawriter/create_datareader (profiles in " + o.qos_file + "?)");
  }
  ~Endpoints() {
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
  Endpoints(const Endpoints&) = delete;
  Endpoints& operator=(const Endpoints&) = delete;

  dds::DataWriter* writer() const { return writer_; }
  dds::DataReader* reader() const { return reader_; }
  bool waitMatched(std::chrono::seconds timeout) const {
    const auto until = Clock::now() + timeout;
    dds::PublicationMatchedStatus ps;
    dds::SubscriptionMatchedStatus ss;
    while (Clock::now() < until && !g_stop) {
      writer_->get_publication_matched_status(ps);
      reader_->get_subscription_matched_status(ss);
      if (ps.current_count > 0 && ss.current_count > 0) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

 private:
  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::Subscriber* subscriber_ = nullptr;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
};

// ---- pong: Measurement in, Command out -------------------------------------------------------

class Pong : public dds::DataReaderListener {
 public:
  explicit Pong(const Options& o) {
    command_.loop_id(o.loop_id);
    command_.controller_id(o.controller_id);
    command_.active(true);
  }
  void answerAll(dds::DataReader* reader, dds::DataWriter* out) {
    dds::SampleInfo info;
    while (reader->take_next_sample(&m_, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      command_.answers_seq(m_.seq());
      command_.u(m_.u_applied());
      command_.measurement_wall_ns(m_.wall_time_ns());
      command_.wall_time_ns(std::chrono::system_clock::now().time_since_epoch().count());
      out->write(&command_);
    }
  }
  void on_data_available(dds::DataReader* reader) override { answerAll(reader, writer); }
  dds::DataWriter* writer = nullptr;

 private:
  cstr::msg::Measurement m_;
  cstr::msg::Command command_;
};

int runPong(const Options& o) {
  Pong pong(o);
  const bool in_listener = o.dispatch == "listener";
  Endpoints e(o, in_listener ? &pong : nullptr);
  pong.writer = e.writer();
  if (in_listener) {
    while (!g_stop) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return 0;
  }
  dds::WaitSet ws;
  e.reader()->get_statuscondition().set_enabled_statuses(dds::StatusMask::data_available());
  ws.attach_condition(e.reader()->get_statuscondition());
  dds::ConditionSeq active;
  while (!g_stop) {
    if (ws.wait(active, seconds(0.05)) == ReturnCode_t::RETCODE_OK) pong.answerAll(e.reader(), e.writer());
  }
  return 0;
}

// ---- ping: Measurement out, Command back, round trip recorded ---------------------------------

class Ping : public dds::DataReaderListener {
 public:
  explicit Ping(const Options& o)
      : sent_at_(static_cast<size_t>(o.samples)), answered_(static_cast<size_t>(o.samples), false) {
    rtt_ns_.reserve(static_cast<size_t>(o.samples));
    m_.loop_id(o.loop_id);
    m_.applied_controller(o.controller_id);
    m_.mode(cstr::msg::PLANT_NORMAL);
  }
  /// Stamps and writes sample k (the stamp is taken just before write(), as in cstr-plant).
  void send(dds::DataWriter* writer, uint64_t k) {
    m_.seq(k);
    m_.model_time(static_cast<double>(k) * 0.01);
    m_.wall_time_ns(std::chrono::system_clock::now().time_since_epoch().count());
    {
      std::lock_guard<std::mutex> lock(mutex_);
      sent_at_[k] = Clock::now();
    }
    writer->write(&m_);
  }
  /// Takes every command; the first answer to each ping gives its round trip, however late.
  void takeAll(dds::DataReader* reader) {
    dds::SampleInfo info;
    while (reader->take_next_sample(&c_, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      const auto now = Clock::now();
      const uint64_t k = c_.answers_seq();
      std::lock_guard<std::mutex> lock(mutex_);
      if (k >= answered_.size() || answered_[k] || sent_at_[k] == Clock::time_point{}) continue;
      answered_[k] = true;
      rtt_ns_.push_back(std::chrono::duration_cast<std::chrono::nanoseconds>(now - sent_at_[k]).count());
    }
  }
  void on_data_available(dds::DataReader* reader) override { takeAll(reader); }
  std::vector<int64_t> results() {
    std::lock_guard<std::mutex> lock(mutex_);
    return rtt_ns_;
  }

 private:
  std::mutex mutex_;  // in listener mode the listener thread records while the main thread sends
  std::vector<Clock::time_point> sent_at_;
  std::vector<bool> answered_;
  std::vector<int64_t> rtt_ns_;
  cstr::msg::Measurement m_;
  cstr::msg::Command c_;
};

int runPing(const Options& o) {
  Ping ping(o);
  const bool in_listener = o.dispatch == "listener";
  Endpoints e(o, in_listener ? &ping : nullptr);
  if (!e.waitMatched(std::chrono::seconds(30))) fail("no pong matched within 30 s");
  dds::WaitSet ws;
  e.reader()->get_statuscondition().set_enabled_statuses(dds::StatusMask::data_available());
  ws.attach_condition(e.reader()->get_statuscondition());
  dds::ConditionSeq active;
  const auto period =
      std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double, std::milli>(o.period_ms));
  auto next = Clock::now();
  for (int k = 0; k < o.samples && !g_stop; ++k) {
    ping.send(e.writer(), static_cast<uint64_t>(k));
    next += period;
    // Like the plant: wait for answers until the next tick, on this thread or the listener's.
    for (auto now = Clock::now(); now < next; now = Clock::now()) {
      if (in_listener) {
        std::this_thread::sleep_until(next);
      } else if (ws.wait(active, seconds(std::chrono::duration<double>(next - now).count())) ==
                 ReturnCode_t::RETCODE_OK) {
        ping.takeAll(e.reader());
      }
    }
    if (Clock::now() > next + 10 * period) next = Clock::now();  // after a stall, no burst
  }
  const auto rtt = ping.results();
  std::printf("ping: %d sent, %zu answered\n", o.samples, rtt.size());
  if (!o.out.empty()) {
    const std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(o.out.c_str(), "w"), &std::fclose);
    if (!f) fail("cannot write " + o.out);
    for (const int64_t ns : rtt) std::fprintf(f.get(), "%.3f\n", static_cast<double>(ns) / 1e3);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cstr-bench-pingpong: raw Fast DDS Measurement/Command ping-pong (latency baseline)",
               "cstr-bench-pingpong"};
  Options o;
  app.add_option("--role", o.role, "ping | pong")->required()->check(CLI::IsMember({"ping", "pong"}));
  app.add_option("--dispatch", o.dispatch, "Where samples are handled: listener callback | waitset thread")
      ->check(CLI::IsMember({"listener", "waitset"}))
      ->capture_default_str();
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("--qos", o.qos_file, "Fast DDS XML profiles (deploy/qos/cstr_qos.xml or a transport variant)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--samples", o.samples, "ping: round trips to measure")
      ->check(CLI::Range(1, 100'000'000))
      ->capture_default_str();
  app.add_option("--period-ms", o.period_ms, "Wall time between pings [ms]")
      ->check(CLI::Range(0.01, 10000.0))
      ->capture_default_str();
  app.add_option("--deadline-periods", o.deadline_periods, "Deadline and lease in periods")
      ->check(CLI::Range(1.0, 1000.0))
      ->capture_default_str();
  app.add_option("--out", o.out, "ping: write round trips [us] here, one per line");
  app.add_option("--controller-id", o.controller_id, "Payload string, as the controller id of the service run")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  return o.role == "ping" ? runPing(o) : runPong(o);
}
