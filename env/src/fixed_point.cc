// Periodic orbits of the return map by damped Newton steps, and their multipliers (Eqs. 18-19).
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "invalid_value.h"
#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

using detail::check_period;
using detail::check_T_set;
using detail::invalid_value;
using detail::require;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The checks before a Newton iteration: converged, or out of iterations (then true).
bool done_before_iteration(double norm, const NewtonOptions& options, NewtonReport* rep) {
  if (norm <= options.tolerance) {
    rep->status = NewtonStatus::kConverged;
    rep->message = "residual within tolerance";
    return true;
  }
  if (rep->iterations >= options.max_iterations) {
    rep->status = NewtonStatus::kMaxIterations;
    rep->message = "no convergence in " + std::to_string(options.max_iterations) + " iterations";
    return true;
  }
  return false;
}

// Books one Newton iteration; false (and kNoDecrease) when no damped step was accepted.
bool end_iteration(bool accepted, double norm, NewtonReport* rep) {
  ++rep->iterations;
  if (!accepted) {
    rep->status = NewtonStatus::kNoDecrease;
    std::ostringstream msg;
    msg << "no damped step decreased the residual " << norm;
    rep->message = msg.str();
    return false;
  }
  rep->residual_history.push_back(norm);
  return true;
}

std::string describe_failure(const MapResult& r, const char* where) {
  std::ostringstream msg;
  msg << "stride " << r.failed_stride << " " << where << " ended in " << to_string(r.outcome);
  return msg.str();
}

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

void NewtonOptions::validate() const {
  if (!(tolerance > 0)) throw invalid_value("tolerance", tolerance, "must be > 0");
  if (!(fd_step > 0 && std::isfinite(fd_step)))
    throw invalid_value("fd_step", fd_step, "must be > 0");
  if (max_iterations < 1) throw invalid_value("max_iterations", max_iterations, "must be >= 1");
  if (!(max_step > 0)) throw invalid_value("max_step", max_step, "must be > 0");
  if (max_halvings < 0) throw invalid_value("max_halvings", max_halvings, "must be >= 0");
  if (settle_strides < 0) throw invalid_value("settle_strides", settle_strides, "must be >= 0");
  if (!(periodic_tolerance > 0))
    throw invalid_value("periodic_tolerance", periodic_tolerance, "must be > 0");
}

std::string_view to_string(NewtonStatus status) {
  switch (status) {
    case NewtonStatus::kConverged:
      return "converged";
    case NewtonStatus::kMapFailed:
      return "map_failed";
    case NewtonStatus::kJacobianFailed:
      return "jacobian_failed";
    case NewtonStatus::kSingularJacobian:
      return "singular_jacobian";
    case NewtonStatus::kNoDecrease:
      return "no_decrease";
    case NewtonStatus::kMaxIterations:
      return "max_iterations";
    case NewtonStatus::kNotPeriodic:
      return "not_periodic";
  }
  return "unknown";
}

OrbitSolve OrbitSolve::state(const ReturnMap& map, const SectionState& guess, double T_set,
                             int period, const NewtonOptions& options) {
  check_period(period);
  check_T_set(T_set);
  options.validate();
  if (!guess.allFinite()) throw std::invalid_argument("guess must be finite");
  OrbitSolve s(map, Mode::kState, period, options);
  s.orbit_.period = period;
  s.orbit_.T_set = T_set;
  s.x_ = guess;
  return s;
}

OrbitSolve OrbitSolve::tset(const ReturnMap& map, double dtheta_minus, double T_set_guess,
                            int period, const NewtonOptions& options) {
  check_period(period);
  check_T_set(T_set_guess);
  options.validate();
  OrbitSolve s(map, Mode::kTset, period, options);
  s.orbit_.period = period;
  s.orbit_.dtheta_minus = dtheta_minus;
  s.dtheta_minus_ = dtheta_minus;
  s.x_ = to_section(paper_start_post_impact(map.model(), dtheta_minus));
  s.T_ = T_set_guess;
  return s;
}

void OrbitSolve::iterate() {
  if (stage_ == Stage::kDone) return;
  ++units_;
  const bool start = stage_ == Stage::kStart;
  if (mode_ == Mode::kState) {
    start ? start_state() : iterate_state();
  } else {
    start ? start_tset() : iterate_tset();
  }
}

void OrbitSolve::check_done() {
  if (done_before_iteration(norm_, options_, &orbit_.report)) finish();
}

