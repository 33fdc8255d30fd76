// Gait analysis over the stride function: the post-impact return map (Sec. IV-A), fixed points
// and period-n orbits by Newton's method, their multipliers (Eqs. 18-19), and the parameter
// sweeps of Figs. 3 and 4.
#pragma once

#include <Eigen/Core>
#include <complex>
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "wheelgait/stride.h"
#include "wheelgait/thread_pool.h"

namespace wheelgait {

/// A point of the post-impact section x = (θ1, θ̇1, θ̇2) [rad, rad/s, rad/s]. After every impact
/// θ2 = -θ1 (SPEC.md), so these three numbers are the whole post-impact state.
using SectionState = Eigen::Vector3d;

/// (θ1, θ̇1, θ̇2) of a post-impact state [θ1, θ2, θ̇1, θ̇2] (θ2 is dropped).
SectionState to_section(const State& post);
/// The post-impact state [θ1, -θ1, θ̇1, θ̇2] of a section point.
State from_section(const SectionState& x);

/// The post-impact state of the paper's start: the impact (Eq. 9-11) of the pre-impact state of
/// Eq. (20) with both legs at θ̇⁻ [rad/s]. Throws std::invalid_argument naming θ̇⁻ when it is not
/// finite or when that impact leaves the rear leg on the ground.
State paper_start_post_impact(const Model& model, double dtheta_minus);

/// The result of n applications of the return map.
struct MapResult {
  bool ok = false;        ///< every stride ended in a valid impact (StrideResult::walking())
  int failed_stride = 0;  ///< 1-based index of the stride that failed; 0 when ok
  Outcome outcome = Outcome::kImpact;     ///< outcome of the failed stride, kImpact when ok
  SectionState x = SectionState::Zero();  ///< P^n(x0) when ok
  std::vector<StrideResult> strides;      ///< every stride simulated, in order
};

/// The post-impact return map P (the Poincaré map f of Eq. 18 on the section after impact), for
/// the model's parameters, gait, controller and α, with T_set [s] passed per call so that it can
/// vary without rebuilding the Model. Immutable and thread-safe: each call runs its own Walker.
class ReturnMap {
 public:
  /// Validates `options` (std::invalid_argument naming the offending value).
  ReturnMap(const Model& model, const SimulationOptions& options);

  const Model& model() const { return model_; }
  const SimulationOptions& options() const { return options_; }
  /// Called before every stride (from any thread: it must be thread-safe); it may throw to stop
  /// the analysis in progress (a server's per-request deadline). Empty: nothing is called.
  void set_interrupt(std::function<void()> interrupt) { interrupt_ = std::move(interrupt); }

  /// One stride from the post-impact state `post` with the settling time T_set [s].
  StrideResult stride(const State& post, double T_set) const;
  /// x ↦ P^n(x): n ≥ 1 strides from the section point x0 at T_set. Throws
  /// std::invalid_argument naming n or T_set when n < 1 or T_set is not finite and > 0.
  MapResult apply(const SectionState& x0, double T_set, int n = 1) const;
  /// The paper's one-dimensional map of Eq. (19) on the pre-impact rate of Eq. (20): n strides
  /// from the impact of the Eq. (20) state with both legs at θ̇⁻, and the stance-leg rate θ̇1
  /// just before the n-th landing. With the control completed (t ≥ T_set) at that landing the
  /// hip is locked, θ̇1 = θ̇2 and θ1 = α/2, so the walker is back in an Eq. (20) state with
  /// θ̇⁻ replaced by the returned value. `strides` holds the simulated strides; the value is
  /// std::nullopt if a stride fails.
  std::optional<double> paper_map(double dtheta_minus, double T_set, int n = 1,
                                  std::vector<StrideResult>* strides = nullptr) const;

