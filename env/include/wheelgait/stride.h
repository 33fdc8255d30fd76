// One stride of the hybrid system: stance integration under the controller, event location for
// every outcome of SPEC.md, the impact, and diagnostics.
#pragma once

#include <algorithm>
#include <cassert>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "wheelgait/controller.h"
#include "wheelgait/dop853.h"
#include "wheelgait/impact.h"
#include "wheelgait/integrator.h"
#include "wheelgait/taylor.h"

namespace wheelgait {

/// How a stride ended (SPEC.md, "Outcomes of a stride").
enum class Outcome {
  kImpact,          ///< the swing tip landed ahead; the next stride can start
  kEarlyContact,    ///< landed before T_set under EarlyContactPolicy::kFail (a failure)
  kLiftOff,         ///< Fz ≤ 0: the stance tip would leave the ground (condition i)
  kFall,            ///< the hip reached the ground, r cos θ1 ≤ 0
  kScuff,           ///< the rear leg cannot take off, or the swing tip hit the ground behind
  kTimeout,         ///< no impact within SimulationOptions::t_max
  kSlip,            ///< |Fx| > μ Fz with μ configured
  kNumericalError,  ///< non-finite state or step-size underflow (reported, never propagated)
  kStepLimit        ///< SimulationOptions::max_steps integration steps without an end
};
std::string_view to_string(Outcome outcome);

/// SPEC.md: an early contact is an impact (flagged) by default, or a failure.
enum class EarlyContactPolicy { kImpact, kFail };
/// SPEC.md: lift-off ends the stride by default; `kIgnore` holds the tip as a pin.
enum class LiftOffPolicy { kFail, kIgnore };
EarlyContactPolicy parse_early_contact_policy(std::string_view name);  ///< "impact" | "fail"
LiftOffPolicy parse_lift_off_policy(std::string_view name);            ///< "fail" | "ignore"

/// Which equations the stance phase integrates. `kFull` is the 4-state closed loop (Eqs. 5,
/// 12-15), the reference. `kZeroDynamics` is the 2-state hybrid zero dynamics
/// (zero_dynamics.h), exact for the baseline controller without residual torque; it throws
/// where that does not hold. `kAuto` (the default) takes the zero dynamics while they hold and
/// switches to the full model for the rest of the stride the moment a residual torque is
/// applied (and uses the full model throughout without the baseline controller).
enum class IntegrationPath { kAuto, kFull, kZeroDynamics };
/// The stepper of the full model: DOP853 or DOPRI5, or the Taylor stepper (taylor.h) on the full
/// model's series in output-error coordinates (error_series.h), which needs the baseline
/// controller. `kAuto` (the default) is the Taylor stepper under the baseline controller and
/// DOP853 without it. The zero dynamics always use a Taylor stepper.
enum class StepperKind { kDop853, kDopri5, kTaylor, kAuto };
IntegrationPath parse_integration_path(
    std::string_view name);  ///< "auto" | "full" | "zero_dynamics"
/// "dop853" | "dopri5" | "taylor" | "auto"
StepperKind parse_stepper(std::string_view name);
/// The stepper `kind` is under the controller: kAuto made kTaylor or kDop853.
StepperKind resolve_stepper(StepperKind kind, ControllerKind controller);
std::string_view to_string(IntegrationPath path);
std::string_view to_string(StepperKind stepper);

/// The factor from SimulationOptions' rtol and atol to a stepper's own tolerances, so that an
/// error follows the tolerance on every path: with it the Table II stride-1 and the Fig. 7
/// stride-20 post-impact errors are within 10x rtol = atol from 1e-4 to 1e-10 (the Fig. 7
/// transient amplifies a stride's error about x5000 in 20 strides; below 1e-10 double precision
/// sets a floor of 1e-10 to 4e-10 there). DOP853 takes 1/300 on the full model (which it steps
/// in output-error coordinates), the zero dynamics' Taylor stepper 1/300 (its Fig. 7 stride-20
/// error within 3.3x the tolerance to 1e-10, 11x at 1/150), DOPRI5 1/100. Under
/// `kAuto` the full model runs only under a residual torque, in ticks (the stride starts on the
/// zero dynamics): there DOP853 takes 1/40, which keeps a stride's error within 0.01x the
/// tolerance from 1e-4 to 1e-12 (steps end at the ticks where the torque changes) and the tick
/// ends read from the dense output within the tolerance of stepping to them (1/10 gave 2.6x).
/// The last step of an advance under a torque new at it (a tick whose torque changed) needs only
/// the tolerance itself: it is stretched to the tick end and accepted at 40x the stepper's
/// tolerance (Dop853::step's stretch), one step a tick of 0.01 s at 1e-8 where there were two.
/// The full model's Taylor stepper takes 1/300 as the zero dynamics' does (the same series but
/// for the output error), and 1/3 under `kAuto` (a stride's error in ticks within 0.17x the
/// tolerance from 1e-4 to 1e-12 over held and changing torques up to 5 N·m). `stepper` is the
/// resolved kind (resolve_stepper): kAuto gives the Taylor stepper's factor, which is the
/// stepper it means under the baseline controller. A stepper tolerance is never below 1e-14.
double stepper_tolerance_factor(IntegrationPath path, StepperKind stepper);

/// Integration and event options.
struct SimulationOptions {
  double rtol = 1e-10;  ///< relative tolerance (stepper_tolerance_factor gives the stepper's)
  double atol = 1e-10;  ///< absolute tolerance (likewise)
  /// Largest step [s]. Large enough by default not to cap the error at loose tolerances (the
  /// stepper stops at T_set and at events anyway); the environment keeps 0.05.
  double h_max = 1.0;
  double t_max = 10.0;  ///< stride time after which the stride times out [s]
  EarlyContactPolicy early_contact = EarlyContactPolicy::kImpact;
  LiftOffPolicy lift_off = LiftOffPolicy::kFail;
  /// Friction coefficient for the slip check (|Fx| > μ Fz at a sample, or at a located Fx/Fz
  /// extremum between samples); 0 disables it.
  double mu = 0;
  double record_interval = 0;  ///< trace sampling interval [s]; 0 records nothing
  /// Locate the maxima of |u|, |Fx/Fz| and Fz by Brent's method on the dense output (about 30%
  /// of a stride's cost at 1e-8). Off (the default), they are the vertex of the parabola through
  /// the three samples around each extremum (the step ends, or the ends of a Taylor step's parts:
  /// no evaluations); the Fz minima, on which the lift-off outcome depends, are always located,
  /// and with μ > 0 the Fx/Fz extremes (a peak of |Fx/Fz| above μ slips). Outcomes, states and
  /// fz_min do not depend on this option.
  bool refine_extremes = false;
  /// Accepted integration steps one stride may take before it ends with Outcome::kStepLimit:
  /// a cap on the work of a stride. The default is about 15x the longest stride measured at
  /// the tightest tolerance: SPEC.md vector 3's 2.26 s fall takes 6,822 DOPRI5 steps at
  /// rtol = atol = 1e-14 (3,000 steps a second of stride: a whole 10 s t_max is 30,000).
  long max_steps = 100000;
  IntegrationPath path = IntegrationPath::kAuto;
  StepperKind stepper = StepperKind::kAuto;
  /// Throws std::invalid_argument naming the offending value: tolerances outside [1e-14, 1),
  /// h_max outside [1e-6, 1] s, t_max outside (0, 1000] s, μ < 0, a negative record interval,
  /// max_steps outside [1, 1e8], an unknown path or stepper.
  void validate() const;
};

/// What happened over one stride. The Fz minima are located on the dense output; the other
/// extremes too with SimulationOptions::refine_extremes, else estimated from the samples.
struct StrideDiagnostics {
  double period = 0;                                         ///< stride time T [s]
  double fz_min = std::numeric_limits<double>::infinity();   ///< [N]
  double fz_max = -std::numeric_limits<double>::infinity();  ///< [N]
  double t_fz_min = 0;                                       ///< phase time of fz_min [s]
  double u_max = 0;                                          ///< max |u| [N·m]
  double fx_fz_max = 0;                                      ///< max |Fx / Fz|
  double hip_work = 0;                                       ///< ∫ u ẏ dt [J]
  double step_length = 0;      ///< stance tip advance at the impact [m]
  bool early_contact = false;  ///< the swing tip landed before T_set
  long rhs_evaluations = 0;    ///< integration plus event location and extremum refinement
  int steps = 0;               ///< accepted integration steps
};

/// One recorded instant: phase time, q = [x, z, θ1, θ2] with the stance tip at (x, 0), q̇, u, λ.
struct TraceSample {
  double t;
  Vec4 q, dq;
  double u, Fx, Fz;
};

/// The end of a stride.
struct StrideResult {
  Outcome outcome = Outcome::kTimeout;
  State end = State::Zero();  ///< state at the event: pre-impact, or where it failed
  State post =
      State::Zero();      ///< post-impact state (valid when outcome == kImpact or kEarlyContact)
  ImpactResult impact{};  ///< valid when outcome is kImpact, kEarlyContact or a failed take-off
  StrideDiagnostics diagnostics;
  /// True when the walker goes on: a valid impact.
  bool walking() const { return outcome == Outcome::kImpact; }
};

/// The hybrid simulator of one stance phase at a time: begin a stride at a post-impact state,
/// advance it (in one go, or a control tick at a time with a residual torque held), read the
/// result when it ends. Holds its model by value; all mutable state is in `Walker::Data`.
class Walker {
 public:
  /// [θ1, θ2, θ̇1, θ̇2, hip work W = ∫ u ẏ dt since the stride's start]. The full model's steppers
  /// integrate W; on the zero dynamics it is the energy balance W = Model::stance_energy(state)
  /// - Core::e0 (dE/dt = u ẏ).
  using Vec5 = Eigen::Matrix<double, 5, 1>;

