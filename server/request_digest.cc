#include "request_digest.h"

#include <sodium.h>

#include <stdexcept>

namespace wheelgait::server {

static_assert(sizeof(RequestDigest{}.hash) == crypto_generichash_BYTES);  // 32

RequestDigest RequestDigest::of(const void* data, std::size_t size) {
  static const int ok = sodium_init();  // picks the fastest BLAKE2b for this CPU
  if (ok < 0) throw std::runtime_error("libsodium could not be initialized");
  RequestDigest d;
  d.size = size;
  crypto_generichash(d.hash.data(), d.hash.size(), static_cast<const unsigned char*>(data), size,
                     nullptr, 0);
  return d;
}

}  // namespace wheelgait::server
