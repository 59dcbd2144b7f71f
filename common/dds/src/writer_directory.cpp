#include "cstr/dds/writer_directory.hpp"

#include <algorithm>
#include <cstdio>

namespace cstr::dds {

void WriterDirectory::watch(const std::string& topic) {
  std::lock_guard<std::mutex> lock(mutex_);
  topics_.insert(topic);
}

WriterIdentity WriterDirectory::lookup(const WriterGuid& writer) const {
  std::lock_guard<std::mutex> lock(mutex_);
  WriterIdentity id;
  if (auto it = strengths_.find(writer); it != strengths_.end()) id.strength = it->second;
  std::array<uint8_t, 12> prefix{};
  std::copy_n(writer.begin(), prefix.size(), prefix.begin());
  if (auto it = subjects_.find(prefix); it != subjects_.end()) id.subject = it->second;
  return id;
}

void WriterDirectory::writerDiscovered(const std::string& topic, const WriterGuid& writer, int32_t strength) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (topics_.count(topic) == 0) return;
  if (strengths_.size() >= kMaxWriters && strengths_.count(writer) == 0) return;  // unknown = refused
  strengths_[writer] = strength;
}

void WriterDirectory::writerRemoved(const WriterGuid& writer) {
  std::lock_guard<std::mutex> lock(mutex_);
  strengths_.erase(writer);
}

void WriterDirectory::participantAuthenticated(const std::array<uint8_t, 12>& prefix, std::string subject_cn) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (subjects_.size() >= kMaxParticipants && subjects_.count(prefix) == 0) return;
  subjects_[prefix] = std::move(subject_cn);
}

std::vector<std::string> WriterDirectory::authenticatedPeers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<std::string> out;
  for (const auto& [prefix, cn] : subjects_) out.push_back(cn);
  std::sort(out.begin(), out.end());
  return out;
}

void WriterDirectory::participantRemoved(const std::array<uint8_t, 12>& prefix) {
  std::lock_guard<std::mutex> lock(mutex_);
  subjects_.erase(prefix);
  // Its writers go with it (Fast DDS reports no REMOVED_WRITER for a participant that dropped).
  for (auto it = strengths_.begin(); it != strengths_.end();)
    it = std::equal(prefix.begin(), prefix.end(), it->first.begin()) ? strengths_.erase(it) : std::next(it);
}

std::string WriterDirectory::text(const WriterGuid& writer) {
  std::string out;
  char byte[4];
  for (std::size_t i = 0; i < writer.size(); ++i) {
    std::snprintf(byte, sizeof byte, "%02x", writer[i]);
    out += byte;
    if (i == 11) out += '|';
    else if (i + 1 < writer.size()) out += '.';
  }
  return out;
}

std::string WriterDirectory::commonName(const std::string& subject) {
  const auto at = subject.rfind("/CN=");
  if (at == std::string::npos) return subject.rfind("CN=", 0) == 0 ? subject.substr(3) : "";
  const auto begin = at + 4;
  const auto end = subject.find('/', begin);
  return subject.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
}

}  // namespace cstr::dds
