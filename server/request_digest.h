// What the reply cache keeps of a request (server.cc): its size and BLAKE2b-256 digest, so the
// memory of a cached entry does not grow with the request (16 MiB requests are allowed).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace wheelgait::server {

/// The size and unkeyed BLAKE2b-256 digest (libsodium's crypto_generichash, 32 bytes) of a
/// request's bytes. Equal digests stand for byte-identical requests: a different request with
/// the same digest is a BLAKE2b collision (about 2^128 work), and would only replay the cached
/// reply of its own session to the session's owner.
struct RequestDigest {
  std::uint64_t size = 0;
  std::array<unsigned char, 32> hash{};

  static RequestDigest of(const void* data, std::size_t size);
  bool operator==(const RequestDigest& o) const { return size == o.size && hash == o.hash; }
  bool operator!=(const RequestDigest& o) const { return !(*this == o); }
};

}  // namespace wheelgait::server
