#include "curve.h"

#include <sys/stat.h>

#include <cerrno>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "logging.h"

namespace wheelgait::server {
namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

bool is_z85_key(const std::string& s) {
  if (s.size() != 40) return false;
  std::uint8_t raw[32];
  return zmq_z85_decode(raw, s.c_str()) != nullptr;
}

}  // namespace

KeyPair generate_keypair() {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0) {
    throw std::runtime_error(std::string("zmq_curve_keypair: ") + zmq_strerror(zmq_errno()));
  }
  return {pub, sec};
}

std::string public_key_of(const std::string& secret_key) {
  char pub[41];
  if (!is_z85_key(secret_key) || zmq_curve_public(pub, secret_key.c_str()) != 0) {
    throw std::invalid_argument("not a Z85 CURVE secret key (40 characters expected)");
  }
  return pub;
}

void write_keypair(const std::string& prefix, const KeyPair& keys) {
  const std::string sec_path = prefix + ".key", pub_path = prefix + ".pub";
  {
    std::ofstream sec(sec_path, std::ios::trunc);
    if (!sec) throw std::runtime_error("cannot write " + sec_path);
    sec << "# wheelgait CURVE secret key (Z85). Keep private.\n" << keys.secret_key << "\n";
  }
  ::chmod(sec_path.c_str(), 0600);
  std::ofstream pub(pub_path, std::ios::trunc);
  if (!pub) throw std::runtime_error("cannot write " + pub_path);
  pub << "# wheelgait CURVE public key (Z85)\n" << keys.public_key << "\n";
}

std::string read_key_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("cannot read key file " + path);
  std::string line;
  while (std::getline(in, line)) {
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    if (!is_z85_key(line)) {
      throw std::invalid_argument("key file " + path + ": not a 40-character Z85 key");
    }
    return line;
  }
  throw std::invalid_argument("key file " + path + " holds no key");
}

std::set<std::string> read_allow_list(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("cannot read allow-list " + path);
  std::set<std::string> keys;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    if (!is_z85_key(line)) {
      throw std::invalid_argument("allow-list " + path + " line " + std::to_string(n) +
                                  ": not a 40-character Z85 public key");
    }
    keys.insert(line);
  }
  return keys;
}

ZapHandler::ZapHandler(zmq::context_t& context, std::set<std::string> allowed)
    : allowed_(std::move(allowed)), socket_(context, zmq::socket_type::rep) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind("inproc://zeromq.zap.01");
  thread_ = std::thread([this] { run(); });
}

ZapHandler::~ZapHandler() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

void ZapHandler::run() {
  zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
  while (!stop_) {
    try {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) == 0) continue;
      std::vector<zmq::message_t> frames;
      zmq::recv_result_t ok;
      do {
        frames.emplace_back();
        ok = socket_.recv(frames.back(), zmq::recv_flags::none);
      } while (ok && frames.back().more());
      // RFC 27: version, request id, domain, address, identity, mechanism, credentials...
      const std::string version = frames.size() > 0 ? frames[0].to_string() : "";
      const std::string request_id = frames.size() > 1 ? frames[1].to_string() : "";
      const std::string mechanism = frames.size() > 5 ? frames[5].to_string() : "";
      const std::string address = frames.size() > 3 ? frames[3].to_string() : "";
      std::string user, code = "400", text = "refused";
      if (version == "1.0" && mechanism == "CURVE" && frames.size() >= 7 &&
          frames[6].size() == 32) {
        char z85[41];
        zmq_z85_encode(z85, static_cast<const std::uint8_t*>(frames[6].data()), 32);
        if (allowed_.count(z85)) {
          user = z85;
          code = "200";
          text = "OK";
        } else {
          text = "client key not on the allow-list";
        }
      } else {
        text = "CURVE required";
      }
      (code == "200" ? accepted_ : refused_)++;
      Log(code == "200" ? LogLevel::kDebug : LogLevel::kWarn)
          << "ZAP " << code << " " << mechanism << " from " << address
          << (user.empty() ? "" : " key " + user) << ": " << text;
      const std::string reply[] = {"1.0", request_id, code, text, user, ""};
      for (int i = 0; i < 6; ++i) {
        socket_.send(zmq::buffer(reply[i]),
                     i < 5 ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      if (e.num() == ETERM) return;
      Log(LogLevel::kError) << "ZAP handler: " << e.what();
    }
  }
}

}  // namespace wheelgait::server
