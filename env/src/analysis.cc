#include "wheelgait/analysis.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>

namespace wheelgait {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <class T>
std::invalid_argument bad(const char* name, T value, const char* why) {
  std::ostringstream msg;
  msg.precision(17);
  msg << name << " = " << value << ": " << why;
  return std::invalid_argument(msg.str());
}

void check_T_set(double T_set) {
  if (!(std::isfinite(T_set) && T_set > 0)) throw bad("T_set", T_set, "must be finite and > 0");
}

void check_period(int n) {
  if (n < 1) throw bad("period", n, "must be >= 1");
}

std::string describe_failure(const MapResult& r, const char* where) {
  std::ostringstream msg;
  msg << "stride " << r.failed_stride << " " << where << " ended in "
      << to_string(r.outcome);
  return msg.str();
}

}  // namespace

SectionState to_section(const State& post) { return SectionState(post[0], post[2], post[3]); }

State from_section(const SectionState& x) { return State(x[0], -x[0], x[1], x[2]); }

State paper_start_post_impact(const Model& model, double dtheta_minus) {
  if (!std::isfinite(dtheta_minus)) throw bad("dtheta_minus", dtheta_minus, "must be finite");
  const ImpactResult impact =
      apply_impact(model, paper_initial_state(model.parameters(), dtheta_minus));
  if (!impact.rear_leg_takes_off)
    throw bad("dtheta_minus", dtheta_minus,
              "the Eq. (20) impact leaves the rear leg on the ground");
  return impact.post;
}

// ---------------------------------------------------------------------------------------------
// Return map

ReturnMap::ReturnMap(const Model& model, const SimulationOptions& options)
    : model_(model), options_(options) {
  options_.validate();
}

StrideResult ReturnMap::stride(const State& post, double T_set) const {
  check_T_set(T_set);
  Walker walker(model_, options_);
  walker.begin_stride(post, T_set, model_.parameters().alpha);
  walker.advance(kInf);
  return walker.result();
}

MapResult ReturnMap::apply(const SectionState& x0, double T_set, int n) const {
  check_period(n);
  check_T_set(T_set);
  if (!x0.allFinite()) throw std::invalid_argument("section state must be finite");
  MapResult r;
  State post = from_section(x0);
  for (int k = 1; k <= n; ++k) {
    r.strides.push_back(stride(post, T_set));
    const StrideResult& s = r.strides.back();
    if (!s.walking()) {
      r.failed_stride = k;
      r.outcome = s.outcome;
      return r;
    }
    post = s.post;
  }
  r.ok = true;
  r.x = to_section(post);
  return r;
}

std::optional<double> ReturnMap::paper_map(double dtheta_minus, double T_set, int n,
                                           std::vector<StrideResult>* strides) const {
  check_period(n);
  check_T_set(T_set);
  const MapResult r = apply(to_section(paper_start_post_impact(model_, dtheta_minus)), T_set, n);
  if (strides) *strides = r.strides;
  if (!r.ok) return std::nullopt;
  return r.strides.back().end[2];  // θ̇1 just before the n-th landing
}

// ---------------------------------------------------------------------------------------------
// Newton

void NewtonOptions::validate() const {
  if (!(tolerance > 0)) throw bad("tolerance", tolerance, "must be > 0");
  if (!(fd_step > 0 && std::isfinite(fd_step))) throw bad("fd_step", fd_step, "must be > 0");
  if (max_iterations < 1) throw bad("max_iterations", max_iterations, "must be >= 1");
  if (!(max_step > 0)) throw bad("max_step", max_step, "must be > 0");
  if (max_halvings < 0) throw bad("max_halvings", max_halvings, "must be >= 0");
  if (!(periodic_tolerance > 0))
    throw bad("periodic_tolerance", periodic_tolerance, "must be > 0");
}

std::string_view to_string(NewtonStatus status) {
  switch (status) {
    case NewtonStatus::kConverged: return "converged";
    case NewtonStatus::kMapFailed: return "map_failed";
    case NewtonStatus::kJacobianFailed: return "jacobian_failed";
    case NewtonStatus::kSingularJacobian: return "singular_jacobian";
    case NewtonStatus::kNoDecrease: return "no_decrease";
    case NewtonStatus::kMaxIterations: return "max_iterations";
    case NewtonStatus::kNotPeriodic: return "not_periodic";
  }
  return "unknown";
}

