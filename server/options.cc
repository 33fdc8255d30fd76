#include "options.h"

#include <limits>
#include <stdexcept>

namespace wheelgait::server {
namespace {

std::uint64_t parse_unsigned(const std::string& name, const std::string& text, std::uint64_t max) {
  std::size_t used = 0;
  unsigned long long value = 0;
  try {
    if (text.empty() || text[0] == '-') throw std::invalid_argument(text);
    value = std::stoull(text, &used, 10);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || value > max) {
    throw std::invalid_argument(name + " = '" + text + "': expected an integer in [0, " +
                                std::to_string(max) + "]");
  }
  return value;
}

}  // namespace

bool is_loopback_endpoint(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) == 0 || endpoint.rfind("inproc://", 0) == 0) return true;
  if (endpoint.rfind("tcp://", 0) != 0) return false;
  const std::string rest = endpoint.substr(6);
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos) return false;
  const std::string host = rest.substr(0, colon);
  if (host == "localhost" || host == "[::1]") return true;
  if (host.rfind("127.", 0) != 0) return false;
  int dots = 0;
  for (char ch : host) {
    if (ch == '.') {
      ++dots;
    } else if (ch < '0' || ch > '9') {
      return false;
    }
  }
  return dots == 3;
}

void ServerOptions::validate() const {
  if (threads < 1 || threads > 256) {
    throw std::invalid_argument("--threads = " + std::to_string(threads) + ": must be in [1, 256]");
  }
  if (limits.max_sessions == 0) throw std::invalid_argument("--max-sessions must be positive");
  if (limits.max_environments_per_session == 0) {
    throw std::invalid_argument("--max-envs-per-session must be positive");
  }
  if (limits.max_batch_size == 0) throw std::invalid_argument("--max-batch must be positive");
  if (limits.max_total_environments == 0)
    throw std::invalid_argument("--max-total-envs must be positive");
  if (limits.max_message_bytes < 1024) {
    throw std::invalid_argument(
        "--max-message-bytes = " + std::to_string(limits.max_message_bytes) + ": must be >= 1024");
  }
  if (limits.idle_timeout_ms == 0) throw std::invalid_argument("--idle-timeout must be positive");
  if (limits.request_deadline_ms == 0)
    throw std::invalid_argument("--request-deadline must be positive");
  if (limits.max_queued_per_peer == 0)
    throw std::invalid_argument("--max-queued-per-peer must be positive");
  if (limits.max_sessions_per_peer == 0)
    throw std::invalid_argument("--max-sessions-per-peer must be positive");
  if (limits.max_receive_bytes_per_connection != 0 &&
      limits.max_receive_bytes_per_connection < limits.max_message_bytes) {
    throw std::invalid_argument(
        "--max-receive-bytes = " + std::to_string(limits.max_receive_bytes_per_connection) +
        ": must be 0 (default) or >= --max-message-bytes");
  }
  if (limits.max_queued_reply_bytes_per_peer != 0 &&
      limits.max_queued_reply_bytes_per_peer < limits.max_message_bytes) {
    throw std::invalid_argument(
        "--max-queued-reply-bytes = " + std::to_string(limits.max_queued_reply_bytes_per_peer) +
        ": must be 0 (default) or >= --max-message-bytes");
  }
  if (curve_secret_key_file.empty() != curve_allow_file.empty()) {
    throw std::invalid_argument("CURVE needs both --curve-secret-key and --curve-allow");
  }
  std::vector<std::string> all = extra_binds;
  all.insert(all.begin(), bind);
  for (const std::string& e : all) {
    if (!is_loopback_endpoint(e) && !curve() && !insecure) {
      throw std::invalid_argument("--bind " + e +
                                  " is not loopback: configure CURVE (--curve-secret-key and "
                                  "--curve-allow) or pass --insecure");
    }
  }
}

