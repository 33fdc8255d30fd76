// EnvConfig validation, the specs, and the environment's constant data (environment.h).
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "env_internal.h"
#include "invalid_value.h"
#include "wheelgait/environment.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;

constexpr double kPi = 3.14159265358979323846;

void require_finite(const std::string& name, double value) {
  require(std::isfinite(value), name, value, "must be finite");
}

void require_range(const std::string& name, const Range& r) {
  require_finite(name + ".low", r.low);
  require_finite(name + ".high", r.high);
  require(r.low <= r.high, name + ".low", r.low, "must be <= high");
}

Spec make_observation_spec(const EnvConfig& c) {
  Spec s;
  const double theta2_high = c.params.gait == Gait::kWheel ? 3 * kPi : kPi;
  s.names = {"theta1", "theta2", "dtheta1", "dtheta2"};
  s.low = {-kPi, -kPi, -c.max_rate, -c.max_rate};
  s.high = {kPi, theta2_high, c.max_rate, c.max_rate};
  if (c.mode == ActionMode::kTick) {
    s.names.push_back("time_since_impact");
    s.low.push_back(0);
    s.high.push_back(c.sim.t_max);
  }
  return s;
}

Spec make_action_spec(const EnvConfig& c) {
  Spec s;
  if (c.mode == ActionMode::kTick) {
    s.names = {"u_residual"};
    s.low = {-c.u_max};
    s.high = {c.u_max};
  } else {
    s.names = {"T_set"};
    s.low = {c.T_set_bounds.low};
    s.high = {c.T_set_bounds.high};
    if (c.stride_action_alpha) {
      s.names.push_back("alpha");
      s.low.push_back(c.alpha_bounds.low);
      s.high.push_back(c.alpha_bounds.high);
    }
  }
  return s;
}

}  // namespace

std::string_view to_string(ActionMode mode) {
  return mode == ActionMode::kStride ? "stride" : "tick";
}

ActionMode parse_action_mode(std::string_view name) {
  if (name == "stride") return ActionMode::kStride;
  if (name == "tick") return ActionMode::kTick;
  throw std::invalid_argument("unknown action mode '" + std::string(name) +
                              "' (expected stride|tick)");
}

// The env's tolerance, 1e-8 (the core's default is 1e-10): see environment.h. Tick mode ends
// steps at the tick ends where the residual changes (and retakes a step with an event in it to
// end at the tick's end), stride mode does not, so the two differ by the integration error, which
// the Table II gait amplifies about x3.8 a stride (environment_test,
// TickWithZeroResidualMatchesStride, runs at 1e-11). The environment keeps h_max = 0.05 s, its
// documented default (the core's is 1 s).
SimulationOptions default_env_simulation_options() {
  SimulationOptions o;
  o.rtol = 1e-8;
  o.atol = 1e-8;
  o.h_max = 0.05;
  o.record_interval = 0;
  return o;
}

