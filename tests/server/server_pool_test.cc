// Tests of server.cc's shared pool (issue 16) from outside, as a hostile and an ordinary client
// would see it: fairness under valid heavy work, the thread count, and what EndSession frees.
// RUN_SERIAL (tests/CMakeLists.txt): the latency bounds need the cores.
#include <dirent.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <vector>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;
using testing::client_options;
using testing::handshake_request;
using testing::RawPeer;
using testing::start_server;
using testing::test_options;
using Millis = std::chrono::duration<double, std::milli>;

int threads_of_this_process() {
  int n = 0;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d)) n += e->d_name[0] != '.';
    closedir(d);
  }
  return n;
}

/// A raw session: its peer and its id.
struct RawSession {
  explicit RawSession(const Server& s) : peer(s.endpoint()) {
    const auto r = peer.call(handshake_request());
    EXPECT_TRUE(r && r->has_handshake());
    id = r ? r->session() : 0;
  }
  v1::Request next() {
    v1::Request q;
    q.set_session(id);
    q.set_sequence(++sequence);
    q.set_request_id(sequence);
    return q;
  }
  RawPeer peer;
  std::uint64_t id = 0;
  std::uint64_t sequence = 0;
};

/// The slowest valid sweep (server_test_util.h) as the session's next request.
v1::Request hostile_sweep(RawSession& s) {
  v1::Request q = s.next();
  testing::slowest_valid_sweep(q.mutable_sweep());
  return q;
}

/// The slowest valid stride configuration of an environment (the tightest tolerance it accepts,
/// the full model on DOPRI5, h_max 1e-4), at the largest batch: created, reset, and a step sent.
void start_hostile_step(RawSession& s, std::uint32_t batch) {
  v1::Request c = s.next();
  c.mutable_create()->set_num_envs(batch);
  testing::slowest_valid_stride(c.mutable_create()->mutable_config()->mutable_simulation());
  const auto created = s.peer.call(c);
  ASSERT_TRUE(created && created->has_create()) << (created ? created->ShortDebugString() : "");
  v1::Request r = s.next();
  r.mutable_reset()->set_handle(created->create().handle());
  r.mutable_reset()->add_seeds(1);
  const auto reset = s.peer.call(r);
  ASSERT_TRUE(reset && reset->has_reset());
  v1::Request st = s.next();
  st.mutable_step()->set_handle(created->create().handle());
  for (std::uint32_t i = 0; i < batch; ++i) st.mutable_step()->add_actions(1.12842);
  s.peer.send(st);  // not awaited: it runs for the rest of the test
}

double p(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const std::size_t rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
  return v[std::max<std::size_t>(rank, 1) - 1];
}

// Finding 1: two 89-byte sweeps made a fresh client's create wait 59 s (the whole deadline):
// sessions were pinned to a worker that served its queue in order, a request whole. On the pool
// without its express lane a fresh request still waited for the running slice, one or two
// 49 ms strides (p99 85-170 ms at load 4-6); now it runs on the lane at once.
void fresh_client_under_attack(int threads) {
  ServerOptions o = test_options(threads);
  auto server = start_server(o);
  constexpr int kSweeps = 4;
  std::vector<std::unique_ptr<RawSession>> hostile;
  for (int i = 0; i < kSweeps + 2; ++i) hostile.push_back(std::make_unique<RawSession>(*server));
  for (int i = 0; i < 2; ++i)
    start_hostile_step(*hostile[static_cast<std::size_t>(kSweeps + i)], 4096);
  for (int i = 0; i < kSweeps; ++i) {
    auto& s = *hostile[static_cast<std::size_t>(i)];
    s.peer.send(hostile_sweep(s));
  }
  std::this_thread::sleep_for(200ms);  // the workers are busy with the hostile requests
  std::vector<double> latency[4];
  for (int k = 0; k < 100; ++k) {  // 100 tries: the p99 is not the single worst one
    client::Client c(client_options(*server, 5000ms));
    auto t0 = std::chrono::steady_clock::now();
    auto lap = [&](int i) {
      const auto t = std::chrono::steady_clock::now();
      latency[i].push_back(Millis(t - t0).count());
      t0 = t;
    };
    try {
      c.handshake();
      lap(0);
      const auto env = c.create(v1::EnvConfig(), 1);
      lap(1);
      c.reset(env.handle(), {static_cast<std::uint64_t>(k)});
      lap(2);
      c.step(env.handle(), std::vector<double>{1.12842});
      lap(3);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "try " << k << ": " << e.what();
      return;
    }
  }
  // The hostile requests were still running when the last try ended: the workers were busy.
  for (auto& s : hostile) {
    const auto r = s->peer.receive(0ms);
    EXPECT_FALSE(r.has_value()) << "a hostile request ended during the test";
  }
  const char* names[] = {"handshake", "create", "reset", "step"};
  for (int i = 0; i < 4; ++i) {
    std::cout << threads << " threads, " << names[i] << ": p50 " << p(latency[i], 0.5)
              << " ms, p99 " << p(latency[i], 0.99) << " ms\n";
    EXPECT_LE(p(latency[i], 0.99), 100.0) << names[i] << " on " << threads << " threads";
  }
  server->stop();  // cancels the hostile requests at their next slice boundary
}

