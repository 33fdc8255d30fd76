#include "wheelgait/model.h"

#include <cmath>

#include "wheelgait/trig.h"

namespace wheelgait {

Model::Model(const Parameters& p) : p_(p) {
  p_.validate();
  r_ = p_.a + p_.b;
  m_ = p_.m_H + 2 * p_.m_L;
  m1_ = p_.m_H + p_.m_L;
  m2_ = m1_ * r_ + p_.m_L * p_.a;
  sin_phi_ = std::sin(p_.phi);
  cos_phi_ = std::cos(p_.phi);
  const double m_L = p_.m_L, a = p_.a, b = p_.b, g = p_.g, r = r_;
  k_ = {m1_ * r * r + m_L * a * a, m_L * b * b,      m_L * b, m_L * r * b, m2_ * g, m_L * b * g,
        m_ * g * sin_phi_,         m_ * g * cos_phi_};
}

Mat4 Model::M(const Vec4& q) const {
  const double theta1 = q[2], theta2 = q[3];
  const double m_L = p_.m_L, a = p_.a, b = p_.b, r = r_;
  const double M13 = m2_ * std::cos(theta1);
  const double M14 = -m_L * b * std::cos(theta2);
  const double M23 = -m2_ * std::sin(theta1);
  const double M24 = m_L * b * std::sin(theta2);
  const double M33 = m1_ * r * r + m_L * a * a;
  const double M34 = -m_L * r * b * std::cos(theta1 - theta2);
  const double M44 = m_L * b * b;
  Mat4 M;
  // clang-format off
  M << m_,  0,   M13, M14,
       0,   m_,  M23, M24,
       M13, M23, M33, M34,
       M14, M24, M34, M44;
  // clang-format on
  return M;
}

Vec4 Model::h(const Vec4& q, const Vec4& dq) const {
  const double theta1 = q[2], theta2 = q[3], dtheta1 = dq[2], dtheta2 = dq[3];
  const double m_L = p_.m_L, b = p_.b, g = p_.g, phi = p_.phi, r = r_;
  const double s1 = std::sin(theta1), c1 = std::cos(theta1);
  const double s2 = std::sin(theta2), c2 = std::cos(theta2);
  const double s12 = std::sin(theta1 - theta2);
  return Vec4(
      -m_ * g * std::sin(phi) - m2_ * dtheta1 * dtheta1 * s1 + m_L * b * dtheta2 * dtheta2 * s2,
      m_ * g * std::cos(phi) - m2_ * dtheta1 * dtheta1 * c1 + m_L * b * dtheta2 * dtheta2 * c2,
      -m2_ * g * std::sin(theta1 + phi) - m_L * r * b * dtheta2 * dtheta2 * s12,
      m_L * b * g * std::sin(theta2 + phi) + m_L * r * b * dtheta1 * dtheta1 * s12);
}

Mat24 Model::J_c() {
  Mat24 J;
  // clang-format off
  J << 1, 0, 0, 0,
       0, 1, 0, 0;
  // clang-format on
  return J;
}

Mat24 Model::J_I(const Vec4& q) const {
  const double theta1 = q[2], theta2 = q[3], r = r_;
  Mat24 J;
  // clang-format off
  J << 1, 0,  r * std::cos(theta1), -r * std::cos(theta2),
       0, 1, -r * std::sin(theta1),  r * std::sin(theta2);
  // clang-format on
  return J;
}

Vec2 Model::hip(const Vec4& q) const {
  return Vec2(q[0] + r_ * std::sin(q[2]), q[1] + r_ * std::cos(q[2]));
}

Vec2 Model::stance_mass(const Vec4& q) const {
  return Vec2(q[0] + p_.a * std::sin(q[2]), q[1] + p_.a * std::cos(q[2]));
}

Vec2 Model::swing_mass(const Vec4& q) const {
  return hip(q) - p_.b * Vec2(std::sin(q[3]), std::cos(q[3]));
}

Vec2 Model::swing_tip(const Vec4& q) const {
  return hip(q) - r_ * Vec2(std::sin(q[3]), std::cos(q[3]));
}

double Model::kinetic_energy(const Vec4& q, const Vec4& dq) const {
  return 0.5 * dq.dot(M(q) * dq);
}

double Model::potential_energy(const Vec4& q) const {
  // V = -Σ m_i g·p_i with g = g(sin φ, -cos φ).
  const Vec2 gvec(p_.g * std::sin(p_.phi), -p_.g * std::cos(p_.phi));
  return -(p_.m_H * gvec.dot(hip(q)) + p_.m_L * gvec.dot(stance_mass(q)) +
           p_.m_L * gvec.dot(swing_mass(q)));
}

double Model::stance_energy(const State& s) const {
  double s1, c1, s2, c2;
  sin_cos2(s[0], s[1], &s1, &c1, &s2, &c2);
  const double M34 = -k_.mL_r_b * (c1 * c2 + s1 * s2);  // cos(θ1 - θ2)
  const double kinetic =
      0.5 * (k_.M33 * s[2] * s[2] + 2 * M34 * s[2] * s[3] + k_.M44 * s[3] * s[3]);
  return kinetic + k_.m2_g * (c1 * cos_phi_ - s1 * sin_phi_) -
         k_.mL_b_g * (c2 * cos_phi_ - s2 * sin_phi_);
}

}  // namespace wheelgait
