#pragma once
// RAII owner of a DomainParticipant with one publisher and one subscriber. Destruction deletes
// every contained entity before the participant, as Fast DDS requires.
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>
#include <fastrtps/utils/md5.h>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "cstr/dds/writer_directory.hpp"
#include "cstr/dds/endpoint_totals.hpp"

namespace cstr::dds {

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The generated type support (fastddsgen 2.x) serialises a sample's key into a fixed buffer sized
/// for 255-character strings and throws when a key is longer. Fast DDS computes the key of a
/// received sample on its receive thread, where the exception is std::terminate, and a key it
/// cannot compute trips an assertion in DataReaderHistory: one sample with a long loop_id from
/// anyone on the domain would kill the service. Here a long key is hashed as RTPS defines the
/// key hash (MD5 of the big-endian CDR key) in a buffer of the sample's own size, so the sample
/// arrives as an instance of its own and the services' gates refuse it by name.
/// The generated getKey also serialises into a buffer and an MD5 state that are members of the
/// one type support a topic shares: a writer on an application thread and a reader on the receive
/// thread of the same topic (the historian's and the supervisor's event topic) raced on them,
/// which TSan reported and which can hash a sample into another instance. Hence the mutex.
template <class PubSubType>
class KeyGuard final : public PubSubType {
 public:
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle, bool force_md5 = false) override {
    try {
      std::lock_guard<std::mutex> lock(key_mutex_);
      return PubSubType::getKey(data, handle, force_md5);
    } catch (const eprosima::fastcdr::exception::Exception&) {
      using Sample = typename PubSubType::type;
      const auto* sample = static_cast<const Sample*>(data);
      std::vector<char> buffer(Sample::getCdrSerializedSize(*sample) + 64);
      eprosima::fastcdr::FastBuffer fast_buffer(buffer.data(), buffer.size());
      eprosima::fastcdr::Cdr ser(fast_buffer, eprosima::fastcdr::Cdr::BIG_ENDIANNESS);
      sample->serializeKey(ser);
      MD5 md5;
      md5.init();
      md5.update(buffer.data(), static_cast<unsigned int>(ser.getSerializedDataLength()));
      md5.finalize();
      for (int i = 0; i < 16; ++i) handle->value[i] = md5.digest[i];
      return true;
    }
  }

 private:
  std::mutex key_mutex_;
};

struct ParticipantOptions {
  int domain = 0;
  std::string name;          // participant name shown in discovery tools
  std::string qos_file;      // "" = FASTRTPS_DEFAULT_PROFILES_FILE or the project's default file
  std::string security_dir;  // "" = no DDS Security; else certificates of `name` in this dir
  void validate() const;
};

/// Loads the XML profiles once per process (idempotent); returns the file used.
std::string loadQosProfiles(const std::string& qos_file);

/// Fast DDS's own log to stderr, errors only: by default it writes to stdout, which is a command
/// line tool's document (cstrctl --json).
void quietDdsLog();

class Participant {
 public:
  /// watched_writers: the topics whose remote writers writers() keeps (discovery is reported
  /// from creation on, so they are named here).
  explicit Participant(const ParticipantOptions& options, const std::vector<std::string>& watched_writers = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  /// Registers T's type on first use and returns the topic `name` (one per name).
  template <class PubSubType>
  eprosima::fastdds::dds::Topic* topic(const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = topics_.find(name); it != topics_.end()) return it->second;
    eprosima::fastdds::dds::TypeSupport type(new KeyGuard<PubSubType>());  // TypeSupport owns it
    type.register_type(participant_);
    auto* t = participant_->create_topic(name, type.get_type_name(), eprosima::fastdds::dds::TOPIC_QOS_DEFAULT);
    if (t == nullptr) throw DdsError("create_topic failed for " + name);
    topics_.emplace(name, t);
    return t;
  }

  [[nodiscard]] eprosima::fastdds::dds::DomainParticipant* get() const noexcept { return participant_; }
  [[nodiscard]] eprosima::fastdds::dds::Publisher* publisher() const noexcept { return publisher_; }
  [[nodiscard]] eprosima::fastdds::dds::Subscriber* subscriber() const noexcept { return subscriber_; }
  [[nodiscard]] const ParticipantOptions& options() const noexcept { return options_; }
  /// Puts the publisher, and every writer it makes from now on, in DDS partition `name`.
  void addPublisherPartition(const std::string& name);
  /// The remote writers of the topics watched in it, as discovery reports them.
  [[nodiscard]] WriterDirectory& writers() noexcept { return writers_; }
  /// Matched endpoints and deadline misses over all of this participant's writers and readers;
  /// shared, so a metrics scrape may outlive the participant.
  [[nodiscard]] std::shared_ptr<const EndpointTotals> endpointTotals() const noexcept { return totals_; }
  [[nodiscard]] EndpointTotals& totals() noexcept { return *totals_; }

 private:
  class DiscoveryListener;
  ParticipantOptions options_;
  WriterDirectory writers_;
  std::unique_ptr<DiscoveryListener> listener_;  // outlives participant_ (deleted in ~Participant)
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  std::shared_ptr<EndpointTotals> totals_ = std::make_shared<EndpointTotals>();
};

}  // namespace cstr::dds