  Walker(const Model& model, const SimulationOptions& options);

  /// Starts a stride at the post-impact state `post` with the stance tip at `stance_x`: t = 0,
  /// y_d planned from the actual y⁺, ẏ⁺ (Eq. 17) to y_set(α) in T_set. Throws
  /// std::invalid_argument on a non-finite state, T_set ≤ 0 or α outside (0, π). `post` may be
  /// this walker's own result().post.
  void begin_stride(const State& post, double T_set, double alpha, double stance_x = 0);
  /// As above with the model's T_set and α.
  void begin_stride(const State& post, double stance_x = 0);

  /// Integrates for at most `duration` seconds of phase time with u_residual added to the
  /// controller's torque (held constant). Returns true when the stride has ended.
  ///
  /// Held torques step across the ends of advances: when u_residual is the torque in force (the
  /// last advance's, or 0 at the start of a stride), the DOP853 and Taylor steppers take their
  /// steps as in one call, and an advance that ends inside a step reads the state there from the
  /// step's dense output (DOP853's of 7th order, the Taylor step's series; phase_time(), state()
  /// and hip_work() are then those of the end of the advance, to the tolerance in force), leaving
  /// the step to be finished by the next advance with the same torque; a new torque starts again
  /// from there. A step with the impact after the advance's end is kept so too, and the advance
  /// that reaches the impact ends the stride there; a step in which another event or a lift-off
  /// happens, or the impact before the advance's end, is taken again to end at the advance's end.
  /// An advance never ends walking past a lift-off or slip it can see (Walker::ends_early). With
  /// `exact`, or a new torque, or DOPRI5, or record_interval > 0, steps end exactly at the end of
  /// the advance.
  bool advance(double duration, double u_residual = 0, bool exact = false);

