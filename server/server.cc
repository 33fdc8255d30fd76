#include "server.h"

#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "bounded_parse.h"
#include "connections.h"
#include "curve.h"
#include "dispatch.h"
#include "ipc_path.h"
#include "logging.h"
#include "scheduler.h"
#include "session.h"
#include "state_mac.h"
#include "status.h"
#include "wheelgait/stride.h"
#include "wheelgait/v1/wheelgait.pb.h"
#include "worker.h"

namespace wheelgait::server {
namespace {

constexpr std::uint32_t kProtocolVersion = 1;
constexpr std::uint32_t kProtocolMinor = 1;  // protocol 1.1
constexpr int kPollMs = 50;                  // bounds the stop latency
constexpr int kMaxBurst = 256;               // messages read per poll round before serving workers
// ... and at most this long (a flood of large bodies must not hold the workers' results back):
// the worker results are collected between bursts.
constexpr auto kBurstBudget = std::chrono::milliseconds(2);
constexpr auto kExpiryPeriod = std::chrono::milliseconds(500);
constexpr std::size_t kMaxFrames = 3;                      // routing id, delimiter, body
constexpr std::size_t kTrimAfterBytes = 1u << 20;          // malloc_trim after larger requests
constexpr auto kShutdownDrain = std::chrono::seconds(10);  // for Jobs still on the workers

std::string hex(std::uint64_t v) {
  std::ostringstream s;
  s << "0x" << std::hex << v;
  return s.str();
}

/// The handle a handle-based request names, or 0.
std::uint64_t handle_of(const v1::Request& q) {
  switch (q.payload_case()) {
    case v1::Request::kReset:
      return q.reset().handle();
    case v1::Request::kStep:
      return q.step().handle();
    case v1::Request::kGetState:
      return q.get_state().handle();
    case v1::Request::kSetState:
      return q.set_state().handle();
    case v1::Request::kClose:
      return q.close().handle();
    default:
      return 0;
  }
}

bool names_handle(const v1::Request& q) {
  switch (q.payload_case()) {
    case v1::Request::kReset:
    case v1::Request::kStep:
    case v1::Request::kGetState:
    case v1::Request::kSetState:
    case v1::Request::kClose:
      return true;
    default:
      return false;
  }
}

/// ZMQ_MAXMSGSIZE: frames up to twice the limit reach the server, which answers them with
/// RESOURCE_EXHAUSTED; larger ones make ZeroMQ drop the connection (no hook to reply).
std::int64_t hard_max_message_bytes(std::uint64_t limit) {
  return limit > static_cast<std::uint64_t>(INT64_MAX / 2) ? INT64_MAX
                                                           : static_cast<std::int64_t>(2 * limit);
}

std::string version_text(std::uint32_t version, std::uint32_t minor) {
  return std::to_string(version) + "." + std::to_string(minor);
}

}  // namespace

Server::Server(ServerOptions options) : options_(std::move(options)), context_(1) {
  options_.validate();
  set_log_level(parse_log_level(options_.log_level));
  route_protobuf_logs();
  if (options_.state_mac_key.empty()) {
    options_.state_mac_key = options_.state_key_file.empty()
                                 ? StateMac::random_key()
                                 : StateMac::key_from_file(options_.state_key_file);
  }
  if (options_.curve()) {
    secret_key_ = read_key_file(options_.curve_secret_key_file);
    public_key_ = public_key_of(secret_key_);
    zap_ = std::make_unique<ZapHandler>(context_, read_allow_list(options_.curve_allow_file));
  }
  sessions_ = std::make_unique<SessionTable>(
      options_.limits.max_sessions, std::chrono::milliseconds(options_.limits.idle_timeout_ms),
      options_.limits.max_sessions_per_peer, options_.limits.reply_cache_bytes());
}

Server::~Server() { stop(); }

void Server::start() {
  if (running_) return;
  auto router = std::make_unique<zmq::socket_t>(context_, zmq::socket_type::router);
  router->set(zmq::sockopt::linger, 0);
  router->set(zmq::sockopt::router_mandatory, 1);
  router->set(zmq::sockopt::maxmsgsize, hard_max_message_bytes(options_.limits.max_message_bytes));
  // Byte budgets per connection, as ZeroMQ's watermarks in messages of the largest size.
  const auto messages = [&](std::uint64_t bytes, std::uint64_t at_least) {
    return static_cast<int>(std::max<std::uint64_t>(
        at_least, std::min<std::uint64_t>(1000, bytes / options_.limits.max_message_bytes)));
  };
  router->set(zmq::sockopt::sndhwm, messages(options_.limits.queued_reply_bytes_per_peer(), 8));
  router->set(zmq::sockopt::rcvhwm, messages(options_.limits.receive_bytes_per_connection(), 1));
  router->set(zmq::sockopt::heartbeat_ivl, 1000);
  router->set(zmq::sockopt::heartbeat_timeout, 5000);
  router->set(zmq::sockopt::heartbeat_ttl, 5000);
  router->set(zmq::sockopt::handshake_ivl, 5000);
  if (options_.curve()) {
    router->set(zmq::sockopt::curve_server, 1);
    router->set(zmq::sockopt::curve_secretkey, secret_key_);
    router->set(zmq::sockopt::zap_domain, "wheelgait");
  }
  std::ostringstream monitor;
  monitor << "wheelgait-monitor-" << static_cast<const void*>(this);
  auto tracker = std::make_unique<ConnectionTracker>(context_, *router, monitor.str());
  std::vector<std::string> binds = options_.extra_binds;
  binds.insert(binds.begin(), options_.bind);
  endpoints_.clear();
  ipc_files_.clear();
  for (const std::string& b : binds) {
    IpcLock lock = claim_ipc(b);  // never take over the socket file of a live server
    try {
      router->bind(b);
    } catch (const zmq::error_t& e) {
      throw std::runtime_error("cannot bind " + b + ": " + e.what());
    }
    endpoints_.push_back(router->get(zmq::sockopt::last_endpoint));
    ipc_files_.push_back(ipc_file_of(endpoints_.back(), std::move(lock)));
  }
  router_ = std::move(router);
  connections_ = std::move(tracker);
  std::ostringstream prefix;
  prefix << "wheelgait-worker-" << static_cast<const void*>(this) << "-";
  dispatcher_ = std::make_unique<Dispatcher>(options_, &stop_, &stats_.started);
  scheduler_ = std::make_unique<Scheduler>(options_.threads);
  // The workers, then the express lane (scheduler.h).
  for (int i = 0; i < options_.threads + Scheduler::express(); ++i) {
    const auto lane = i < options_.threads ? Scheduler::Lane::kWorker : Scheduler::Lane::kExpress;
    workers_.push_back(
        std::make_unique<Worker>(context_, *scheduler_, prefix.str() + std::to_string(i), lane));
  }
  stop_ = false;
  running_ = true;
  thread_ = std::thread([this] { run(); });
  std::string listening;
  for (const auto& e : endpoints_) listening += (listening.empty() ? "" : ", ") + e;
  Log(LogLevel::kInfo) << "wheelgait-server listening on " << listening << " (" << options_.threads
                       << " workers, " << (options_.curve() ? "CURVE" : "no encryption") << ")";
}

void Server::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (running_) {
    // The router socket is closed: remove the socket files of ipc endpoints (not abstract
    // ones) that are still this server's.
    for (const IpcFile& f : ipc_files_) unlink_if_ours(f);
  }
  running_ = false;
}

