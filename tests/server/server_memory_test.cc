// Tests of server.cc as a shared service (issue 17): bounded memory per connection, honest
// routing, blobs that fit. Each test names the finding it checks; each fails on the old code.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using testing::client_options;
using testing::RawPeer;
using testing::start_server;
using testing::test_options;

v1::Request handshake_request(std::uint64_t nonce) {
  v1::Request q;
  q.set_request_id(nonce);
  q.mutable_handshake()->set_protocol_version(1);
  q.mutable_handshake()->set_protocol_minor(1);
  q.mutable_handshake()->set_nonce(nonce);
  return q;
}

// Finding 1: 16 MB of `0x28 0x00` under a made-up session was parsed (352 ms, +143 MB RSS) and
// answered NOT_FOUND. Now it is refused unparsed.
TEST(ServerMemory, AFloodOfUnknownFieldsIsRefusedUnparsed) {
  auto server = start_server();
  RawPeer raw(server->endpoint());
  std::string body;
  body.reserve(16 << 20);
  while (body.size() < (16u << 20) - 64) body += std::string("\x28\x00", 2);
  raw.send(body);
  const auto reply = raw.receive(std::chrono::milliseconds(20000));
  ASSERT_TRUE(reply.has_value());
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*reply));
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED) << r.ShortDebugString();
  EXPECT_NE(r.error().message().find("refused before parsing"), std::string::npos)
      << r.error().message();
}

// Finding 5: one connection opened all 32 sessions and a fresh client was refused. Now one
// connection gets max_sessions_per_peer (announced), and a fresh client gets a session.
TEST(ServerMemory, OneConnectionCannotTakeEverySessionSlot) {
  auto server = start_server();
  RawPeer hog(server->endpoint());
  int opened = 0;
  std::string refusal;
  for (std::uint64_t nonce = 1; nonce <= 32; ++nonce) {
    const auto r = hog.call(handshake_request(nonce));
    ASSERT_TRUE(r.has_value()) << "handshake " << nonce << ", replies dropped "
                               << server->stats().dropped.load();
    if (r->has_handshake()) {
      ++opened;
      EXPECT_EQ(r->handshake().limits().max_sessions_per_peer(), 8u);
    } else {
      EXPECT_EQ(r->error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
      refusal = r->error().message();
    }
  }
  EXPECT_EQ(opened, 8);
  EXPECT_NE(refusal.find("max_sessions_per_peer"), std::string::npos) << refusal;
  client::Client fresh(client_options(*server));
  EXPECT_NO_THROW(fresh.handshake());
}

// The budgets are announced as configured (ServerLimits 16-20).
TEST(ServerMemory, TheBudgetsAreAnnounced) {
  ServerOptions o = test_options();
  o.limits.max_reply_cache_bytes = 100 << 20;
  o.limits.max_queued_request_bytes = 120 << 20;
  auto server = start_server(o);
  client::Client c(client_options(*server));
  const v1::ServerLimits& l = c.handshake().limits();
  EXPECT_EQ(l.max_reply_cache_bytes(), 100u << 20);
  EXPECT_EQ(l.max_queued_request_bytes(), 120u << 20);
  EXPECT_EQ(l.max_receive_bytes_per_connection(), 2 * l.max_message_bytes());
  EXPECT_EQ(l.max_queued_reply_bytes_per_peer(), 8 * l.max_message_bytes());
  EXPECT_EQ(l.max_sessions_per_peer(), 8u);
}

// Finding 7: replies were not held to max_message_bytes, and the cache kept a largest reply per
// session. Now a reply over the limit is RESOURCE_EXHAUSTED, the cache has a byte budget, and a
// retry whose reply was evicted is told so (DATA_LOSS).
TEST(ServerMemory, RepliesAreHeldToTheLimitAndTheCacheToItsBudget) {
  ServerOptions o = test_options();
  o.limits.max_message_bytes = 256 << 10;
  o.limits.max_reply_cache_bytes = 256 << 10;
  auto server = start_server(o);
  // A get_state of 400 stride-mode sub-environments: about 390 KB, over 256 KiB.
  client::Client big(client_options(*server));
  big.handshake();
  const auto h = big.create(v1::EnvConfig(), 400).handle();
  big.reset(h, {1});
  v1::Request q;
  q.mutable_get_state()->set_handle(h);
  const v1::Response& r = big.call(&q);
  ASSERT_TRUE(r.has_error()) << r.ShortDebugString().substr(0, 200);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r.error().message().find("exceeds ServerLimits.max_message_bytes"), std::string::npos)
      << r.error().message();
  // Three sessions' get_state replies of ~95 KB each: the first is evicted by the third.
  std::vector<std::unique_ptr<client::Client>> clients;
  std::vector<std::string> requests;
  RawPeer raw(server->endpoint());
  for (int i = 0; i < 3; ++i) {
    clients.push_back(std::make_unique<client::Client>(client_options(*server)));
    clients.back()->handshake();
    const auto handle = clients.back()->create(v1::EnvConfig(), 100).handle();
    clients.back()->reset(handle, {2});
    v1::Request g;
    g.set_request_id(77);
    g.set_session(clients.back()->session());
    g.set_sequence(1000);
    g.mutable_get_state()->set_handle(handle);
    requests.push_back(g.SerializeAsString());
    raw.send(requests.back());
    const auto reply = raw.receive();
    ASSERT_TRUE(reply.has_value());
    v1::Response ok;
    ASSERT_TRUE(ok.ParseFromString(*reply));
    ASSERT_TRUE(ok.has_get_state()) << ok.ShortDebugString().substr(0, 200);
    EXPECT_GT(reply->size(), 90000u);
  }
  raw.send(requests[2]);  // the newest: still cached
  auto reply = raw.receive();
  ASSERT_TRUE(reply.has_value());
  v1::Response again;
  ASSERT_TRUE(again.ParseFromString(*reply));
  EXPECT_TRUE(again.has_get_state());
  raw.send(requests[0]);  // the oldest: evicted
  reply = raw.receive();
  ASSERT_TRUE(reply.has_value());
  ASSERT_TRUE(again.ParseFromString(*reply));
  EXPECT_EQ(again.error().code(), v1::STATUS_CODE_DATA_LOSS) << again.ShortDebugString();
  EXPECT_NE(again.error().message().find("evicted"), std::string::npos);
}