void EnvConfig::validate() const {
  params.validate();
  sim.validate();
  require(sim.record_interval == 0, "sim.record_interval", sim.record_interval,
          "must be 0 in an environment");
  // The work of one step is bounded by these (with the parameter ranges and the step cap).
  require(sim.rtol >= 1e-12 && sim.rtol <= 1e-2, "sim.rtol", sim.rtol,
          "must be in [1e-12, 1e-2] in an environment");
  require(sim.atol >= 1e-12 && sim.atol <= 1e-2, "sim.atol", sim.atol,
          "must be in [1e-12, 1e-2] in an environment");
  require(sim.h_max >= 1e-4 && sim.h_max <= 1, "sim.h_max", sim.h_max,
          "must be in [1e-4, 1] s in an environment");
  require(sim.t_max >= 0.01 && sim.t_max <= 100, "sim.t_max", sim.t_max,
          "must be in [0.01, 100] s in an environment");
  require(sim.max_steps >= 1 && sim.max_steps <= SimulationOptions{}.max_steps, "sim.max_steps",
          sim.max_steps, "must be in [1, 100000] in an environment");
  if (mode == ActionMode::kTick && sim.path == IntegrationPath::kZeroDynamics)
    throw std::invalid_argument(
        "invalid sim.path 'zero_dynamics' in tick mode: the residual torque needs the full model "
        "(use 'auto', which takes the zero dynamics while the residual is zero, or 'full')");
  require_range("T_set_bounds", T_set_bounds);
  require(T_set_bounds.low > 0, "T_set_bounds.low", T_set_bounds.low, "must be > 0");
  require_range("alpha_bounds", alpha_bounds);
  require(alpha_bounds.low > 0, "alpha_bounds.low", alpha_bounds.low, "must be > 0");
  require(alpha_bounds.high < kPi, "alpha_bounds.high", alpha_bounds.high, "must be < pi");
  require(std::isfinite(dt) && dt >= 1e-4 && dt <= 0.1, "dt", dt, "must be in [1e-4, 0.1]");
  require(std::isfinite(u_max) && u_max > 0, "u_max", u_max, "must be finite and > 0");
  // A hip torque of the order of the robot's weight times its leg length already lifts the
  // stance tip (the ground can only push): ten times that, (m_H + 2 m_L) g (a + b), bounds the
  // residual (196.2 N·m for Table I), as the Python client's u_max_limit says.
  const double u_max_limit = 10 * (params.m_H + 2 * params.m_L) * params.g * (params.a + params.b);
  require(u_max <= u_max_limit, "u_max", u_max,
          "must be <= 10 (m_H + 2 m_L) g (a + b) = " + std::to_string(u_max_limit) + " N·m");
  require_finite("dtheta_minus", dtheta_minus);
  require(std::isfinite(start_noise.dtheta_minus) && start_noise.dtheta_minus >= 0,
          "start_noise.dtheta_minus", start_noise.dtheta_minus, "must be finite and >= 0");
  require(std::isfinite(start_noise.dtheta) && start_noise.dtheta >= 0, "start_noise.dtheta",
          start_noise.dtheta, "must be finite and >= 0");
  require(max_strides >= 0, "max_strides", max_strides, "must be >= 0");
  require(std::isfinite(max_seconds) && max_seconds >= 0, "max_seconds", max_seconds,
          "must be finite and >= 0");
  require(std::isfinite(max_rate) && max_rate > 0, "max_rate", max_rate, "must be finite and > 0");
  require_finite("reward.survival", reward.survival);
  require_finite("reward.velocity_change", reward.velocity_change);
  require_finite("reward.progress", reward.progress);
  require_finite("reward.torque", reward.torque);
  require_finite("reward.stride", reward.stride);
  require_finite("reward.failure", reward.failure);
  const std::pair<const char*, const std::optional<Range>*> ranges[] = {
      {"randomization.phi", &randomization.phi},
      {"randomization.m_H", &randomization.m_H},
      {"randomization.m_L", &randomization.m_L},
      {"randomization.a", &randomization.a},
      {"randomization.b", &randomization.b}};
  for (const auto& [name, range] : ranges) {
    if (!range->has_value()) continue;
    require_range(name, **range);
  }
  // The parameters at either end of every range must be valid.
  for (int end = 0; end < 2; ++end) {
    Parameters p = params;
    auto pick = [end](const std::optional<Range>& r, double* v) {
      if (r) *v = end == 0 ? r->low : r->high;
    };
    pick(randomization.phi, &p.phi);
    pick(randomization.m_H, &p.m_H);
    pick(randomization.m_L, &p.m_L);
    pick(randomization.a, &p.a);
    pick(randomization.b, &p.b);
    try {
      p.validate();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("randomization range ") +
                                  (end == 0 ? "low" : "high") + " end: " + e.what());
    }
  }
}

bool Spec::contains(const double* x) const {
  for (std::size_t i = 0; i < size(); ++i) {
    if (!(x[i] >= low[i] && x[i] <= high[i])) return false;  // NaN fails too
  }
  return true;
}

bool operator==(const Spec& a, const Spec& b) {
  return a.names == b.names && a.low == b.low && a.high == b.high;
}

namespace env_detail {

EnvData::EnvData(const EnvConfig& c)
    : config((c.validate(), c)),
      observation_spec(make_observation_spec(c)),
      action_spec(make_action_spec(c)),
      config_hash(hash_config(c)),
      params(c.params),
      walker(Model(c.params), c.sim) {
  rng.seed(0);
}

}  // namespace env_detail

}  // namespace wheelgait
