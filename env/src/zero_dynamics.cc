#include "wheelgait/zero_dynamics.h"

#include "wheelgait/trig.h"

namespace wheelgait {

ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double theta1, double dtheta1) {
  const State s = zero_dynamics_state(d, theta1, dtheta1);
  const StanceTerms t = stance_terms(model, s);
  const double M33 = t.M_tt(0, 0), M34 = t.M_tt(0, 1), M44 = t.M_tt(1, 1);
  const double h3 = t.h_t[0], h4 = t.h_t[1];
  const double ddtheta1 = ((M34 + M44) * d.ddy - h3 - h4) / (M33 + 2 * M34 + M44);
  const double ddtheta2 = ddtheta1 - d.ddy;
  const double u = M33 * ddtheta1 + M34 * ddtheta2 + h3;  // first θ row of Eq. (1)
  const Vec2 ddtheta(ddtheta1, ddtheta2);
  return {Vec4(s[2], s[3], ddtheta1, ddtheta2), u, t.M_xt * ddtheta + t.h_x};
}

ZeroDynamicsRate zero_dynamics_rate(const Model& model, const DesiredTrajectory::Point& d,
                                    double theta1, double dtheta1) {
  // The θ rows of stance_terms (dynamics.cc), the same operations in the same order.
  const Model::Constants& k = model.constants();
  const double theta2 = theta1 - d.y, dtheta2 = dtheta1 - d.dy;
  double s1, c1, s2, c2;
  sin_cos(theta1, &s1, &c1);
  sin_cos(theta2, &s2, &c2);
  const double sp = model.sin_phi(), cp = model.cos_phi();
  const double c12 = c1 * c2 + s1 * s2;  // cos(θ1 - θ2)
  const double s12 = s1 * c2 - c1 * s2;  // sin(θ1 - θ2)
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  const double M33 = k.M33, M34 = -k.mL_r_b * c12, M44 = k.M44;
  const double h3 = -k.m2_g * (s1 * cp + c1 * sp) - k.mL_r_b * w2 * s12;
  const double h4 = k.mL_b_g * (s2 * cp + c2 * sp) + k.mL_r_b * w1 * s12;
  const double ddtheta1 = ((M34 + M44) * d.ddy - h3 - h4) / (M33 + 2 * M34 + M44);
  const double ddtheta2 = ddtheta1 - d.ddy;
  return {ddtheta1, M33 * ddtheta1 + M34 * ddtheta2 + h3};
}

}  // namespace wheelgait
