#pragma once
// cstr-hmi's DDS side: the plant's measurements into a trend per loop, the supervisor's status,
// alarms and events polled over request/reply, and operator actions sent the same way. Each
// action names its operator in the request's identity, as the user this HMI logged in (the HMI
// vouches for it, under its own certificate); the supervisor records it in its events, which is
// what the page's event log shows. The HMI writes no events itself: its permissions allow it
// to write requests and nothing else (deploy/security/permissions/hmi.xml).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api.hpp"
#include "client.hpp"
#include "trend.hpp"

namespace cstr::hmi {

struct ServiceConfig {
  std::vector<std::string> loops{"R1"};
  std::chrono::milliseconds poll_period{500};
  std::chrono::milliseconds request_timeout{5000};  // how long an action may take in the plant
};

/// What the HTTP side shows: an HTTP status and a JSON document.
struct Result {
  int status = 200;
  nlohmann::json body;
};

class HmiService {
 public:
  HmiService(const dds::ParticipantOptions& options, ServiceConfig config);
  ~HmiService();
  HmiService(const HmiService&) = delete;
  HmiService& operator=(const HmiService&) = delete;

  /// {"loops": [{"id", "plant_seen", "supervisor_seen"}]}.
  [[nodiscard]] nlohmann::json loops() const;
  /// The newest reply body of the supervisor's status (cstrctl status --json's body), alarms or
  /// events for `loop`, with how old it is; 503 if the supervisor never answered.
  [[nodiscard]] Result cached(const std::string& loop, const std::string& what) const;
  [[nodiscard]] nlohmann::json trend(const std::string& loop, double seconds) const;
  /// Waits up to `timeout` for samples after `after`; nullopt if none came. `generation` is the
  /// trend's restart count the caller last saw (a new one sends the whole window again).
  [[nodiscard]] std::optional<nlohmann::json> live(const std::string& loop, uint64_t& after, uint64_t& generation,
                                                   std::chrono::milliseconds timeout) const;
  /// Sends the operator's request to the supervisor on behalf of `user` and waits for its answer;
  /// the supervisor's events record who asked and what came of it.
  Result act(const std::string& loop, const User& user, RouteKind kind, const SupervisorRequest& request);

  /// A security event of the HTTP side (failed logins throttled): logged, and sent to every
  /// loop's supervisor as a notice, which records it as its warning event naming the address.
  /// Waits for the supervisors: call it off the threads that serve connections.
  void securityEvent(const std::string& text);

  void stop();

 private:
  void ingest();
  void poll();
  std::optional<cstr::msg::Reply> call(const std::string& loop, const std::string& user,
                                       const cstr::msg::RequestArgs& args, std::chrono::milliseconds timeout);

  ServiceConfig config_;
  cli::SupervisorClient client_;
  std::mutex client_mutex_;  // the client matches one reply at a time
  dds::Wakeup wakeup_;
  dds::Reader<cstr::msg::Measurement> measurements_;

  struct Cached {
    nlohmann::json body;
    std::chrono::steady_clock::time_point at{};
    std::string problem = "no answer from the supervisor yet";
  };
  mutable std::mutex mutex_;
  mutable std::condition_variable fresh_;
  std::map<std::string, Trend> trends_;
  std::map<std::string, std::map<std::string, Cached>> cache_;  // loop -> status|alarms|events

  std::atomic<bool> stop_{false};
  std::thread ingest_thread_;
  std::thread poll_thread_;
};

}  // namespace cstr::hmi