void Server::run() {
  std::vector<zmq::pollitem_t> items;
  items.push_back({router_->handle(), 0, ZMQ_POLLIN, 0});
  for (auto& w : workers_) items.push_back({w->socket().handle(), 0, ZMQ_POLLIN, 0});
  auto next_expiry = Clock::now() + kExpiryPeriod;
  while (!stop_) {
    try {
      zmq::poll(items.data(), items.size(), std::chrono::milliseconds(kPollMs));
      for (std::size_t w = 0; w < workers_.size(); ++w) {
        if (!(items[w + 1].revents & ZMQ_POLLIN)) continue;
        while (Job* job = workers_[w]->take()) on_done(static_cast<int>(w), job);
      }
      if (items[0].revents & ZMQ_POLLIN) {
        const auto burst_end = Clock::now() + kBurstBudget;
        for (int n = 0; n < kMaxBurst && Clock::now() < burst_end; ++n) {
          std::vector<zmq::message_t> frames;
          if (!receive_message(&frames)) break;
          if (!frames.empty()) on_message(frames);
        }
      }
      if (Clock::now() >= next_expiry) {
        expire_sessions();
        next_expiry = Clock::now() + kExpiryPeriod;
      }
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      if (e.num() == ETERM) break;
      Log(LogLevel::kError) << "router: " << e.what();
    } catch (const std::exception& e) {
      Log(LogLevel::kError) << "router: " << e.what();
    }
  }
  drain_at_shutdown();
  scheduler_->stop();
  workers_.clear();  // joins them: each ends after its current slice
  scheduler_.reset();
  dispatcher_.reset();
  // Let the last replies (UNAVAILABLE) leave before the socket closes.
  router_->set(zmq::sockopt::linger, 1000);
  router_.reset();
  connections_.reset();
  Log(LogLevel::kInfo) << "wheelgait-server stopped";
}

