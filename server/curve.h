// CurveZMQ support: Z85 key files, the client allow-list and the ZAP handler that enforces it.
#pragma once

#include <atomic>
#include <set>
#include <string>
#include <thread>
#include <zmq.hpp>

namespace wheelgait::server {

/// A CURVE key pair as 40-character Z85 strings.
struct KeyPair {
  std::string public_key;
  std::string secret_key;
};

/// A fresh key pair (zmq_curve_keypair). Throws std::runtime_error if libzmq lacks CURVE.
KeyPair generate_keypair();
/// The public key of a Z85 secret key (zmq_curve_public); throws std::invalid_argument.
std::string public_key_of(const std::string& secret_key);
/// Writes PREFIX.key (the secret key, mode 0600) and PREFIX.pub (the public key), one Z85 line
/// each with a '#' comment header. Throws std::runtime_error on I/O errors.
void write_keypair(const std::string& prefix, const KeyPair& keys);
/// Reads the first 40-character Z85 key of a key file ('#' lines and blanks skipped). Throws
/// std::invalid_argument naming the file when there is none.
std::string read_key_file(const std::string& path);
/// Reads an allow-list: every non-comment line is a 40-character Z85 public key. Throws
/// std::invalid_argument naming the file and line of a malformed key.
std::set<std::string> read_allow_list(const std::string& path);

/// Answers ZAP requests (RFC 27) on inproc://zeromq.zap.01 of `context`: a CURVE client is
/// accepted (status 200, User-Id = its Z85 public key) when its key is on the allow-list, refused
/// (400) otherwise; any other mechanism is refused. Must be started before the server socket binds.
class ZapHandler {
 public:
  ZapHandler(zmq::context_t& context, std::set<std::string> allowed);
  ~ZapHandler();
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;

  bool allowed(const std::string& z85_key) const { return allowed_.count(z85_key) != 0; }
  long accepted() const { return accepted_; }
  long refused() const { return refused_; }

 private:
  void run();

  std::set<std::string> allowed_;
  zmq::socket_t socket_;
  std::atomic<bool> stop_{false};
  std::atomic<long> accepted_{0}, refused_{0};
  std::thread thread_;
};

}  // namespace wheelgait::server
