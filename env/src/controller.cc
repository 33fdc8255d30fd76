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
  const Parameters& p = model_->parameters();
  // One inverse of the θ block serves Eq. (14) and Eq. (5): w = M_θθ⁻¹ S_θ, θ̈ = w u - M_θθ⁻¹ h_θ.
  const Mat2& M = terms.M_tt;
  const double inv_det = 1.0 / (M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0));
  const double i00 = M(1, 1) * inv_det, i01 = -M(0, 1) * inv_det, i11 = M(0, 0) * inv_det;
  const double w0 = i00 - i01, w1 = i01 - i11;
  const double Mh0 = i00 * terms.h_t[0] + i01 * terms.h_t[1];
  const double Mh1 = i01 * terms.h_t[0] + i11 * terms.h_t[1];
  double u = u_residual_;
  if (p.controller == ControllerKind::kBaseline) {
    const double v = desired_acceleration(p, (*trajectory_)(t), output(s), output_rate(s));
    u += (v + w0 * terms.h_t[0] + w1 * terms.h_t[1]) / (w0 - w1);  // Eq. (14)
  }
  const Vec2 ddtheta(w0 * u - Mh0, w1 * u - Mh1);  // Eq. (5) on the θ block
  return {Vec4(s[2], s[3], ddtheta[0], ddtheta[1]), u, terms.M_xt * ddtheta + terms.h_x};
}

}  // namespace wheelgait
