#pragma once
// The supervisor's requests from arrival to answer: which are repeats, which are in progress,
// which a newer one supersedes, what in the plant's sample or a controller's status completes
// one, and when one has waited too long. Pure: the supervisor carries out what the book says
// (replies, events); the book never formats a message.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace cstr {

/// A change the operator asked for, kept until the plant or the controller shows it.
struct PendingRequest {
  enum class Kind : uint8_t { Swap, Setpoint, Disturbance, Tune };
  using Clock = std::chrono::steady_clock;
  Kind kind = Kind::Swap;
  std::string loop;
  std::string client;
  std::string by;  // the checked identity, as the record shows it
  uint64_t request_id = 0;
  Clock::time_point started{};
  Clock::time_point deadline{};
  std::string controller;                                         // swap target / tuned controller
  uint32_t epoch = 0;                                             // swap epoch
  double value = 0.0;                                             // setpoint or C_Af
  uint64_t tune_id = 0;                                           // the tuning request forwarded
  double u_before = 0.0;                                          // swap: the input in force when asked
  std::vector<std::pair<std::string, double>> parameters_before;  // tune: as the controller reported them
};

/// An answer as it was sent, kept so that a repeat of the request gets the same one.
struct RequestAnswer {
  std::string loop;
  std::string client;
  uint64_t request_id = 0;
  int code = 0;  // the wire ReplyCode's value
  std::string message;
  std::string body_json;
};

/// What one measurement of the plant shows of the requests.
struct PlantShows {
  std::string applied_controller;
  double setpoint = 0.0;  // C_B in force [mol/L]
  double c_af = 0.0;      // C_Af in force [mol/L]
};

class RequestBook {
 public:
  /// Keeps the newest `recent_answers` answers for repeats (a client repeats until it hears back).
  explicit RequestBook(std::size_t recent_answers = 256) : capacity_(recent_answers) {}

  enum class Seen : uint8_t { New, Answered, InProgress };
  /// A request (client, id) on `loop`: new, answered already (answerTo has it), or still pending.
  [[nodiscard]] Seen seen(const std::string& loop, const std::string& client, uint64_t request_id) const;
  [[nodiscard]] const RequestAnswer* answerTo(const std::string& client, uint64_t request_id) const;
  /// Remembers an answer sent; the oldest beyond the capacity goes.
  void answered(RequestAnswer answer);

  /// The swap in progress on `loop`, if any: one at a time, so that each is judged by its own sample.
  [[nodiscard]] const PendingRequest* swapInProgress(const std::string& loop) const;
  /// Removes and returns what a new request of `kind` (for `controller`, a tuning) supersedes: only
  /// the newest setpoint, C_Af or tuning of one controller can ever show in the plant.
  std::vector<PendingRequest> supersede(const std::string& loop, PendingRequest::Kind kind,
                                        const std::string& controller);
  void add(PendingRequest request);

  /// Removes and returns what this sample completes: a swap once the plant applies its target, a
  /// setpoint or a C_Af once it is in force.
  std::vector<PendingRequest> completedBy(const std::string& loop, const PlantShows& sample);
  /// Removes and returns the C_Af changes to `c_af` that the plant refused (its event's value).
  std::vector<PendingRequest> feedRefused(const std::string& loop, double c_af);
  /// Removes and returns the tunings of `controller` that its status answers (its last request id).
  std::vector<PendingRequest> tuningAnswered(const std::string& loop, const std::string& controller,
                                             uint64_t last_request_id);
  /// Removes and returns the swaps to `controller`, lost before the plant applied it.
  std::vector<PendingRequest> swapsTo(const std::string& loop, const std::string& controller);
  /// Removes and returns the requests whose deadline has passed at `now`.
  std::vector<PendingRequest> expired(PendingRequest::Clock::time_point now);
  /// Removes and returns every pending request (the supervisor stops).
  std::vector<PendingRequest> takeAll();
  [[nodiscard]] std::size_t pendingCount() const noexcept { return pending_.size(); }

 private:
  std::vector<PendingRequest> take(const std::function<bool(const PendingRequest&)>& which);
  static std::string key(const std::string& client, uint64_t request_id);
  std::size_t capacity_;
  std::vector<PendingRequest> pending_;
  std::map<std::string, RequestAnswer> answers_;
  std::deque<std::string> order_;  // of answers_, oldest first
};

}  // namespace cstr