  bool finished() const { return d_.finished; }
  const StrideResult& result() const { return d_.result; }  ///< valid once finished()
  double phase_time() const;
  State state() const { return current().head<4>(); }
  double hip_work() const { return current()[4]; }
  /// True while the stride is integrated on the zero dynamics.
  bool on_zero_dynamics() const { return d_.steppers.on_zero != 0; }
  double stance_x() const { return d_.stance_x; }
  const DesiredTrajectory& trajectory() const { return d_.trajectory; }
  const Model& model() const { return model_; }
  const SimulationOptions& options() const { return options_; }
  /// The full model's stepper: options().stepper resolved for the model's controller.
  StepperKind full_stepper() const { return full_; }
  /// Closed-loop evaluation (u, λ) at the current point with the given residual.
  ClosedLoopEval evaluate(double u_residual = 0) const;

  /// Recorded samples since begin_stride (record_interval > 0).
  const std::vector<TraceSample>& trace() const { return trace_; }

  /// The mutable state, a snapshot of which restores the continuation bit for bit.
  struct Extremum {
    double t[2] = {0, 0}, f[2] = {0, 0};  ///< the last two samples
    long n = 0;                           ///< samples seen (capped at 2; long: no padding)
  };
  /// Which stepper is in use, and its step ahead (plain data).
  struct StepperFlags {
    long on_zero = 0;  ///< the stride is on the zero dynamics
    /// The active stepper's last step ends after the walker's phase time `t_ahead`: taken with
    /// the torque in force and not yet folded into the stride (guards, samples); its dense
    /// output is formed. `end` is f there: [θ̇1, θ̇2, θ̈1, θ̈2, u, Fx, Fz].
    long ahead = 0;
    double t_ahead = 0;
    double end[7] = {0, 0, 0, 0, 0, 0, 0};
    /// The impact located in the step taken ahead, after t_ahead (+∞: none): the advance that
    /// reaches it folds the step in (the stride ends there), so a step with the impact in it is
    /// not taken again tick by tick.
    double t_event = std::numeric_limits<double>::infinity();
    /// The Fz samples of the advances' ends inside the step ahead, after the walker's own: a dip
    /// of Fz below zero between them is a lift-off by the advance that shows it
    /// (Walker::ends_early), not one located ticks later.
    Extremum ahead_fz;
    /// No step ahead (nor an impact pending in one): what every give-up and fold sets.
    void drop_ahead() {
      ahead = 0;
      t_event = std::numeric_limits<double>::infinity();
      ahead_fz = Extremum{};
    }
  };
  /// The steppers, plain data (copied as bytes by a state blob): the full model's (one of the
  /// three is used, by SimulationOptions::stepper resolved (resolve_stepper); DOP853 on [θ1, e,
  /// θ̇1, ė, W] with the output error e = θ1 - θ2 - y_d(t), DOPRI5 on [θ1, θ2, θ̇1, θ̇2, W], the
  /// Taylor stepper on [θ1, e, θ̇1, ė] with W by the energy balance) and the zero dynamics'
  /// Taylor stepper on [θ1, θ̇1]. A stride
  /// reads only the active one (active_stepper): the zero dynamics' while on them, else the
  /// full model's. The others are as begin_stride made them (fresh, for these options), but for
  /// the zero dynamics' once a residual torque has left them, which is never read again; so a
  /// snapshot or a state blob keeps only the active one, and restores the others fresh.
  struct Steppers : StepperFlags {
    Dop853<5> full;
    DormandPrince5<5> dopri5;
    TaylorStepper<2> zero;
    TaylorStepper<4> series;
  };
  /// The steppers a stride begins with, for these options (what a snapshot or a state blob
  /// restores the inactive ones to).
  static Steppers fresh_steppers(const SimulationOptions& options);
  /// The active stepper's bytes in `st` (see Steppers), for the full model's stepper kind `k`
  /// (resolved: full_stepper()).
  static std::pair<const void*, std::size_t> active_stepper(const Steppers& st, StepperKind k) {
    assert(k != StepperKind::kAuto);  // resolved
    if (st.on_zero) return {&st.zero, sizeof st.zero};
    if (k == StepperKind::kDop853) return {&st.full, sizeof st.full};
    if (k == StepperKind::kTaylor) return {&st.series, sizeof st.series};
    return {&st.dopri5, sizeof st.dopri5};
  }
  static std::pair<void*, std::size_t> active_stepper(Steppers& st, StepperKind k) {
    const auto c = active_stepper(static_cast<const Steppers&>(st), k);
    return {const_cast<void*>(c.first), c.second};
  }
  /// The most bytes active_stepper gives.
  static constexpr std::size_t kMaxStepperBytes =
      std::max({sizeof(Dop853<5>), sizeof(DormandPrince5<5>), sizeof(TaylorStepper<2>),
                sizeof(TaylorStepper<4>)});
  /// Everything but the steppers (a snapshot copies this whole and only the stepper in use).
  struct Core {
    DesiredTrajectory trajectory;
    double stance_x = 0;
    double e0 = 0;             ///< Model::stance_energy at the stride's start (Vec5's W)
    double residual = 0;       ///< residual torque of the steps to come
    double last_residual = 0;  ///< residual torque of the last accepted step
    double prev_residual = 0;  ///< residual torque of the step before it
    bool armed = false;        ///< the impact guard is armed (the swing tip has left the ground)
    bool finished = true;
    bool sampled_start = false;  ///< the t = 0 diagnostics sample was taken
    double next_record = 0;
    Extremum fz, u, ratio;
    StrideResult result;
  };
  struct Data : Core {
    Steppers steppers;
  };
  const Data& data() const { return d_; }
  /// An event located within a step (defined in the library's stride_events.h).
  struct Event;
  /// The guards' geometry at one stance state (stride_events.h): the swing tip's height above
  /// the slope and advance ahead of the stance tip [m], cos θ1 (the hip height over r), sin θ1,
  /// sin θ2.
  struct Geometry {
    double z_s, x_s, cos_1, sin_1, sin_2;
  };
  /// Restores a snapshot after checking that it is one this walker could have made (its options,
  /// finite values, consistent flags); throws std::invalid_argument otherwise, changing nothing.
  void set_data(const Data& d);

