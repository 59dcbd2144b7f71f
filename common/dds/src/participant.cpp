#include "cstr/dds/participant.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <filesystem>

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

Participant::Participant(const ParticipantOptions& options) : options_(options) {
  options_.validate();
  loadQosProfiles(options_.qos_file);
  auto* factory = DomainParticipantFactory::get_instance();
  eprosima::fastdds::dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile("cstr_participant", qos) != ReturnCode_t::RETCODE_OK)
    qos = factory->get_default_participant_qos();
  qos.name(options_.name);
  if (!options_.security_dir.empty()) addSecurity(qos, options_.security_dir, options_.name);
  participant_ = factory->create_participant(static_cast<uint32_t>(options_.domain), qos);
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

}  // namespace cstr::dds
