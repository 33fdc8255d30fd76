// Tests of bounded_parse.cc: the wire-format pre-check refuses what would parse into much more
// memory than its size, and accepts the largest valid requests.
#include "bounded_parse.h"

#include <gtest/gtest.h>
#include <malloc.h>

#include <functional>

#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait::server {
namespace {

WireScan scan(const v1::Request& q, const ParseBounds& b = {}) {
  const std::string bytes = q.SerializeAsString();
  return scan_wire(v1::Request::descriptor(), bytes.data(), bytes.size(), b);
}

/// For an accepted request: the parsed message's real heap use is at most 4x its size.
void expect_bounded(const v1::Request& q) {
  const std::string bytes = q.SerializeAsString();
  const WireScan s = scan(q);
  ASSERT_TRUE(s.ok) << s.error;
  v1::Request parsed;
  ASSERT_TRUE(parsed.ParseFromString(bytes));
  EXPECT_LE(static_cast<double>(parsed.SpaceUsedLong()), 4.0 * bytes.size() + 4096)
      << q.payload_case();
}

TEST(BoundedParse, MillionsOfEmptyBlobsAreRefusedBeforeParsing) {
  // Finding 3: a 4 MiB set_state of 2e6 empty blobs raised the peak RSS by 116 MB (29x).
  v1::Request q;
  q.mutable_set_state()->set_handle(1);
  for (int i = 0; i < 200000; ++i) q.mutable_set_state()->add_states("");
  const WireScan s = scan(q);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("wheelgait.v1.SetStateRequest.states has more than 4096 elements"),
            std::string::npos)
      << s.error;
  // Within the count, the expansion bound still refuses many small blobs.
  ParseBounds loose;
  loose.max_repeated_objects = 1 << 30;
  const WireScan t = scan(q, loose);
  EXPECT_FALSE(t.ok);
  EXPECT_NE(t.error.find("would take about"), std::string::npos) << t.error;
}

TEST(BoundedParse, OneByteVarintsThatBecomeEightAreBounded) {
  v1::Request q;
  for (int i = 0; i < 1 << 20; ++i) q.mutable_reset()->add_seeds(1);  // 1 MiB -> 8 MiB+
  const WireScan s = scan(q);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("seeds has more than 16384 elements"), std::string::npos) << s.error;
  // Without the count, the expansion estimate refuses them.
  ParseBounds loose;
  loose.max_repeated_scalars = 1 << 30;
  const WireScan t = scan(q, loose);
  EXPECT_FALSE(t.ok);
  EXPECT_NE(t.error.find("would take about"), std::string::npos) << t.error;
}

TEST(BoundedParse, RepeatedScalarsAreCounted) {
  v1::Request q;
  for (int i = 0; i < 2 * 1024 * 1024; ++i) q.mutable_step()->add_actions(1.0);  // 16 MiB
  const WireScan s = scan(q);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("wheelgait.v1.StepRequest.actions has more than 16384 elements"),
            std::string::npos)
      << s.error;
}

TEST(BoundedParse, LongStringsAndUnknownFieldsAreRefused) {
  v1::Request q;
  q.mutable_handshake()->set_client_name(std::string(1 << 20, 'n'));
  WireScan s = scan(q);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("wheelgait.v1.HandshakeRequest.client_name of 1048576 bytes"),
            std::string::npos)
      << s.error;
  // An unknown length-delimited field 99 of 100 KiB inside the envelope.
  std::string bytes = v1::Request().SerializeAsString();
  bytes += std::string("\x9a\x06", 2);      // field 99, wire type 2
  bytes += std::string("\x80\x80\x06", 3);  // length 98304
  bytes += std::string(98304, 'u');
  s = scan_wire(v1::Request::descriptor(), bytes.data(), bytes.size(), {});
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("unknown field 99"), std::string::npos) << s.error;
}