bool Server::receive_message(std::vector<zmq::message_t>* frames) {
  // All frames of one message are read, but at most kMaxFrames are kept: the frames of a
  // message with more, or with more bytes in all than max_message_bytes, are freed as they are
  // read and the peer gets RESOURCE_EXHAUSTED.
  zmq::message_t frame;
  if (!router_->recv(frame, zmq::recv_flags::dontwait)) return false;
  std::size_t count = 0, bytes = 0;
  for (;;) {
    const bool more = frame.more();
    if (count++ > 0) bytes += frame.size();  // the routing id is the router's own
    if (frames->size() < kMaxFrames) frames->push_back(std::move(frame));
    if (!more) break;
    frame = zmq::message_t();
    (void)router_->recv(frame, zmq::recv_flags::none);
  }
  if (count > kMaxFrames || bytes > options_.limits.max_message_bytes) {
    ++stats_.requests;
    Route route;
    route.routing_id = (*frames)[0].to_string();
    route.delimiter = frames->size() >= 2 && (*frames)[1].size() == 0;
    frames->clear();
    reply_error(route, 0, 0, 0,
                bytes > options_.limits.max_message_bytes ? v1::STATUS_CODE_RESOURCE_EXHAUSTED
                                                          : v1::STATUS_CODE_INVALID_ARGUMENT,
                std::string(bytes > options_.limits.max_message_bytes ? "" : "malformed: ") +
                    "a message of " + std::to_string(count) + " frames and " +
                    std::to_string(bytes) + " bytes: at most " + std::to_string(kMaxFrames) +
                    " frames and " + std::to_string(options_.limits.max_message_bytes) +
                    " bytes in all (ServerLimits.max_message_bytes)");
  }
  return true;
}

void Server::drain_at_shutdown() {
  // Every Job on the pool is cancelled and comes back (queued ones UNAVAILABLE at once, running
  // ones at their next slice boundary or item check) and is answered; what is left after
  // kShutdownDrain is answered UNAVAILABLE here. Every returned Job is freed.
  scheduler_->shutdown();
  const auto until = Clock::now() + kShutdownDrain;
  std::vector<zmq::pollitem_t> items;
  for (auto& w : workers_) items.push_back({w->socket().handle(), 0, ZMQ_POLLIN, 0});
  while (outstanding_ > 0 && Clock::now() < until) {
    try {
      zmq::poll(items.data(), items.size(), std::chrono::milliseconds(kPollMs));
      for (std::size_t w = 0; w < workers_.size(); ++w) {
        while (Job* job = workers_[w]->take()) on_done(static_cast<int>(w), job);
      }
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) break;
    }
  }
  for (Session* s : sessions_->in_flight()) {
    reply_error(s->in_flight_route, 0, s->id, s->in_flight_sequence, v1::STATUS_CODE_UNAVAILABLE,
                "the server is shutting down");
  }
}

void Server::on_message(std::vector<zmq::message_t>& frames) {
  ++stats_.requests;
  Route route;
  route.routing_id = frames[0].to_string();
  route.delimiter = frames.size() >= 2 && frames[1].size() == 0;
  route.connection = connections_->connection_of(frames.back());
  const std::size_t body_index = route.delimiter ? 2 : 1;
  if (frames.size() != body_index + 1) {
    reply_error(route, 0, 0, 0, v1::STATUS_CODE_INVALID_ARGUMENT,
                "malformed: expected one body frame (optionally after an empty delimiter), got " +
                    std::to_string(frames.size() - 1) + " frames");
    return;
  }
  if (frames[body_index].size() > options_.limits.max_message_bytes) {
    reply_error(route, 0, 0, 0, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                "a request of " + std::to_string(frames[body_index].size()) +
                    " bytes exceeds the server's max_message_bytes of " +
                    std::to_string(options_.limits.max_message_bytes));
    return;
  }
  std::string user;
  if (options_.curve()) {
    try {
      const char* id = frames[body_index].gets("User-Id");
      if (id) user = id;
    } catch (const zmq::error_t&) {
    }
  }
  on_request(route, user, frames[body_index]);
}

