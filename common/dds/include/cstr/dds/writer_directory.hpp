#pragma once
// Who the remote writers of a topic are, as discovery reports them: their ownership strength and,
// with DDS Security on, the subject of the certificate their participant authenticated with.
// A sample says what its writer claims (a controller_id); this says who wrote it, so the plant
// can refuse a writer stronger than its epoch allows or speaking as another (docs/reliability.md,
// "Insiders"). Filled on Fast DDS's discovery thread, read on the service's loop thread.
#include <array>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace cstr::dds {

using WriterGuid = std::array<uint8_t, 16>;  // RTPS GUID: 12-byte participant prefix + entity id

struct WriterIdentity {
  std::optional<int32_t> strength;     // empty: never discovered (or gone)
  std::optional<std::string> subject;  // the certificate's CN; empty without security
};

class WriterDirectory {
 public:
  /// Only writers of watched topics are kept (a domain may hold thousands of writers).
  void watch(const std::string& topic);
  [[nodiscard]] WriterIdentity lookup(const WriterGuid& writer) const;
  /// The certificate CNs of the participants that authenticated with us (sorted; empty without
  /// security): what a client that found no peer can tell its operator.
  [[nodiscard]] std::vector<std::string> authenticatedPeers() const;

  // Called by the participant's discovery listener.
  void writerDiscovered(const std::string& topic, const WriterGuid& writer, int32_t strength);
  void writerRemoved(const WriterGuid& writer);
  void participantAuthenticated(const std::array<uint8_t, 12>& prefix, std::string subject_cn);
  void participantRemoved(const std::array<uint8_t, 12>& prefix);

  /// "01.0f.a3...|0.0.1.3": the GUID as Fast DDS tools print it, for alarms.
  static std::string text(const WriterGuid& writer);
  /// The CN of an X509_NAME_oneline subject ("/O=CSTR control/OU=controller/CN=pid" -> "pid").
  static std::string commonName(const std::string& oneline_subject);

  /// Bounds: a participant inventing writers or participants cannot grow the tables for ever.
  static constexpr std::size_t kMaxWriters = 4096;
  static constexpr std::size_t kMaxParticipants = 1024;

 private:
  mutable std::mutex mutex_;
  std::set<std::string> topics_;
  std::map<WriterGuid, int32_t> strengths_;
  std::map<std::array<uint8_t, 12>, std::string> subjects_;
};

}  // namespace cstr::dds