TEST(BoundedParse, MalformedWireDataIsRefused) {
  v1::Request q;
  q.mutable_step()->mutable_actions()->Add(1.0);
  std::string bytes = q.SerializeAsString();
  EXPECT_TRUE(scan_wire(v1::Request::descriptor(), bytes.data(), bytes.size(), {}).ok);
  const std::string cut = bytes.substr(0, bytes.size() - 3);
  EXPECT_FALSE(scan_wire(v1::Request::descriptor(), cut.data(), cut.size(), {}).ok);
  const std::string group = "\x0b";  // field 1, start group
  EXPECT_FALSE(scan_wire(v1::Request::descriptor(), group.data(), group.size(), {}).ok);
  const std::string long_varint(11, '\xff');
  EXPECT_FALSE(scan_wire(v1::Request::descriptor(), long_varint.data(), 11, {}).ok);
}

TEST(BoundedParse, TheLargestValidRequestsPassAndStayWithin4x) {
  v1::Request set;
  for (int i = 0; i < 4096; ++i) set.mutable_set_state()->add_states(std::string(1000, 's'));
  expect_bounded(set);
  v1::Request step;
  for (int i = 0; i < 8192; ++i) step.mutable_step()->add_actions(1.12842);
  expect_bounded(step);
  v1::Request reset;
  for (int i = 0; i < 4096; ++i) {
    reset.mutable_reset()->add_seeds(0xffffffffffffull + i);
    reset.mutable_reset()->add_mask(true);
    reset.mutable_reset()->add_dtheta_minus(1.0);
    for (int k = 0; k < 4; ++k) reset.mutable_reset()->add_post_impact(0.1);
  }
  expect_bounded(reset);
  v1::Request create;
  create.mutable_create()->set_num_envs(4096);
  create.mutable_create()->mutable_config()->mutable_parameters()->set_m_h(1.0);
  expect_bounded(create);
}

WireScan scan_bytes(const std::string& bytes) {
  return scan_wire(v1::Request::descriptor(), bytes.data(), bytes.size(), {});
}

/// Heap in use now (malloc's own count, mmapped blocks included).
std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

// Finding 1: 16 MB of `0x28 0x00` (Request field 5, unknown) passed the scan and took 9.4x its
// size parsed; request_id in a wrong wire type (fixed32) 7.3x.
TEST(BoundedParse, UnknownFieldsAndWrongWireTypesAreCounted) {
  std::string unknown;
  for (int i = 0; i < 8 << 20; ++i) unknown += std::string("\x28\x00", 2);
  WireScan s = scan_bytes(unknown);
  EXPECT_FALSE(s.ok);
  EXPECT_FALSE(s.malformed);
  EXPECT_NE(s.error.find("would take about"), std::string::npos) << s.error;
  // Refused as soon as the estimate passes 3x + 64 KiB: after about 3 of the 16 MB.
  EXPECT_NE(s.error.find("after its first 3"), std::string::npos) << s.error;
  std::string wrong_wire;  // field 1 (request_id, a varint) as fixed32: tag 0x0d
  for (int i = 0; i < 3 << 20; ++i) wrong_wire += std::string("\x0d\x01\x00\x00\x00", 5);
  s = scan_bytes(wrong_wire);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("would take about"), std::string::npos) << s.error;
  // A few unknown fields (a newer client's) still pass.
  v1::Request q;
  q.mutable_handshake()->set_protocol_version(1);
  std::string few = q.SerializeAsString();
  for (int i = 0; i < 100; ++i) few += std::string("\x28\x00", 2);
  EXPECT_TRUE(scan_bytes(few).ok) << scan_bytes(few).error;
}