TEST(ServerPool, AFreshClientIsServedWithin100msUnderHeavyValidWorkOn1Thread) {
  fresh_client_under_attack(1);
}

TEST(ServerPool, AFreshClientIsServedWithin100msUnderHeavyValidWorkOn2Threads) {
  fresh_client_under_attack(2);
}

// Finding 2: every vector environment owned a thread pool: 32 sessions x 8 handles x 64
// sub-environments made a server of 262 threads on --threads 2 (1,804 on --threads 8).
TEST(ServerPool, ThreadsDoNotGrowWithSessionsAndHandles) {
  for (int threads : {2, 8}) {
    ServerOptions o = test_options(threads);
    zmq::context_t context(1);  // one for every client socket: its threads are counted before
    zmq::socket_t first(context, zmq::socket_type::dealer);  // starts the context's threads
    std::vector<std::unique_ptr<zmq::socket_t>> peers;
    const int before = threads_of_this_process();
    auto server = start_server(o);
    const int started = threads_of_this_process() - before;
    auto call = [&](zmq::socket_t& s, const v1::Request& q) {
      s.send(zmq::message_t(), zmq::send_flags::sndmore);
      s.send(zmq::buffer(q.SerializeAsString()), zmq::send_flags::none);
      zmq::message_t frame;
      v1::Response r;
      do {
        EXPECT_TRUE(s.recv(frame, zmq::recv_flags::none));
      } while (frame.more());
      EXPECT_TRUE(r.ParseFromArray(frame.data(), static_cast<int>(frame.size())));
      EXPECT_FALSE(r.has_error()) << r.ShortDebugString();
      return r;
    };
    for (int session = 0; session < 32; ++session) {
      peers.push_back(std::make_unique<zmq::socket_t>(context, zmq::socket_type::dealer));
      zmq::socket_t& s = *peers.back();
      s.set(zmq::sockopt::linger, 0);
      s.connect(server->endpoint());
      const std::uint64_t id = call(s, handshake_request()).session();
      std::uint64_t seq = 0;
      auto next = [&] {
        v1::Request q;
        q.set_session(id);
        q.set_sequence(++seq);
        return q;
      };
      for (int h = 0; h < 8; ++h) {
        v1::Request c = next();
        c.mutable_create()->set_num_envs(64);
        const std::uint64_t handle = call(s, c).create().handle();
        v1::Request r = next();
        r.mutable_reset()->set_handle(handle);
        call(s, r);
        v1::Request st = next();
        st.mutable_step()->set_handle(handle);
        for (int i = 0; i < 64; ++i) st.mutable_step()->add_actions(1.12842);
        call(s, st);
      }
    }
    const int serving = threads_of_this_process() - before;
    std::cout << "--threads " << threads << ": " << started << " server threads at start, "
              << serving << " with 32 x 8 handles x 64 sub-environments\n";
    // The workers, the express lane, the router, ZeroMQ's I/O thread and reaper: threads + 4,
    // whatever is open.
    EXPECT_LE(serving, threads + 4);
    EXPECT_EQ(serving, started);
    server->stop();
  }
}

