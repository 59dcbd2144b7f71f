#pragma once
// The client side of the request/reply protocol with cstr-supervisor (cstrctl and cstr-hmi).
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cstr/dds/endpoint.hpp"
#include "cstr/dds/requests.hpp"
#include "cstr/dds/topics.hpp"

namespace cstr::cli {

/// DDS Security's access control refused us the request writer: the certificate may not ask
/// (a viewer's). Not an internal error: cstrctl exits 1, as for a refused request.
class NotPermitted : public dds::DdsError {
 public:
  using dds::DdsError::DdsError;
};

class SupervisorClient {
 public:
  /// `program` is the last part of the client id (host/program-pid), which only tells our replies
  /// from others'. Who asks is the request's typed identity: the tool is the participant's name
  /// (options.name), under DDS Security the CN of its certificate (which the supervisor checks);
  /// the user is the name of our uid until user() says otherwise. Throws NotPermitted naming the
  /// permissions document when its grant does not allow writing requests (a viewer's).
  SupervisorClient(const dds::ParticipantOptions& options, std::string loop, const std::string& program = "cstrctl");
  ~SupervisorClient();
  SupervisorClient(const SupervisorClient&) = delete;
  SupervisorClient& operator=(const SupervisorClient&) = delete;

  /// Waits until a supervisor's request reader and reply writer are both matched. Under DDS
  /// Security, a participant whose endpoints are still unmatched half the time given (2 to 5 s)
  /// after it authenticated a peer is made anew (participant() changes).
  bool connect(std::chrono::steady_clock::time_point until);
  static constexpr std::chrono::seconds kRejoinMin{2};
  static constexpr std::chrono::seconds kRejoinAfter{5};
  /// How often connect() made its participant anew.
  [[nodiscard]] int rejoins() const noexcept { return rejoins_; }
  /// What connect() waited for, for the message of one that gave up: "0 request readers and 1
  /// reply writer matched; authenticated: hybrid, pid, plant" (the peers only under DDS Security).
  [[nodiscard]] std::string connectionState() const;

  /// Sends the request (its arguments built with cstr/dds/requests.hpp; `timeout` is how long the
  /// supervisor may wait for the plant, 0 for its default) and waits for the reply carrying our
  /// client_id and request_id; nullopt if none came before `until`. The request is repeated every
  /// second (same id, answered once by the supervisor): a reply written before the supervisor
  /// matched our reader is lost.
  std::optional<cstr::msg::Reply> call(const cstr::msg::RequestArgs& args, std::chrono::milliseconds timeout,
                                       std::chrono::steady_clock::time_point until);
  /// The same for another loop, on behalf of `user` (cstr-hmi's logged-in operator: the HMI
  /// vouches for the user it names). Not for concurrent use: callers serialise calls.
  std::optional<cstr::msg::Reply> call(const std::string& loop, const std::string& user,
                                       const cstr::msg::RequestArgs& args, std::chrono::milliseconds timeout,
                                       std::chrono::steady_clock::time_point until);

  /// The loops the supervisors on our domain serve, from their durable ActiveController samples
  /// (at most `wait` to receive them): what a request for an unknown loop is told.
  [[nodiscard]] std::vector<std::string> servedLoops(std::chrono::milliseconds wait);

  /// The person our own requests name (cstrctl --user); checked: 1..32 characters of [A-Za-z0-9_.-].
  void user(const std::string& name);
  [[nodiscard]] const std::string& user() const noexcept { return user_; }
  [[nodiscard]] const std::string& tool() const noexcept { return tool_; }
  [[nodiscard]] const std::string& clientId() const noexcept { return client_id_; }
  [[nodiscard]] const std::string& loop() const noexcept { return loop_; }
  /// For readers of our own (cstrctl watch takes the plant's measurements directly).
  [[nodiscard]] dds::Participant& participant() noexcept { return *participant_; }

 private:
  void openEndpoints();

  int rejoins_ = 0;
  std::string loop_;
  std::string client_id_;
  std::string tool_;
  std::string user_;
  dds::Wakeup wakeup_;
  std::unique_ptr<dds::Participant> participant_;
  std::unique_ptr<dds::Writer<cstr::msg::Request>> requests_;
  std::unique_ptr<dds::Reader<cstr::msg::Reply>> replies_;
};

}  // namespace cstr::cli