 private:
  Model model_;
  SimulationOptions options_;
  std::function<void()> interrupt_;
};

/// Options of the Newton solver.
struct NewtonOptions {
  double tolerance = 1e-12;  ///< converged when the ∞-norm of the residual is at most this
  double fd_step = 1e-6;     ///< central-difference step of the Jacobian [rad, rad/s or s]
  int max_iterations = 40;
  double max_step = 0.25;  ///< largest ∞-norm of one Newton step (the step is scaled down)
  int max_halvings = 30;   ///< damping: halvings of a step before giving up
  /// For the T_set solve: the largest ∞-norm of P^n(x*) - x* on the full section for the orbit
  /// to count as periodic (it is not when a stride lands before T_set, an early contact).
  double periodic_tolerance = 1e-8;
  /// Strides of P applied to the guess before Newton starts, to approach an attracting orbit as a
  /// rollout does (Fig. 7 settles on its period-2 gait within about 50 strides).
  int settle_strides = 0;
  /// Throws std::invalid_argument naming the offending value.
  void validate() const;
};

/// Why Newton's method stopped.
enum class NewtonStatus {
  kConverged,         ///< the residual is within NewtonOptions::tolerance
  kMapFailed,         ///< a stride from the current iterate failed (its outcome is reported)
  kJacobianFailed,    ///< a stride of a finite-difference perturbation failed
  kSingularJacobian,  ///< the Newton matrix DP^n - I (or dg/dT_set) is singular
  kNoDecrease,        ///< no damped step decreased the residual
  kMaxIterations,     ///< NewtonOptions::max_iterations reached
  kNotPeriodic,       ///< T_set solve: θ̇⁻ returns but the full section state does not
};
std::string_view to_string(NewtonStatus status);

/// What the solver did.
struct NewtonReport {
  NewtonStatus status = NewtonStatus::kMaxIterations;
  int iterations = 0;                    ///< Newton steps taken
  double residual = 0;                   ///< ∞-norm of the final residual
  std::vector<double> residual_history;  ///< ∞-norm of the residual at each iterate
  std::string message;  ///< a sentence on why it stopped (the failing outcome, the value)
  bool converged() const { return status == NewtonStatus::kConverged; }
};

/// A period-n orbit of P (a fixed point for n = 1).
struct Orbit {
  NewtonReport report;
  int period = 1;    ///< n
  double T_set = 0;  ///< [s]
  /// Stance-leg rate just before the n-th landing [rad/s]: θ̇⁻ of Eq. (20) in the T_set solve.
  double dtheta_minus = 0;
  /// Post-impact states x*, P(x*), ..., P^(n-1)(x*); when the strides from the last iterate
  /// failed, only that iterate (and `periods`, `early_contact` are empty).
  std::vector<State> states;
  std::vector<double> periods;      ///< stride times from each state [s]
  std::vector<bool> early_contact;  ///< whether each stride landed before T_set
  bool converged() const { return report.converged(); }
};

/// Solves P^n(x) = x for the section point x at fixed T_set [s] by damped Newton steps with a
/// central-difference Jacobian (the paper's "Newton's method", Sec. V-A). On failure the orbit
/// holds the last iterate and the report says why. Throws std::invalid_argument naming period,
/// T_set or a non-finite guess.
Orbit find_orbit(const ReturnMap& map, const SectionState& guess, double T_set, int period = 1,
                 const NewtonOptions& options = {});

/// Solves for the T_set [s] at which the paper's start, Eq. (20) with θ̇⁻ [rad/s], returns to
/// itself after n strides: g(T_set) = θ̇⁻_n(T_set) - θ̇⁻ = 0 (Table II's search), by damped scalar
/// Newton from `T_set_guess`. The orbit starts at the impact of that Eq. (20) state; convergence
/// also requires P^n(x*) = x* on the whole section within NewtonOptions::periodic_tolerance.
Orbit find_orbit_tset(const ReturnMap& map, double dtheta_minus, double T_set_guess, int period = 1,
                      const NewtonOptions& options = {});

/// One Newton solve of find_orbit or find_orbit_tset, run an iteration at a time for a scheduler
/// of its own (a server's slices: a long solve need not hold a thread from start to end). Each
/// iterate() runs one unit: first the start (the settling strides and P^n at the guess), then
/// one Newton iteration each (the finite-difference Jacobian and the damped steps). Once done(),
/// take() is find_orbit's or find_orbit_tset's result, bit for bit (those run this loop). The
/// map must outlive the solve; an exception from the map's interrupt leaves it unusable.
class OrbitSolve {
 public:
  /// find_orbit's solve (throws std::invalid_argument as it does).
  static OrbitSolve state(const ReturnMap& map, const SectionState& guess, double T_set,
                          int period = 1, const NewtonOptions& options = {});
  /// find_orbit_tset's solve (throws std::invalid_argument as it does).
  static OrbitSolve tset(const ReturnMap& map, double dtheta_minus, double T_set_guess,
                         int period = 1, const NewtonOptions& options = {});

  /// Whether the solve has stopped (converged or failed): take() is ready.
  bool done() const { return stage_ == Stage::kDone; }
  /// Runs the next unit (the start or one Newton iteration); no-op once done().
  void iterate();
  /// Units run so far (the start counts as one).
  int units() const { return units_; }
  /// The orbit, once done() (moved out).
  Orbit take() { return std::move(orbit_); }