std::string help_text() {
  return R"(Usage: wheelgait-server [options]

Serves wheelgait environments over ZeroMQ (protocol wheelgait.v1, proto/wheelgait/v1/).

Options:
  --help                       print this text and exit
  --bind ENDPOINT              endpoint to bind (default tcp://127.0.0.1:5555; port * = any);
                               repeat to bind more, e.g. --bind ipc:///tmp/wheelgait.sock
  --threads N                  worker threads (default 2)
  --max-sessions N             concurrent sessions (default 32)
  --max-envs-per-session N     environment handles per session (default 8)
  --max-batch N                sub-environments per handle (default 4096)
  --max-total-envs N           sub-environments over all sessions (default 65536)
  --max-message-bytes N        largest frame accepted; larger ones drop the peer (default 16 MiB)
  --idle-timeout SECONDS       close sessions idle this long (default 600)
  --peer-timeout-ms MS         close heartbeat sessions (HandshakeRequest.heartbeats) after this
                               long without a request or heartbeat; 0: off (default 10000)
  --max-sweep-points N         grid points per sweep request (default 100000)
  --request-deadline MS         worker time one request may take; then it stops, changes
                               nothing and is answered DEADLINE_EXCEEDED (default 60000)
  --max-queued-per-peer N      requests of one peer on the workers at once (default 8)
  --max-sessions-per-peer N    sessions open per connection and per CURVE key (default 8)
  --max-reply-cache-bytes N    cached replies of all sessions, oldest evicted first (256 MiB)
  --max-queued-request-bytes N requests on the workers in all (default 256 MiB)
  --max-receive-bytes N        bytes buffered from one connection (default 2 x message limit)
  --max-queued-reply-bytes N   replies queued to one connection that does not read; past it
                               they are dropped (default 8 x message limit)
  --state-key FILE             key state blobs' MAC with FILE (>= 32 secret bytes) so blobs
                               survive a restart (default: a random key per server)
  --curve-secret-key FILE      enable CurveZMQ with this server secret key (Z85 text)
  --curve-allow FILE           allowed client public keys, Z85, one per line ('#' comments)
  --insecure                   allow a non-loopback bind without CURVE
  --log-level LEVEL            debug, info, warn, error or off (default info)
  --gen-keys PREFIX            write a CURVE key pair to PREFIX.key and PREFIX.pub, and exit

Binding anything but loopback requires CURVE or --insecure. SIGINT / SIGTERM stop the server.
)";
}

CommandLine parse_command_line(const std::vector<std::string>& args) {
  CommandLine cl;
  ServerOptions& o = cl.options;
  constexpr std::uint64_t kU32 = std::numeric_limits<std::uint32_t>::max();
  bool bind_seen = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
      return args[++i];
    };
    if (a == "--help" || a == "-h") {
      cl.action = CommandLine::Action::kHelp;
    } else if (a == "--bind") {
      if (bind_seen) {
        o.extra_binds.push_back(value());
      } else {
        o.bind = value();
        bind_seen = true;
      }
    } else if (a == "--threads") {
      o.threads = static_cast<int>(parse_unsigned(a, value(), 256));
    } else if (a == "--max-sessions") {
      o.limits.max_sessions = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-envs-per-session") {
      o.limits.max_environments_per_session =
          static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-batch") {
      o.limits.max_batch_size = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-total-envs") {
      o.limits.max_total_environments = parse_unsigned(a, value(), std::uint64_t{1} << 40);
    } else if (a == "--max-message-bytes") {
      o.limits.max_message_bytes = parse_unsigned(a, value(), std::uint64_t{1} << 31);
    } else if (a == "--idle-timeout") {
      o.limits.idle_timeout_ms =
          static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32 / 1000) * 1000);
    } else if (a == "--peer-timeout-ms") {
      o.limits.peer_timeout_ms = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-sweep-points") {
      o.limits.max_sweep_points = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--request-deadline") {
      o.limits.request_deadline_ms = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-queued-per-peer") {
      o.limits.max_queued_per_peer = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-sessions-per-peer") {
      o.limits.max_sessions_per_peer = static_cast<std::uint32_t>(parse_unsigned(a, value(), kU32));
    } else if (a == "--max-reply-cache-bytes") {
      o.limits.max_reply_cache_bytes = parse_unsigned(a, value(), std::uint64_t{1} << 40);
    } else if (a == "--max-queued-request-bytes") {
      o.limits.max_queued_request_bytes = parse_unsigned(a, value(), std::uint64_t{1} << 40);
    } else if (a == "--max-receive-bytes") {
      o.limits.max_receive_bytes_per_connection =
          parse_unsigned(a, value(), std::uint64_t{1} << 40);
    } else if (a == "--max-queued-reply-bytes") {
      o.limits.max_queued_reply_bytes_per_peer = parse_unsigned(a, value(), std::uint64_t{1} << 40);
    } else if (a == "--state-key") {
      o.state_key_file = value();
    } else if (a == "--curve-secret-key") {
      o.curve_secret_key_file = value();
    } else if (a == "--curve-allow") {
      o.curve_allow_file = value();
    } else if (a == "--insecure") {
      o.insecure = true;
    } else if (a == "--log-level") {
      o.log_level = value();
    } else if (a == "--gen-keys") {
      cl.action = CommandLine::Action::kGenKeys;
      cl.gen_keys_prefix = value();
    } else {
      throw std::invalid_argument("unknown option '" + a + "' (see --help)");
    }
  }
  if (cl.action == CommandLine::Action::kServe) o.validate();
  return cl;
}

}  // namespace wheelgait::server
