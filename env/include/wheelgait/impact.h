// The impact of the swing tip: Eqs. (6)-(11), and the paper's pre-impact start (Eq. 20).
#pragma once

#include "wheelgait/model.h"

namespace wheelgait {

/// The outcome of one impact.
struct ImpactResult {
  State post = State::Zero();   ///< post-impact stance state after the leg exchange (Eqs. 10-11)
  double step_length = 0;       ///< x advance of the stance tip, r sin θ1⁻ - r sin θ2⁻ [m]
  Vec4 dq_plus = Vec4::Zero();  ///< q̇⁺ of Eq. (9), before the exchange
  Vec2 impulse = Vec2::Zero();  ///< λ_I of Eq. (6) [N·s]
  double rear_tip_dz = 0;       ///< post-impact normal velocity of the old stance tip, ż⁺ [m/s]
  bool rear_leg_takes_off = false;  ///< ż⁺ ≥ 0: the rear leg can leave the ground
};

/// Applies Eq. (9) on the full 4-DOF M at the pre-impact stance state `pre` (the stance tip at
/// rest), then the leg exchange of Eqs. (10)-(11): θ1 ← θ2 - 2π (wheel gait) or θ2 (normal gait),
/// θ2 ← θ1, the angular velocities swap. Eq. (10)'s x row is printed with a sign typo; the step
/// is the swing tip's X, r sin θ1⁻ - r sin θ2⁻ under the convention of Eq. (8).
ImpactResult apply_impact(const Model& model, const State& pre);

/// Eq. (20): the pre-impact state with the control completed, θ1 = α/2, θ2 = 2π - α/2 (wheel)
/// or -α/2 (normal), both legs at θ̇⁻ (hip locked).
State paper_initial_state(const Parameters& p, double dtheta_minus);

}  // namespace wheelgait