 private:
  enum class Mode { kState, kTset };
  enum class Stage { kStart, kIterating, kDone };
  OrbitSolve(const ReturnMap& map, Mode mode, int period, const NewtonOptions& options)
      : map_(&map), mode_(mode), period_(period), options_(options) {}
  void start_state();
  void start_tset();
  void iterate_state();
  void iterate_tset();
  void check_done();  // after the start and each iteration: converged or out of iterations
  void finish();

  const ReturnMap* map_;
  Mode mode_;
  int period_;
  NewtonOptions options_;
  Stage stage_ = Stage::kStart;
  int units_ = 0;
  Orbit orbit_;
  SectionState x_ = SectionState::Zero();     // the iterate (kState) or the start x0 (kTset)
  SectionState F_ = SectionState::Zero();     // kState: P^n(x) - x
  double T_ = 0, gT_ = 0, dtheta_minus_ = 0;  // kTset
  MapResult r_;                               // P^n at the iterate
  double norm_ = 0;                           // of the residual
};

/// The multipliers of an orbit.
struct Multipliers {
  Eigen::Matrix3d jacobian = Eigen::Matrix3d::Zero();  ///< J = DP^n at x* (Eq. 18), by central
                                                       ///< differences
  std::vector<std::complex<double>> eigenvalues;       ///< of J, by decreasing modulus
  /// The paper's J_θ̇1 of Eq. (19) for the orbit: dθ̇⁻_n / dθ̇⁻ of ReturnMap::paper_map at fixed
  /// T_set, by central differences at the orbit's θ̇⁻. Defined only when every stride of the
  /// orbit completes the control (no early contact), where J has rank one and this is its only
  /// nonzero eigenvalue.
  std::optional<double> multiplier_1d;
  double spectral_radius = 0;  ///< max |μ|
  bool stable = false;         ///< every eigenvalue strictly inside the unit circle
};

/// The multipliers of a converged orbit, with finite-difference step `fd_step`. Throws
/// std::invalid_argument if the orbit did not converge or fd_step is not positive; throws
/// std::runtime_error if a perturbed stride fails.
Multipliers orbit_multipliers(const ReturnMap& map, const Orbit& orbit, double fd_step = 1e-6);

/// One point of a first-return sweep (Figs. 3 and 4).
struct SweepPoint {
  double dtheta1_first = 0;  ///< θ̇1^(1): post-impact stance rate after the Eq. (20) impact
  double T_set = 0;          ///< [s]
  Outcome outcome = Outcome::kImpact;  ///< of the stride from the first to the second impact
  bool early_contact = false;          ///< that stride landed before T_set
  double dtheta1_second = 0;  ///< θ̇1^(2): post-impact stance rate after the second impact (NaN
                              ///< on failure)
  double difference = 0;      ///< θ̇1^(2) - θ̇1^(1), the value of Fig. 3 (NaN on failure)
  double period = 0;          ///< stride time, or the time of the failure [s]
  double fz_min = 0;          ///< minimum stance normal force over the stride [N]
};

/// A θ̇1^(1) × T_set grid. Each axis has `n` ≥ 1 evenly spaced values from `min` to `max`
/// inclusive (n = 1 takes `min`).
struct SweepAxis {
  double min = 0, max = 0;
  int n = 1;
  double value(int i) const;
};
struct SweepGrid {
  SweepAxis dtheta1_first;  ///< θ̇1^(1) [rad/s]
  SweepAxis T_set;          ///< [s]
  /// Throws std::invalid_argument naming the offending value.
  void validate() const;
};

/// Point (i, j) of the grid is one stride at T_set = T_set.value(j) from the post-impact state of
/// the Eq. (20) start whose θ̇⁻ gives θ̇1^(1) = dtheta1_first.value(i) (the impact is linear in the
/// rates, so θ̇⁻ = θ̇1^(1) / (θ̇1⁺ per unit θ̇⁻)). The result is in row-major order (index
/// i * T_set.n + j) and is the same, bit for bit, for every thread count. The paper's Fig. 3
/// counts an early contact as a failure (condition iii): pass a ReturnMap with
/// EarlyContactPolicy::kFail for that. `progress(done, total)`, if given, is called with the
/// number of points finished, serialized, from the pool's threads.
std::vector<SweepPoint> sweep_first_return(
    const ReturnMap& map, const SweepGrid& grid, ThreadPool& pool,
    const std::function<void(std::size_t, std::size_t)>& progress = {});
/// Points [begin, end) of sweep_first_return (by row-major index) into out[begin, end), bit for
/// bit the same, for a scheduler of its own: disjoint ranges may run concurrently. `grid` must be
/// valid (SweepGrid::validate) and `out` hold its n × n points.
void sweep_first_return_range(const ReturnMap& map, const SweepGrid& grid, std::size_t begin,
                              std::size_t end, SweepPoint* out);

}  // namespace wheelgait