// Finding 8: a set_state of a full default batch (4,096 blobs of 4,930 bytes) was refused at the
// default 16 MiB limit. Now the blobs of a stride-mode batch take ~950 bytes and the batch is
// restored in one message.
TEST(ServerMemory, AFullDefaultBatchIsSavedAndRestoredInOneMessage) {
  auto server = start_server();
  client::Client c(client_options(*server, std::chrono::milliseconds(60000)));
  c.handshake();
  const auto h = c.create(v1::EnvConfig(), 4096).handle();
  c.reset(h, {3});
  const v1::GetStateResponse saved = c.get_state(h);
  ASSERT_EQ(saved.states_size(), 4096);
  std::vector<std::string> blobs(saved.states().begin(), saved.states().end());
  std::size_t bytes = 0;
  for (const auto& b : blobs) bytes += b.size();
  std::printf("4096 blobs: %zu bytes (%.0f a blob)\n", bytes, bytes / 4096.0);
  EXPECT_LT(bytes, std::size_t{8} << 20);
  EXPECT_NO_THROW(c.set_state(h, blobs));
  EXPECT_EQ(c.get_state(h).states(17), blobs[17]);
}

/// Waits until the server has served `n` requests (up to 60 s).
bool wait_served(const Server& server, long n) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (server.stats().served.load() < n) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

// Finding 6: replies followed the routing id: client A sent a long sweep and disconnected, B
// connected with A's routing id and received A's reply. Now the reply goes only to the
// connection the request came on.
TEST(ServerMemory, AReplyGoesOnlyToTheConnectionItsRequestCameOn) {
  auto server = start_server();
  client::Client a(client_options(*server));
  a.handshake();
  v1::Request sweep;
  sweep.set_request_id(5);
  sweep.set_session(a.session());
  sweep.set_sequence(100);
  auto* m = sweep.mutable_sweep();
  m->mutable_dtheta1_first()->set_min(1.0);
  m->mutable_dtheta1_first()->set_max(1.3);
  m->mutable_dtheta1_first()->set_n(300);
  m->mutable_t_set()->set_min(0.5);
  m->mutable_t_set()->set_max(0.6);
  m->mutable_t_set()->set_n(4);
  const long served = server->stats().served.load();
  {
    zmq::context_t ctx(1);
    zmq::socket_t owner(ctx, zmq::socket_type::dealer);
    owner.set(zmq::sockopt::linger, 0);
    owner.set(zmq::sockopt::routing_id, "victim");
    owner.connect(server->endpoint());
    owner.send(zmq::message_t(), zmq::send_flags::sndmore);
    owner.send(zmq::buffer(sweep.SerializeAsString()), zmq::send_flags::none);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }  // disconnects while the sweep runs
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  RawPeer thief(server->endpoint(), "victim");
  ASSERT_TRUE(wait_served(*server, served + 1));
  EXPECT_FALSE(thief.receive(std::chrono::milliseconds(1000)).has_value());
  // (Dropped by the server, or by ZeroMQ into the old connection's pipe if the router had not
  // yet seen it close; either way not to the thief.)
  // The owner's retry from a new connection gets the cached reply.
  RawPeer retry(server->endpoint());
  const auto r = retry.call(sweep);
  ASSERT_TRUE(r.has_value());
  EXPECT_TRUE(r->has_sweep()) << r->ShortDebugString().substr(0, 200);
}