// Finding (EndSession): an ended session's 16,384 sub-environments were freed only when the
// request its worker was busy with ended; the freeing now takes its turn on the shared pool.
TEST(ServerPool, AnEndedSessionsEnvironmentsAreFreedWhileOthersWork) {
  ServerOptions o = test_options(1);
  o.limits.max_total_environments = 4096 + 2 * 4096;
  auto server = start_server(o);
  RawSession busy(*server);
  start_hostile_step(busy, 4096);  // keeps the one worker busy for far longer than the test
  client::Client a(client_options(*server, 5000ms));
  a.handshake();
  for (int i = 0; i < 2; ++i) a.create(v1::EnvConfig(), 4096);
  const auto t0 = std::chrono::steady_clock::now();
  const auto ended = a.end_session();
  EXPECT_EQ(ended.environments_released(), 2u * 4096);
  // The capacity comes back once the memory is freed: a new session can take all of it.
  client::Client b(client_options(*server, 5000ms));
  b.handshake();
  bool created = false;
  for (int attempt = 0; attempt < 100 && !created; ++attempt) {
    try {
      b.create(v1::EnvConfig(), 4096);
      created = true;
    } catch (const client::StatusError& e) {
      ASSERT_EQ(e.code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED) << e.what();
      std::this_thread::sleep_for(20ms);
    }
  }
  ASSERT_TRUE(created);
  EXPECT_NO_THROW(b.create(v1::EnvConfig(), 4096));
  const double ms = Millis(std::chrono::steady_clock::now() - t0).count();
  std::cout << "freed and re-created 8192 sub-environments in " << ms << " ms\n";
  EXPECT_LT(ms, 3000.0);
  server->stop();
}

// The work one session can queue is bounded: one request on the pool (the handshake announces
// max_queued_per_session = 1). A request with a new sequence while it runs is refused
// RESOURCE_EXHAUSTED, naming the limit, and not taken: the same request sent again after the
// reply is served (before: ABORTED, so the bound never showed as RESOURCE_EXHAUSTED).
TEST(ServerPool, ASessionQueuesOneRequestAndIsRefusedResourceExhaustedBeyond) {
  auto server = start_server(test_options(1));
  RawPeer peer(server->endpoint());
  const auto opened = peer.call(handshake_request());
  ASSERT_TRUE(opened && opened->has_handshake());
  EXPECT_EQ(opened->handshake().limits().max_queued_per_session(), 1u);
  RawSession s(*server);
  v1::Request sweep = hostile_sweep(s);  // 3 x 3 points of ~49 ms: about 0.45 s of work
  sweep.mutable_sweep()->mutable_dtheta1_first()->set_n(3);
  sweep.mutable_sweep()->mutable_t_set()->set_n(3);
  s.peer.send(sweep);
  v1::Request create = s.next();
  create.mutable_create()->set_num_envs(1);
  s.peer.send(create);
  v1::Response first, second;
  const auto a = s.peer.receive(10000ms), b = s.peer.receive(60000ms);
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(first.ParseFromString(*a) && second.ParseFromString(*b));
  // The refusal comes from the router at once, before the sweep's reply.
  EXPECT_EQ(first.request_id(), create.request_id());
  ASSERT_TRUE(first.has_error());
  EXPECT_EQ(first.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(first.error().message().find("still in flight"), std::string::npos);
  EXPECT_NE(first.error().message().find("max_queued_per_session"), std::string::npos);
  EXPECT_EQ(second.request_id(), sweep.request_id());
  EXPECT_TRUE(second.has_sweep()) << second.ShortDebugString().substr(0, 300);
  // Not taken: its sequence is still free, and the same request is served now.
  const auto again = s.peer.call(create);
  ASSERT_TRUE(again.has_value());
  EXPECT_TRUE(again->has_create()) << again->ShortDebugString();
  server->stop();
}

}  // namespace
}  // namespace wheelgait::server