namespace {

// Fills the orbit's states, stride times and early-contact flags from the strides of P^n(x*).
void record_orbit(const SectionState& x, const MapResult& r, Orbit* orbit) {
  orbit->states.clear();
  orbit->periods.clear();
  orbit->early_contact.clear();
  State post = from_section(x);
  for (const StrideResult& s : r.strides) {
    orbit->states.push_back(post);
    orbit->periods.push_back(s.diagnostics.period);
    orbit->early_contact.push_back(s.diagnostics.early_contact);
    post = s.post;
  }
  if (!r.strides.empty()) orbit->dtheta_minus = r.strides.back().end[2];
}

// Central-difference Jacobian of x ↦ P^n(x) (Eq. 18); false if a perturbed stride fails.
bool map_jacobian(const ReturnMap& map, const SectionState& x, double T_set, int n, double h,
                  Eigen::Matrix3d* J, std::string* why) {
  for (int c = 0; c < 3; ++c) {
    SectionState xp = x, xm = x;
    xp[c] += h;
    xm[c] -= h;
    const MapResult rp = map.apply(xp, T_set, n), rm = map.apply(xm, T_set, n);
    if (!rp.ok || !rm.ok) {
      if (why) *why = describe_failure(rp.ok ? rm : rp, "of a perturbed start");
      return false;
    }
    J->col(c) = (rp.x - rm.x) / (2 * h);
  }
  return true;
}

}  // namespace

Orbit find_orbit(const ReturnMap& map, const SectionState& guess, double T_set, int period,
                 const NewtonOptions& options) {
  check_period(period);
  check_T_set(T_set);
  options.validate();
  if (!guess.allFinite()) throw std::invalid_argument("guess must be finite");
  Orbit orbit;
  orbit.period = period;
  orbit.T_set = T_set;
  NewtonReport& rep = orbit.report;

  SectionState x = guess;
  MapResult r = map.apply(x, T_set, period);
  if (!r.ok) {
    rep.status = NewtonStatus::kMapFailed;
    rep.residual = kInf;
    rep.message = describe_failure(r, "from the guess");
    orbit.states = {from_section(x)};
    return orbit;
  }
  SectionState F = r.x - x;
  double norm = F.lpNorm<Eigen::Infinity>();
  rep.residual_history.push_back(norm);
  for (;;) {
    if (norm <= options.tolerance) {
      rep.status = NewtonStatus::kConverged;
      rep.message = "residual within tolerance";
      break;
    }
    if (rep.iterations >= options.max_iterations) {
      rep.status = NewtonStatus::kMaxIterations;
      rep.message = "no convergence in " + std::to_string(options.max_iterations) + " iterations";
      break;
    }
    Eigen::Matrix3d J;
    std::string why;
    if (!map_jacobian(map, x, T_set, period, options.fd_step, &J, &why)) {
      rep.status = NewtonStatus::kJacobianFailed;
      rep.message = why;
      break;
    }
    const Eigen::Matrix3d A = J - Eigen::Matrix3d::Identity();  // D(P^n - id)
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
    if (lu.rank() < 3 || lu.rcond() < 1e-13) {
      rep.status = NewtonStatus::kSingularJacobian;
      rep.message = "DP^n - I is singular (a multiplier at 1)";
      break;
    }
    SectionState dx = lu.solve(-F);
    const double dx_norm = dx.lpNorm<Eigen::Infinity>();
    if (dx_norm > options.max_step) dx *= options.max_step / dx_norm;
    // Damping: halve the step until the residual decreases.
    bool accepted = false;
    double lambda = 1;
    for (int k = 0; k <= options.max_halvings; ++k, lambda /= 2) {
      const SectionState xt = x + lambda * dx;
      MapResult rt = map.apply(xt, T_set, period);
      if (!rt.ok) continue;
      const SectionState Ft = rt.x - xt;
      const double nt = Ft.lpNorm<Eigen::Infinity>();
      if (nt < norm) {
        x = xt;
        r = std::move(rt);
        F = Ft;
        norm = nt;
        accepted = true;
        break;
      }
    }
    ++rep.iterations;
    if (!accepted) {
      rep.status = NewtonStatus::kNoDecrease;
      std::ostringstream msg;
      msg << "no damped step decreased the residual " << norm;
      rep.message = msg.str();
      break;
    }
    rep.residual_history.push_back(norm);
  }
  rep.residual = norm;
  record_orbit(x, r, &orbit);
  return orbit;
}

