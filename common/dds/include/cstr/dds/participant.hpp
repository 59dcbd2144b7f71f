#pragma once
// RAII owner of a DomainParticipant with one publisher and one subscriber. Destruction deletes
// every contained entity before the participant, as Fast DDS requires.
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>

namespace cstr::dds {

class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ParticipantOptions {
  int domain = 0;
  std::string name;            // participant name shown in discovery tools
  std::string qos_file;        // "" = FASTRTPS_DEFAULT_PROFILES_FILE or the project's default file
  std::string security_dir;    // "" = no DDS Security; else certificates of `name` in this dir
  void validate() const;
};

/// Loads the XML profiles once per process (idempotent); returns the file used.
std::string loadQosProfiles(const std::string& qos_file);

class Participant {
 public:
  explicit Participant(const ParticipantOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  /// Registers T's type on first use and returns the topic `name` (one per name).
  template <class PubSubType>
  eprosima::fastdds::dds::Topic* topic(const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = topics_.find(name); it != topics_.end()) return it->second;
    eprosima::fastdds::dds::TypeSupport type(new PubSubType());  // TypeSupport owns it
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

 private:
  ParticipantOptions options_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::mutex mutex_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
};

}  // namespace cstr::dds
