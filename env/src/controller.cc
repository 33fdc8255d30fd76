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
  d.derive();
  return d;
}

void DesiredTrajectory::derive() {
  da_ = {2 * a_[2], 3 * a_[3], 4 * a_[4], 6 * a_[3], 12 * a_[4], 0};
}

DesiredTrajectory DesiredTrajectory::from_coefficients(const std::array<double, 6>& a, double y_set,
                                                       double T_set) {
  DesiredTrajectory d;
  d.a_ = a;
  d.y_set_ = y_set;
  d.T_set_ = T_set;
  d.derive();
  return d;
}

double output_tracking_torque(const StanceTerms& t, double v) {
  // With S_θ = [1, -1]: w = M_θθ⁻¹ S_θ, SᵀM⁻¹S = S_θ·w, SᵀM⁻¹h = w·h_θ.
  const double det = t.M_tt(0, 0) * t.M_tt(1, 1) - t.M_tt(0, 1) * t.M_tt(1, 0);
  const Vec2 w((t.M_tt(1, 1) + t.M_tt(0, 1)) / det, (-t.M_tt(1, 0) - t.M_tt(0, 0)) / det);
  const double SMS = w[0] - w[1];
  return (v + w.dot(t.h_t)) / SMS;
}

}  // namespace wheelgait
