// Tests of logging.cc: escaping, the cap on client text, and protobuf's messages under our level.
#include "logging.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait::server {
namespace {

TEST(Logging, EscapeWritesControlCharactersAsHex) {
  EXPECT_EQ(escape("plain text 123"), "plain text 123");
  EXPECT_EQ(escape("a\nb\r\x1b[31m\x7f"), "a\\x0ab\\x0d\\x1b[31m\\x7f");
  EXPECT_EQ(escape("back\\slash"), "back\\\\slash");
  EXPECT_EQ(escape(std::string("nul\0x", 5)), "nul\\x00x");
  EXPECT_EQ(escape("\xc3\xa9"), "\\xc3\\xa9");  // non-ASCII too: the log stays ASCII
  EXPECT_EQ(escape("abcdef", 3), "abc...(6 bytes)");
}

TEST(Logging, ClipCapsClientText) {
  EXPECT_EQ(clip("short"), "short");
  const std::string big(1 << 20, 'x');
  const std::string c = clip(big);
  EXPECT_EQ(c, std::string(kMaxClientText, 'x') + "...(1048576 bytes)");
}

TEST(Logging, ANewlineInClientTextCannotForgeALine) {
  // Finding 5: a newline in client_name wrote a second, forged log line.
  set_log_level(LogLevel::kInfo);
  ::testing::internal::CaptureStderr();
  log_line(LogLevel::kInfo, "session opened by 'x'\n2026-01-01T00:00:00.000Z INFO forged");
  const std::string out = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_NE(out.find("'x'\\x0a2026-01-01"), std::string::npos) << out;
}

TEST(Logging, ALongMessageIsCapped) {
  set_log_level(LogLevel::kInfo);
  ::testing::internal::CaptureStderr();
  log_line(LogLevel::kInfo, std::string(1 << 20, 'n'));
  const std::string out = ::testing::internal::GetCapturedStderr();
  EXPECT_LT(out.size(), kMaxLogMessage + 100);
  EXPECT_NE(out.find("...(1048576 bytes)"), std::string::npos);
}

/// Parses a HandshakeRequest whose client_name is not UTF-8 (protobuf logs an ERROR for it).
bool parse_invalid_utf8() {
  v1::HandshakeRequest h;
  h.set_client_name("ok");
  std::string bytes = h.SerializeAsString();
  bytes[bytes.size() - 1] = '\xff';
  v1::HandshakeRequest out;
  return out.ParseFromString(bytes);
}

TEST(Logging, ProtobufMessagesFollowTheServersLevel) {
  // Finding 5: with --log-level off protobuf still wrote a line per non-UTF-8 string.
  route_protobuf_logs();
  set_log_level(LogLevel::kOff);
  ::testing::internal::CaptureStderr();
  EXPECT_FALSE(parse_invalid_utf8());
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  set_log_level(LogLevel::kError);
  ::testing::internal::CaptureStderr();
  EXPECT_FALSE(parse_invalid_utf8());
  const std::string out = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(out.find("ERROR protobuf "), std::string::npos) << out;
  EXPECT_NE(out.find("UTF-8"), std::string::npos) << out;
  set_log_level(LogLevel::kInfo);
}

}  // namespace
}  // namespace wheelgait::server