Orbit find_orbit_tset(const ReturnMap& map, double dtheta_minus, double T_set_guess, int period,
                      const NewtonOptions& options) {
  check_period(period);
  check_T_set(T_set_guess);
  options.validate();
  Orbit orbit;
  orbit.period = period;
  orbit.dtheta_minus = dtheta_minus;
  NewtonReport& rep = orbit.report;
  const SectionState x0 = to_section(paper_start_post_impact(map.model(), dtheta_minus));

  // g(T_set) = θ̇⁻_n(T_set) - θ̇⁻, the residual of the 1-D map of Eq. (19).
  auto g = [&](double T, MapResult* out) -> std::optional<double> {
    MapResult r = map.apply(x0, T, period);
    const bool ok = r.ok;
    const double value = ok ? r.strides.back().end[2] - dtheta_minus : kNaN;
    if (out) *out = std::move(r);
    if (!ok) return std::nullopt;
    return value;
  };
  double T = T_set_guess;
  MapResult r;
  std::optional<double> gT = g(T, &r);
  orbit.T_set = T;
  if (!gT) {
    rep.status = NewtonStatus::kMapFailed;
    rep.residual = kInf;
    rep.message = describe_failure(r, "at the T_set guess");
    orbit.states = {from_section(x0)};
    return orbit;
  }
  double norm = std::abs(*gT);
  rep.residual_history.push_back(norm);
  for (;;) {
    if (norm <= options.tolerance) {
      rep.status = NewtonStatus::kConverged;
      rep.message = "residual within tolerance";
      break;
    }
    if (rep.iterations >= options.max_iterations) {
      rep.status = NewtonStatus::kMaxIterations;
      rep.message = "no convergence in " + std::to_string(options.max_iterations) + " iterations";
      break;
    }
    const double h = options.fd_step;
    MapResult rp, rm;
    const std::optional<double> gp = T - h > 0 ? g(T + h, &rp) : std::nullopt;
    const std::optional<double> gm = T - h > 0 ? g(T - h, &rm) : std::nullopt;
    if (!gp || !gm) {
      rep.status = NewtonStatus::kJacobianFailed;
      rep.message = describe_failure(gp ? rm : rp, "at a perturbed T_set");
      break;
    }
    const double dg = (*gp - *gm) / (2 * h);
    if (!(std::abs(dg) > 1e-14)) {
      rep.status = NewtonStatus::kSingularJacobian;
      rep.message = "dg/dT_set vanishes";
      break;
    }
    double dT = std::clamp(-*gT / dg, -options.max_step, options.max_step);
    bool accepted = false;
    for (int k = 0; k <= options.max_halvings; ++k, dT /= 2) {
      if (!(T + dT > 0)) continue;
      MapResult rt;
      const std::optional<double> gt = g(T + dT, &rt);
      if (gt && std::abs(*gt) < norm) {
        T += dT;
        gT = gt;
        r = std::move(rt);
        norm = std::abs(*gt);
        accepted = true;
        break;
      }
    }
    ++rep.iterations;
    if (!accepted) {
      rep.status = NewtonStatus::kNoDecrease;
      std::ostringstream msg;
      msg << "no damped step decreased the residual " << norm;
      rep.message = msg.str();
      break;
    }
    rep.residual_history.push_back(norm);
  }
  rep.residual = norm;
  orbit.T_set = T;
  record_orbit(x0, r, &orbit);
  orbit.dtheta_minus = dtheta_minus;
  if (rep.converged()) {
    // θ̇⁻ returns; the orbit is periodic only if the whole post-impact state does too.
    const double section_residual = (r.x - x0).lpNorm<Eigen::Infinity>();
    if (section_residual > options.periodic_tolerance) {
      rep.status = NewtonStatus::kNotPeriodic;
      std::ostringstream msg;
      msg << "theta-dot-minus returns but the post-impact state misses by " << section_residual
          << " (a stride lands before T_set)";
      rep.message = msg.str();
    }
  }
  return orbit;
}

// ---------------------------------------------------------------------------------------------
// Multipliers

