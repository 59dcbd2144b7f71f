#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>
#include <filesystem>
#include <mutex>

#include "cstr/dds/data_dir.hpp"
#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/participant.hpp"
#include "cstr/validation.hpp"

namespace cstr::dds {

eprosima::fastrtps::Duration_t toDuration(double seconds) {
  if (seconds == EndpointQos::kForever) return eprosima::fastrtps::c_TimeInfinite;
  const auto sec = static_cast<int32_t>(seconds);
  const auto nsec = static_cast<uint32_t>((seconds - sec) * 1e9);
  return {sec, nsec};
}

std::filesystem::path dataDir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return (exe.parent_path() / ".." / "share" / "cstr").lexically_normal();
}

void quietDdsLog() {
  using eprosima::fastdds::dds::Log;
  Log::ClearConsumers();
  Log::RegisterConsumer(std::make_unique<eprosima::fastdds::dds::StdoutErrConsumer>());
  Log::SetVerbosity(Log::Kind::Error);
}

std::string loadQosProfiles(const std::string& qos_file) {
  static std::mutex mutex;
  static std::string loaded;
  std::lock_guard<std::mutex> lock(mutex);
  std::string file = qos_file;
  if (file.empty()) {
    if (const char* env = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE"); env && *env) file = env;
    else file = (dataDir() / "qos" / "cstr_qos.xml").string();
  }
  if (file == loaded) return loaded;
  if (!std::filesystem::is_regular_file(file))
    throw ParameterError("qos file = '" + file + "' does not exist or is not a file");
  // Fast DDS reads the whole file into memory and builds a DOM of it: refuse what no profiles file
  // needs (ours is ~10 kB) before a hostile or mistaken file can exhaust memory.
  constexpr std::uintmax_t kMaxQosFileBytes = 1u << 20;
  if (const auto size = std::filesystem::file_size(file); size > kMaxQosFileBytes)
    throw ParameterError("qos file = '" + file + "' is " + std::to_string(size) + " bytes; allowed: at most 1 MiB");
  if (eprosima::fastdds::dds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(file) !=
      ReturnCode_t::RETCODE_OK)
    throw ParameterError("qos file = '" + file + "' is not a valid Fast DDS XML profiles file");
  loaded = file;
  return loaded;
}

}  // namespace cstr::dds
