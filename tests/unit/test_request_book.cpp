// RequestBook: a repeat is answered the same way and never twice in progress; a newer setpoint,
// C_Af or tuning of the same controller supersedes the older; a sample completes exactly what it
// shows; a deadline expires a request and nothing else; the answers kept are bounded.
#include "cstr/request_book.hpp"

#include <gtest/gtest.h>

namespace {
using cstr::PendingRequest;
using cstr::PlantShows;
using cstr::RequestAnswer;
using cstr::RequestBook;
using Kind = PendingRequest::Kind;
using Clock = PendingRequest::Clock;
using namespace std::chrono_literals;

PendingRequest request(Kind kind, uint64_t id, const std::string& loop = "R1", const std::string& client = "c") {
  PendingRequest q;
  q.kind = kind;
  q.loop = loop;
  q.client = client;
  q.request_id = id;
  q.started = Clock::time_point{} + 1s;
  q.deadline = q.started + 5s;
  return q;
}

std::vector<uint64_t> ids(const std::vector<PendingRequest>& v) {
  std::vector<uint64_t> out;
  for (const auto& q : v) out.push_back(q.request_id);
  return out;
}

TEST(RequestBook, ARequestIsNewThenInProgressThenAnsweredTheSameWay) {
  RequestBook book;
  EXPECT_EQ(book.seen("R1", "c", 7), RequestBook::Seen::New);
  book.add(request(Kind::Setpoint, 7));
  EXPECT_EQ(book.seen("R1", "c", 7), RequestBook::Seen::InProgress);
  EXPECT_EQ(book.seen("R2", "c", 7), RequestBook::Seen::New);  // in progress is per loop
  EXPECT_EQ(book.seen("R1", "d", 7), RequestBook::Seen::New);  // and per client
  book.answered({"R1", "c", 7, 0, "in force", "{}"});
  EXPECT_EQ(book.seen("R1", "c", 7), RequestBook::Seen::Answered);
  ASSERT_NE(book.answerTo("c", 7), nullptr);
  EXPECT_EQ(book.answerTo("c", 7)->message, "in force");
  EXPECT_EQ(book.answerTo("c", 8), nullptr);
}

TEST(RequestBook, TheAnswersKeptAreTheNewestUpToTheCapacity) {
  RequestBook book(3);
  for (uint64_t id = 1; id <= 5; ++id) book.answered({"R1", "c", id, 0, std::to_string(id), ""});
  EXPECT_EQ(book.answerTo("c", 1), nullptr);
  EXPECT_EQ(book.answerTo("c", 2), nullptr);
  for (uint64_t id = 3; id <= 5; ++id) ASSERT_NE(book.answerTo("c", id), nullptr) << id;
  // A second answer to the same request replaces the first and keeps its place.
  book.answered({"R1", "c", 3, 2, "again", ""});
  EXPECT_EQ(book.answerTo("c", 3)->message, "again");
  book.answered({"R1", "c", 6, 0, "6", ""});
  EXPECT_EQ(book.answerTo("c", 3), nullptr);
  EXPECT_NE(book.answerTo("c", 4), nullptr);
}

TEST(RequestBook, ANewerSetpointFeedOrTuningOfTheSameControllerSupersedesTheOlder) {
  RequestBook book;
  book.add(request(Kind::Setpoint, 1));
  book.add(request(Kind::Disturbance, 2));
  auto pid = request(Kind::Tune, 3);
  pid.controller = "pid";
  book.add(pid);
  auto hybrid = request(Kind::Tune, 4);
  hybrid.controller = "hybrid";
  book.add(hybrid);
  book.add(request(Kind::Setpoint, 5, "R2"));
  EXPECT_EQ(ids(book.supersede("R1", Kind::Setpoint, "")), std::vector<uint64_t>{1});
  EXPECT_EQ(ids(book.supersede("R1", Kind::Tune, "pid")), std::vector<uint64_t>{3});
  EXPECT_TRUE(book.supersede("R1", Kind::Setpoint, "").empty());
  EXPECT_EQ(book.pendingCount(), 3u);  // the C_Af, hybrid's tuning, R2's setpoint
}

TEST(RequestBook, OneSwapAtATimePerLoop) {
  RequestBook book;
  EXPECT_EQ(book.swapInProgress("R1"), nullptr);
  auto s = request(Kind::Swap, 1);
  s.controller = "hybrid";
  book.add(s);
  ASSERT_NE(book.swapInProgress("R1"), nullptr);
  EXPECT_EQ(book.swapInProgress("R1")->controller, "hybrid");
  EXPECT_EQ(book.swapInProgress("R2"), nullptr);
  EXPECT_EQ(ids(book.swapsTo("R1", "pid")), std::vector<uint64_t>{});
  EXPECT_EQ(ids(book.swapsTo("R1", "hybrid")), std::vector<uint64_t>{1});
  EXPECT_EQ(book.swapInProgress("R1"), nullptr);
}

TEST(RequestBook, ASampleCompletesExactlyWhatItShows) {
  RequestBook book;
  auto swap = request(Kind::Swap, 1);
  swap.controller = "hybrid";
  book.add(swap);
  auto sp = request(Kind::Setpoint, 2);
  sp.value = 1.05;
  book.add(sp);
  auto caf = request(Kind::Disturbance, 3);
  caf.value = 11.0;
  book.add(caf);
  auto tune = request(Kind::Tune, 4);
  tune.controller = "hybrid";
  book.add(tune);
  // pid still applied, the old setpoint, C_Af 11 in force: only the C_Af is done.
  EXPECT_EQ(ids(book.completedBy("R1", PlantShows{"pid", 1.0, 11.0})), std::vector<uint64_t>{3});
  // Another loop's sample completes nothing here.
  EXPECT_TRUE(book.completedBy("R2", PlantShows{"hybrid", 1.05, 11.0}).empty());
  // A setpoint near but not equal is not in force (the plant publishes the very value written).
  EXPECT_TRUE(book.completedBy("R1", PlantShows{"pid", 1.05 + 1e-12, 10.0}).empty());
  EXPECT_EQ(ids(book.completedBy("R1", PlantShows{"hybrid", 1.05, 10.0})), (std::vector<uint64_t>{1, 2}));
  EXPECT_EQ(book.pendingCount(), 1u);  // a sample never completes a tuning
}

TEST(RequestBook, AControllerStatusAnswersItsOwnTuningOnly) {
  RequestBook book;
  auto a = request(Kind::Tune, 1);
  a.controller = "pid";
  a.tune_id = 100;
  book.add(a);
  auto b = request(Kind::Tune, 2);
  b.controller = "hybrid";
  b.tune_id = 101;
  book.add(b);
  EXPECT_TRUE(book.tuningAnswered("R1", "pid", 99).empty());  // an earlier request's answer
  EXPECT_TRUE(book.tuningAnswered("R1", "hybrid", 100).empty());
  EXPECT_EQ(ids(book.tuningAnswered("R1", "pid", 100)), std::vector<uint64_t>{1});
  EXPECT_EQ(book.pendingCount(), 1u);
}

TEST(RequestBook, ThePlantRefusesTheFeedItNames) {
  RequestBook book;
  auto caf = request(Kind::Disturbance, 1);
  caf.value = 12.0;
  book.add(caf);
  auto sp = request(Kind::Setpoint, 2);
  sp.value = 12.0;
  book.add(sp);
  EXPECT_TRUE(book.feedRefused("R1", 11.0).empty());
  EXPECT_EQ(ids(book.feedRefused("R1", 12.0)), std::vector<uint64_t>{1});  // not the setpoint of the same value
  EXPECT_EQ(book.pendingCount(), 1u);
}

TEST(RequestBook, ADeadlineExpiresTheRequestAtItAndNotBefore) {
  RequestBook book;
  auto early = request(Kind::Setpoint, 1);
  early.deadline = Clock::time_point{} + 3s;
  book.add(early);
  auto late = request(Kind::Disturbance, 2);
  late.deadline = Clock::time_point{} + 6s;
  book.add(late);
  EXPECT_TRUE(book.expired(Clock::time_point{} + 3s - 1ns).empty());
  EXPECT_EQ(ids(book.expired(Clock::time_point{} + 3s)), std::vector<uint64_t>{1});
  EXPECT_EQ(ids(book.takeAll()), std::vector<uint64_t>{2});
  EXPECT_EQ(book.pendingCount(), 0u);
}

}  // namespace
