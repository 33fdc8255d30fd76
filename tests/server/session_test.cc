// Tests of session.cc: sequence classification, the reply cache, handle ownership and expiry.
#include "session.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>
#include <sstream>

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;

TEST(SessionTable, OpensUniqueNonZeroSessionsUpToTheLimit) {
  SessionTable t(3, 1000ms);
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

/// Inverts MT19937-64's output tempering (y -> state word).
std::uint64_t untemper(std::uint64_t y) {
  y ^= y >> 43;
  y ^= (y << 37) & 0xFFF7EEE000000000ull;
  std::uint64_t x = y;
  for (int i = 0; i < 4; ++i) x = y ^ ((x << 17) & 0x71D67FFFEDA60000ull);  // 17 * 4 >= 64
  y = x;
  for (int i = 0; i < 3; ++i) x = y ^ ((x >> 29) & 0x5555555555555555ull);  // 29 * 3 >= 64
  return x;
}

/// Predicts output 313 of a std::mt19937_64 from its first 312 outputs (its whole state).
std::uint64_t predict_mt19937_64(const std::vector<std::uint64_t>& first) {
  std::ostringstream state;
  for (std::uint64_t y : first) state << untemper(y) << ' ';
  state << 312;  // libstdc++'s textual form: the words, then the index
  std::mt19937_64 clone;
  std::istringstream(state.str()) >> clone;
  return clone();
}

TEST(SessionTable, TheAttackOnMersenneTwisterIdsWorks) {
  // The check of the attack itself: it predicts a std::mt19937_64 exactly.
  std::mt19937_64 rng(12345);
  std::vector<std::uint64_t> first(312);
  for (auto& v : first) v = rng();
  EXPECT_EQ(predict_mt19937_64(first), rng());
}

TEST(SessionTable, SessionIdsCannotBePredictedFromEarlierOnes) {
  // Finding 1: ids from std::mt19937_64 let 312 handshakes predict the next id exactly.
  SessionTable t(400, 1000ms);
  const auto now = Clock::now();
  std::vector<std::uint64_t> ids;
  for (int i = 0; i < 313; ++i) ids.push_back(t.open("", "", 0, now)->id);
  const std::uint64_t next = ids.back();
  ids.pop_back();
  EXPECT_NE(predict_mt19937_64(ids), next);
  // 64 random bits each: 313 ids are distinct and use the high and the low bits.
  EXPECT_EQ(std::set<std::uint64_t>(ids.begin(), ids.end()).size(), ids.size());
  std::uint64_t all_or = 0, all_and = ~0ull;
  for (auto v : ids) all_or |= v, all_and &= v;
  EXPECT_EQ(all_or, ~0ull);
  EXPECT_EQ(all_and, 0ull);
  // Two tables (two servers) do not repeat each other's ids.
  SessionTable u(4, 1000ms);
  EXPECT_EQ(std::count(ids.begin(), ids.end(), u.open("", "", 0, now)->id), 0);
}

TEST(SessionTable, SequenceDecisions) {
  SessionTable t(4, 1000ms);
  const auto now = Clock::now();
  Session* s = t.open("", "", 0, now);
  EXPECT_EQ(SessionTable::classify(*s, 0), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kNew);
  SessionTable::begin(s, 1, Route{"r1", true}, now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kInFlight);
  EXPECT_EQ(SessionTable::classify(*s, 2), SequenceDecision::kBusy);
  t.complete(s, "reply-1", now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kReplay);
  EXPECT_EQ(s->cached_reply, "reply-1");
  EXPECT_EQ(SessionTable::classify(*s, 0), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 5), SequenceDecision::kNew);  // gaps are allowed
  SessionTable::begin(s, 5, Route{"r2", false}, now);
  t.complete(s, "reply-5", now);
  EXPECT_EQ(SessionTable::classify(*s, 1), SequenceDecision::kStale);
  EXPECT_EQ(SessionTable::classify(*s, 5), SequenceDecision::kReplay);
}

