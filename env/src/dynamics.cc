#include "wheelgait/dynamics.h"

#include <Eigen/LU>
#include <cmath>

#include "wheelgait/trig.h"

namespace wheelgait {

StanceTerms stance_terms(const Model& model, const State& s) {
  const Model::Constants& k = model.constants();
  const double theta1 = s[0], theta2 = s[1], dtheta1 = s[2], dtheta2 = s[3];
  const double m2 = model.m2();
  double s1, c1, s2, c2;
  sin_cos(theta1, &s1, &c1);
  sin_cos(theta2, &s2, &c2);
  const double sp = model.sin_phi(), cp = model.cos_phi();
  const double c12 = c1 * c2 + s1 * s2;  // cos(θ1 - θ2)
  const double s12 = s1 * c2 - c1 * s2;  // sin(θ1 - θ2)
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  StanceTerms t;
  // Appendix A, the blocks of M and h (entry by entry: cheaper than comma initializers here).
  const double M34 = -k.mL_r_b * c12;
  t.M_tt(0, 0) = k.M33;
  t.M_tt(0, 1) = M34;
  t.M_tt(1, 0) = M34;
  t.M_tt(1, 1) = k.M44;
  t.M_xt(0, 0) = m2 * c1;       // M13
  t.M_xt(0, 1) = -k.mL_b * c2;  // M14
  t.M_xt(1, 0) = -m2 * s1;      // M23
  t.M_xt(1, 1) = k.mL_b * s2;   // M24
  t.h_x[0] = -k.m_g_sin_phi - m2 * w1 * s1 + k.mL_b * w2 * s2;
  t.h_x[1] = k.m_g_cos_phi - m2 * w1 * c1 + k.mL_b * w2 * c2;
  t.h_t[0] = -k.m2_g * (s1 * cp + c1 * sp) - k.mL_r_b * w2 * s12;   // sin(θ1 + φ)
  t.h_t[1] = k.mL_b_g * (s2 * cp + c2 * sp) + k.mL_r_b * w1 * s12;  // sin(θ2 + φ)
  return t;
}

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
