// Authenticated state blobs: the server appends a keyed MAC (libsodium crypto_auth,
// HMAC-SHA-512-256) to every blob it hands out and refuses any blob without a valid one, so a
// forged blob, or one from a server with another key, never reaches an environment. The env
// library stays free of crypto: it sees only the inner blob.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace wheelgait::server {

class StateMac {
 public:
  /// Bytes of the MAC appended to each blob.
  static constexpr std::size_t kTagBytes = 32;
  /// Bytes of a key.
  static constexpr std::size_t kKeyBytes = 32;

  /// A key from the OS CSPRNG (libsodium randombytes_buf).
  static std::string random_key();
  /// The key derived from a file of at least 32 secret bytes (BLAKE2b-256 of its contents);
  /// throws std::invalid_argument naming the file if it cannot be read or is too short.
  static std::string key_from_file(const std::string& path);

  /// `key` must have kKeyBytes bytes (std::invalid_argument otherwise).
  explicit StateMac(std::string key);

  /// blob || MAC(blob).
  std::string seal(std::string blob) const;
  /// The inner blob of a sealed one; std::invalid_argument if it is too short or its MAC does
  /// not verify (constant-time comparison).
  std::string_view open(std::string_view sealed) const;

 private:
  std::string key_;
};

}  // namespace wheelgait::server
