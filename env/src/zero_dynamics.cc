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

}  // namespace wheelgait
