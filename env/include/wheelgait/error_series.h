// The full stance model under the baseline controller as a Taylor series, in the output-error
// coordinates x = [θ1, e, θ̇1, ė], e = y - y_d(t), y = θ1 - θ2 (Eq. 12): for the Taylor stepper
// (taylor.h) where a residual torque has left the zero dynamics.
//
// The input-output linearization (Eqs. 14-15) makes the output error obey
//   ë = -k_d ė - k_p e + g(y) u_residual,   g = SᵀM⁻¹S = D / det M_θθ,
// with D = M33 + 2 M34 + M44 = M33 + M44 - 2 m_L r b cos y and det M_θθ = M33 M44 - (m_L r b
// cos y)² (Appendix A: M34 = -m_L r b cos y), and the sum of the θ rows of Eq. (1) has no u:
//   θ̈1 D = (M44 - m_L r b cos y) ÿ + m2 g sin(θ1 + φ) - m_L b g sin(θ2 + φ)
//          - m_L r b sin(y) ẏ (2 θ̇1 - ẏ),        ÿ = ÿ_d + ë,
// the zero dynamics' equation (zero_dynamics.h) with y_d replaced by y. With e ≡ 0 and no residual
// the two are the same equations.
#pragma once

#include "wheelgait/controller.h"
#include "wheelgait/taylor.h"

namespace wheelgait {

/// The Taylor coefficients at t0 of the solution through x = [θ1, e, θ̇1, ė] of the full model
/// under the baseline controller with `u_residual` added to its torque (held): x_i(t0 + τ) =
/// Σ_k c[i][k] τ^k to the order `truncation` stops at (returned). The recurrences of automatic
/// differentiation on the equations above: the sines and cosines of θ1 + φ, θ2 + φ and y; the
/// products cos(y) ÿ and sin(y) ẏ, sin(y) ẏ (2 θ̇1 - ẏ); the division by D; and, with a residual,
/// cos² y and the division by det M_θθ. Order n costs about 5n products of two lanes (6n with a
/// residual). y_d is Eq. (16)'s quintic shifted to t0 (its constant y_set from T_set on: a series
/// never spans T_set).
int error_series(const Model& model, const DesiredTrajectory& trajectory, double u_residual,
                 double t0, const Vec4& x, const TaylorTruncation<4>& truncation,
                 double (*c)[kMaxTaylorOrder + 1]);

}  // namespace wheelgait
