#include "wheelgait/controller.h"

#include <cassert>

namespace wheelgait {

DesiredTrajectory DesiredTrajectory::plan(double y_plus, double dy_plus, double y_set,
                                          double T_set) {
  assert(T_set > 0);
  const double T = T_set, T2 = T * T, T3 = T2 * T;
  const double dy_T = dy_plus * T, dY = y_plus - y_set;
  DesiredTrajectory d;
  d.y_set_ = y_set;
  d.T_set_ = T_set;
  // Eq. (17).
  d.a_[5] = -3 * (dy_T + 2 * dY) / (T3 * T2);
  d.a_[4] = (8 * dy_T + 15 * dY) / (T2 * T2);
  d.a_[3] = -2 * (3 * dy_T + 5 * dY) / T3;
  d.a_[2] = 0;
  d.a_[1] = dy_plus;
  d.a_[0] = y_plus;
  return d;
}

DesiredTrajectory DesiredTrajectory::from_coefficients(const std::array<double, 6>& a, double y_set,
                                                       double T_set) {
  DesiredTrajectory d;
  d.a_ = a;
  d.y_set_ = y_set;
  d.T_set_ = T_set;
  return d;
}

DesiredTrajectory::Point DesiredTrajectory::operator()(double t) const {
  if (t >= T_set_) return {y_set_, 0, 0};  // Eq. (16), second case
  const auto& a = a_;
  // Horner's scheme on Eq. (16) and its derivatives.
  const double y = a[0] + t * (a[1] + t * (a[2] + t * (a[3] + t * (a[4] + t * a[5]))));
  const double dy = a[1] + t * (2 * a[2] + t * (3 * a[3] + t * (4 * a[4] + t * 5 * a[5])));
  const double ddy = 2 * a[2] + t * (6 * a[3] + t * (12 * a[4] + t * 20 * a[5]));
  return {y, dy, ddy};
}

double desired_acceleration(const Parameters& p, const DesiredTrajectory::Point& d, double y,
                            double dy) {
  return d.ddy + p.k_d * (d.dy - dy) + p.k_p * (d.y - y);
}

double output_tracking_torque(const StanceTerms& t, double v) {
  // With S_θ = [1, -1]: w = M_θθ⁻¹ S_θ, SᵀM⁻¹S = S_θ·w, SᵀM⁻¹h = w·h_θ.
  const double det = t.M_tt(0, 0) * t.M_tt(1, 1) - t.M_tt(0, 1) * t.M_tt(1, 0);
  const Vec2 w((t.M_tt(1, 1) + t.M_tt(0, 1)) / det, (-t.M_tt(1, 0) - t.M_tt(0, 0)) / det);
  const double SMS = w[0] - w[1];
  return (v + w.dot(t.h_t)) / SMS;
}

ClosedLoopEval ClosedLoop::evaluate(double t, const State& s) const {
  const StanceTerms terms = stance_terms(*model_, s);
  double u = u_residual_;
  const Parameters& p = model_->parameters();
  if (p.controller == ControllerKind::kBaseline) {
    const double v = desired_acceleration(p, (*trajectory_)(t), output(s), output_rate(s));
    u += output_tracking_torque(terms, v);
  }
  const StanceAcceleration acc = constrained_acceleration(terms, u);
  return {Vec4(s[2], s[3], acc.ddtheta[0], acc.ddtheta[1]), u, acc.lambda};
}

}  // namespace wheelgait
