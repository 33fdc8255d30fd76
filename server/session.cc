#include "session.h"

#include <sys/random.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace wheelgait::server {

namespace {

/// 64 bits from the kernel's CSPRNG (blocks only before the pool is first initialized at boot).
std::uint64_t random_id() {
  std::uint64_t v = 0;
  auto* p = reinterpret_cast<unsigned char*>(&v);
  std::size_t got = 0;
  while (got < sizeof v) {
    const ssize_t n = getrandom(p + got, sizeof v - got, 0);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("getrandom: ") + std::strerror(errno));
    }
    got += static_cast<std::size_t>(n);
  }
  return v;
}

}  // namespace

SessionTable::SessionTable(std::uint32_t max_sessions, std::chrono::milliseconds idle_timeout,
                           std::uint32_t max_per_peer, std::size_t max_cache_bytes)
    : max_sessions_(max_sessions),
      idle_timeout_(idle_timeout),
      max_per_peer_(max_per_peer),
      max_cache_bytes_(max_cache_bytes) {}

std::string SessionTable::refusal(const std::string& owner_key, const std::string& peer) const {
  if (sessions_.size() >= max_sessions_) {
    return "the server has its maximum of " + std::to_string(max_sessions_) + " sessions open";
  }
  const auto on_peer = per_peer_.find(peer);
  if (on_peer != per_peer_.end() && on_peer->second >= max_per_peer_) {
    return "this connection already has its maximum of " + std::to_string(max_per_peer_) +
           " sessions open (ServerLimits.max_sessions_per_peer); end one first";
  }
  const auto on_key = owner_key.empty() ? per_key_.end() : per_key_.find(owner_key);
  if (on_key != per_key_.end() && on_key->second >= max_per_peer_) {
    return "this client key already has its maximum of " + std::to_string(max_per_peer_) +
           " sessions open (ServerLimits.max_sessions_per_peer); end one first";
  }
  return "";
}

Session* SessionTable::open(const std::string& owner_key, const std::string& client_name,
                            int worker, Clock::time_point now, const std::string& peer) {
  if (!refusal(owner_key, peer).empty()) return nullptr;
  std::uint64_t id = 0;
  while (id == 0 || sessions_.count(id)) id = random_id();
  Session& s = sessions_[id];
  s.id = id;
  s.owner_key = owner_key;
  s.opened_by = peer;
  ++per_peer_[peer];
  if (!owner_key.empty()) ++per_key_[owner_key];
  s.client_name = client_name;
  s.worker = worker;
  s.last_seen = now;
  return &s;
}

Session* SessionTable::find(std::uint64_t id) {
  auto it = sessions_.find(id);
  return it == sessions_.end() ? nullptr : &it->second;
}

SequenceDecision SessionTable::classify(const Session& s, std::uint64_t sequence) {
  if (s.in_flight) {
    return sequence == s.in_flight_sequence ? SequenceDecision::kInFlight : SequenceDecision::kBusy;
  }
  if (s.has_cached && sequence == s.last_sequence) return SequenceDecision::kReplay;
  if (s.evicted && sequence == s.last_sequence) return SequenceDecision::kEvicted;
  if (sequence <= s.last_sequence) return SequenceDecision::kStale;
  return SequenceDecision::kNew;
}

void SessionTable::begin(Session* s, std::uint64_t sequence, const Route& route,
                         Clock::time_point now) {
  s->in_flight = true;
  s->in_flight_sequence = sequence;
  s->in_flight_route = route;
  s->last_seen = now;
}

const std::string& SessionTable::complete(Session* s, std::string reply, Clock::time_point now) {
  drop_cached(s);
  s->evicted = false;
  // The oldest other cached replies go first, until this one fits the budget.
  while (cache_bytes_ + reply.size() > max_cache_bytes_ && cache_bytes_ > 0) {
    Session* oldest = nullptr;
    for (auto& [id, other] : sessions_) {
      if (other.has_cached && (!oldest || other.completed_at < oldest->completed_at))
        oldest = &other;
    }
    if (!oldest) break;
    drop_cached(oldest);
    oldest->evicted = true;
    ++evictions_;
  }
  s->in_flight = false;
  s->last_sequence = s->in_flight_sequence;
  s->cached_reply = std::move(reply);
  s->has_cached = true;
  s->last_seen = now;
  s->completed_at = now;
  cache_bytes_ += s->cached_reply.size();
  return s->cached_reply;
}

void SessionTable::drop_cached(Session* s) {
  if (!s->has_cached) return;
  cache_bytes_ -= s->cached_reply.size();
  std::string().swap(s->cached_reply);  // frees the buffer
  s->has_cached = false;
}

HandleAccess SessionTable::access(const Session& s, std::uint64_t handle) const {
  auto it = handle_owner_.find(handle);
  if (it == handle_owner_.end()) return HandleAccess::kNotFound;
  return it->second == s.id ? HandleAccess::kOwned : HandleAccess::kOtherSession;
}

void SessionTable::add_handle(Session* s, std::uint64_t handle) {
  s->handles.insert(handle);
  handle_owner_[handle] = s->id;
}

void SessionTable::remove_handle(Session* s, std::uint64_t handle) {
  s->handles.erase(handle);
  handle_owner_.erase(handle);
}

std::vector<Session> SessionTable::expire(Clock::time_point now) {
  std::vector<std::uint64_t> ids;
  for (const auto& [id, s] : sessions_) {
    const auto timeout = s.timeout.count() > 0 ? s.timeout : idle_timeout_;
    if (!s.in_flight && now - s.last_seen > timeout) ids.push_back(id);
  }
  std::vector<Session> out;
  for (std::uint64_t id : ids) out.push_back(close(id));
  return out;
}

std::vector<Session*> SessionTable::in_flight() {
  std::vector<Session*> out;
  for (auto& [id, s] : sessions_) {
    if (s.in_flight) out.push_back(&s);
  }
  return out;
}

Session SessionTable::close(std::uint64_t id) {
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return {};
  drop_cached(&it->second);
  Session s = std::move(it->second);
  sessions_.erase(it);
  for (std::uint64_t h : s.handles) handle_owner_.erase(h);
  auto uncount = [](std::unordered_map<std::string, std::uint32_t>& m, const std::string& k) {
    const auto c = m.find(k);
    if (c != m.end() && --c->second == 0) m.erase(c);
  };
  uncount(per_peer_, s.opened_by);
  if (!s.owner_key.empty()) uncount(per_key_, s.owner_key);
  return s;
}

}  // namespace wheelgait::server
