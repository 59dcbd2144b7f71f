#include "client.hpp"

#include <pwd.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <optional>
#include <set>

#include "cstr/dds/certificate.hpp"
#include "cstr/request_identity.hpp"

namespace cstr::cli {

namespace {
std::string hostName() {
  std::array<char, 256> buf{};
  if (gethostname(buf.data(), buf.size() - 1) != 0) return "host";
  return buf.data();
}
// The account this process runs as (its uid, not $USER or the terminal's login, which a caller
// sets at will), so that a request in the audit trail names a person. A name outside the user
// name rule (rare, but POSIX allows more) is recorded by its uid.
std::string accountName() {
  std::array<char, 1024> buf{};
  passwd pw{};
  passwd* found = nullptr;
  if (getpwuid_r(getuid(), &pw, buf.data(), buf.size(), &found) == 0 && found != nullptr &&
      validUserName(found->pw_name))
    return found->pw_name;
  return "uid-" + std::to_string(getuid());
}
}  // namespace

SupervisorClient::SupervisorClient(const dds::ParticipantOptions& options, std::string loop, const std::string& program)
    : loop_(std::move(loop)),
      client_id_(hostName() + "/" + program + "-" + std::to_string(getpid())),
      user_(accountName()) {
  participant_ = std::make_unique<dds::Participant>(options);  // checks the security files first
  // Under DDS Security the tool is who our certificate says we are: that is what the supervisor
  // checks it against, and what it records.
  tool_ = options.security_dir.empty() ? options.name : dds::certificateCommonName(options.security_dir, options.name);
  openEndpoints();
}

void SupervisorClient::openEndpoints() {
  const auto& options = participant_->options();
  try {
    requests_ =
        std::make_unique<dds::Writer<cstr::msg::Request>>(*participant_, dds::topic::kRequest, "request_writer");
  } catch (const dds::DdsError& e) {
    if (options.security_dir.empty()) throw;
    // DDS Security's access control refused the writer: say whose permissions, not only the call.
    throw NotPermitted(std::string(e.what()) + ": the permissions of '" + options.name + "' (" + options.security_dir +
                       "/" + options.name + "_permissions.smime) do not allow writing requests (topic " +
                       dds::topic::kRequest + "); a viewer's certificate may only read");
  }
  replies_ =
      std::make_unique<dds::Reader<cstr::msg::Reply>>(*participant_, dds::topic::kReply, "request_reader", &wakeup_);
}

SupervisorClient::~SupervisorClient() = default;

bool SupervisorClient::connect(std::chrono::steady_clock::time_point until) {
  const bool secured = !participant_->options().security_dir.empty();
  auto opened = std::chrono::steady_clock::now();
  // Half the time given, within [kRejoinMin, kRejoinAfter]: a default 5 s call rejoins once.
  const auto rejoin_after = std::clamp(std::chrono::duration_cast<std::chrono::milliseconds>(until - opened) / 2,
                                       std::chrono::milliseconds(kRejoinMin), std::chrono::milliseconds(kRejoinAfter));
  while (requests_->status().matched.load() < 1 || replies_->status().matched.load() < 1) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= until) return false;
    // Fast DDS 2.9 under DDS Security now and then never completes the key exchange with a
    // peer it did authenticate (its "No key material yet" warning for ever; about 1 secured
    // client in 20 on a busy host, docs/reliability.md). New endpoints do not help; a new
    // participant authenticates, and exchanges its keys, afresh.
    if (secured && now - opened >= rejoin_after && !participant_->writers().authenticatedPeers().empty()) {
      const auto options = participant_->options();
      replies_.reset();
      requests_.reset();
      participant_.reset();
      participant_ = std::make_unique<dds::Participant>(options);
      openEndpoints();
      opened = now;
      ++rejoins_;
      continue;
    }
    wakeup_.waitUntil(std::min(until, now + std::chrono::milliseconds(5)));
  }
  return true;
}

std::string SupervisorClient::connectionState() const {
  const auto plural = [](int n, const char* what) { return std::to_string(n) + " " + what + (n == 1 ? "" : "s"); };
  std::string out = plural(requests_->status().matched.load(), "request reader") + " and " +
                    plural(replies_->status().matched.load(), "reply writer") + " matched";
  if (!participant_->options().security_dir.empty()) {
    const auto peers = participant_->writers().authenticatedPeers();
    std::string names;
    for (const auto& p : peers) names += (names.empty() ? "" : ", ") + p;
    out += "; authenticated: " + (names.empty() ? std::string("none") : names);
    if (rejoins_ > 0) out += "; joined anew " + plural(rejoins_, "time");
  }
  return out;
}

std::vector<std::string> SupervisorClient::servedLoops(std::chrono::milliseconds wait) {
  dds::Wakeup wake;
  dds::Reader<cstr::msg::ActiveController> epochs(*participant_, dds::topic::kActiveController, "state_reader", &wake);
  std::set<std::string> loops;
  const auto until = std::chrono::steady_clock::now() + wait;
  // Durable samples arrive right after the match; a little longer for a second supervisor's.
  std::optional<std::chrono::steady_clock::time_point> settle;
  while (std::chrono::steady_clock::now() < until && (!settle || std::chrono::steady_clock::now() < *settle)) {
    cstr::msg::ActiveController a;
    while (epochs.take(a)) loops.insert(a.loop_id());
    if (!settle && !loops.empty()) settle = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
    wake.waitUntil(std::min(until, std::chrono::steady_clock::now() + std::chrono::milliseconds(20)));
  }
  return {loops.begin(), loops.end()};
}

void SupervisorClient::user(const std::string& name) {
  requireUserName("--user", name);
  user_ = name;
}

std::optional<cstr::msg::Reply> SupervisorClient::call(const cstr::msg::RequestArgs& args,
                                                       std::chrono::milliseconds timeout,
                                                       std::chrono::steady_clock::time_point until) {
  return call(loop_, user_, args, timeout, until);
}

std::optional<cstr::msg::Reply> SupervisorClient::call(const std::string& loop, const std::string& user,
                                                       const cstr::msg::RequestArgs& args,
                                                       std::chrono::milliseconds timeout,
                                                       std::chrono::steady_clock::time_point until) {
  const std::string& client_id = client_id_;
  cstr::msg::Request request;
  request.loop_id(loop);
  request.client_id(client_id);
  request.requester().user(user);
  request.requester().tool(tool_);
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
