#include "wheelgait/zero_dynamics.h"

namespace wheelgait {

ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double theta1, double dtheta1) {
  return zero_dynamics_evaluate(model, d, theta1, dtheta1,
                                zero_detail::rows(model, d, theta1, dtheta1));
}

ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double /*theta1*/, double dtheta1,
                                      const zero_detail::Rows& r) {
  const Model::Constants& k = model.constants();
  const double m2 = model.m2(), dtheta2 = dtheta1 - d.dy;
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  // λ = M_xθ θ̈ + h_x, the (x, z) rows of Eq. (1) with the tip pinned (Eq. 4; stance_terms).
  const double Fx = m2 * r.c1 * r.ddtheta1 - k.mL_b * r.c2 * r.ddtheta2 +
                    (-k.m_g_sin_phi - m2 * w1 * r.s1 + k.mL_b * w2 * r.s2);
  const double Fz = -m2 * r.s1 * r.ddtheta1 + k.mL_b * r.s2 * r.ddtheta2 +
                    (k.m_g_cos_phi - m2 * w1 * r.c1 + k.mL_b * w2 * r.c2);
  return {Vec4(dtheta1, dtheta2, r.ddtheta1, r.ddtheta2), r.u, Vec2(Fx, Fz)};
}

}  // namespace wheelgait
