// Tests of request_digest.cc: BLAKE2b-256 (RFC 7693's parameters; values from Python's
// hashlib.blake2b(digest_size=32)) and equality only for byte-identical requests.
#include "request_digest.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace wheelgait::server {
namespace {

std::string hex(const RequestDigest& d) {
  std::string out;
  char buf[3];
  for (unsigned char c : d.hash) {
    std::snprintf(buf, sizeof buf, "%02x", c);
    out += buf;
  }
  return out;
}

TEST(RequestDigest, IsBlake2b256AndTheSize) {
  const RequestDigest abc = RequestDigest::of("abc", 3);
  EXPECT_EQ(abc.size, 3u);
  EXPECT_EQ(hex(abc), "bddd813c634239723171ef3fee98579b94964e3bb1cb3e427262c8c068d52319");
  const RequestDigest empty = RequestDigest::of("", 0);
  EXPECT_EQ(empty.size, 0u);
  EXPECT_EQ(hex(empty), "0e5751c026e543b2e8ab2eb06099daa1d1e5df47778f7787faab45cdf12fe3a8");
}

TEST(RequestDigest, EqualOnlyForTheSameBytes) {
  std::string a(1 << 20, '\0');
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = static_cast<char>(i * 2654435761u >> 13);
  const RequestDigest da = RequestDigest::of(a.data(), a.size());
  EXPECT_TRUE(da == RequestDigest::of(std::string(a).data(), a.size()));
  for (std::size_t at : {std::size_t{0}, a.size() / 2, a.size() - 1}) {
    std::string b = a;
    b[at] = static_cast<char>(b[at] ^ 0x80);
    EXPECT_TRUE(da != RequestDigest::of(b.data(), b.size())) << "byte " << at;
  }
  EXPECT_TRUE(da != RequestDigest::of(a.data(), a.size() - 1));  // a prefix
  RequestDigest same_hash = da;
  same_hash.size += 1;
  EXPECT_FALSE(da == same_hash);  // the size is compared too
  EXPECT_EQ(sizeof(RequestDigest), 40u);
}

}  // namespace
}  // namespace wheelgait::server