void Server::on_request(const Route& route, const std::string& user, zmq::message_t& body) {
  auto job = std::make_unique<Job>();
  v1::Request& q = job->request;
  // Bounded parsing: the wire format is scanned against the limits before anything is parsed.
  ParseBounds bounds;
  bounds.max_repeated_objects = options_.limits.max_batch_size;
  bounds.max_repeated_scalars = 4 * std::size_t{options_.limits.max_batch_size};
  bounds.max_string_bytes = options_.limits.max_state_bytes;
  const WireScan scan = scan_wire(v1::Request::descriptor(), body.data(), body.size(), bounds);
  if (!scan.ok) {
    reply_error(
        route, 0, 0, 0,
        scan.malformed ? v1::STATUS_CODE_INVALID_ARGUMENT : v1::STATUS_CODE_RESOURCE_EXHAUSTED,
        std::string(scan.malformed ? "malformed: " : "") + "request of " +
            std::to_string(body.size()) + " bytes refused before parsing: " + scan.error);
    return;
  }
  if (body.size() > static_cast<std::size_t>(INT32_MAX) ||
      !q.ParseFromArray(body.data(), static_cast<int>(body.size()))) {
    reply_error(route, 0, 0, 0, v1::STATUS_CODE_INVALID_ARGUMENT,
                "malformed: could not parse " + std::to_string(body.size()) +
                    " bytes as a wheelgait.v1.Request");
    return;
  }
  // Unknown fields are not kept (a queued request holds only what it uses); an unknown payload
  // is answered UNIMPLEMENTED below.
  const bool unknown_payload = q.payload_case() == v1::Request::PAYLOAD_NOT_SET &&
                               !q.GetReflection()->GetUnknownFields(q).empty();
  q.DiscardUnknownFields();
  const auto id = q.request_id();
  const auto seq = q.sequence();
  if (options_.curve() && (user.empty() || !zap_->allowed(user))) {
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_UNAUTHENTICATED,
                "client key is not on the allow-list");
    return;
  }
  const auto now = Clock::now();
  if (q.has_handshake()) {
    on_handshake(route, user, q);
    return;
  }
  // The cache keeps this digest, not the bytes: only a byte-identical retry matches it.
  const RequestDigest digest = RequestDigest::of(body.data(), body.size());
  Session* s = sessions_->find(q.session());
  if (!s) {
    const auto ended = ended_.find(q.session());
    if (ended != ended_.end() && ended->second.owner_key == user &&
        ended->second.request == digest) {
      ++stats_.replays;  // a retry of the EndSessionRequest
      reply(route, ended->second.reply);
      return;
    }
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_NOT_FOUND,
                "unknown session " + hex(q.session()) +
                    (ended != ended_.end()
                         ? ": it was ended"
                         : ": handshake first (idle sessions expire after " +
                               std::to_string(options_.limits.idle_timeout_ms / 1000) + " s)"));
    return;
  }
  if (s->owner_key != user) {
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_PERMISSION_DENIED,
                "session " + hex(q.session()) + " belongs to another client key");
    return;
  }
  s->last_seen = now;       // every request of the owner, refused or not, keeps its session alive
  if (q.has_heartbeat()) {  // issue 20: not numbered, never cached, answered at once
    v1::Response r;
    r.set_request_id(id);
    r.set_session(s->id);
    r.mutable_heartbeat()->set_peer_timeout_ms(s->timeout.count() > 0
                                                   ? static_cast<std::uint32_t>(s->timeout.count())
                                                   : options_.limits.idle_timeout_ms);
    reply(route, r.SerializeAsString());
    return;
  }
  if (seq == 0) {
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_INVALID_ARGUMENT,
                "sequence 0 is reserved for the handshake: a session's requests are numbered "
                "from 1");
    return;
  }
  switch (SessionTable::classify(*s, seq)) {
    case SequenceDecision::kReplay:
      if (s->request != digest) {
        reply_error(route, id, q.session(), seq, v1::STATUS_CODE_ABORTED,
                    "sequence " + std::to_string(seq) +
                        " was used by a different request (only a byte-identical retry gets the "
                        "cached reply); the next sequence must be above " +
                        std::to_string(s->last_sequence));
        return;
      }
      ++stats_.replays;
      s->last_seen = now;
      reply(route, s->cached_reply);
      return;
    case SequenceDecision::kEvicted:
      reply_error(route, id, q.session(), seq,
                  s->request == digest ? v1::STATUS_CODE_DATA_LOSS : v1::STATUS_CODE_ABORTED,
                  "sequence " + std::to_string(seq) +
                      (s->request == digest
                           ? " was executed, but its reply was evicted from the reply cache "
                             "(ServerLimits.max_reply_cache_bytes); continue with a sequence "
                             "above it"
                           : " was used by a different request; the next sequence must be "
                             "above " +
                                 std::to_string(s->last_sequence)));
      return;
    case SequenceDecision::kInFlight:
      if (s->request != digest) {
        reply_error(route, id, q.session(), seq, v1::STATUS_CODE_ABORTED,
                    "sequence " + std::to_string(seq) +
                        " is in flight with a different request; one request per session at a "
                        "time");
        return;
      }
      s->in_flight_route = route;  // the reply goes to the latest retry
      return;
    case SequenceDecision::kBusy:
      // The session's queue on the pool is full: its work is bounded, and this request is not
      // taken (its sequence stays unused; the client sends it again once the reply has come).
      reply_error(route, id, q.session(), seq, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                  "sequence " + std::to_string(s->in_flight_sequence) +
                      " is still in flight: a session has at most 1 request on the pool "
                      "(ServerLimits.max_queued_per_session); send this one again after its "
                      "reply");
      return;
    case SequenceDecision::kStale:
      reply_error(route, id, q.session(), seq, v1::STATUS_CODE_ABORTED,
                  "sequence " + std::to_string(seq) + " was already used: the last used is " +
                      std::to_string(s->last_sequence));
      return;
    case SequenceDecision::kNew:
      break;
  }
  // The sequence is accepted: from here every reply is cached.
  if (q.payload_case() == v1::Request::PAYLOAD_NOT_SET) {
    const bool unknown = unknown_payload;
    refuse_accepted(route, s->id, digest, q,
                    unknown ? v1::STATUS_CODE_UNIMPLEMENTED : v1::STATUS_CODE_INVALID_ARGUMENT,
                    unknown ? "unknown request payload (this server speaks wheelgait.v1, protocol "
                              "1.1)"
                            : "malformed: the request has no payload");
    return;
  }
  if (q.has_end_session()) {
    end_session(route, s->id, digest, q);
    return;
  }
  if (names_handle(q)) {
    const std::uint64_t h = handle_of(q);
    switch (sessions_->access(*s, h)) {
      case HandleAccess::kOwned:
        break;
      case HandleAccess::kNotFound:
        refuse_accepted(route, s->id, digest, q, v1::STATUS_CODE_NOT_FOUND,
                        "unknown handle " + std::to_string(h));
        return;
      case HandleAccess::kOtherSession:
        refuse_accepted(route, s->id, digest, q, v1::STATUS_CODE_PERMISSION_DENIED,
                        "handle " + std::to_string(h) + " belongs to another session");
        return;
    }
  }
  if (q.has_create()) {
    if (s->handles.size() >= options_.limits.max_environments_per_session) {
      refuse_accepted(route, s->id, digest, q, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "the session already has its maximum of " +
                          std::to_string(options_.limits.max_environments_per_session) +
                          " environment handles; close one first");
      return;
    }
    const std::uint32_t n = q.create().num_envs();
    if (total_envs_ + n > options_.limits.max_total_environments) {
      refuse_accepted(route, s->id, digest, q, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "the server holds " + std::to_string(total_envs_) + " sub-environments; " +
                          std::to_string(n) + " more would exceed its limit of " +
                          std::to_string(options_.limits.max_total_environments));
      return;
    }
    total_envs_ += n;  // reserved now, released if the create fails
    job->reserved_envs = n;
    job->new_handle = sessions_->next_handle();
  }
  std::uint32_t& queued = peer_queued_[route.routing_id];
  if (queued >= options_.limits.max_queued_per_peer) {
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                "this peer already has " + std::to_string(queued) +
                    " requests on the workers (ServerLimits.max_queued_per_peer)");
    if (q.has_create()) total_envs_ -= job->reserved_envs;
    return;
  }
  // The bytes of the parsed requests on the workers, over all sessions (unknown fields dropped).
  const std::size_t parsed_bytes = q.SpaceUsedLong();
  if (queued_request_bytes_ + parsed_bytes > options_.limits.queued_request_bytes()) {
    reply_error(route, id, q.session(), seq, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                "the requests on the workers take " + std::to_string(queued_request_bytes_) +
                    " bytes; this one's " + std::to_string(parsed_bytes) +
                    " more would exceed ServerLimits.max_queued_request_bytes = " +
                    std::to_string(options_.limits.queued_request_bytes()) + "; retry later");
    if (q.has_create()) total_envs_ -= job->reserved_envs;
    return;
  }
  queued_request_bytes_ += parsed_bytes;
  queued_bytes_of_[s->id] = parsed_bytes;
  ++queued;
  s->queued_peer = route.routing_id;
  s->in_flight_bytes = parsed_bytes;
  ++outstanding_;
  job->session = s->id;
  job->peer = route.routing_id;
  SessionTable::begin(s, seq, route, now);
  s->request = digest;
  Job* raw = job.release();
  scheduler_->submit(s->id, dispatcher_->plan(raw));
}

