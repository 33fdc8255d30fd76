// Tests of session.cc: sequence classification, the reply cache, handle ownership and expiry.
#include "session.h"

#include <gtest/gtest.h>

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;

TEST(SessionTable, OpensUniqueNonZeroSessionsUpToTheLimit) {
  SessionTable t(3, 1000ms, 42);
  const auto now = Clock::now();
  Session* a = t.open("", "a", 0, now);
  Session* b = t.open("", "b", 1, now);
  Session* c = t.open("", "c", 0, now);
  ASSERT_TRUE(a && b && c);
  EXPECT_NE(a->id, 0u);
  EXPECT_NE(a->id, b->id);
  EXPECT_NE(b->id, c->id);
  EXPECT_EQ(t.open("", "d", 0, now), nullptr);
  EXPECT_EQ(t.find(b->id)->client_name, "b");
  EXPECT_EQ(t.find(12345), nullptr);
}

TEST(SessionTable, SequenceDecisions) {
  SessionTable t(4, 1000ms, 1);
  const auto now = Clock::now();
  Session* s = t.open("", "", 0, now);
  EXPECT_EQ(SessionTable::classify(*s, 0), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kNew);
  SessionTable::begin(s, 1, Route{"r1", true}, now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kInFlight);
  EXPECT_EQ(SessionTable::classify(*s, 2), SequenceDecision::kBusy);
  SessionTable::complete(s, "reply-1", now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kReplay);
  EXPECT_EQ(s->cached_reply, "reply-1");
  EXPECT_EQ(SessionTable::classify(*s, 0), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 5), SequenceDecision::kNew);  // gaps are allowed
  SessionTable::begin(s, 5, Route{"r2", false}, now);
  SessionTable::complete(s, "reply-5", now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 5), SequenceDecision::kReplay);
}

TEST(SessionTable, HandleOwnership) {
  SessionTable t(4, 1000ms, 2);
  const auto now = Clock::now();
  Session* a = t.open("", "", 0, now);
  Session* b = t.open("", "", 1, now);
  const auto h = t.next_handle();
  EXPECT_EQ(t.access(*a, h), HandleAccess::kNotFound);
  t.add_handle(a, h);
  EXPECT_EQ(t.access(*a, h), HandleAccess::kOwned);
  EXPECT_EQ(t.access(*b, h), HandleAccess::kOtherSession);
  EXPECT_NE(t.next_handle(), h);
  t.remove_handle(a, h);
  EXPECT_EQ(t.access(*a, h), HandleAccess::kNotFound);
}

TEST(SessionTable, ExpiresIdleSessionsButNotInFlightOnes) {
  SessionTable t(4, 100ms, 3);
  const auto t0 = Clock::now();
  Session* a = t.open("", "", 0, t0);
  Session* b = t.open("", "", 1, t0);
  const auto h = t.next_handle();
  t.add_handle(a, h);
  SessionTable::begin(b, 1, Route{}, t0);
  const std::uint64_t a_id = a->id, b_id = b->id;
  EXPECT_TRUE(t.expire(t0 + 50ms).empty());
  const auto gone = t.expire(t0 + 200ms);
  ASSERT_EQ(gone.size(), 1u);
  EXPECT_EQ(gone[0].id, a_id);
  EXPECT_EQ(gone[0].handles.count(h), 1u);
  EXPECT_EQ(t.find(a_id), nullptr);
  ASSERT_NE(t.find(b_id), nullptr);
  EXPECT_EQ(t.size(), 1u);
}

}  // namespace
}  // namespace wheelgait::server
