#pragma once
// Typed RAII DataWriter and DataReader, each with its own listener (a deadline callback routed
// to a participant or publisher listener can crash Fast DDS 2.9.1). Listeners count statuses
// and wake the service loop; they never touch entities.
#include <fastdds/dds/core/LoanableSequence.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <thread>

#include "cstr/dds/matched_peers.hpp"
#include "cstr/dds/participant.hpp"
#include "cstr/dds/type_support.hpp"
#include "cstr/dds/wakeup.hpp"
#include "cstr/dds/writer_directory.hpp"
#include "cstr/validation.hpp"

namespace cstr::dds {

/// A resource limit of 0 is no limit (Fast DDS's convention).
struct ResourceLimits {
  int32_t max_samples = 0;
  int32_t max_instances = 0;
  int32_t max_samples_per_instance = 0;
  int32_t allocated_samples = 0;
};

/// What a caller sets of an endpoint beyond its XML profile, in plain values: the services never
/// see a Fast DDS QoS type (docs/architecture.md, "Layers"). An unset field keeps the profile's.
struct EndpointQos {
  static constexpr double kForever = std::numeric_limits<double>::infinity();
  std::optional<double> deadline_s{};   // deadline period [s]; kForever: none
  std::optional<double> lease_s{};      // liveliness lease [s]; kForever: none
  std::optional<double> heartbeat_s{};  // a reliable writer's heartbeat period [s]; writers only
  std::optional<uint32_t> strength{};   // ownership strength; writers only
  std::optional<int32_t> keep_last{};   // KEEP_LAST with this depth
  bool keep_all = false;                // KEEP_ALL (the profile's resource limits stay)
  std::optional<ResourceLimits> limits{};
};

/// Sets a Duration_t from seconds (kForever: infinite).
eprosima::fastrtps::Duration_t toDuration(double seconds);
/// The profile's QoS with `edit` applied; ParameterError (exit code 2) names a missing profile.
eprosima::fastdds::dds::DataWriterQos writerQos(Participant& p, const std::string& profile, const EndpointQos& edit);
eprosima::fastdds::dds::DataReaderQos readerQos(Participant& p, const std::string& profile, const EndpointQos& edit);

/// What DDS says about a sample, as plain values: services see this, never a Fast DDS
/// SampleInfo (the layer's boundary, docs/architecture.md "Layers").
enum class InstanceState : uint8_t { Alive, Disposed, NoWriters };
using InstanceKey = std::array<uint8_t, 16>;  // the keyed instance (one loop id, or loop + controller)

struct SampleMeta {
  WriterGuid writer{};       // the writing DataWriter's RTPS GUID (also what WriterDirectory keys on)
  uint64_t writer_seq = 0;   // the writer's own sequence number of this sample
  int64_t source_ns = 0;     // source timestamp [ns since the epoch, the writer's clock]
  int64_t reception_ns = 0;  // reception timestamp [ns, this host's clock]; 0 if not stamped
  InstanceKey instance{};
  InstanceState instance_state = InstanceState::Alive;
  bool first_read = true;  // false once an earlier read() already returned this sample
};

/// Fills meta from a SampleInfo: fixed-size copies only (the plant takes each command with it).
void toSampleMeta(const eprosima::fastdds::dds::SampleInfo& info, SampleMeta& meta) noexcept;
/// A GUID as the 16 bytes WriterGuid holds.
WriterGuid toWriterGuid(const eprosima::fastrtps::rtps::GUID_t& guid) noexcept;

struct WriterStatus {
  std::atomic<int> matched{0};
  std::atomic<long> write_failed{0};  // samples that could not be serialised (see Writer::write)
  std::atomic<long> deadline_missed{0};
  std::atomic<long> liveliness_lost{0};
};

struct ReaderStatus {
  std::atomic<int> matched{0};
  std::atomic<long> deadline_missed{0};
  std::atomic<int> alive_writers{0};
  std::atomic<long> liveliness_lost_events{0};
  std::atomic<long> samples_lost{0};
};

template <class T, class PubSubType = typename TypeSupportOf<T>::type>
class Writer {
 public:
  Writer(Participant& p, const std::string& topic, const std::string& profile, const EndpointQos& edit = {})
      : participant_(p) {
    listener_.totals = &p.totals();
    writer_ = p.publisher()->create_datawriter(p.topic<PubSubType>(topic), writerQos(p, profile, edit), &listener_,
                                               eprosima::fastdds::dds::StatusMask::all());
    if (writer_ == nullptr) throw DdsError("create_datawriter failed for " + topic + " (profile " + profile + ")");
  }
  ~Writer() {
    if (retiring_) participant_.publisher()->delete_datawriter(retiring_);
    if (writer_) participant_.publisher()->delete_datawriter(writer_);
    listener_.totals->writers_matched -= listener_.status.matched.load();
  }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// False if the sample was not written. The generated type support throws when a key is longer
  /// than its fixed bound (255 characters): a loop id taken from a hostile sample must not take
  /// the service down with it.
  bool write(T& sample) {
    if (retiring_ != nullptr) writeRetiring(sample);
    try {
      return writer_->write(&sample);
    } catch (const std::exception&) {
      ++listener_.status.write_failed;
      return false;
    }
  }
  /// Ownership strength is mutable QoS: the supervisor's epoch decides who is strongest.
  bool setStrength(int32_t strength) {
    if (!participant_.options().security_dir.empty()) return replace(strength);
    eprosima::fastdds::dds::DataWriterQos qos = writer_->get_qos();
    qos.ownership_strength().value = static_cast<uint32_t>(strength);
    return writer_->set_qos(qos) == ReturnCode_t::RETCODE_OK;
  }
  /// How long a replaced writer may still write (it goes as soon as its successor is matched).
  static constexpr std::chrono::seconds kRetireAfter{10};
  /// A replaced writer still writing (setStrength under DDS Security).
  [[nodiscard]] bool retiring() const noexcept { return retiring_ != nullptr; }
  /// Blocks until at least n readers matched or the timeout passes.
  bool waitForMatched(int n, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (listener_.status.matched.load() < n) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  /// Waits (bounded) until every matched reliable reader acknowledged what was written. A
  /// service that ends calls this first: deleting a writer drops what it has not yet delivered,
  /// and the historian would lose the run's last samples.
  bool flush(std::chrono::milliseconds timeout) const {
    return writer_->wait_for_acknowledgments(toDuration(std::chrono::duration<double>(timeout).count())) ==
           ReturnCode_t::RETCODE_OK;
  }
  /// Writes with the given source timestamp (the replayer keeps the recorded one).
  bool writeAt(T& sample, int64_t source_ns) {
    const eprosima::fastrtps::Time_t ts(static_cast<int32_t>(source_ns / 1'000'000'000),
                                        static_cast<uint32_t>(source_ns % 1'000'000'000));
    try {
      return writer_->write_w_timestamp(&sample, eprosima::fastdds::dds::HANDLE_NIL, ts) == ReturnCode_t::RETCODE_OK;
    } catch (const std::exception&) {
      ++listener_.status.write_failed;
      return false;
    }
  }
  /// This writer's GUID, as SampleMeta::writer shows it to readers of the same participant.
  [[nodiscard]] WriterGuid guid() const noexcept { return toWriterGuid(writer_->guid()); }
  [[nodiscard]] const WriterStatus& status() const noexcept { return listener_.status; }
  /// The readers this writer is matched with: is a given participant's among them?
  [[nodiscard]] const MatchedPeers& peers() const noexcept { return listener_.peers; }
  [[nodiscard]] eprosima::fastdds::dds::DataWriter* raw() const noexcept { return writer_; }

 private:
  struct Listener final : eprosima::fastdds::dds::DataWriterListener {
    WriterStatus status;
    MatchedPeers peers;
    EndpointTotals* totals = nullptr;  // the participant's, which outlives this writer
    void on_publication_matched(eprosima::fastdds::dds::DataWriter* w,
                                const eprosima::fastdds::dds::PublicationMatchedStatus& s) override {
      // By difference: the totals stay the sum of the writers' own counts, also when setStrength
      // replaced the writer and the callbacks of two writers reach this listener.
      totals->writers_matched += s.current_count - status.matched.exchange(s.current_count);
      WriterGuid reader{};
      std::memcpy(reader.data(), s.last_subscription_handle.value, reader.size());
      if (s.current_count_change > 0) peers.matched(w, reader);
      if (s.current_count_change < 0) peers.unmatched(w, reader);
    }
    void on_offered_deadline_missed(eprosima::fastdds::dds::DataWriter*,
                                    const eprosima::fastdds::dds::OfferedDeadlineMissedStatus&) override {
      ++status.deadline_missed;
      ++totals->offered_deadline_missed;
    }
    void on_liveliness_lost(eprosima::fastdds::dds::DataWriter*,
                            const eprosima::fastdds::dds::LivelinessLostStatus&) override {
      ++status.liveliness_lost;
    }
  };
  /// A new writer with `strength` in this one's place: setStrength's way under DDS Security.
  bool replace(int32_t strength) {
    eprosima::fastdds::dds::DataWriterQos qos = writer_->get_qos();
    qos.ownership_strength().value = static_cast<uint32_t>(strength);
    // With DDS Security on, Fast DDS 2.9.1 does not pass a writer's changed strength to readers
    // already matched, so a swap would never reach the plant (docs/reliability.md, "Security").
    // A new writer with the new strength is matched afresh. The old one keeps writing until the
    // new one is matched by every participant the old one was, or kRetireAfter: secured, that
    // match can take seconds on a busy host, and the plant would hear neither meanwhile.
    auto* fresh = participant_.publisher()->create_datawriter(writer_->get_topic(), qos, &listener_,
                                                              eprosima::fastdds::dds::StatusMask::all());
    if (fresh == nullptr) return false;
    if (retiring_ != nullptr) retire();  // a second swap before the first one's writer matched
    retiring_ = writer_;
    retiring_since_ = std::chrono::steady_clock::now();
    writer_ = fresh;
    return true;
  }
  void writeRetiring(T& sample) {
    if (listener_.peers.covers(writer_, retiring_) ||
        std::chrono::steady_clock::now() - retiring_since_ >= kRetireAfter) {
      retire();
      return;
    }
    try {
      retiring_->write(&sample);
    } catch (const std::exception&) {
      ++listener_.status.write_failed;
    }
  }
  void retire() {
    participant_.publisher()->delete_datawriter(retiring_);
    listener_.peers.forget(retiring_);
    retiring_ = nullptr;
  }
  Participant& participant_;
  Listener listener_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  eprosima::fastdds::dds::DataWriter* retiring_ = nullptr;  // replaced, writing until writer_ is matched
  std::chrono::steady_clock::time_point retiring_since_{};
};

template <class T, class PubSubType = typename TypeSupportOf<T>::type>
class Reader {
 public:
  /// wake (optional) is notified on data and on every status change.
  Reader(Participant& p, const std::string& topic, const std::string& profile, Wakeup* wake,
         const EndpointQos& edit = {})
      : participant_(p) {
    listener_.wake = wake;
    listener_.totals = &p.totals();
    reader_ = p.subscriber()->create_datareader(p.topic<PubSubType>(topic), readerQos(p, profile, edit), &listener_,
                                                eprosima::fastdds::dds::StatusMask::all());
    if (reader_ == nullptr) throw DdsError("create_datareader failed for " + topic + " (profile " + profile + ")");
  }
  ~Reader() {
    if (reader_) participant_.subscriber()->delete_datareader(reader_);
    listener_.totals->readers_matched -= listener_.status.matched.load();
  }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  /// Takes one valid sample; false when none is left.
  bool take(T& sample, SampleMeta* meta = nullptr) {
    eprosima::fastdds::dds::SampleInfo info;
    while (reader_->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) {
        if (meta) toSampleMeta(info, *meta);
        return true;
      }
    }
    return false;
  }

  /// One loaned batch: the samples stay Fast DDS's (no copy) until the callback returns.
  class Batch {
   public:
    [[nodiscard]] std::size_t size() const noexcept { return static_cast<std::size_t>(data_.length()); }
    [[nodiscard]] bool valid(std::size_t i) const noexcept { return infos_[idx(i)].valid_data; }
    [[nodiscard]] const T& operator[](std::size_t i) const noexcept { return data_[idx(i)]; }
    [[nodiscard]] bool sameInstance(std::size_t i, std::size_t j) const noexcept {
      return infos_[idx(i)].instance_handle == infos_[idx(j)].instance_handle;
    }
    void meta(std::size_t i, SampleMeta& out) const noexcept { toSampleMeta(infos_[idx(i)], out); }

   private:
    friend class Reader;
    using Index = eprosima::fastdds::dds::LoanableCollection::size_type;
    static Index idx(std::size_t i) noexcept { return static_cast<Index>(i); }
    eprosima::fastdds::dds::LoanableSequence<T> data_;
    eprosima::fastdds::dds::SampleInfoSeq infos_;
  };

  /// Takes everything in loaned batches of at most kMaxBatch and calls fn(const Batch&) for each;
  /// the loan is returned after fn, also when fn throws. Batches, not take_next_sample: Fast DDS
  /// 2.9 starts every take_next_sample from the first instance, O(instances) per sample.
  template <class Fn>
  void takeBatches(Fn&& fn) {
    loanBatches(/*take=*/true, std::forward<Fn>(fn));
  }
  /// read instead of take: the samples stay in the reader's cache (SampleMeta::first_read tells
  /// which ones are new), and their instance state tells whether the writer is still alive.
  template <class Fn>
  void readBatches(Fn&& fn) {
    loanBatches(/*take=*/false, std::forward<Fn>(fn));
  }
  /// takeBatches for one sample at a time: fn(const T&, const SampleMeta&) for each valid one.
  template <class Fn>
  void takeBatch(Fn&& fn) {
    takeBatches([&fn](const Batch& b) { forEachValid(b, fn); });
  }
  template <class Fn>
  void readBatch(Fn&& fn) {
    readBatches([&fn](const Batch& b) { forEachValid(b, fn); });
  }
  static constexpr int32_t kMaxBatch = 1024;

  bool waitForMatched(int n, std::chrono::milliseconds timeout) const {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (listener_.status.matched.load() < n) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  [[nodiscard]] const ReaderStatus& status() const noexcept { return listener_.status; }
  [[nodiscard]] eprosima::fastdds::dds::DataReader* raw() const noexcept { return reader_; }

 private:
  template <class Fn>
  static void forEachValid(const Batch& b, Fn& fn) {
    SampleMeta meta;
    for (std::size_t i = 0; i < b.size(); ++i)
      if (b.valid(i)) {
        b.meta(i, meta);
        fn(b[i], meta);
      }
  }
  /// The batch's sequences are members: reused, they never allocate (the plant's zero
  /// allocations per sample, scripts/bench_latency.sh). Not reentrant, like the loop thread.
  template <class Fn>
  void loanBatches(bool take, Fn&& fn) {
    struct Loan {  // RAII: the loan goes back whatever fn does
      eprosima::fastdds::dds::DataReader* reader;
      Batch& b;
      ~Loan() { reader->return_loan(b.data_, b.infos_); }
    };
    for (;;) {
      const ReturnCode_t rc =
          take ? reader_->take(batch_.data_, batch_.infos_, kMaxBatch)
               : reader_->read(batch_.data_, batch_.infos_, eprosima::fastdds::dds::LENGTH_UNLIMITED);
      if (rc != ReturnCode_t::RETCODE_OK) return;
      std::size_t n = 0;
      {
        Loan loan{reader_, batch_};
        n = batch_.size();
        fn(static_cast<const Batch&>(batch_));
      }
      // read returns the same samples again: one pass. take goes on while batches are full.
      if (!take || n < static_cast<std::size_t>(kMaxBatch)) return;
    }
  }
  Batch batch_;

  struct Listener final : eprosima::fastdds::dds::DataReaderListener {
    ReaderStatus status;
    Wakeup* wake = nullptr;
    EndpointTotals* totals = nullptr;  // the participant's, which outlives this reader
    void poke() {
      if (wake) wake->notify();
    }
    void on_data_available(eprosima::fastdds::dds::DataReader*) override { poke(); }
    void on_subscription_matched(eprosima::fastdds::dds::DataReader*,
                                 const eprosima::fastdds::dds::SubscriptionMatchedStatus& s) override {
      totals->readers_matched += s.current_count - status.matched.exchange(s.current_count);
      poke();
    }
    void on_requested_deadline_missed(eprosima::fastdds::dds::DataReader*,
                                      const eprosima::fastdds::dds::RequestedDeadlineMissedStatus&) override {
      ++status.deadline_missed;
      ++totals->requested_deadline_missed;
      poke();
    }
    void on_liveliness_changed(eprosima::fastdds::dds::DataReader*,
                               const eprosima::fastdds::dds::LivelinessChangedStatus& s) override {
      status.alive_writers = s.alive_count;
      if (s.not_alive_count_change > 0) status.liveliness_lost_events += s.not_alive_count_change;
      poke();
    }
    void on_sample_lost(eprosima::fastdds::dds::DataReader*,
                        const eprosima::fastdds::dds::SampleLostStatus& s) override {
      status.samples_lost = s.total_count;
    }
  };
  Participant& participant_;
  Listener listener_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

/// Fast DDS keeps at most resource_limits.max_instances keyed instances (loops) per endpoint, 10
/// unless the profile says otherwise, and quietly drops the samples of any further loop. A
/// service told to serve more loops than its profile holds refuses to start instead.
template <class Endpoint>
void requireInstances(const Endpoint& endpoint, const std::string& profile, size_t loops) {
  const int32_t max = endpoint.raw()->get_qos().resource_limits().max_instances;
  if (max > 0 && loops > static_cast<size_t>(max))
    throw ParameterError("qos profile '" + profile + "' holds resourceLimitsQos max_instances = " +
                         std::to_string(max) + " loops, fewer than the " + std::to_string(loops) +
                         " to serve; raise it (deploy/qos/cstr_qos_scale.xml does, to 1024) or serve fewer loops");
}

}  // namespace cstr::dds