 private:
  struct Refined;
  Vec5 current() const;
  Vec5 state_at(double t);    ///< on the last two steps' dense output, with W
  State stance_at(double t);  ///< state_at without W (for the searches of guards and extremes)
  template <class Out>
  Out dense_state_at(double t);
  double last_step_t0() const;  ///< start of the active stepper's last step, -∞ without one before
  /// Restarts the extremum trackers at a jump of the torque (f just after it: e) and returns the
  /// lift-off or slip that point itself shows (point_event), else an event of kind kNone.
  Event restart_trackers(double t, const ClosedLoopEval& e);
  /// A lift-off (Fz ≤ 0, under LiftOffPolicy::kFail) or a slip (|Fx| > μ Fz) at the point (t, e)
  /// itself: where a torque jumps, Fz may jump below zero and recover within the step, which no
  /// step end and no minimum between samples shows.
  Event point_event(double t, const ClosedLoopEval& e) const;
  /// f(stepper, rhs, lift) on the full model's active stepper, its right-hand side with
  /// `u_residual` and its lift (stride.cc).
  template <class F>
  decltype(auto) on_full_model(double u_residual, F&& f);
  ClosedLoopEval evaluate_at(double t, const State& s);
  ClosedLoopEval evaluate_on_dense(double t);  ///< evaluate_at(t, stance_at(t))
  Refined feed(Extremum* x, double t, double f, int which);
  bool sample(double t, const ClosedLoopEval& e, Event* lift_off);
  void record_until(double t_end);
  template <class Stepper, class Rhs, class Lift>
  bool integrate(Stepper& stepper, Rhs& rhs, const Lift& lift, double duration, double u_residual,
                 bool exact, bool new_torque);
  struct FoldPoint {
    double t;
    State s;
    ClosedLoopEval e;
  };
  template <class Stepper, class Rhs, class Lift>
  FoldPoint dense_point(Stepper& stepper, Rhs& rhs, const Lift& lift, double t);
  template <class Stepper, class Rhs, class Lift>
  FoldPoint fold_point(Stepper& stepper, Rhs& rhs, const Lift& lift, int i, int parts,
                       const ClosedLoopEval& e1);
  /// Moves the window of an extremum tracker on by the sample (t, f), as feed() without locating.
  static void push_sample(Extremum* x, double t, double f);
  bool slips(const Extremum& before, const Refined& rr) const;
  double hidden_lift_off(const Extremum& w);
  template <class Stepper, class Rhs, class Lift>
  bool fold_step(Stepper& stepper, Rhs& rhs, const Lift& lift, Geometry* g,
                 const ClosedLoopEval& e1);
  template <class Stepper, class Rhs, class Lift, class Point>
  bool fold_points(Stepper& stepper, Rhs& rhs, const Lift& lift, Geometry* g, int parts,
                   const Point& point);
  template <class Stepper, class Rhs, class Lift>
  bool fold_ahead(Stepper& stepper, Rhs& rhs, const Lift& lift, double t);
  template <class Stepper, class Rhs, class Lift>
  bool ends_early(Stepper& stepper, Rhs& rhs, const Lift& lift, double t_stop, double fx1,
                  double fz1);
  template <class Stepper, class Rhs, class Lift>
  bool quiet_step(Stepper& stepper, Rhs& rhs, const Lift& lift, const Geometry& g0,
                  const ClosedLoopEval& e1, double t_stop, double* t_event);
  /// stride_detail::geometry(r, s), remembered for the last two states asked: a step's end is
  /// asked again as the next step's start (a pure function of the state: the same numbers).
  Geometry geometry_at(const State& s) const;
  template <class Stepper, class Rhs, class Lift>
  void finish(Stepper& stepper, Rhs& rhs, const Lift& lift, const Event& event);
  bool conclude(const Event& event, double t, const Vec5& x, Event* earlier);