void Server::on_handshake(const Route& route, const std::string& user, const v1::Request& q) {
  const auto id = q.request_id();
  const auto seq = q.sequence();
  const v1::HandshakeRequest& h = q.handshake();
  if (h.protocol_version() != kProtocolVersion || h.protocol_minor() != kProtocolMinor) {
    reply_error(route, id, 0, seq, v1::STATUS_CODE_FAILED_PRECONDITION,
                "protocol " + version_text(h.protocol_version(), h.protocol_minor()) +
                    " is not supported; this server speaks " +
                    version_text(kProtocolVersion, kProtocolMinor) +
                    " (HandshakeRequest.protocol_version = 1, protocol_minor = 1)");
    return;
  }
  const auto now = Clock::now();
  Session* s = nullptr;
  if (h.nonce() != 0) {  // idempotent: the same nonce returns the session it opened
    const auto it = nonces_.find({user, h.nonce()});
    if (it != nonces_.end()) s = sessions_->find(it->second);
    if (s) s->last_seen = now;
  }
  const bool opened = s == nullptr;
  if (!s) {
    const std::string refused = sessions_->refusal(user, route.routing_id);
    if (!refused.empty()) {
      reply_error(route, id, 0, seq, v1::STATUS_CODE_RESOURCE_EXHAUSTED, refused);
      return;
    }
    s = sessions_->open(user, h.client_name(), 0, now, route.routing_id);
    stats_.sessions = static_cast<long>(sessions_->size());
    s->nonce = h.nonce();
    if (h.nonce() != 0) nonces_[{user, h.nonce()}] = s->id;
    if (h.heartbeats() && options_.limits.peer_timeout_ms > 0) {
      s->timeout = std::chrono::milliseconds(options_.limits.peer_timeout_ms);
    }
  }
  v1::Response r;
  r.set_request_id(id);
  r.set_session(s->id);
  r.set_sequence(seq);
  v1::HandshakeResponse* out = r.mutable_handshake();
  out->set_protocol_version(kProtocolVersion);
  out->set_protocol_minor(kProtocolMinor);
  out->set_session(s->id);
  for (const auto& c : Dispatcher::capabilities()) out->add_capabilities(c);
  if (options_.curve()) out->add_capabilities("curve");
  v1::ServerLimits* l = out->mutable_limits();
  l->set_max_sessions(options_.limits.max_sessions);
  l->set_max_environments_per_session(options_.limits.max_environments_per_session);
  l->set_max_batch_size(options_.limits.max_batch_size);
  l->set_max_message_bytes(options_.limits.max_message_bytes);
  l->set_idle_timeout_ms(options_.limits.idle_timeout_ms);
  l->set_threads(static_cast<std::uint32_t>(options_.threads));
  l->set_max_total_environments(options_.limits.max_total_environments);
  l->set_hard_max_message_bytes(
      static_cast<std::uint64_t>(hard_max_message_bytes(options_.limits.max_message_bytes)));
  l->set_request_deadline_ms(options_.limits.request_deadline_ms);
  l->set_max_queued_per_peer(options_.limits.max_queued_per_peer);
  l->set_max_state_bytes(options_.limits.max_state_bytes);
  l->set_max_integration_steps(static_cast<std::uint64_t>(SimulationOptions{}.max_steps));
  l->set_max_queued_per_session(1);  // the protocol's one request in flight per session
  l->set_slice_us(static_cast<std::uint32_t>(scheduler_->slice().count() / 1000));
  l->set_quantum_us(static_cast<std::uint32_t>(scheduler_->quantum().count() / 1000));
  l->set_peer_timeout_ms(options_.limits.peer_timeout_ms);
  out->set_peer_timeout_ms(static_cast<std::uint32_t>(s->timeout.count()));
  l->set_max_receive_bytes_per_connection(options_.limits.receive_bytes_per_connection());
  l->set_max_queued_request_bytes(options_.limits.queued_request_bytes());
  l->set_max_queued_reply_bytes_per_peer(options_.limits.queued_reply_bytes_per_peer());
  l->set_max_reply_cache_bytes(options_.limits.reply_cache_bytes());
  l->set_max_sessions_per_peer(options_.limits.max_sessions_per_peer);
  out->set_server_version("wheelgait-server 0.2.0 (protocol 1.1)");
  Log(LogLevel::kInfo) << "session " << hex(s->id) << (opened ? " opened" : " resumed") << " by '"
                       << s->client_name << "'";
  reply(route, r.SerializeAsString());
}

