// Constrained stance dynamics: acceleration (Eq. 5) and ground reaction (Eq. 4).
#pragma once

#include "wheelgait/model.h"

namespace wheelgait {

/// The blocks of Eq. (1) at one stance state, split as q = [x, z | θ1, θ2]. With the tip pinned
/// (Eq. 3) the θ rows are M_θθ θ̈ + h_θ = S_θ u and the (x, z) rows give λ = M_xθ θ̈ + h_x.
struct StanceTerms {
  Mat2 M_tt;  ///< rows/cols θ of M
  Mat2 M_xt;  ///< rows (x, z), cols θ of M
  Vec2 h_t;   ///< θ rows of h
  Vec2 h_x;   ///< (x, z) rows of h
};

/// Evaluates the blocks of M and h at a stance state with the tip pinned (q̇ = [0, 0, θ̇]).
StanceTerms stance_terms(const Model& model, const State& s);

/// Stance acceleration θ̈ and ground reaction λ = [Fx, Fz] under hip torque u.
struct StanceAcceleration {
  Vec2 ddtheta;  ///< [θ̈1, θ̈2] [rad/s²]
  Vec2 lambda;   ///< [Fx, Fz] [N]
};

/// Eqs. (4)-(5) solved on the θ block (the pinned tip makes ẍ = z̈ = 0); same result as
/// `constrained_acceleration_full`, at a fraction of the cost.
StanceAcceleration constrained_acceleration(const StanceTerms& t, double u);

/// Eqs. (4)-(5) literally, on the full 4-DOF M, h, S and J_c: returns q̈ (4) and λ (2).
void constrained_acceleration_full(const Model& model, const Vec4& q, const Vec4& dq, double u,
                                   Vec4* ddq, Vec2* lambda);

}  // namespace wheelgait