Multipliers orbit_multipliers(const ReturnMap& map, const Orbit& orbit, double fd_step) {
  if (!orbit.converged() || orbit.states.empty())
    throw std::invalid_argument("orbit_multipliers: the orbit did not converge");
  if (!(fd_step > 0 && std::isfinite(fd_step))) throw bad("fd_step", fd_step, "must be > 0");
  Multipliers m;
  const SectionState x = to_section(orbit.states.front());
  std::string why;
  if (!map_jacobian(map, x, orbit.T_set, orbit.period, fd_step, &m.jacobian, &why))
    throw std::runtime_error("orbit_multipliers: " + why);
  const Eigen::EigenSolver<Eigen::Matrix3d> eig(m.jacobian, /*computeEigenvectors=*/false);
  for (int i = 0; i < 3; ++i) m.eigenvalues.push_back(eig.eigenvalues()[i]);
  std::sort(m.eigenvalues.begin(), m.eigenvalues.end(),
            [](const std::complex<double>& a, const std::complex<double>& b) {
              if (std::abs(a) != std::abs(b)) return std::abs(a) > std::abs(b);
              if (a.real() != b.real()) return a.real() > b.real();
              return a.imag() > b.imag();
            });
  m.spectral_radius = std::abs(m.eigenvalues.front());
  m.stable = m.spectral_radius < 1;

  // Eq. (19): defined when every stride completes the control, so that each landing is an
  // Eq. (20) state and θ̇⁻ is the whole state.
  const bool completes =
      std::none_of(orbit.early_contact.begin(), orbit.early_contact.end(), [](bool e) { return e; });
  if (completes) {
    std::vector<StrideResult> sp, sm;
    const double v = orbit.dtheta_minus;
    const std::optional<double> vp = map.paper_map(v + fd_step, orbit.T_set, orbit.period, &sp);
    const std::optional<double> vm = map.paper_map(v - fd_step, orbit.T_set, orbit.period, &sm);
    const auto early = [](const std::vector<StrideResult>& s) {
      return std::any_of(s.begin(), s.end(),
                         [](const StrideResult& r) { return r.diagnostics.early_contact; });
    };
    if (vp && vm && !early(sp) && !early(sm)) m.multiplier_1d = (*vp - *vm) / (2 * fd_step);
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
// Sweeps

double SweepAxis::value(int i) const {
  if (n <= 1) return min;
  return min + (max - min) * static_cast<double>(i) / static_cast<double>(n - 1);
}

void SweepGrid::validate() const {
  const auto check = [](const SweepAxis& a, const char* name_min, const char* name_n) {
    if (!std::isfinite(a.min) || !std::isfinite(a.max)) throw bad(name_min, a.min, "must be finite");
    if (a.n < 1) throw bad(name_n, a.n, "must be >= 1");
  };
  check(dtheta1_first, "dtheta1_first.min", "dtheta1_first.n");
  check(T_set, "T_set.min", "T_set.n");
  for (int j = 0; j < T_set.n; ++j)
    if (!(T_set.value(j) > 0)) throw bad("T_set", T_set.value(j), "grid values must be > 0");
}

std::vector<SweepPoint> sweep_first_return(
    const ReturnMap& map, const SweepGrid& grid, ThreadPool& pool,
    const std::function<void(std::size_t, std::size_t)>& progress) {
  grid.validate();
  // θ̇1⁺ per unit θ̇⁻ of the Eq. (20) impact (linear in the rates at fixed angles).
  const double gain = paper_start_post_impact(map.model(), 1.0)[2];
  if (!(std::abs(gain) > 1e-12)) throw std::invalid_argument("the Eq. (20) impact gain is zero");
  const std::size_t n_v = grid.dtheta1_first.n, n_t = grid.T_set.n, total = n_v * n_t;
  std::vector<SweepPoint> points(total);

  // Dynamic scheduling: each pool thread takes the next index; results go to their own slot, so
  // the output does not depend on which thread computed what.
  std::atomic<std::size_t> next{0};
  std::mutex progress_mutex;
  std::size_t done = 0;
  const int threads = pool.threads();
  pool.parallel_for(static_cast<std::size_t>(threads), [&](std::size_t, std::size_t) {
    for (std::size_t k; (k = next.fetch_add(1)) < total;) {
      SweepPoint& p = points[k];
      p.dtheta1_first = grid.dtheta1_first.value(static_cast<int>(k / n_t));
      p.T_set = grid.T_set.value(static_cast<int>(k % n_t));
      p.dtheta1_second = p.difference = kNaN;
      State post;
      try {
        post = paper_start_post_impact(map.model(), p.dtheta1_first / gain);
      } catch (const std::invalid_argument&) {
        p.outcome = Outcome::kScuff;  // the Eq. (20) impact itself cannot take off
      }
      if (p.outcome != Outcome::kScuff) {
        const StrideResult s = map.stride(post, p.T_set);
        p.outcome = s.outcome;
        p.early_contact = s.diagnostics.early_contact;
        p.period = s.diagnostics.period;
        p.fz_min = s.diagnostics.fz_min;
        if (s.walking()) {
          p.dtheta1_second = s.post[2];
          p.difference = s.post[2] - post[2];
        }
      }
      if (progress) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        progress(++done, total);
      }
    }
  });
  return points;
}

}  // namespace wheelgait
