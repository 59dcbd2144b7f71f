#include "client.hpp"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdlib>

namespace cstr::cli {

namespace {
std::string hostName() {
  std::array<char, 256> buf{};
  if (gethostname(buf.data(), buf.size() - 1) != 0) return "host";
  return buf.data();
}
// The operator's login, so that an acknowledgement in the audit trail names a person.
std::string userName() {
  std::array<char, 256> buf{};
  if (getlogin_r(buf.data(), buf.size() - 1) == 0 && buf[0] != 0) return buf.data();
  const char* u = std::getenv("USER");
  return u != nullptr && *u != 0 ? std::string(u).substr(0, 32) : "unknown";
}
}  // namespace

SupervisorClient::SupervisorClient(const dds::ParticipantOptions& options, std::string loop)
    : SupervisorClient(options, std::move(loop), "cstrctl") {}

SupervisorClient::SupervisorClient(const dds::ParticipantOptions& options, std::string loop, const std::string& program)
    : loop_(std::move(loop)),
      client_id_(userName() + "@" + hostName() + "/" + program + "-" + std::to_string(getpid())) {
  participant_ = std::make_unique<dds::Participant>(options);
  requests_ = std::make_unique<dds::Writer<cstr::msg::Request, cstr::msg::RequestPubSubType>>(
      *participant_, dds::topic::kRequest, "request_writer");
  replies_ = std::make_unique<dds::Reader<cstr::msg::Reply, cstr::msg::ReplyPubSubType>>(
      *participant_, dds::topic::kReply, "request_reader", &wakeup_);
}

SupervisorClient::~SupervisorClient() = default;

bool SupervisorClient::connect(std::chrono::steady_clock::time_point until) {
  while (requests_->status().matched.load() < 1 || replies_->status().matched.load() < 1) {
    if (std::chrono::steady_clock::now() >= until) return false;
    wakeup_.waitUntil(std::min(until, std::chrono::steady_clock::now() + std::chrono::milliseconds(5)));
  }
  return true;
}

std::optional<cstr::msg::Reply> SupervisorClient::call(const cstr::msg::RequestArgs& args,
                                                       std::chrono::milliseconds timeout,
                                                       std::chrono::steady_clock::time_point until) {
  return call(loop_, client_id_, args, timeout, until);
}

std::optional<cstr::msg::Reply> SupervisorClient::call(const std::string& loop, const std::string& client_id,
                                                       const cstr::msg::RequestArgs& args,
                                                       std::chrono::milliseconds timeout,
                                                       std::chrono::steady_clock::time_point until) {
  cstr::msg::Request request;
  request.loop_id(loop);
  request.client_id(client_id);
  // Wall microseconds: unique for this client id even if the pid is reused later.
  request.request_id(static_cast<uint64_t>(dds::wallNowNs() / 1000));
  request.timeout_ms(static_cast<uint32_t>(std::clamp<int64_t>(timeout.count(), 0, requests::kMaxTimeoutMs)));
  request.args(args);
  const auto repeat = std::chrono::seconds(1);
  auto next_send = std::chrono::steady_clock::now();
  cstr::msg::Reply reply;
  while (true) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= next_send) {
      requests_->write(request);
      next_send = now + repeat;
    }
    while (replies_->take(reply))
      if (reply.client_id() == client_id && reply.request_id() == request.request_id() && reply.loop_id() == loop)
        return reply;
    if (now >= until) return std::nullopt;
    wakeup_.waitUntil(std::min(until, next_send));
  }
}

}  // namespace cstr::cli
