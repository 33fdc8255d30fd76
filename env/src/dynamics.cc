#include "wheelgait/dynamics.h"

#include <Eigen/LU>
#include <cmath>

#include "wheelgait/trig.h"

namespace wheelgait {

StanceAcceleration constrained_acceleration(const StanceTerms& t, double u) {
  StanceAcceleration out;
  const Vec2 rhs(u - t.h_t[0], -u - t.h_t[1]);  // S_θ u - h_θ
  out.ddtheta = t.M_tt.inverse() * rhs;         // closed-form 2x2 inverse
  out.lambda = t.M_xt * out.ddtheta + t.h_x;
  return out;
}

void constrained_acceleration_full(const Model& model, const Vec4& q, const Vec4& dq, double u,
                                   Vec4* ddq, Vec2* lambda) {
  const Mat4 M = model.M(q);
  const Mat4 M_inv = M.inverse();
  const Vec4 h = model.h(q, dq);
  const Mat24 J_c = Model::J_c();
  const Vec4 Su_minus_h = Model::S() * u - h;
  const Mat2 X_c = J_c * M_inv * J_c.transpose();                                     // Eq. (4)
  *lambda = -X_c.inverse() * J_c * M_inv * Su_minus_h;                                // Eq. (4)
  const Mat4 Y_c = Mat4::Identity() - J_c.transpose() * X_c.inverse() * J_c * M_inv;  // Eq. (5)
  *ddq = M_inv * Y_c * Su_minus_h;                                                    // Eq. (5)
}

}  // namespace wheelgait