TEST(SessionTable, HandleOwnership) {
  SessionTable t(4, 1000ms);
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
  SessionTable t(4, 100ms);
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

// Issue 20: a heartbeat session ends after its own (peer) timeout, the others after the table's.
TEST(SessionTable, PeerTimeoutEndsHeartbeatSessionsFirst) {
  SessionTable t(4, 10000ms);
  const auto t0 = Clock::now();
  Session* beating = t.open("", "learner", 0, t0);
  Session* old = t.open("", "old client", 0, t0);
  beating->timeout = 100ms;
  const std::uint64_t beating_id = beating->id, old_id = old->id;
  EXPECT_TRUE(t.expire(t0 + 50ms).empty());
  const auto gone = t.expire(t0 + 150ms);
  ASSERT_EQ(gone.size(), 1u);
  EXPECT_EQ(gone[0].id, beating_id);
  ASSERT_NE(t.find(old_id), nullptr);  // an old client keeps the idle timeout
  EXPECT_EQ(t.expire(t0 + 5000ms).size(), 0u);
  EXPECT_EQ(t.expire(t0 + 10001ms).size(), 1u);
}

// Issue 17, finding 5: one connection opened all 32 sessions. Now at most max_per_peer per
// connection (routing id) and per CURVE key; ending one frees its slot.
TEST(SessionTable, AtMostNSessionsPerConnectionAndPerKey) {
  SessionTable t(32, 1000ms, 3);
  const auto now = Clock::now();
  std::vector<std::uint64_t> ids;
  for (int i = 0; i < 3; ++i) ids.push_back(t.open("", "", 0, now, "conn-a")->id);
  EXPECT_EQ(t.open("", "", 0, now, "conn-a"), nullptr);
  EXPECT_NE(t.refusal("", "conn-a").find("this connection already has its maximum of 3"),
            std::string::npos)
      << t.refusal("", "conn-a");
  EXPECT_NE(t.open("", "", 0, now, "conn-b"), nullptr);  // another connection, no key: fine
  t.close(ids[0]);
  EXPECT_NE(t.open("", "", 0, now, "conn-a"), nullptr);
  // With CURVE: the key is counted whatever the connection.
  for (int i = 0; i < 3; ++i)
    ASSERT_NE(t.open("KEY", "", 0, now, "c" + std::to_string(i)), nullptr);
  EXPECT_EQ(t.open("KEY", "", 0, now, "c9"), nullptr);
  EXPECT_NE(t.refusal("KEY", "c9").find("this client key"), std::string::npos);
  EXPECT_NE(t.open("OTHER", "", 0, now, "c9"), nullptr);
  // Expiry frees the slots too.
  EXPECT_EQ(t.expire(now + 2000ms).size(), 8u);
  EXPECT_EQ(t.size(), 0u);
  EXPECT_EQ(t.refusal("KEY", "conn-a"), "");
}

// Issue 17, finding 7: every session kept a largest reply. Now the cache has a byte budget,
// the oldest replies go first, and a retry of an evicted one is told (kEvicted).
TEST(SessionTable, TheReplyCacheHasAByteBudget) {
  SessionTable t(32, 1000ms, 32, 3000);
  auto now = Clock::now();
  std::vector<Session*> s;
  for (int i = 0; i < 4; ++i) {
    s.push_back(t.open("", "", 0, now, "p"));
    t.begin(s[i], 1, Route{}, now);
    now += 1ms;
    EXPECT_EQ(t.complete(s[i], std::string(1000, static_cast<char>('a' + i)), now),
              std::string(1000, static_cast<char>('a' + i)));
    EXPECT_LE(t.cache_bytes(), 3000u);
  }
  EXPECT_EQ(t.cache_bytes(), 3000u);
  EXPECT_EQ(t.evictions(), 1u);
  EXPECT_EQ(SessionTable::classify(*s[0], 1), SequenceDecision::kEvicted);  // the oldest
  EXPECT_TRUE(s[0]->cached_reply.empty());
  for (int i = 1; i < 4; ++i)
    EXPECT_EQ(SessionTable::classify(*s[i], 1), SequenceDecision::kReplay);
  EXPECT_EQ(SessionTable::classify(*s[0], 2), SequenceDecision::kNew);  // it can go on
  // A new reply replaces the session's own entry (its bytes are given back first).
  t.begin(s[1], 2, Route{}, now);
  t.complete(s[1], std::string(1500, 'x'), now + 1ms);
  EXPECT_EQ(t.cache_bytes(), 3500u - 1000u);  // s[2] went (oldest), s[1]'s 1000 replaced
  EXPECT_EQ(SessionTable::classify(*s[2], 1), SequenceDecision::kEvicted);
  // Closing a session gives its bytes back.
  t.close(s[3]->id);
  EXPECT_EQ(t.cache_bytes(), 1500u);
}

}  // namespace
}  // namespace wheelgait::server