void OrbitSolve::start_state() {
  const ReturnMap& map = *map_;
  NewtonReport& rep = orbit_.report;
  const double T_set = orbit_.T_set;
  if (options_.settle_strides > 0) {
    const MapResult settle = map.apply(x_, T_set, options_.settle_strides);
    if (!settle.ok) {
      rep.status = NewtonStatus::kMapFailed;
      rep.residual = kInf;
      rep.message = describe_failure(settle, "of the settling strides");
      orbit_.states = {from_section(x_)};
      stage_ = Stage::kDone;
      return;
    }
    x_ = settle.x;
  }
  r_ = map.apply(x_, T_set, period_);
  if (!r_.ok) {
    rep.status = NewtonStatus::kMapFailed;
    rep.residual = kInf;
    rep.message = describe_failure(r_, "from the guess");
    orbit_.states = {from_section(x_)};
    stage_ = Stage::kDone;
    return;
  }
  F_ = r_.x - x_;
  norm_ = F_.lpNorm<Eigen::Infinity>();
  rep.residual_history.push_back(norm_);
  stage_ = Stage::kIterating;
  check_done();
}

void OrbitSolve::iterate_state() {
  const ReturnMap& map = *map_;
  NewtonReport& rep = orbit_.report;
  const double T_set = orbit_.T_set;
  Eigen::Matrix3d J;
  std::string why;
  if (!map_jacobian(map, x_, T_set, period_, options_.fd_step, &J, &why)) {
    rep.status = NewtonStatus::kJacobianFailed;
    rep.message = why;
    return finish();
  }
  const Eigen::Matrix3d A = J - Eigen::Matrix3d::Identity();  // D(P^n - id)
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
  if (lu.rank() < 3 || lu.rcond() < 1e-13) {
    rep.status = NewtonStatus::kSingularJacobian;
    rep.message = "DP^n - I is singular (a multiplier at 1)";
    return finish();
  }
  SectionState dx = lu.solve(-F_);
  const double dx_norm = dx.lpNorm<Eigen::Infinity>();
  if (dx_norm > options_.max_step) dx *= options_.max_step / dx_norm;
  // Damping: halve the step until the residual decreases.
  bool accepted = false;
  double lambda = 1;
  for (int k = 0; k <= options_.max_halvings; ++k, lambda /= 2) {
    const SectionState xt = x_ + lambda * dx;
    MapResult rt = map.apply(xt, T_set, period_);
    if (!rt.ok) continue;
    const SectionState Ft = rt.x - xt;
    const double nt = Ft.lpNorm<Eigen::Infinity>();
    if (nt < norm_) {
      x_ = xt;
      r_ = std::move(rt);
      F_ = Ft;
      norm_ = nt;
      accepted = true;
      break;
    }
  }
  if (!end_iteration(accepted, norm_, &rep)) return finish();
  check_done();
}

namespace {

// g(T_set) = θ̇⁻_n(T_set) - θ̇⁻, the residual of the 1-D map of Eq. (19), from x0.
std::optional<double> tset_residual(const ReturnMap& map, const SectionState& x0,
                                    double dtheta_minus, double T, int period, MapResult* out) {
  MapResult r = map.apply(x0, T, period);
  const bool ok = r.ok;
  const double value = ok ? r.strides.back().end[2] - dtheta_minus : kNaN;
  if (out) *out = std::move(r);
  if (!ok) return std::nullopt;
  return value;
}

}  // namespace

void OrbitSolve::start_tset() {
  NewtonReport& rep = orbit_.report;
  const std::optional<double> gT = tset_residual(*map_, x_, dtheta_minus_, T_, period_, &r_);
  orbit_.T_set = T_;
  if (!gT) {
    rep.status = NewtonStatus::kMapFailed;
    rep.residual = kInf;
    rep.message = describe_failure(r_, "at the T_set guess");
    orbit_.states = {from_section(x_)};
    stage_ = Stage::kDone;
    return;
  }
  gT_ = *gT;
  norm_ = std::abs(gT_);
  rep.residual_history.push_back(norm_);
  stage_ = Stage::kIterating;
  check_done();
}

