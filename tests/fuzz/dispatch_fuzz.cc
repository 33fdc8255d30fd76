// libFuzzer target: bytes -> the router's wire pre-check -> Request parse -> Dispatcher::serve on
// real environments (a stride batch as handle 1, a tick batch as handle 2). Every input must get
// a Response, never a crash, a sanitizer report or a hang past the request deadline.
#include <cstddef>
#include <cstdint>

#include "bounded_parse.h"
#include "dispatch.h"
#include "logging.h"

namespace {

using namespace wheelgait::server;

struct World {
  ServerOptions options;
  std::unique_ptr<Dispatcher> d;
  std::uint64_t next_handle = 100;

  World() {
    set_log_level(LogLevel::kOff);
    route_protobuf_logs();
    options.limits.max_batch_size = 8;
    options.limits.max_sweep_points = 64;
    options.limits.request_deadline_ms = 250;
    options.state_mac_key = std::string(32, 'f');  // the corpus' blobs verify
    d = std::make_unique<Dispatcher>(options);
    create(1, wheelgait::v1::ACTION_MODE_STRIDE, 4);
    create(2, wheelgait::v1::ACTION_MODE_TICK, 2);
  }
  void create(std::uint64_t handle, wheelgait::v1::ActionMode mode, unsigned n) {
    wheelgait::v1::Request q;
    q.mutable_create()->set_num_envs(n);
    q.mutable_create()->set_action_mode(mode);
    wheelgait::v1::Response r;
    d->serve(q, handle, &r);
    wheelgait::v1::Request reset;
    reset.mutable_reset()->set_handle(handle);
    d->serve(reset, 0, &r);
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static World world;
  ParseBounds bounds;
  bounds.max_repeated_objects = world.options.limits.max_batch_size;
  bounds.max_repeated_scalars = 4 * std::size_t{world.options.limits.max_batch_size};
  bounds.max_string_bytes = world.options.limits.max_state_bytes;
  if (!scan_wire(wheelgait::v1::Request::descriptor(), data, size, bounds).ok) return 0;
  wheelgait::v1::Request q;
  if (!q.ParseFromArray(data, static_cast<int>(size))) return 0;
  // The router lets a handle through only if the session owns it: here handles 1 and 2.
  const bool creates = q.has_create();
  if (q.has_close()) return 0;  // keep the two handles
  wheelgait::v1::Response r;
  const std::uint64_t handle = creates ? world.next_handle++ : 0;
  world.d->serve(q, handle, &r);
  // Every request gets its payload or a Status with a message.
  if (r.payload_case() == wheelgait::v1::Response::PAYLOAD_NOT_SET) __builtin_trap();
  if (r.has_error() && (r.error().code() == 0 || r.error().message().empty())) __builtin_trap();
  if (creates) world.d->close(handle);
  return 0;
}
