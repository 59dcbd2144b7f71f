#include "cstr/dds/endpoint.hpp"

namespace cstr::dds {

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