// Finding 4: a client that never reads made the server hold every reply (+19 MB a request, only
// SNDHWM = 1000 messages bounding it). Now a connection's queue holds 8 replies of the largest
// size; the later ones are dropped (and stay cached).
TEST(ServerMemory, AConsumerThatDoesNotReadHasItsRepliesDropped) {
  auto server = start_server();
  client::Client c(client_options(*server, std::chrono::milliseconds(60000)));
  c.handshake();
  const auto h = c.create(v1::EnvConfig(), 4096).handle();
  c.reset(h, {4});
  zmq::context_t ctx(1);
  zmq::socket_t slow(ctx, zmq::socket_type::dealer);
  slow.set(zmq::sockopt::linger, 0);
  slow.set(zmq::sockopt::rcvhwm, 1);  // its own queue holds one: it does not read
  slow.set(zmq::sockopt::rcvbuf, 65536);
  slow.connect(server->endpoint());
  long served = server->stats().served.load();
  const long dropped = server->stats().dropped.load();
  for (int k = 0; k < 40; ++k) {  // 3.8 MB each
    v1::Request q;
    q.set_request_id(k);
    q.set_session(c.session());
    q.set_sequence(1000 + k);
    q.mutable_get_state()->set_handle(h);
    slow.send(zmq::message_t(), zmq::send_flags::sndmore);
    slow.send(zmq::buffer(q.SerializeAsString()), zmq::send_flags::none);
    ASSERT_TRUE(wait_served(*server, ++served));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_GE(server->stats().dropped.load() - dropped, 20);
}

// Finding 3: with the workers busy, queued requests kept their parsed form without a bound.
// Now the parsed bytes of the requests on the pool have a budget: past it RESOURCE_EXHAUSTED.
TEST(ServerMemory, QueuedRequestBytesHaveABudget) {
  ServerOptions o = test_options(1);
  o.limits.max_message_bytes = 1 << 20;
  o.limits.max_queued_request_bytes = 1 << 20;
  auto server = start_server(o);
  std::vector<std::unique_ptr<client::Client>> clients;
  std::vector<std::uint64_t> handles;
  for (int i = 0; i < 2; ++i) {
    clients.push_back(std::make_unique<client::Client>(client_options(*server)));
    clients.back()->handshake();
    handles.push_back(clients.back()->create(v1::EnvConfig(), 1).handle());
  }
  RawPeer raw(server->endpoint());
  // Two set_states of 12 x 60,000 bytes (720 KB parsed each) sent back to back: when the second
  // arrives while the first is still counted on the pool, it is refused. Whether the first is
  // still counted is a race with the worker (its 12 blobs fail their MAC in about a
  // millisecond), so the pair is sent until one pair shows it; the old server never refused.
  int pairs_with_a_refusal = 0;
  for (int attempt = 0; attempt < 40 && pairs_with_a_refusal == 0; ++attempt) {
    for (int i = 0; i < 2; ++i) {
      v1::Request q;
      q.set_request_id(static_cast<std::uint64_t>(2 * attempt + i));
      q.set_session(clients[i]->session());
      q.set_sequence(static_cast<std::uint64_t>(50 + attempt));
      q.mutable_set_state()->set_handle(handles[i]);
      for (int k = 0; k < 12; ++k) q.mutable_set_state()->add_states(std::string(60000, 'b'));
      raw.send(q);
    }
    int refused = 0;
    for (int i = 0; i < 2; ++i) {
      const auto body = raw.receive();
      ASSERT_TRUE(body.has_value());
      v1::Response r;
      ASSERT_TRUE(r.ParseFromString(*body));
      if (r.error().code() == v1::STATUS_CODE_RESOURCE_EXHAUSTED) {
        ++refused;
        EXPECT_NE(r.error().message().find("max_queued_request_bytes"), std::string::npos)
            << r.error().message();
      } else {
        EXPECT_EQ(r.error().code(), v1::STATUS_CODE_INVALID_ARGUMENT) << r.ShortDebugString();
      }
    }
    EXPECT_LE(refused, 1);  // 720 KB alone is within the 1 MiB budget
    if (refused == 1) ++pairs_with_a_refusal;
  }
  EXPECT_EQ(pairs_with_a_refusal, 1);
}

// Finding 2: the router read up to 256 messages before it collected the workers' results, so
// a flood of requests that are costly to parse held every reply back (a victim's 1-env step
// waited 7.8 s). Now a burst of reads lasts at most 2 ms. The evidence is the order of the
// replies on one connection, not wall time: behind a victim's step come 292 requests that the
// router parses (~1 ms each: a set_state of 4,096 blobs under a made-up session, NOT_FOUND).
// The step's reply must come before the 64th of them is answered; the old router answered a
// whole burst of 256 first (about 247 of them).
TEST(ServerMemory, AFloodOfCostlyRequestsDoesNotHoldTheWorkersResultsBack) {
  ServerOptions o = test_options();
  // A receive queue of 1,000 messages (ZeroMQ's default, the old RCVHWM), so that the flood is
  // queued ahead of the router, and room for the flood's replies while the peer still sends.
  o.limits.max_receive_bytes_per_connection = 1000 * o.limits.max_message_bytes;
  o.limits.max_queued_reply_bytes_per_peer = 1000 * o.limits.max_message_bytes;
  auto server = start_server(o);
  client::Client victim(client_options(*server));
  victim.handshake();
  const auto h = victim.create(v1::EnvConfig(), 1).handle();
  victim.reset(h, {1});
  v1::Request flood;
  flood.set_request_id(9);
  flood.set_session(0x5EED);
  flood.set_sequence(1);
  flood.mutable_set_state()->set_handle(1);
  for (int k = 0; k < 4096; ++k) flood.mutable_set_state()->add_states(std::string(64, 'x'));
  const std::string body = flood.SerializeAsString();
  ASSERT_GT(body.size(), 270000u);
  constexpr int kBefore = 8, kAfter = 292;
  RawPeer raw(server->endpoint());
  raw.socket().set(zmq::sockopt::sndhwm, 2 * (kBefore + kAfter));
  const auto send_flood = [&](int n) {
    for (int i = 0; i < n; ++i) {  // zero-copy: every message points at `body`
      raw.socket().send(zmq::message_t(), zmq::send_flags::sndmore);
      zmq::message_t m(
          const_cast<char*>(body.data()), body.size(), [](void*, void*) {}, nullptr);
      raw.socket().send(m, zmq::send_flags::none);
    }
  };
  v1::Request step;
  step.set_request_id(1);
  step.set_session(victim.session());
  step.set_sequence(100);
  step.mutable_step()->set_handle(h);
  step.mutable_step()->add_actions(1.12842);
  const auto t0 = std::chrono::steady_clock::now();
  send_flood(kBefore);
  raw.send(step);
  send_flood(kAfter);
  int flood_replies = 0, flood_replies_before_the_step = -1;
  double step_ms = 0;
  for (int i = 0; i < kBefore + 1 + kAfter; ++i) {
    const auto reply = raw.receive(std::chrono::milliseconds(60000));
    ASSERT_TRUE(reply.has_value()) << "reply " << i;
    v1::Response r;
    ASSERT_TRUE(r.ParseFromString(*reply));
    if (r.has_step()) {
      flood_replies_before_the_step = flood_replies;
      step_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_EQ(r.step().reward_size(), 1);
      continue;
    }
    ASSERT_EQ(r.error().code(), v1::STATUS_CODE_NOT_FOUND) << r.ShortDebugString();
    ++flood_replies;
  }
  const double all_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("the step's reply after %d flood replies (%d sent before it), %.0f ms; all %.0f ms\n",
              flood_replies_before_the_step, kBefore, step_ms, all_ms);
  ASSERT_GE(flood_replies_before_the_step, 0) << "no reply to the step";
  EXPECT_LT(flood_replies_before_the_step - kBefore, 64);
}

}  // namespace
}  // namespace wheelgait::server