  Model model_;
  SimulationOptions options_;
  StepperKind full_ = StepperKind::kDop853;  // options_.stepper resolved
  /// Dop853::step's stretch for the full model's steps under a torque new at this advance
  /// (kAuto): their trials accept the error of SimulationOptions' own tolerance (stride.cc).
  double new_torque_stretch_ = 1;
  Data d_;
  std::vector<TraceSample> trace_;
  /// current() (a dense-output evaluation inside a step taken ahead, else the stepper's point
  /// lifted), with the stepper and time it was read at: a tick reads the state, the hip work
  /// and u several times.
  mutable struct {
    bool valid = false;
    long on_zero = 0, ahead = 0, evals = 0;
    double t = 0;
    Vec5 x = Vec5::Zero();
  } current_point_;
  /// The full model's closed loop at the end of the last step folded in, with its time, state
  /// and residual torque: what evaluate() gives there (a tick reports u and λ at its end).
  struct {
    bool valid = false;
    double t = 0, u = 0;
    State s = State::Zero();
    ClosedLoopEval e{};
  } end_eval_;
  mutable struct {
    State s[2] = {State::Constant(std::numeric_limits<double>::quiet_NaN()),
                  State::Constant(std::numeric_limits<double>::quiet_NaN())};
    Geometry g[2] = {};
    int next = 0;
  } geometry_cache_;
};

/// Runs one whole stride from the post-impact state `post` (model's T_set and α).
StrideResult simulate_stride(const Model& model, const SimulationOptions& options,
                             const State& post);

}  // namespace wheelgait
