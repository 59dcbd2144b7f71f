#include "cstr/request_book.hpp"

#include <algorithm>
#include <iterator>

namespace cstr {

std::string RequestBook::key(const std::string& client, uint64_t request_id) {
  return client + '\n' + std::to_string(request_id);
}

RequestBook::Seen RequestBook::seen(const std::string& loop, const std::string& client, uint64_t request_id) const {
  if (answers_.count(key(client, request_id)) != 0) return Seen::Answered;
  const bool pending = std::any_of(pending_.begin(), pending_.end(), [&](const PendingRequest& q) {
    return q.loop == loop && q.client == client && q.request_id == request_id;
  });
  return pending ? Seen::InProgress : Seen::New;
}

const RequestAnswer* RequestBook::answerTo(const std::string& client, uint64_t request_id) const {
  const auto it = answers_.find(key(client, request_id));
  return it == answers_.end() ? nullptr : &it->second;
}

void RequestBook::answered(RequestAnswer answer) {
  std::string k = key(answer.client, answer.request_id);
  if (answers_.insert_or_assign(k, std::move(answer)).second) order_.push_back(std::move(k));
  while (order_.size() > capacity_) {
    answers_.erase(order_.front());
    order_.pop_front();
  }
}

const PendingRequest* RequestBook::swapInProgress(const std::string& loop) const {
  const auto it = std::find_if(pending_.begin(), pending_.end(), [&](const PendingRequest& q) {
    return q.loop == loop && q.kind == PendingRequest::Kind::Swap;
  });
  return it == pending_.end() ? nullptr : &*it;
}

std::vector<PendingRequest> RequestBook::supersede(const std::string& loop, PendingRequest::Kind kind,
                                                   const std::string& controller) {
  return take([&](const PendingRequest& q) { return q.loop == loop && q.kind == kind && q.controller == controller; });
}

void RequestBook::add(PendingRequest request) { pending_.push_back(std::move(request)); }

std::vector<PendingRequest> RequestBook::completedBy(const std::string& loop, const PlantShows& sample) {
  using Kind = PendingRequest::Kind;
  // Exact equality: the plant publishes the very value the supervisor wrote.
  return take([&](const PendingRequest& q) {
    if (q.loop != loop) return false;
    switch (q.kind) {
      case Kind::Swap: return sample.applied_controller == q.controller;
      case Kind::Setpoint: return sample.setpoint == q.value;
      case Kind::Disturbance: return sample.c_af == q.value;
      case Kind::Tune: return false;
    }
    return false;
  });
}

std::vector<PendingRequest> RequestBook::feedRefused(const std::string& loop, double c_af) {
  return take([&](const PendingRequest& q) {
    return q.kind == PendingRequest::Kind::Disturbance && q.loop == loop && q.value == c_af;
  });
}

std::vector<PendingRequest> RequestBook::tuningAnswered(const std::string& loop, const std::string& controller,
                                                        uint64_t last_request_id) {
  return take([&](const PendingRequest& q) {
    return q.kind == PendingRequest::Kind::Tune && q.loop == loop && q.controller == controller &&
           q.tune_id == last_request_id;
  });
}

std::vector<PendingRequest> RequestBook::swapsTo(const std::string& loop, const std::string& controller) {
  return take([&](const PendingRequest& q) {
    return q.kind == PendingRequest::Kind::Swap && q.loop == loop && q.controller == controller;
  });
}

std::vector<PendingRequest> RequestBook::expired(PendingRequest::Clock::time_point now) {
  return take([&](const PendingRequest& q) { return now >= q.deadline; });
}

std::vector<PendingRequest> RequestBook::takeAll() {
  std::vector<PendingRequest> all;
  all.swap(pending_);
  return all;
}

std::vector<PendingRequest> RequestBook::take(const std::function<bool(const PendingRequest&)>& which) {
  std::vector<PendingRequest> out;
  // In arrival order, and the rest keep theirs.
  auto keep =
      std::stable_partition(pending_.begin(), pending_.end(), [&](const PendingRequest& q) { return !which(q); });
  std::move(keep, pending_.end(), std::back_inserter(out));
  pending_.erase(keep, pending_.end());
  return out;
}

}  // namespace cstr
