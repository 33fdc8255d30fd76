// Tests of the reply cache of server.cc with large requests: a byte-identical retry of a 1 MB
// request gets the cached reply, a request differing in one byte is ABORTED, and the cache keeps
// a digest of the request (request_digest.h), not its bytes.
#include <gtest/gtest.h>
#include <malloc.h>

#include <cstddef>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using testing::client_options;
using testing::RawPeer;
using testing::start_server;

// A SetStateRequest of `blobs` states of 64000 pseudo-random bytes each (not valid blobs: the
// worker refuses them, and the refusal is cached like any reply of an accepted sequence).
v1::Request large_set_state(std::uint64_t session, std::uint64_t sequence, std::uint64_t handle,
                            int blobs) {
  std::mt19937_64 gen(sequence);
  v1::Request q;
  q.set_request_id(sequence);
  q.set_session(session);
  q.set_sequence(sequence);
  q.mutable_set_state()->set_handle(handle);
  for (int i = 0; i < blobs; ++i) {
    std::string blob(64000, '\0');
    for (char& c : blob) c = static_cast<char>(gen());
    q.mutable_set_state()->add_states(std::move(blob));
  }
  return q;
}

// Bytes in use on the heap, every arena and the mmapped chunks included.
std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

TEST(ReplyCache, OnlyAByteIdenticalRetryOfALargeRequestGetsTheCachedReply) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), 1);
  RawPeer raw(server->endpoint());
  const std::string bytes =
      large_set_state(c.session(), 1000, env.handle(), 16).SerializeAsString();
  ASSERT_GT(bytes.size(), 1000000u);
  raw.send(bytes);
  const auto first = raw.receive();
  ASSERT_TRUE(first.has_value());
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*first));
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_INVALID_ARGUMENT) << r.ShortDebugString();
  const long served = server->stats().served.load(), replays = server->stats().replays.load();
  // The same bytes again: the cached reply, not executed again.
  raw.send(bytes);
  const auto again = raw.receive();
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(*again, *first);
  EXPECT_EQ(server->stats().replays.load(), replays + 1);
  // One byte changed (same size, inside a state blob: still a valid Request): ABORTED.
  for (std::size_t at : {bytes.size() / 2, bytes.size() - 1}) {
    std::string other = bytes;
    other[at] = static_cast<char>(other[at] ^ 0x01);
    raw.send(other);
    const auto aborted = raw.receive();
    ASSERT_TRUE(aborted.has_value());
    ASSERT_TRUE(r.ParseFromString(*aborted));
    EXPECT_EQ(r.error().code(), v1::STATUS_CODE_ABORTED) << "byte " << at;
    EXPECT_NE(r.error().message().find("a different request"), std::string::npos)
        << r.error().message();
  }
  EXPECT_EQ(server->stats().served.load(), served);  // neither was executed
  EXPECT_EQ(server->stats().replays.load(), replays + 1);
  // And the cache still answers the original bytes.
  raw.send(bytes);
  const auto third = raw.receive();
  ASSERT_TRUE(third.has_value());
  EXPECT_EQ(*third, *first);
}

TEST(ReplyCache, ACachedEntryDoesNotGrowWithTheRequest) {
  // 16 sessions each complete a 1 MB request: the heap in use grows by what the cache keeps
  // per session (the reply and a 40-byte digest; the 1 MB request copy before the digest).
  constexpr int kSessions = 16;
  auto server = start_server();
  std::vector<std::unique_ptr<client::Client>> clients;
  std::vector<std::uint64_t> handles;
  for (int i = 0; i <= kSessions; ++i) {  // the last one warms up and fences
    clients.push_back(std::make_unique<client::Client>(client_options(*server)));
    clients.back()->handshake();
    handles.push_back(clients.back()->create(v1::EnvConfig(), 1).handle());
  }
  std::vector<std::string> requests;
  for (int i = 0; i <= kSessions; ++i)
    requests.push_back(
        large_set_state(clients[i]->session(), 1000, handles[i], 16).SerializeAsString());
  RawPeer raw(server->endpoint());
  auto call = [&](const std::string& body) {
    raw.send(body);
    const auto reply = raw.receive();
    ASSERT_TRUE(reply.has_value());
    v1::Response r;
    ASSERT_TRUE(r.ParseFromString(*reply));
    EXPECT_EQ(r.error().code(), v1::STATUS_CODE_INVALID_ARGUMENT) << r.ShortDebugString();
  };
  // A small request on the warm-up session after it: its large request's cached entry is
  // replaced, and (the router thread being sequential) the previous job is destroyed before.
  auto fence = [&](std::uint64_t sequence) {
    v1::Request q;
    q.set_session(clients[kSessions]->session());
    q.set_sequence(sequence);
    q.mutable_get_state()->set_handle(handles[kSessions]);
    const auto r = raw.call(q);
    ASSERT_TRUE(r && r->has_get_state());
  };
  call(requests[kSessions]);
  fence(2000);
  const std::size_t before = heap_in_use();
  for (int i = 0; i < kSessions; ++i) call(requests[i]);
  fence(2001);
  const std::size_t after = heap_in_use();
  const double per_entry = (static_cast<double>(after) - static_cast<double>(before)) / kSessions;
  std::printf("heap per cached entry of a %zu-byte request: %.0f bytes\n", requests[0].size(),
              per_entry);
  EXPECT_LT(per_entry, 64 * 1024);  // under 1/16 of the request
}

}  // namespace
}  // namespace wheelgait::server
