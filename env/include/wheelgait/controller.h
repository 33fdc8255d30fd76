// The baseline hip controller: desired trajectory (Eqs. 16-17) and input-output linearization
// (Eqs. 12-15), plus a residual torque added on top for learned controllers.
#pragma once

#include <array>

#include "wheelgait/dynamics.h"

namespace wheelgait {

/// The desired output y_d(t) of Eq. (16): a quintic from (y⁺, ẏ⁺, 0) at t = 0 to (y_set, 0, 0)
/// at T_set, then constant. C2 at T_set (not C3): integrators must stop there.
class DesiredTrajectory {
 public:
  struct Point {
    double y, dy, ddy;  ///< y_d [rad], ẏ_d [rad/s], ÿ_d [rad/s²]
  };

  DesiredTrajectory() = default;
  /// Eq. (17). Requires T_set > 0 (asserted: callers validate).
  static DesiredTrajectory plan(double y_plus, double dy_plus, double y_set, double T_set);
  /// Rebuilds a trajectory from its stored coefficients (for state restore).
  static DesiredTrajectory from_coefficients(const std::array<double, 6>& a, double y_set,
                                             double T_set);

  Point operator()(double t) const;
  /// a_0 ... a_5 of Eq. (17).
  const std::array<double, 6>& coefficients() const { return a_; }
  double y_set() const { return y_set_; }
  double T_set() const { return T_set_; }

 private:
  std::array<double, 6> a_{};
  double y_set_ = 0, T_set_ = 1;
};

/// Output y = Sᵀq = θ1 - θ2 (Eq. 12) and its rate.
inline double output(const State& s) { return s[0] - s[1]; }
inline double output_rate(const State& s) { return s[2] - s[3]; }

/// Eq. (15): v = ÿ_d + k_d (ẏ_d - ẏ) + k_p (y_d - y).
double desired_acceleration(const Parameters& p, const DesiredTrajectory::Point& d, double y,
                            double dy);

/// Eq. (14): u = (SᵀM⁻¹Y_cS)⁻¹ (v + SᵀM⁻¹Y_c h), on the θ block (Y_c removes the pinned rows).
double output_tracking_torque(const StanceTerms& t, double v);

/// One evaluation of the closed loop at (t, s).
struct ClosedLoopEval {
  Vec4 ds;      ///< [θ̇1, θ̇2, θ̈1, θ̈2]
  double u;     ///< hip torque, baseline + residual [N·m]
  Vec2 lambda;  ///< ground reaction [Fx, Fz] [N] (Eq. 4)
};

/// The stance right-hand side with the controller evaluated continuously inside it (not sampled):
/// u = u_baseline(t, s) + u_residual, u_baseline = 0 for ControllerKind::kNone.
class ClosedLoop {
 public:
  ClosedLoop(const Model& model, const DesiredTrajectory& trajectory, double u_residual)
      : model_(&model), trajectory_(&trajectory), u_residual_(u_residual) {}

  ClosedLoopEval evaluate(double t, const State& s) const;
  Vec4 operator()(double t, const State& s) const { return evaluate(t, s).ds; }

 private:
  const Model* model_;
  const DesiredTrajectory* trajectory_;
  double u_residual_;
};

}  // namespace wheelgait
