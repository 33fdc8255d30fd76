#include "wheelgait/client/client.h"

#include <cerrno>
#include <random>
#include <zmq.hpp>

namespace wheelgait::client {

Client::Client(ClientOptions options)
    : options_(std::move(options)), context_(std::make_unique<zmq::context_t>(1)) {
  const int set = !options_.server_public_key.empty() + !options_.client_public_key.empty() +
                  !options_.client_secret_key.empty();
  if (set != 0 && set != 3) {
    throw std::invalid_argument(
        "CURVE needs server_public_key, client_public_key and client_secret_key");
  }
  if (options_.timeout.count() <= 0 || options_.retries < 0) {
    throw std::invalid_argument("timeout must be positive and retries non-negative");
  }
  std::random_device entropy;
  while (nonce_ == 0) nonce_ = (static_cast<std::uint64_t>(entropy()) << 32) ^ entropy();
  open_socket();
}

Client::~Client() {
  if (session_ == 0) return;
  try {
    options_.timeout = options_.end_session_timeout;
    options_.retries = 0;
    end_session();
  } catch (const std::exception&) {  // the server is gone or busy: it expires the session
  }
}

const v1::CreateResponse* Client::created(std::uint64_t handle) const {
  const auto it = created_.find(handle);
  return it == created_.end() ? nullptr : &it->second;
}

v1::EndSessionResponse Client::end_session() {
  if (session_ == 0) return {};
  request_.Clear();
  request_.mutable_end_session();
  const v1::Response& r = call(&request_);
  session_ = 0;
  created_.clear();
  if (r.has_error()) throw StatusError(r.error().code(), r.error().message());
  return r.end_session();
}

void Client::open_socket() {
  socket_.reset();
  socket_ = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::dealer);
  socket_->set(zmq::sockopt::linger, 0);
  socket_->set(zmq::sockopt::heartbeat_ivl, 1000);
  socket_->set(zmq::sockopt::heartbeat_timeout, 5000);
  if (!options_.server_public_key.empty()) {
    socket_->set(zmq::sockopt::curve_serverkey, options_.server_public_key);
    socket_->set(zmq::sockopt::curve_publickey, options_.client_public_key);
    socket_->set(zmq::sockopt::curve_secretkey, options_.client_secret_key);
  }
  socket_->connect(options_.endpoint);
}

const v1::Response& Client::call(v1::Request* request) {
  request->set_request_id(next_request_id_++);
  request->set_session(session_);
  request->set_sequence(request->has_handshake() ? 0 : next_sequence_++);
  request->SerializeToString(&buffer_);
  for (int attempt = 0; attempt <= options_.retries; ++attempt) {
    if (attempt > 0) {
      ++retries_done_;
      open_socket();  // Lazy Pirate: a fresh socket, the same request
    }
    socket_->send(zmq::message_t(), zmq::send_flags::sndmore);
    socket_->send(zmq::buffer(buffer_), zmq::send_flags::none);
    const auto deadline = std::chrono::steady_clock::now() + options_.timeout;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) break;
      zmq::pollitem_t item{socket_->handle(), 0, ZMQ_POLLIN, 0};
      try {
        if (zmq::poll(&item, 1, left) == 0) continue;
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;
        throw;
      }
      std::vector<zmq::message_t> frames;
      zmq::message_t frame;
      bool more = true;
      while (more && socket_->recv(frame, zmq::recv_flags::dontwait)) {
        more = frame.more();
        frames.push_back(std::move(frame));
      }
      if (frames.empty()) continue;
      const zmq::message_t& body = frames.back();
      if (!response_.ParseFromArray(body.data(), static_cast<int>(body.size()))) continue;
      if (response_.request_id() == request->request_id() ||
          (response_.request_id() == 0 && response_.has_error())) {
        return response_;
      }
      // A late reply to an earlier attempt of another request: ignore it.
    }
  }
  throw TimeoutError("no reply from " + options_.endpoint + " after " +
                     std::to_string(options_.retries + 1) + " attempts of " +
                     std::to_string(options_.timeout.count()) + " ms");
}

