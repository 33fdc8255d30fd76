// Tests of state_mac.cc: blobs sealed by one key open with it only; any changed byte is refused.
#include "state_mac.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <stdexcept>

namespace wheelgait::server {
namespace {

std::string error_of(const StateMac& mac, const std::string& sealed) {
  try {
    mac.open(sealed);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(StateMac, SealedBlobsOpenWithTheirKeyOnly) {
  const StateMac mac(StateMac::random_key()), other(StateMac::random_key());
  const std::string blob = "a state blob \x01\x02";
  const std::string sealed = mac.seal(blob);
  ASSERT_EQ(sealed.size(), blob.size() + StateMac::kTagBytes);
  EXPECT_EQ(mac.open(sealed), blob);
  EXPECT_NE(error_of(other, sealed).find("not authenticated by this server"), std::string::npos);
}

TEST(StateMac, EveryChangedByteIsRefused) {
  const StateMac mac(StateMac::random_key());
  const std::string sealed = mac.seal(std::string(300, 'b'));
  for (std::size_t i = 0; i < sealed.size(); ++i) {
    std::string forged = sealed;
    forged[i] ^= 0x01;
    EXPECT_NE(error_of(mac, forged), "") << "byte " << i;
  }
  EXPECT_NE(error_of(mac, sealed.substr(0, sealed.size() - 1)), "");
  EXPECT_NE(error_of(mac, "short").find("shorter than its MAC"), std::string::npos);
}

TEST(StateMac, KeysFromTheSameFileAgree) {
  const std::string path = "/tmp/wheelgait-state-key-" + std::to_string(::getpid());
  std::ofstream(path) << std::string(40, 'k');
  const StateMac a(StateMac::key_from_file(path)), b(StateMac::key_from_file(path));
  EXPECT_EQ(b.open(a.seal("blob")), "blob");
  std::ofstream(path) << "too short";
  EXPECT_THROW(StateMac::key_from_file(path), std::invalid_argument);
  ::unlink(path.c_str());
  EXPECT_THROW(StateMac::key_from_file(path), std::invalid_argument);
  EXPECT_THROW(StateMac(std::string(5, 'k')), std::invalid_argument);
}

}  // namespace
}  // namespace wheelgait::server
