// Writes the seed corpus of the fuzz targets: valid requests of every kind (dispatch/) and real
// state blobs of both modes (set_state/). Run: make_corpus tests/fuzz/corpus
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "wheelgait/v1/wheelgait.pb.h"
#include "wheelgait/vector_env.h"

namespace v1 = wheelgait::v1;

namespace {

void write(const std::filesystem::path& dir, const std::string& name, const std::string& bytes) {
  std::filesystem::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

std::vector<std::pair<std::string, v1::Request>> requests() {
  std::vector<std::pair<std::string, v1::Request>> out;
  auto add = [&](const std::string& name) -> v1::Request& {
    out.emplace_back(name, v1::Request());
    v1::Request& q = out.back().second;
    q.set_request_id(out.size());
    q.set_session(0x1234);
    q.set_sequence(out.size());
    return q;
  };
  {
    auto* h = add("handshake").mutable_handshake();
    h->set_protocol_version(1);
    h->set_protocol_minor(1);
    h->set_nonce(77);
  }
  {
    auto* c = add("create_stride").mutable_create();
    c->set_num_envs(3);
    c->mutable_config()->mutable_parameters()->set_t_set(1.1);
    c->mutable_config()->mutable_simulation()->set_rtol(1e-6);
    c->mutable_config()->mutable_randomization()->mutable_phi()->set_low(0.04);
    c->mutable_config()->mutable_randomization()->mutable_phi()->set_high(0.06);
  }
  {
    auto* c = add("create_tick").mutable_create();
    c->set_num_envs(2);
    c->set_action_mode(v1::ACTION_MODE_TICK);
    c->set_autoreset_mode(v1::AUTORESET_MODE_SAME_STEP);
    c->set_info_detail(v1::INFO_DETAIL_EVENTS);
    c->mutable_config()->set_dt(0.01);
  }
  {
    auto* r = add("reset").mutable_reset();
    r->set_handle(1);
    for (int i = 0; i < 4; ++i) r->add_seeds(i), r->add_mask(i % 2), r->add_dtheta_minus(1.2);
  }
  {
    auto* r = add("reset_post_impact").mutable_reset();
    r->set_handle(2);
    for (double v : {0.25, -0.25, 1.0, 1.3, 0.25, -0.25, 1.1, 1.2}) r->add_post_impact(v);
  }
  {
    auto* s = add("step_stride").mutable_step();
    s->set_handle(1);
    for (int i = 0; i < 4; ++i) s->add_actions(1.12842);
  }
  {
    auto* s = add("step_tick").mutable_step();
    s->set_handle(2);
    s->add_actions(0.1), s->add_actions(-0.1);
  }
  add("get_state").mutable_get_state()->set_handle(1);
  {
    auto* s = add("set_state").mutable_set_state();
    s->set_handle(2);
    s->add_states("x"), s->add_states("y");
  }
  add("close").mutable_close()->set_handle(1);
  {
    auto* f = add("fixed_point").mutable_fixed_point();
    f->set_solve_t_set(true);
    f->set_dtheta_minus(1.5);
    f->set_t_set(1.1);
    f->mutable_newton()->set_max_iterations(3);
  }
  {
    auto* f = add("fixed_point_guess").mutable_fixed_point();
    f->set_t_set(1.12842);
    for (double v : {0.25, 1.0, 1.3}) f->add_guess(v);
    f->mutable_newton()->set_max_iterations(2);
  }
  {
    auto* m = add("multipliers").mutable_multipliers();
    m->mutable_orbit()->set_solve_t_set(true);
    m->mutable_orbit()->set_dtheta_minus(1.5);
    m->mutable_orbit()->set_t_set(1.1);
    m->set_fd_step(1e-6);
  }
  {
    auto* s = add("sweep").mutable_sweep();
    s->mutable_dtheta1_first()->set_min(1.1), s->mutable_dtheta1_first()->set_max(1.2);
    s->mutable_dtheta1_first()->set_n(2);
    s->mutable_t_set()->set_min(1.1), s->mutable_t_set()->set_max(1.15),
        s->mutable_t_set()->set_n(2);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_corpus DIR\n");
    return 2;
  }
  const std::filesystem::path root = argv[1];
  for (const auto& [name, q] : requests()) write(root / "dispatch", name, q.SerializeAsString());
  // Blobs of the set_state target's two batches (2 stride, 2 tick sub-environments, default
  // configuration), after a few steps; byte 0 selects the handle and sub-environment.
  for (int mode = 0; mode < 2; ++mode) {
    wheelgait::EnvConfig c;
    c.mode = mode == 0 ? wheelgait::ActionMode::kStride : wheelgait::ActionMode::kTick;
    wheelgait::VectorEnvironment v(c, 2);
    wheelgait::VectorStepResult out;
    v.reset(std::nullopt, &out);
    for (int k = 0; k < 3; ++k) v.step(std::vector<double>(2, mode == 0 ? 1.12842 : 0.0), &out);
    for (int i = 0; i < 2; ++i) {
      const char selector = static_cast<char>(mode | (i << 1));
      write(root / "set_state", std::string(mode == 0 ? "stride" : "tick") + std::to_string(i),
            selector + v.get_state(static_cast<std::size_t>(i)));
    }
  }
  return 0;
}