// Finding 10: Request.step repeated 8 times with 16,384 actions each parsed into one StepRequest
// of 131,072 actions (the limit is 4 x max_batch_size = 16,384).
TEST(BoundedParse, ElementLimitsHoldOverAllOccurrences) {
  v1::Request one;
  for (int i = 0; i < 16384; ++i) one.mutable_step()->add_actions(0.5);
  const std::string part = one.SerializeAsString();
  ASSERT_TRUE(scan_bytes(part).ok);
  std::string eight;
  for (int i = 0; i < 8; ++i) eight += part;
  v1::Request merged;
  ASSERT_TRUE(merged.ParseFromString(eight));
  ASSERT_EQ(merged.step().actions_size(), 8 * 16384);  // what the parser would build
  const WireScan s = scan_bytes(eight);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.error.find("wheelgait.v1.StepRequest.actions has more than 16384 elements"),
            std::string::npos)
      << s.error;
  // Two packed chunks of one field in one occurrence add up too.
  v1::Request half;
  for (int i = 0; i < 10000; ++i) half.mutable_step()->add_actions(0.5);
  const std::string h = half.step().SerializeAsString();
  std::string step_twice = h + h;                       // StepRequest with actions twice: 20,000
  std::string body(1, static_cast<char>(13 << 3 | 2));  // Request.step, wire type 2
  ASSERT_EQ(v1::Request::descriptor()->FindFieldByNumber(13)->name(), "step");
  std::string len;
  for (std::size_t n = step_twice.size();; n >>= 7) {
    len += static_cast<char>((n & 0x7f) | (n >= 0x80 ? 0x80 : 0));
    if (n < 0x80) break;
  }
  EXPECT_FALSE(scan_bytes(body + len + step_twice).ok);
}

// The documented bound (parsed at most 3x the size + 64 KiB) holds for whatever the scan
// accepts: adversarial bodies just under each limit, parsed, take at most their estimate (real
// heap by malloc's count, 5% + 4 KiB tolerance for the parser's own rounding).
TEST(BoundedParse, WhatPassesTheScanStaysWithinItsEstimate) {
  const std::size_t kSize = 2 << 20;
  std::vector<std::pair<const char*, std::function<std::string(std::size_t)>>> bodies = {
      {"unknown varints",
       [](std::size_t n) {
         std::string b;
         while (b.size() < n) b += std::string("\x28\x00", 2);
         return b;
       }},
      {"request_id as fixed32",
       [](std::size_t n) {
         std::string b;
         while (b.size() < n) b += std::string("\x0d\x01\x00\x00\x00", 5);
         return b;
       }},
      {"unknown empty strings",
       [](std::size_t n) {
         std::string b;
         while (b.size() < n) b += std::string("\x2a\x00", 2);
         return b;
       }},
      {"empty state blobs",
       [](std::size_t n) {
         v1::Request q;
         q.mutable_set_state()->set_handle(1);
         for (std::size_t k = 0; k < n / 18; ++k)  // 18 bytes each on the wire
           q.mutable_set_state()->add_states(std::string(16, 'x'));
         return q.SerializeAsString();
       }},
      {"1-byte seeds",
       [](std::size_t n) {
         v1::Request q;
         for (std::size_t k = 0; k < n; ++k) q.mutable_reset()->add_seeds(1);  // 1 byte each
         return q.SerializeAsString();
       }},
  };
  for (auto& [name, make] : bodies) {
    // The largest prefix size (halving) that passes the scan, up to kSize.
    std::string body;
    for (std::size_t n = kSize; n >= 256; n /= 2) {
      body = make(n);
      if (scan_bytes(body).ok) break;
      body.clear();
    }
    ASSERT_FALSE(body.empty()) << name;
    const WireScan s = scan_bytes(body);
    ASSERT_TRUE(s.ok) << name << ": " << s.error;
    EXPECT_LE(static_cast<double>(s.estimated_bytes), 3.0 * body.size() + (64 << 10)) << name;
    malloc_trim(0);
    const std::size_t before = heap_in_use();
    auto* q = new v1::Request;
    ASSERT_TRUE(q->ParseFromString(body)) << name;
    const std::size_t used = heap_in_use() - before;
    delete q;
    EXPECT_LE(static_cast<double>(used), 1.05 * static_cast<double>(s.estimated_bytes) + 4096)
        << name << ": " << body.size() << " bytes took " << used << " parsed";
  }
}

}  // namespace
}  // namespace wheelgait::server
