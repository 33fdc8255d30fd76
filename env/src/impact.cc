#include "wheelgait/impact.h"

#include <Eigen/LU>
#include <cmath>

namespace wheelgait {
namespace {
constexpr double kTwoPi = 6.28318530717958647692;
// Tolerated round-off in the rear tip's take-off velocity [m/s].
constexpr double kTakeOffTolerance = 1e-12;
}  // namespace

ImpactResult apply_impact(const Model& model, const State& pre) {
  const Vec4 q = coordinates(pre);
  const Vec4 dq_minus = velocities(pre);
  const Mat4 M = model.M(q);
  const Mat4 M_inv = M.inverse();
  const Mat24 J_I = model.J_I(q);
  const Mat2 X_I = J_I * M_inv * J_I.transpose();
  ImpactResult out;
  out.impulse = -X_I.inverse() * (J_I * dq_minus);                 // Eqs. (6)-(7)
  out.dq_plus = dq_minus + M_inv * J_I.transpose() * out.impulse;  // Eq. (9)
  out.rear_tip_dz = out.dq_plus[1];
  out.rear_leg_takes_off = out.rear_tip_dz >= -kTakeOffTolerance;
  const double theta1 = pre[0], theta2 = pre[1], r = model.r();
  out.step_length = r * std::sin(theta1) - r * std::sin(theta2);
  const double reset = model.parameters().gait == Gait::kWheel ? kTwoPi : 0.0;
  // Eqs. (10)-(11): exchange the legs.
  out.post = State(theta2 - reset, theta1, out.dq_plus[3], out.dq_plus[2]);
  return out;
}

State paper_initial_state(const Parameters& p, double dtheta_minus) {
  const double theta2 = p.gait == Gait::kWheel ? kTwoPi - p.alpha / 2 : -p.alpha / 2;
  return State(p.alpha / 2, theta2, dtheta_minus, dtheta_minus);
}

}  // namespace wheelgait