const v1::Response& Client::call_ok(v1::Request* request) {
  const v1::Response& r = call(request);
  if (r.has_error()) throw StatusError(r.error().code(), r.error().message());
  return r;
}

const v1::HandshakeResponse& Client::handshake() {
  request_.Clear();
  request_.mutable_handshake()->set_protocol_version(1);
  request_.mutable_handshake()->set_protocol_minor(1);
  request_.mutable_handshake()->set_nonce(nonce_);
  request_.mutable_handshake()->set_client_name(options_.client_name);
  const std::uint64_t before = session_;
  session_ = 0;  // a handshake names no session
  try {
    handshake_ = call_ok(&request_).handshake();
  } catch (...) {
    session_ = before;
    throw;
  }
  if (handshake_.session() != before) next_sequence_ = 1;  // a new session numbers from 1
  session_ = handshake_.session();
  return handshake_;
}

v1::CreateResponse Client::create(const v1::EnvConfig& config, std::uint32_t num_envs,
                                  v1::ActionMode action_mode, v1::AutoresetMode autoreset,
                                  v1::InfoDetail info_detail) {
  v1::CreateRequest c;
  *c.mutable_config() = config;
  c.set_num_envs(num_envs);
  c.set_action_mode(action_mode);
  c.set_autoreset_mode(autoreset);
  c.set_info_detail(info_detail);
  return create(c);
}

v1::CreateResponse Client::create(const v1::CreateRequest& m) {
  request_.Clear();
  *request_.mutable_create() = m;
  const v1::CreateResponse& r = call_ok(&request_).create();
  created_[r.handle()] = r;
  return r;
}

v1::ResetResponse Client::reset(std::uint64_t handle, const std::vector<std::uint64_t>& seeds) {
  v1::ResetRequest m;
  m.set_handle(handle);
  m.mutable_seeds()->Add(seeds.begin(), seeds.end());
  return reset(m);
}

v1::ResetResponse Client::reset(const v1::ResetRequest& m) {
  request_.Clear();
  *request_.mutable_reset() = m;
  return call_ok(&request_).reset();
}

const v1::StepResponse& Client::step(std::uint64_t handle, const double* actions, std::size_t size,
                                     std::uint32_t ticks) {
  request_.Clear();
  v1::StepRequest* s = request_.mutable_step();
  s->set_handle(handle);
  if (ticks > 1) s->set_ticks(ticks);
  s->mutable_actions()->Add(actions, actions + size);
  return call_ok(&request_).step();
}

v1::GetStateResponse Client::get_state(std::uint64_t handle) {
  request_.Clear();
  request_.mutable_get_state()->set_handle(handle);
  return call_ok(&request_).get_state();
}

v1::SetStateResponse Client::set_state(std::uint64_t handle,
                                       const std::vector<std::string>& states) {
  request_.Clear();
  request_.mutable_set_state()->set_handle(handle);
  for (const auto& s : states) request_.mutable_set_state()->add_states(s);
  return call_ok(&request_).set_state();
}

void Client::close(std::uint64_t handle) {
  request_.Clear();
  request_.mutable_close()->set_handle(handle);
  call_ok(&request_);
  created_.erase(handle);
}

v1::FixedPointResponse Client::fixed_point(const v1::FixedPointRequest& m) {
  request_.Clear();
  *request_.mutable_fixed_point() = m;
  return call_ok(&request_).fixed_point();
}

v1::MultipliersResponse Client::multipliers(const v1::MultipliersRequest& m) {
  request_.Clear();
  *request_.mutable_multipliers() = m;
  return call_ok(&request_).multipliers();
}

v1::SweepResponse Client::sweep(const v1::SweepRequest& m) {
  request_.Clear();
  *request_.mutable_sweep() = m;
  return call_ok(&request_).sweep();
}

}  // namespace wheelgait::client
