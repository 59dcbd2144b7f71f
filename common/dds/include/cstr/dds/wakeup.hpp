#pragma once
// Listeners run on Fast DDS threads; they only signal this, and the service's own loop thread
// does the work (no entity creation or deletion inside callbacks).
#include <chrono>
#include <condition_variable>
#include <mutex>

namespace cstr::dds {

class Wakeup {
 public:
  void notify() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      pending_ = true;
    }
    cv_.notify_one();
  }
  /// Returns true if notified before `until`; clears the notification.
  template <class Clock, class Duration>
  bool waitUntil(const std::chrono::time_point<Clock, Duration>& until) {
    std::unique_lock<std::mutex> lock(mutex_);
    const bool woken = cv_.wait_until(lock, until, [this] { return pending_; });
    pending_ = false;
    return woken;
  }
  template <class Rep, class Period>
  bool waitFor(const std::chrono::duration<Rep, Period>& d) {
    return waitUntil(std::chrono::steady_clock::now() + d);
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool pending_ = false;
};

}  // namespace cstr::dds
