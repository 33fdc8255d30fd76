// wheelgait-demo-client: handshake, solve the Table II fixed point on the server, create a batch
// of walkers, reset them with seeds, and walk them a few hundred strides with a simple policy
// (T_set at the fixed point plus a proportional correction of the post-impact rate).
//
// Usage: wheelgait-demo-client [--endpoint tcp://127.0.0.1:5555] [--envs 16] [--steps 300]
//                              [--gain K]  (default: the deadbeat gain, from a sweep)
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "wheelgait/client/client.h"

int main(int argc, char** argv) {
  using namespace wheelgait;
  client::ClientOptions options;
  options.client_name = "wheelgait-demo-client";
  unsigned envs = 16, steps = 300;
  double gain = std::nan("");  // default: the deadbeat gain from a sweep
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    if (a == "--help") {
      std::cout << "usage: wheelgait-demo-client [--endpoint E] [--envs N] [--steps N] "
                   "[--gain K]\n";
      return 0;
    } else if (v && a == "--endpoint") {
      options.endpoint = v, ++i;
    } else if (v && a == "--envs") {
      envs = static_cast<unsigned>(std::atoi(v)), ++i;
    } else if (v && a == "--steps") {
      steps = static_cast<unsigned>(std::atoi(v)), ++i;
    } else if (v && a == "--gain") {
      gain = std::atof(v), ++i;
    } else {
      std::cerr << "unknown argument " << a << " (see --help)\n";
      return 2;
    }
  }
  try {
    client::Client c(options);
    const v1::HandshakeResponse& h = c.handshake();
    std::printf("connected to %s: %s, protocol %u.%u, %u workers, session %016llx\n",
                options.endpoint.c_str(), h.server_version().c_str(), h.protocol_version(),
                h.protocol_minor(), h.limits().threads(),
                static_cast<unsigned long long>(h.session()));

    // The T_set that returns θ̇⁻ = 1.5 to itself (Table II: 1.12842).
    v1::FixedPointRequest fp;
    fp.set_solve_t_set(true);
    fp.set_dtheta_minus(1.5);
    fp.set_t_set(1.1);
    const v1::FixedPointResponse orbit = c.fixed_point(fp);
    const double T_star = orbit.converged() ? orbit.t_set() : 1.12842;
    const double rate_star = orbit.states_size() >= 4 ? orbit.states(2) : 0.0;
    std::printf("fixed point: T_set* = %.10f (%s, %u iterations), post-impact rate %.6f\n", T_star,
                orbit.status().c_str(), orbit.iterations(), rate_star);

    // The deadbeat gain of the one-dimensional return map P(θ̇1, T_set) at the fixed point, by
    // central differences from a 2 x 2 sweep: T_set = T* - (∂P/∂θ̇1) / (∂P/∂T_set) (θ̇1 - θ̇1*).
    if (std::isnan(gain)) {
      const double fd = 1e-4;
      v1::SweepRequest sw;
      sw.mutable_dtheta1_first()->set_min(rate_star - fd);
      sw.mutable_dtheta1_first()->set_max(rate_star + fd);
      sw.mutable_dtheta1_first()->set_n(2);
      sw.mutable_t_set()->set_min(T_star - fd);
      sw.mutable_t_set()->set_max(T_star + fd);
      sw.mutable_t_set()->set_n(2);
      const v1::SweepResponse p = c.sweep(sw);  // row-major: index i * 2 + j
      const double dP_dx =
          (p.dtheta1_second(2) + p.dtheta1_second(3) - p.dtheta1_second(0) - p.dtheta1_second(1)) /
          (4 * fd);
      const double dP_dT =
          (p.dtheta1_second(1) + p.dtheta1_second(3) - p.dtheta1_second(0) - p.dtheta1_second(2)) /
          (4 * fd);
      gain = -dP_dx / dP_dT;
      std::printf("return map: dP/drate = %.4f (the multiplier), dP/dT_set = %.4f -> gain %.4f\n",
                  dP_dx, dP_dT, gain);
    }

    v1::EnvConfig config;
    config.mutable_start_noise()->set_dtheta_minus(0.01);
    config.set_max_strides(200);
    const v1::CreateResponse env = c.create(config, envs, v1::ACTION_MODE_STRIDE);
    std::vector<std::uint64_t> seeds(envs);
    for (unsigned i = 0; i < envs; ++i) seeds[i] = 1000 + i;
    v1::ResetResponse reset = c.reset(env.handle(), seeds);
    const int obs = env.observation_spec().names_size();
    std::vector<double> observation(reset.observation().begin(), reset.observation().end());

    const double lo = env.action_spec().lower(0), hi = env.action_spec().upper(0);
    std::vector<double> actions(envs);
    double total_reward = 0;
    long episodes = 0, strides = 0, truncated = 0;
    std::map<int, long> outcomes;
    for (unsigned t = 0; t < steps; ++t) {
      for (unsigned i = 0; i < envs; ++i) {
        const double rate = observation[i * obs + 2];
        actions[i] = std::fmin(hi, std::fmax(lo, T_star + gain * (rate - rate_star)));
      }
      const v1::StepResponse& r = c.step(env.handle(), actions);
      for (unsigned i = 0; i < envs; ++i) {
        total_reward += r.reward(static_cast<int>(i));
        if (r.autoreset(static_cast<int>(i))) continue;
        ++strides;
        if (r.terminated(static_cast<int>(i)) || r.truncated(static_cast<int>(i))) {
          ++episodes;
          if (r.terminated(static_cast<int>(i))) {
            ++outcomes[r.info().outcome(static_cast<int>(i))];
          } else {
            ++truncated;
          }
        }
      }
      observation.assign(r.observation().begin(), r.observation().end());
    }
    c.close(env.handle());
    std::printf("%u sub-environments x %u steps: %ld strides, %ld episodes ended, reward %.3f\n",
                envs, steps, strides, episodes, total_reward);
    std::printf("  truncated at max_strides = %d (still walking): %ld\n", config.max_strides(),
                truncated);
    for (const auto& [o, n] : outcomes) {
      std::printf("  terminated by %s: %ld\n",
                  v1::Outcome_Name(static_cast<v1::Outcome>(o)).c_str(), n);
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "wheelgait-demo-client: " << e.what() << "\n";
    return 1;
  }
}