void Server::refuse_accepted(const Route& route, std::uint64_t session, const RequestDigest& digest,
                             const v1::Request& q, int code, const std::string& message) {
  ++stats_.errors;
  Log(LogLevel::kDebug) << "request " << q.request_id() << " refused: " << message;
  Session* s = sessions_->find(session);
  v1::Response r;
  r.set_request_id(q.request_id());
  r.set_session(q.session());
  r.set_sequence(q.sequence());
  set_error(&r, static_cast<v1::StatusCode>(code), message);
  const auto now = Clock::now();
  SessionTable::begin(s, q.sequence(), route, now);
  s->request = digest;
  reply(route, sessions_->complete(s, r.SerializeAsString(), now));
}

void Server::end_session(const Route& route, std::uint64_t id, const RequestDigest& digest,
                         const v1::Request& q) {
  Session s = sessions_->close(id);
  std::uint64_t released = 0;
  for (std::uint64_t h : s.handles) {
    const auto it = handle_envs_.find(h);
    if (it != handle_envs_.end()) released += it->second;
  }
  close_session_handles(id, s.handles);
  forget_session(id, s.nonce, s.owner_key);
  stats_.sessions = static_cast<long>(sessions_->size());
  v1::Response r;
  r.set_request_id(q.request_id());
  r.set_session(q.session());
  r.set_sequence(q.sequence());
  r.mutable_end_session()->set_handles_closed(static_cast<std::uint32_t>(s.handles.size()));
  r.mutable_end_session()->set_environments_released(released);
  Ended& e = ended_[id];
  e.owner_key = s.owner_key;
  e.request = digest;
  e.reply = r.SerializeAsString();
  e.at = Clock::now();
  // Bounded: at most max_sessions ended sessions are remembered (the oldest go first).
  while (ended_.size() > options_.limits.max_sessions) {
    auto oldest = ended_.begin();
    for (auto it = ended_.begin(); it != ended_.end(); ++it) {
      if (it->second.at < oldest->second.at) oldest = it;
    }
    ended_.erase(oldest);
  }
  Log(LogLevel::kInfo) << "session " << hex(id) << " ended with " << s.handles.size() << " handles";
  reply(route, e.reply);
}