void OrbitSolve::iterate_tset() {
  const ReturnMap& map = *map_;
  NewtonReport& rep = orbit_.report;
  auto g = [&](double T, MapResult* out) {
    return tset_residual(map, x_, dtheta_minus_, T, period_, out);
  };
  const double h = options_.fd_step;
  MapResult rp, rm;
  const std::optional<double> gp = T_ - h > 0 ? g(T_ + h, &rp) : std::nullopt;
  const std::optional<double> gm = T_ - h > 0 ? g(T_ - h, &rm) : std::nullopt;
  if (!gp || !gm) {
    rep.status = NewtonStatus::kJacobianFailed;
    rep.message = describe_failure(gp ? rm : rp, "at a perturbed T_set");
    return finish();
  }
  const double dg = (*gp - *gm) / (2 * h);
  if (!(std::abs(dg) > 1e-14)) {
    rep.status = NewtonStatus::kSingularJacobian;
    rep.message = "dg/dT_set vanishes";
    return finish();
  }
  double dT = std::clamp(-gT_ / dg, -options_.max_step, options_.max_step);
  bool accepted = false;
  for (int k = 0; k <= options_.max_halvings; ++k, dT /= 2) {
    if (!(T_ + dT > 0)) continue;
    MapResult rt;
    const std::optional<double> gt = g(T_ + dT, &rt);
    if (gt && std::abs(*gt) < norm_) {
      T_ += dT;
      gT_ = *gt;
      r_ = std::move(rt);
      norm_ = std::abs(*gt);
      accepted = true;
      break;
    }
  }
  if (!end_iteration(accepted, norm_, &rep)) return finish();
  check_done();
}

void OrbitSolve::finish() {
  stage_ = Stage::kDone;
  NewtonReport& rep = orbit_.report;
  rep.residual = norm_;
  if (mode_ == Mode::kState) {
    record_orbit(x_, r_, &orbit_);
    return;
  }
  orbit_.T_set = T_;
  record_orbit(x_, r_, &orbit_);
  orbit_.dtheta_minus = dtheta_minus_;
  if (rep.converged()) {
    // θ̇⁻ returns; the orbit is periodic only if the whole post-impact state does too.
    const double section_residual = (r_.x - x_).lpNorm<Eigen::Infinity>();
    if (section_residual > options_.periodic_tolerance) {
      rep.status = NewtonStatus::kNotPeriodic;
      std::ostringstream msg;
      msg << "theta-dot-minus returns but the post-impact state misses by " << section_residual
          << " (a stride lands before T_set)";
      rep.message = msg.str();
    }
  }
}

Orbit find_orbit(const ReturnMap& map, const SectionState& guess, double T_set, int period,
                 const NewtonOptions& options) {
  OrbitSolve solve = OrbitSolve::state(map, guess, T_set, period, options);
  while (!solve.done()) solve.iterate();
  return solve.take();
}

Orbit find_orbit_tset(const ReturnMap& map, double dtheta_minus, double T_set_guess, int period,
                      const NewtonOptions& options) {
  OrbitSolve solve = OrbitSolve::tset(map, dtheta_minus, T_set_guess, period, options);
  while (!solve.done()) solve.iterate();
  return solve.take();
}

// On the paper's J_θ̇1 = 1.43484 (Sec. V-B) for the Table II gait (SPEC.md, vector 4). We get
// 3.8439 for J_θ̇1 of Eq. (19), dθ̇⁻'/dθ̇⁻ at T_set* = 1.1284205476, and the same number as the only
// nonzero eigenvalue of the 3-D Jacobian J of Eq. (18): the other two are ~1e-9, because with the
// control completed every landing is an Eq. (20) state, so P factors through the scalar θ̇⁻ and J
// has rank one (its nonzero eigenvalue is then exactly J_θ̇1). 3.84 is what a rollout shows: from
// Table II's T_set = 1.12842 the deviation of θ̇⁻ grows ×4.8, ×4.1, ×3.9, ×3.85 a stride until
// the fall of stride 10 (SPEC.md, vector 3), not ×1.43. No single partial derivative at the fixed
// point gives 1.43 either (∂θ̇1⁺'/∂θ̇1⁺ = 4.05 with θ̇2⁺ held; with only the stance rate of Eq. (20)
// perturbed, 4.27), so the paper's number does not reproduce; both values call the gait unstable.
Multipliers orbit_multipliers(const ReturnMap& map, const Orbit& orbit, double fd_step) {
  if (!orbit.converged() || orbit.states.empty())
    throw std::invalid_argument("orbit_multipliers: the orbit did not converge");
  if (!(fd_step > 0 && std::isfinite(fd_step)))
    throw invalid_value("fd_step", fd_step, "must be > 0");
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
  const bool completes = std::none_of(orbit.early_contact.begin(), orbit.early_contact.end(),
                                      [](bool e) { return e; });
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

}  // namespace wheelgait
