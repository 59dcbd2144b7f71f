// Fast DDS XML profiles, loaded as the services load --qos FILE (loadQosProfiles), then every
// profile the services ask for is resolved. Properties: a bad file is refused with ParameterError
// and nothing else, and resolving the profiles of an accepted one does not crash.
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "cstr/dds/participant.hpp"
#include "cstr/validation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using eprosima::fastrtps::xmlparser::XMLProfileManager;
  // Fast DDS logs every parse error: silence, or the fuzzer spends its time printing.
  static const bool quiet = [] {
    eprosima::fastdds::dds::Log::ClearConsumers();
    return true;
  }();
  (void)quiet;
  // loadQosProfiles skips a file it loaded last: a new name every time.
  static unsigned n = 0;
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("cstr-fuzz-qos-" + std::to_string(getpid()) + "-" + std::to_string(n++) + ".xml"))
                               .string();
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  bool loaded = false;
  try {
    cstr::dds::loadQosProfiles(path);
    loaded = true;
  } catch (const cstr::ParameterError&) {
  }
  if (loaded) {
    eprosima::fastdds::dds::DomainParticipantQos pq;
    (void)eprosima::fastdds::dds::DomainParticipantFactory::get_instance()->get_participant_qos_from_profile(
        "cstr_participant", pq);
    for (const char* w :
         {"measurement_writer", "command_writer", "state_writer", "status_writer", "event_writer", "request_writer"}) {
      eprosima::fastrtps::PublisherAttributes a;
      (void)XMLProfileManager::fillPublisherAttributes(w, a, false);
    }
    for (const char* r :
         {"measurement_reader", "command_reader", "state_reader", "status_reader", "event_reader", "request_reader",
          "historian_volatile_reader", "historian_state_reader", "historian_command_reader"}) {
      eprosima::fastrtps::SubscriberAttributes a;
      (void)XMLProfileManager::fillSubscriberAttributes(r, a, false);
    }
  }
  // Forget every profile: the next input starts from nothing, as a new process would.
  XMLProfileManager::DeleteInstance();
  std::filesystem::remove(path);
  return 0;
}
