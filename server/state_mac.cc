#include "state_mac.h"

#include <sodium.h>

#include <fstream>
#include <iterator>
#include <stdexcept>

namespace wheelgait::server {
namespace {

void init_sodium() {
  static const int ok = sodium_init();
  if (ok < 0) throw std::runtime_error("libsodium could not be initialized");
}

static_assert(StateMac::kTagBytes == crypto_auth_BYTES);
static_assert(StateMac::kKeyBytes == crypto_auth_KEYBYTES);

}  // namespace

std::string StateMac::random_key() {
  init_sodium();
  std::string key(kKeyBytes, '\0');
  randombytes_buf(key.data(), key.size());
  return key;
}

std::string StateMac::key_from_file(const std::string& path) {
  init_sodium();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("--state-key " + path + ": cannot read the file");
  const std::string secret((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (secret.size() < 32) {
    throw std::invalid_argument("--state-key " + path + ": " + std::to_string(secret.size()) +
                                " bytes; at least 32 secret bytes are needed");
  }
  std::string key(kKeyBytes, '\0');
  crypto_generichash(reinterpret_cast<unsigned char*>(key.data()), key.size(),
                     reinterpret_cast<const unsigned char*>(secret.data()), secret.size(), nullptr,
                     0);
  return key;
}

StateMac::StateMac(std::string key) : key_(std::move(key)) {
  init_sodium();
  if (key_.size() != kKeyBytes) {
    throw std::invalid_argument("state MAC key of " + std::to_string(key_.size()) +
                                " bytes: expected " + std::to_string(kKeyBytes));
  }
}

std::string StateMac::seal(std::string blob) const {
  unsigned char tag[kTagBytes];
  crypto_auth(tag, reinterpret_cast<const unsigned char*>(blob.data()), blob.size(),
              reinterpret_cast<const unsigned char*>(key_.data()));
  blob.append(reinterpret_cast<const char*>(tag), kTagBytes);
  return blob;
}

std::string_view StateMac::open(std::string_view sealed) const {
  if (sealed.size() < kTagBytes) {
    throw std::invalid_argument("a state blob of " + std::to_string(sealed.size()) +
                                " bytes is shorter than its MAC");
  }
  const std::string_view blob = sealed.substr(0, sealed.size() - kTagBytes);
  const auto* tag = reinterpret_cast<const unsigned char*>(sealed.data() + blob.size());
  if (crypto_auth_verify(tag, reinterpret_cast<const unsigned char*>(blob.data()), blob.size(),
                         reinterpret_cast<const unsigned char*>(key_.data())) != 0) {
    throw std::invalid_argument(
        "the state blob is not authenticated by this server (forged, corrupt, or from a server "
        "with another --state-key)");
  }
  return blob;
}

}  // namespace wheelgait::server