void Server::forget_session(std::uint64_t id, std::uint64_t nonce, const std::string& owner_key) {
  if (nonce == 0) return;
  const auto it = nonces_.find({owner_key, nonce});
  if (it != nonces_.end() && it->second == id) nonces_.erase(it);
}

void Server::close_session_handles(std::uint64_t session, const std::set<std::uint64_t>& handles) {
  std::unique_ptr<Job> job;
  if (!handles.empty()) {
    job = std::make_unique<Job>();
    job->kind = Job::Kind::kCloseHandles;
    job->session = session;
    job->handles.assign(handles.begin(), handles.end());
    ++outstanding_;
  }
  std::unique_ptr<Task> task = job ? dispatcher_->plan(job.get()) : nullptr;
  job.release();  // owned by the pool until on_done
  scheduler_->end_session(session, std::move(task));
}

void Server::on_done(int /*worker*/, Job* raw) {
  std::unique_ptr<Job> job(raw);
  --outstanding_;
  if (job->kind != Job::Kind::kRequest) {
    // The handles' memory is gone: their sub-environments no longer count against the limit.
    for (std::uint64_t h : job->handles) release_handle(h);
    return;
  }
  ++stats_.served;
  stats_.worker_ns += job->busy_ns;
  if (!job->ok) ++stats_.errors;
  const v1::Request& q = job->request;
  const auto peer = peer_queued_.find(job->peer);
  if (peer != peer_queued_.end() && --peer->second == 0) peer_queued_.erase(peer);
  const auto charged = queued_bytes_of_.find(job->session);  // one request per session
  if (charged != queued_bytes_of_.end()) {
    queued_request_bytes_ -= charged->second;
    queued_bytes_of_.erase(charged);
  }
  Session* s = sessions_->find(job->session);
  if (!s) {  // the session ended while its request was on the pool: free what it created
    if (q.has_create() && job->ok) {
      handle_envs_[job->new_handle] = job->reserved_envs;
      close_session_handles(job->session, {job->new_handle});
    } else if (q.has_create()) {
      total_envs_ -= job->reserved_envs;
    }
    return;
  }
  if (q.has_create()) {
    if (job->ok) {
      sessions_->add_handle(s, job->new_handle);
      handle_envs_[job->new_handle] = job->reserved_envs;
    } else {
      total_envs_ -= job->reserved_envs;
    }
  }
  if (job->ok && q.has_close()) {
    sessions_->remove_handle(s, q.close().handle());
    release_handle(q.close().handle());
  }
  const Route route = s->in_flight_route;
  hold_to_message_limit(q, &job->reply);
  reply(route, sessions_->complete(s, std::move(job->reply), Clock::now()));
  if (s->in_flight_bytes > kTrimAfterBytes) {
    job.reset();
    malloc_trim(0);  // give a large request's memory back to the system
  }
}

