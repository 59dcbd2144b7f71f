#include "cstr/dds/participant.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/rtps/builtin/data/ParticipantProxyData.h>
#include <fastdds/rtps/builtin/data/WriterProxyData.h>
#include <fastdds/rtps/common/Token.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <climits>
#include <filesystem>
#include <mutex>
#include <set>

#include "cstr/identifiers.hpp"
#include "cstr/validation.hpp"

namespace cstr::dds {

using eprosima::fastdds::dds::DomainParticipantFactory;

void ParticipantOptions::validate() const {
  // Fast DDS maps domain ids to UDP ports (7400 + 250 * domain): 232 is the last that fits.
  requireInRange("domain", domain, 0, 232);
  if (!security_dir.empty() && !std::filesystem::is_directory(security_dir))
    throw ParameterError("security_dir = '" + security_dir + "' is not a directory");
}

namespace {
void addSecurity(eprosima::fastdds::dds::DomainParticipantQos& qos, const std::string& dir, const std::string& name) {
  auto file = [&](const std::string& f) {
    const auto path = std::filesystem::absolute(std::filesystem::path(dir) / f);
    if (!std::filesystem::exists(path)) throw ParameterError("security file missing: " + path.string());
    return "file://" + path.string();
  };
  auto& p = qos.properties().properties();
  p.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file("identity_ca.pem"));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(name + "_cert.pem"));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file(name + "_key.pem"));
  p.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file("permissions_ca.pem"));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file("governance.smime"));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file(name + "_permissions.smime"));
  p.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}
}  // namespace

/// Feeds the WriterDirectory from discovery. Fast DDS calls the discovery callbacks whatever the
/// status mask, so the mask stays empty: the entities' own listeners keep their statuses.
class Participant::DiscoveryListener final : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  explicit DiscoveryListener(WriterDirectory& writers) : writers_(writers) {}

  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    using Status = eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;
    std::array<uint8_t, 12> prefix{};
    std::copy_n(info.info.m_guid.guidPrefix.value, prefix.size(), prefix.begin());
    const std::string name = cstr::printable(info.info.m_participantName.to_string());
    if (info.status == Status::REMOVED_PARTICIPANT || info.status == Status::DROPPED_PARTICIPANT) {
      // Dropped: no announcement within its lease. A process that lives on is rediscovered at its
      // next announcement; one that is not again has stopped hearing us (or we it): say both.
      if (info.status == Status::DROPPED_PARTICIPANT) {
        spdlog::warn("dds: participant '{}' dropped: no announcement within its lease", name);
        std::lock_guard<std::mutex> l(mutex_);
        if (dropped_.size() >= kMaxDropped) dropped_.clear();  // killed peers never return: bounded
        dropped_.insert(prefix);
      }
      writers_.participantRemoved(prefix);
      return;
    }
    if (info.status == Status::DISCOVERED_PARTICIPANT) {
      std::lock_guard<std::mutex> l(mutex_);
      if (dropped_.erase(prefix) > 0) spdlog::info("dds: participant '{}' rediscovered after a drop", name);
    }
#if HAVE_SECURITY
    // With security on, Fast DDS reports a participant only once it authenticated, and its
    // PKI-DH plugin refused it unless the identity token's subject is its certificate's
    // (begin_handshake_reply); the token carries that subject as "dds.cert.sn".
    using eprosima::fastrtps::rtps::DataHolderHelper;
    if (const std::string* sn = DataHolderHelper::find_property_value(info.info.identity_token_, "dds.cert.sn"))
      writers_.participantAuthenticated(prefix, WriterDirectory::commonName(*sn));
#endif
  }

  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    WriterGuid guid{};
    const auto& g = info.info.guid();
    std::copy_n(g.guidPrefix.value, 12, guid.begin());
    std::copy_n(g.entityId.value, 4, guid.begin() + 12);
    if (info.status == eprosima::fastrtps::rtps::WriterDiscoveryInfo::REMOVED_WRITER) {
      writers_.writerRemoved(guid);
      return;
    }
    // The strength is unsigned on the wire: 4294967295 is the strongest, not -1.
    const uint32_t strength = info.info.m_qos.m_ownershipStrength.value;
    writers_.writerDiscovered(info.info.topicName().to_string(), guid,
                              static_cast<int32_t>(std::min<uint32_t>(strength, INT32_MAX)));
  }

 private:
  WriterDirectory& writers_;
  std::mutex mutex_;
  static constexpr std::size_t kMaxDropped = 1024;
  std::set<std::array<uint8_t, 12>> dropped_;  // prefixes dropped by lease and not yet seen again
};

Participant::Participant(const ParticipantOptions& options, const std::vector<std::string>& watched_writers)
    : options_(options) {
  options_.validate();
  loadQosProfiles(options_.qos_file);
  auto* factory = DomainParticipantFactory::get_instance();
  eprosima::fastdds::dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile("cstr_participant", qos) != ReturnCode_t::RETCODE_OK)
    qos = factory->get_default_participant_qos();
  qos.name(options_.name);
  if (!options_.security_dir.empty()) addSecurity(qos, options_.security_dir, options_.name);
  for (const auto& t : watched_writers) writers_.watch(t);  // before discovery starts
  listener_ = std::make_unique<DiscoveryListener>(writers_);
  participant_ = factory->create_participant(static_cast<uint32_t>(options_.domain), qos, listener_.get(),
                                             eprosima::fastdds::dds::StatusMask::none());
  if (participant_ == nullptr)
    throw DdsError("create_participant failed on domain " + std::to_string(options_.domain) +
                   (options_.security_dir.empty() ? "" : " (check the security files)"));
  publisher_ = participant_->create_publisher(eprosima::fastdds::dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(eprosima::fastdds::dds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher_ == nullptr || subscriber_ == nullptr) {
    participant_->delete_contained_entities();
    factory->delete_participant(participant_);
    throw DdsError("create_publisher/create_subscriber failed");
  }
}

Participant::~Participant() {
  if (participant_ == nullptr) return;
  // Writers and readers are owned (and deleted) by their RAII wrappers, which the service
  // destroys first; whatever is left goes here.
  participant_->delete_contained_entities();
  DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

void Participant::addPublisherPartition(const std::string& name) {
  eprosima::fastdds::dds::PublisherQos q = publisher_->get_qos();
  q.partition().push_back(name.c_str());
  if (publisher_->set_qos(q) != ReturnCode_t::RETCODE_OK)
    throw DdsError("could not set partition '" + name + "' on the publisher");
}

}  // namespace cstr::dds
