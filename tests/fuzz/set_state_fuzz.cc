// libFuzzer target: bytes -> an authenticated state blob -> set_state through the Dispatcher
// (MAC, then the environment's field-by-field checks, all or nothing) -> a step. The first byte
// picks the handle (stride or tick batch) and which sub-environment gets the fuzzed blob; the
// others get their own current blob. An accepted state must step without a crash.
#include <cstddef>
#include <cstdint>
#include <string>

#include "dispatch.h"
#include "logging.h"
#include "state_mac.h"

namespace {

using namespace wheelgait::server;
namespace v1 = wheelgait::v1;

struct World {
  ServerOptions options;
  std::unique_ptr<Dispatcher> d;
  std::unique_ptr<StateMac> mac;

  World() {
    set_log_level(LogLevel::kOff);
    route_protobuf_logs();
    options.limits.request_deadline_ms = 250;
    options.state_mac_key = std::string(32, 'f');
    d = std::make_unique<Dispatcher>(options);
    mac = std::make_unique<StateMac>(options.state_mac_key);
    for (std::uint64_t h : {1, 2}) {
      v1::Request q;
      q.mutable_create()->set_num_envs(2);
      q.mutable_create()->set_action_mode(h == 1 ? v1::ACTION_MODE_STRIDE : v1::ACTION_MODE_TICK);
      serve(q, h);
    }
  }
  v1::Response serve(const v1::Request& q, std::uint64_t new_handle = 0) {
    v1::Response r;
    d->serve(q, new_handle, &r);
    return r;
  }
  void reset(std::uint64_t h) {
    v1::Request q;
    q.mutable_reset()->set_handle(h);
    serve(q);
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static World w;
  if (size < 1) return 0;
  const std::uint64_t h = (data[0] & 1) + 1;
  const int target = (data[0] >> 1) & 1;
  w.reset(h);
  v1::Request get;
  get.mutable_get_state()->set_handle(h);
  const v1::Response current = w.serve(get);
  v1::Request set;
  set.mutable_set_state()->set_handle(h);
  for (int i = 0; i < 2; ++i) {
    set.mutable_set_state()->add_states(
        i == target ? w.mac->seal(std::string(reinterpret_cast<const char*>(data + 1), size - 1))
                    : current.get_state().states(i));
  }
  const v1::Response r = w.serve(set);
  if (r.has_error()) {
    // All or nothing: a refused batch keeps the states it had.
    const v1::Response after = w.serve(get);
    if (after.get_state().SerializeAsString() != current.get_state().SerializeAsString())
      __builtin_trap();
    return 0;
  }
  v1::Request step;
  step.mutable_step()->set_handle(h);
  for (int i = 0; i < 2; ++i) step.mutable_step()->add_actions(h == 1 ? 1.12842 : 0.0);
  for (int k = 0; k < 3; ++k) w.serve(step);
  return 0;
}
