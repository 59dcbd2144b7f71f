#include "admission.hpp"

namespace cstr::hmi {

bool ConnectionBudget::openConnection(const std::string& address) {
  const std::lock_guard<std::mutex> lock(mutex_);
  auto& n = by_address_[address];
  if (n >= limits_.connections_per_address || connections_ >= limits_.connections_total) {
    if (n == 0) by_address_.erase(address);
    return false;
  }
  ++n;
  ++connections_;
  return true;
}

void ConnectionBudget::closeConnection(const std::string& address) {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto it = by_address_.find(address);
  if (it == by_address_.end()) return;
  if (--it->second == 0) by_address_.erase(it);
  --connections_;
}

std::optional<ConnectionBudget::Refusal> ConnectionBudget::openStream(const std::string& user) {
  const std::lock_guard<std::mutex> lock(mutex_);
  auto& n = by_user_[user];
  if (n >= limits_.streams_per_user) {
    return Refusal{429, "user '" + user + "' has " + std::to_string(n) + " live views open; allowed: at most " +
                            std::to_string(limits_.streams_per_user) + " per user (close one)"};
  }
  if (streams_ >= limits_.streams_total) {
    if (n == 0) by_user_.erase(user);
    return Refusal{503, "the server has " + std::to_string(streams_) + " live views open; allowed: at most " +
                            std::to_string(limits_.streams_total) + " in total (try again later)"};
  }
  ++n;
  ++streams_;
  return std::nullopt;
}

void ConnectionBudget::closeStream(const std::string& user) {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto it = by_user_.find(user);
  if (it == by_user_.end()) return;
  if (--it->second == 0) by_user_.erase(it);
  --streams_;
}

std::size_t ConnectionBudget::connections() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return connections_;
}

std::size_t ConnectionBudget::streams() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return streams_;
}

void LoginThrottle::expire(std::deque<Clock::time_point>& tries, Clock::time_point now) const {
  while (!tries.empty() && now - tries.front() >= limits_.failed_login_window) tries.pop_front();
}

std::optional<std::chrono::seconds> LoginThrottle::blocked(const std::string& address, Clock::time_point now) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  const auto it = failures_.find(address);
  if (it == failures_.end()) return std::nullopt;
  expire(it->second, now);
  if (it->second.size() < limits_.failed_logins) {
    if (it->second.empty()) failures_.erase(it);
    return std::nullopt;
  }
  // Free again when the oldest failure of the window leaves it (rounded up to whole seconds).
  const auto wait = limits_.failed_login_window - (now - it->second.front());
  return std::chrono::ceil<std::chrono::seconds>(wait);
}

bool LoginThrottle::failed(const std::string& address, Clock::time_point now) {
  const std::lock_guard<std::mutex> lock(mutex_);
  auto& tries = failures_[address];
  expire(tries, now);
  if (tries.size() >= limits_.failed_logins) return false;  // already blocked: not counted again
  tries.push_back(now);
  return tries.size() == limits_.failed_logins;
}

}  // namespace cstr::hmi