void Server::expire_sessions() {
  const auto now = Clock::now();
  for (auto it = ended_.begin(); it != ended_.end();) {
    it = now - it->second.at > std::chrono::milliseconds(options_.limits.idle_timeout_ms)
             ? ended_.erase(it)
             : std::next(it);
  }
  for (auto it = slow_peers_.begin(); it != slow_peers_.end();)
    it = now - it->second > std::chrono::seconds(10) ? slow_peers_.erase(it) : std::next(it);
  for (Session& s : sessions_->expire(now)) {
    forget_session(s.id, s.nonce, s.owner_key);
    Log(LogLevel::kInfo) << "session " << hex(s.id) << " expired with " << s.handles.size()
                         << " handles";
    close_session_handles(s.id, s.handles);
  }
  stats_.sessions = static_cast<long>(sessions_->size());
}

void Server::release_handle(std::uint64_t handle) {
  const auto it = handle_envs_.find(handle);
  if (it == handle_envs_.end()) return;
  total_envs_ -= it->second;
  handle_envs_.erase(it);
}

void Server::hold_to_message_limit(const v1::Request& q, std::string* reply) const {
  const std::uint64_t limit = options_.limits.max_message_bytes;
  if (reply->size() <= limit) return;
  // Only read-only requests (get_state, sweep) have replies this large: nothing changed.
  v1::Response r;
  r.set_request_id(q.request_id());
  r.set_session(q.session());
  r.set_sequence(q.sequence());
  set_error(&r, v1::STATUS_CODE_RESOURCE_EXHAUSTED,
            "the reply of " + std::to_string(reply->size()) +
                " bytes exceeds ServerLimits.max_message_bytes = " + std::to_string(limit) +
                "; ask for less at a time (fewer sub-environments or sweep points)");
  Log(LogLevel::kWarn) << "a reply of " << reply->size() << " bytes to request " << q.request_id()
                       << " was over the message limit";
  *reply = r.SerializeAsString();
}

void Server::reply(const Route& route, const std::string& bytes) {
  if (connections_ && !connections_->alive(route.connection)) {
    // The connection the request came on is gone: whoever has its routing id now is another
    // client. The reply stays cached for a retry of the owner.
    ++stats_.dropped;
    Log(LogLevel::kDebug) << "reply dropped: its connection is gone";
    return;
  }
  try {
    // With ZMQ_ROUTER_MANDATORY the first frame fails (EAGAIN) when the peer's queue is full.
    // The router learns of the peer's reads by commands: process them (ZMQ_EVENTS) and retry.
    auto first = router_->send(zmq::buffer(route.routing_id),
                               zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    if (!first) {
      (void)router_->get(zmq::sockopt::events);
      first = router_->send(zmq::buffer(route.routing_id),
                            zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    }
    if (!first) {
      ++stats_.dropped;
      const auto now = Clock::now();
      auto [it, new_peer] = slow_peers_.try_emplace(route.routing_id, now);
      if (new_peer || now - it->second > std::chrono::seconds(10)) {
        it->second = now;
        Log(LogLevel::kWarn) << "a connection does not read its replies: a reply of "
                             << bytes.size() << " bytes dropped (its queue is full: "
                             << options_.limits.queued_reply_bytes_per_peer()
                             << " bytes, ServerLimits.max_queued_reply_bytes_per_peer)";
      }
      return;
    }
    if (route.delimiter) router_->send(zmq::message_t(), zmq::send_flags::sndmore);
    if (!router_->send(zmq::buffer(bytes), zmq::send_flags::dontwait)) ++stats_.dropped;
  } catch (const zmq::error_t& e) {
    // EHOSTUNREACH: the peer is gone (it gets the cached reply if it retries); EAGAIN: its queue
    // is full.
    ++stats_.dropped;
    Log(LogLevel::kDebug) << "reply dropped: " << e.what();
  }
}

void Server::reply_error(const Route& route, std::uint64_t request_id, std::uint64_t session,
                         std::uint64_t sequence, int code, const std::string& message) {
  ++stats_.errors;
  Log(LogLevel::kDebug) << "request " << request_id << " refused: " << message;
  v1::Response r;
  r.set_request_id(request_id);
  r.set_session(session);
  r.set_sequence(sequence);
  set_error(&r, static_cast<v1::StatusCode>(code), message);
  reply(route, r.SerializeAsString());
}

}  // namespace wheelgait::server
