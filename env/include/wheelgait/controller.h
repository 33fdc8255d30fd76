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

  Point operator()(double t) const;  ///< inline (below): every stage evaluates it
  /// a_0 ... a_5 of Eq. (17).
  const std::array<double, 6>& coefficients() const { return a_; }
  double y_set() const { return y_set_; }
  double T_set() const { return T_set_; }

 private:
  void derive();  // da_ from a_

  std::array<double, 6> a_{};
  std::array<double, 6> da_{};  // 2 a_2, 3 a_3, 4 a_4, 6 a_3, 12 a_4 and 0: ẏ_d's and ÿ_d's
  double y_set_ = 0, T_set_ = 1;
};

[[gnu::always_inline]] inline DesiredTrajectory::Point DesiredTrajectory::operator()(
    double t) const {
  if (t >= T_set_) return {y_set_, 0, 0};  // Eq. (16), second case
  const auto& a = a_;
  const auto& b = da_;
  // Horner's scheme on Eq. (16) and its derivatives (their coefficients' multiples made once).
  const double y = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))));
  const double dy = a[1] + t * (b[0] + t * (b[1] + t * (b[2] + t * 5 * a[5])));
  const double ddy = b[0] + t * (b[3] + t * (b[4] + t * 20 * a[5]));
  return {y, dy, ddy};
}

/// Output y = Sᵀq = θ1 - θ2 (Eq. 12) and its rate.
inline double output(const State& s) { return s[0] - s[1]; }
inline double output_rate(const State& s) { return s[2] - s[3]; }

/// Eq. (15): v = ÿ_d + k_d (ẏ_d - ẏ) + k_p (y_d - y).
inline double desired_acceleration(const Parameters& p, const DesiredTrajectory::Point& d, double y,
                                   double dy) {
  return d.ddy + p.k_d * (d.dy - dy) + p.k_p * (d.y - y);
}

/// Eq. (14): u = (SᵀM⁻¹Y_cS)⁻¹ (v + SᵀM⁻¹Y_c h), on the θ block (Y_c removes the pinned rows).
double output_tracking_torque(const StanceTerms& t, double v);

/// One evaluation of the closed loop at (t, s).
struct ClosedLoopEval {
  Vec4 ds;      ///< [θ̇1, θ̇2, θ̈1, θ̈2]
  double u;     ///< hip torque, baseline + residual [N·m]
  Vec2 lambda;  ///< ground reaction [Fx, Fz] [N] (Eq. 4)
};

/// ClosedLoopEval without λ, and the angles' sines and cosines from which ClosedLoop::complete
/// adds λ: what the integrator's stages need (λ feeds nothing back into the motion).
struct ClosedLoopRate {
  Vec4 ds;   ///< [θ̇1, θ̇2, θ̈1, θ̈2]
  double u;  ///< hip torque, baseline + residual [N·m]
  StanceAngles angles;
};

/// The stance right-hand side with the controller evaluated continuously inside it (not sampled):
/// u = u_baseline(t, s) + u_residual, u_baseline = 0 for ControllerKind::kNone.
class ClosedLoop {
 public:
  ClosedLoop(const Model& model, const DesiredTrajectory& trajectory, double u_residual)
      : model_(&model), trajectory_(&trajectory), u_residual_(u_residual) {}

  ClosedLoopEval evaluate(double t, const State& s) const {
    return complete(rate((*trajectory_)(t), s));
  }
  Vec4 operator()(double t, const State& s) const { return evaluate(t, s).ds; }
  /// The rate at a state s at time t, given d = y_d(t) (read only under the baseline controller):
  /// ds and u of evaluate(t, s), bit for bit, without λ (the θ rows of Eq. 1 only). Inline.
  ClosedLoopRate rate(const DesiredTrajectory::Point& d, const State& s) const;
  /// evaluate(t, s) from r = rate(y_d(t), s): adds λ = M_xθ θ̈ + h_x (Eq. 4), bit for bit.
  ClosedLoopEval complete(const ClosedLoopRate& r) const;

 private:
  const Model* model_;
  const DesiredTrajectory* trajectory_;
  double u_residual_;
};

[[gnu::always_inline]] inline ClosedLoopRate ClosedLoop::rate(const DesiredTrajectory::Point& d,
                                                              const State& s) const {
  const StanceAngles a = stance_angles(s);
  Mat2 M;
  Vec2 h_t;
  stance_theta_rows(*model_, a, s, &M, &h_t);
  const Parameters& p = model_->parameters();
  // One inverse of the θ block serves Eq. (14) and Eq. (5): w = M_θθ⁻¹ S_θ, θ̈ = w u - M_θθ⁻¹ h_θ.
  // With S_θ = [1, -1], SᵀM⁻¹S = w0 - w1 = (M00 + 2 M01 + M11) / det: its reciprocal and
  // 1 / det are two independent divisions (they overlap), and u needs no 1 / det.
  const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
  const double inv_det = 1.0 / det;
  const double inv_SMS_det = 1.0 / (M(0, 0) + 2 * M(0, 1) + M(1, 1));  // 1 / (det SᵀM⁻¹S)
  const double i00 = M(1, 1) * inv_det, i01 = -M(0, 1) * inv_det, i11 = M(0, 0) * inv_det;
  const double w0 = i00 - i01, w1 = i01 - i11;
  const double Mh0 = i00 * h_t[0] + i01 * h_t[1];
  const double Mh1 = i01 * h_t[0] + i11 * h_t[1];
  double u = u_residual_;
  if (p.controller == ControllerKind::kBaseline) {
    const double v = desired_acceleration(p, d, output(s), output_rate(s));
    // Eq. (14): (v + w·h_θ) / (w0 - w1), with det w = [M11 + M01, -(M01 + M00)].
    u += (v * det + (M(1, 1) + M(0, 1)) * h_t[0] - (M(1, 0) + M(0, 0)) * h_t[1]) * inv_SMS_det;
  }
  // Eq. (5) on the θ block.
  return {Vec4(s[2], s[3], w0 * u - Mh0, w1 * u - Mh1), u, a};
}

[[gnu::always_inline]] inline ClosedLoopEval ClosedLoop::complete(const ClosedLoopRate& r) const {
  const State s(0, 0, r.ds[0], r.ds[1]);  // the (x, z) rows read the rates, and the angles in r
  Mat2 M_xt;
  Vec2 h_x;
  stance_x_rows(*model_, r.angles, s, &M_xt, &h_x);
  const Vec2 ddtheta(r.ds[2], r.ds[3]);
  return {r.ds, r.u, M_xt * ddtheta + h_x};
}

}  // namespace wheelgait
