#include "hmi_service.hpp"

#include <spdlog/spdlog.h>

namespace cstr::hmi {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

HmiService::HmiService(const dds::ParticipantOptions& options, ServiceConfig config)
    : config_(std::move(config)),
      client_(options, config_.loops.front(), "cstr-hmi"),
      measurements_(client_.participant(), dds::topic::kMeasurement, "measurement_reader", &wakeup_) {
  for (const auto& l : config_.loops) trends_.emplace(l, Trend());
  ingest_thread_ = std::thread([this] { ingest(); });
  poll_thread_ = std::thread([this] { poll(); });
}

HmiService::~HmiService() { stop(); }

void HmiService::stop() {
  if (stop_.exchange(true)) return;
  wakeup_.notify();
  fresh_.notify_all();
  if (ingest_thread_.joinable()) ingest_thread_.join();
  if (poll_thread_.joinable()) poll_thread_.join();
}

void HmiService::ingest() {
  cstr::msg::Measurement m;
  while (!stop_.load()) {
    bool any = false;
    while (measurements_.take(m)) {
      const std::lock_guard<std::mutex> lock(mutex_);
      auto it = trends_.find(m.loop_id());
      if (it == trends_.end()) continue;  // a loop this HMI does not show
      it->second.add({m.seq(), m.wall_time_ns(), m.model_time(), m.c_a(), m.c_b(), m.c_af(), m.setpoint(),
                      m.u_applied(), static_cast<int>(m.mode()), m.applied_controller()});
      any = true;
    }
    if (any) fresh_.notify_all();
    wakeup_.waitFor(std::chrono::milliseconds(100));
  }
}

std::optional<cstr::msg::Reply> HmiService::call(const std::string& loop, const std::string& user,
                                                 const cstr::msg::RequestArgs& args,
                                                 std::chrono::milliseconds timeout) {
  const std::lock_guard<std::mutex> lock(client_mutex_);
  // One second past the supervisor's own deadline, so its timeout answer arrives first (as cstrctl).
  return client_.call(loop, user, args, timeout, Clock::now() + timeout + std::chrono::seconds(1));
}

void HmiService::poll() {
  // The HMI's own polls name the account it runs as: no operator asked for them.
  const std::string self = client_.user();
  const std::vector<std::pair<std::string, cstr::msg::RequestArgs>> queries{
      {"status", requests::status()}, {"alarms", requests::alarms()}, {"events", requests::events(300)}};
  // The event list is the supervisor's largest answer: asked for every other round only, so the
  // supervisor (at a real-time priority) builds it once a second.
  for (uint64_t round = 0; !stop_.load(); ++round) {
    const auto started = Clock::now();
    for (const auto& loop : config_.loops)
      for (const auto& [what, args] : queries) {
        if (stop_.load()) return;
        if (what == "events" && round % 2 == 1) continue;
        const auto reply = call(loop, self, args, std::chrono::milliseconds(1000));
        const std::lock_guard<std::mutex> lock(mutex_);
        auto& c = cache_[loop][what];
        if (reply && reply->ok()) {
          auto body = json::parse(reply->body_json(), nullptr, false);
          c.body = body.is_discarded() ? json() : std::move(body);
          c.at = Clock::now();
          c.problem.clear();
        } else {
          // The last answer stays, marked stale: an operator still wants to see it.
          c.problem = reply ? "refused: " + reply->message() : "the supervisor did not answer within 2 s";
        }
      }
    std::unique_lock<std::mutex> lock(mutex_);
    fresh_.wait_until(lock, started + config_.poll_period, [this] { return stop_.load(); });
  }
}

json HmiService::loops() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  json list = json::array();
  for (const auto& l : config_.loops) {
    const auto c = cache_.find(l);
    const bool answered = c != cache_.end() && c->second.count("status") != 0 && c->second.at("status").problem.empty();
    list.push_back({{"id", l}, {"plant_seen", trends_.at(l).size() > 0}, {"supervisor_answers", answered}});
  }
  return {{"loops", list}};
}

Result HmiService::cached(const std::string& loop, const std::string& what) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto l = cache_.find(loop);
  const auto c = l == cache_.end() ? nullptr : &l->second;
  if (c == nullptr || c->count(what) == 0 || c->at(what).body.is_null())
    return {
        503,
        {{"ok", false}, {"status", 503}, {"error", "no " + what + " from the supervisor of loop " + loop + " yet"}}};
  const auto& e = c->at(what);
  json body = e.body;
  // The supervisor's body as it is, plus how fresh it is (the page greys out a stale view).
  body["hmi"] = {{"age_ms", std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - e.at).count()},
                 {"problem", e.problem.empty() ? json() : json(e.problem)}};
  return {200, body};
}

json HmiService::trend(const std::string& loop, double seconds) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto& t = trends_.at(loop);
  json body = t.window(seconds);
  body["generation"] = t.generation();
  body["loop"] = loop;
  return body;
}

std::optional<json> HmiService::live(const std::string& loop, uint64_t& after, uint64_t& generation,
                                     std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(mutex_);
  const auto& t = trends_.at(loop);
  if (after == 0) after = t.newestSeq();
  const bool ready = fresh_.wait_for(
      lock, timeout, [&] { return stop_.load() || t.generation() != generation || t.newestSeq() > after; });
  if (!ready || stop_.load()) return std::nullopt;
  json body;
  if (t.generation() != generation) {
    generation = t.generation();
    body = t.window(kMaxTrendSeconds);
    body["restart"] = true;
    after = t.newestSeq();
  } else {
    body = t.after(after, &after);
  }
  body["generation"] = generation;
  return body;
}

Result HmiService::act(const std::string& loop, const User& user, RouteKind kind, const SupervisorRequest& request) {
  // The request names the operator we logged in, so the supervisor's own events say who asked.
  const auto reply = call(loop, user.name, request.args, config_.request_timeout);
  int status = 504;
  json body;
  std::string outcome;
  if (!reply) {
    outcome = "no reply from the supervisor of loop " + loop;
    body = {{"ok", false}, {"status", status}, {"error", outcome}};
  } else {
    status = Api::statusFor(kind, reply->code());
    outcome = reply->message();
    auto detail = json::parse(reply->body_json(), nullptr, false);
    body = {{"ok", reply->ok()},
            {"status", status},
            {"message", reply->message()},
            {"body", detail.is_discarded() ? json() : detail}};
    // The supervisor's reason verbatim: that is what the operator must read.
    if (!reply->ok()) body["error"] = reply->message();
  }
  // Done or refused, the supervisor recorded it (naming the user), and only it could: this HMI
  // may write requests, not events. What the supervisor never heard of is only in our log.
  if (!reply) spdlog::warn("operator '{}': {}: {}", user.name, request.summary, outcome);
  return {status, body};
}

void HmiService::securityEvent(const std::string& text) {
  spdlog::warn("{}", text);
  // The supervisor records it as its event (this HMI may write requests, not events).
  for (const auto& loop : config_.loops)
    if (!call(loop, client_.user(), requests::notice("hmi.login_throttled", text), std::chrono::milliseconds(2000)))
      spdlog::warn("[{}] the supervisor did not confirm the notice: it is only in this log", loop);
}

}  // namespace cstr::hmi
