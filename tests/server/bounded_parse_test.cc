// Tests of bounded_parse.cc: the wire-format pre-check refuses what would parse into much more
// memory than its size, and accepts the largest valid requests.
#include "bounded_parse.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace wheelgait::server
