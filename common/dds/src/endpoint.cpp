#include "cstr/dds/endpoint.hpp"

namespace cstr::dds {
namespace {
namespace fdds = eprosima::fastdds::dds;

// What writers and readers share of EndpointQos.
template <class Qos>
void applyCommon(const EndpointQos& e, Qos& q) {
  if (e.deadline_s) q.deadline().period = toDuration(*e.deadline_s);
  if (e.lease_s) q.liveliness().lease_duration = toDuration(*e.lease_s);
  if (e.keep_last) {
    q.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    q.history().depth = *e.keep_last;
  }
  if (e.keep_all) q.history().kind = fdds::KEEP_ALL_HISTORY_QOS;
  if (e.limits) {
    q.resource_limits().max_samples = e.limits->max_samples;
    q.resource_limits().max_instances = e.limits->max_instances;
    q.resource_limits().max_samples_per_instance = e.limits->max_samples_per_instance;
    q.resource_limits().allocated_samples = e.limits->allocated_samples;
  }
}
}  // namespace

fdds::DataWriterQos writerQos(Participant& p, const std::string& profile, const EndpointQos& edit) {
  fdds::DataWriterQos q;
  if (p.publisher()->get_datawriter_qos_from_profile(profile, q) != ReturnCode_t::RETCODE_OK)
    throw ParameterError("qos file: no data_writer profile '" + profile + "' in it");
  applyCommon(edit, q);
  if (edit.heartbeat_s) q.reliable_writer_qos().times.heartbeatPeriod = toDuration(*edit.heartbeat_s);
  if (edit.strength) q.ownership_strength().value = *edit.strength;
  return q;
}

fdds::DataReaderQos readerQos(Participant& p, const std::string& profile, const EndpointQos& edit) {
  fdds::DataReaderQos q;
  if (p.subscriber()->get_datareader_qos_from_profile(profile, q) != ReturnCode_t::RETCODE_OK)
    throw ParameterError("qos file: no data_reader profile '" + profile + "' in it");
  applyCommon(edit, q);
  return q;
}

WriterGuid toWriterGuid(const eprosima::fastrtps::rtps::GUID_t& guid) noexcept {
  WriterGuid out{};
  std::memcpy(out.data(), guid.guidPrefix.value, 12);
  std::memcpy(out.data() + 12, guid.entityId.value, 4);
  return out;
}

void toSampleMeta(const eprosima::fastdds::dds::SampleInfo& info, SampleMeta& meta) noexcept {
  namespace fdds = eprosima::fastdds::dds;
  meta.writer = toWriterGuid(info.sample_identity.writer_guid());
  meta.writer_seq = static_cast<uint64_t>(info.sample_identity.sequence_number().to64long());
  meta.source_ns = info.source_timestamp.to_ns();
  meta.reception_ns = info.reception_timestamp.to_ns();
  std::memcpy(meta.instance.data(), info.instance_handle.value, meta.instance.size());
  meta.instance_state = info.instance_state == fdds::ALIVE_INSTANCE_STATE                ? InstanceState::Alive
                        : info.instance_state == fdds::NOT_ALIVE_DISPOSED_INSTANCE_STATE ? InstanceState::Disposed
                                                                                         : InstanceState::NoWriters;
  meta.first_read = info.sample_state == fdds::NOT_READ_SAMPLE_STATE;
}

}  // namespace cstr::dds
