// Tests of the Newton solvers and the multipliers (analysis.h): SPEC.md vectors 2, 4 and 6.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

ReturnMap make_map(double alpha) {
  Parameters p;
  p.alpha = alpha;
  return ReturnMap(Model(p), SimulationOptions{});
}

// Vector 2: the T_set at which Table II's θ̇⁻ = 1.5 returns to itself.
TEST(FindOrbitTset, TableTwoFixedPoint) {
  const ReturnMap map = make_map(0.5);
  const Orbit orbit = find_orbit_tset(map, 1.5, 1.12842);
  ASSERT_TRUE(orbit.converged()) << orbit.report.message;
  EXPECT_NEAR(orbit.T_set, 1.1284205476, 1e-8);
  EXPECT_LE(orbit.report.residual, 1e-12);
  EXPECT_GE(orbit.report.iterations, 1);
  ASSERT_EQ(orbit.states.size(), 1u);
  const State& x = orbit.states[0];
  EXPECT_NEAR(x[0], -0.25, 1e-12);
  EXPECT_NEAR(x[1], 0.25, 1e-12);
  EXPECT_NEAR(x[2], 1.175851750, 1e-9);
  EXPECT_NEAR(x[3], 0.563813983, 1e-9);
  EXPECT_NEAR(orbit.periods[0], 1.228447, 1e-6);
  EXPECT_FALSE(orbit.early_contact[0]);
  EXPECT_DOUBLE_EQ(orbit.dtheta_minus, 1.5);
}

// The state solve at T_set* lands on the same point from a perturbed guess.
TEST(FindOrbit, StateSolveAgreesWithTsetSolve) {
  const ReturnMap map = make_map(0.5);
  const Orbit orbit = find_orbit(map, SectionState(-0.249, 1.18, 0.55), 1.1284205476);
  ASSERT_TRUE(orbit.converged()) << orbit.report.message;
  EXPECT_LE(orbit.report.residual, 1e-12);
  EXPECT_NEAR(orbit.states[0][0], -0.25, 1e-9);
  EXPECT_NEAR(orbit.states[0][2], 1.175851750, 1e-8);
  EXPECT_NEAR(orbit.states[0][3], 0.563813983, 1e-8);
  EXPECT_NEAR(orbit.dtheta_minus, 1.5, 1e-8);
  // Newton converges quadratically: the residual falls below 1e-5 after the first steps.
  ASSERT_GE(orbit.report.residual_history.size(), 3u);
  EXPECT_LT(orbit.report.residual_history[2], 1e-5);
}

// Vector 4. The paper's 1.43484 does not reproduce: see the comment at orbit_multipliers in
// env/src/fixed_point.cc (J has rank one there, its nonzero eigenvalue is J_θ̇1 of Eq. (19), and
// the rollout of vector 3 grows ×3.84 a stride, not ×1.43).
TEST(OrbitMultipliers, TableTwoGaitIsUnstableWithMultiplier3_8439) {
  const ReturnMap map = make_map(0.5);
  const Orbit orbit = find_orbit_tset(map, 1.5, 1.12842);
  ASSERT_TRUE(orbit.converged());
  const Multipliers m = orbit_multipliers(map, orbit);
  ASSERT_EQ(m.eigenvalues.size(), 3u);
  EXPECT_NEAR(m.eigenvalues[0].real(), 3.8439, 1e-3);
  EXPECT_EQ(m.eigenvalues[0].imag(), 0.0);
  EXPECT_LT(std::abs(m.eigenvalues[1]), 1e-6);
  EXPECT_LT(std::abs(m.eigenvalues[2]), 1e-6);
  ASSERT_TRUE(m.multiplier_1d.has_value());
  EXPECT_NEAR(*m.multiplier_1d, 3.8439, 1e-3);
  EXPECT_NEAR(*m.multiplier_1d, m.eigenvalues[0].real(), 1e-5);  // the two definitions agree
  EXPECT_NEAR(m.spectral_radius, 3.8439, 1e-3);
  EXPECT_FALSE(m.stable);
  // θ1⁺ is fixed at -α/2 whatever the start: the first row of J vanishes.
  EXPECT_LT(m.jacobian.row(0).lpNorm<Eigen::Infinity>(), 1e-6);
}

// Vector 6: the period-2 gait of Fig. 7 (every stride an early contact, an impact by policy).
TEST(FindOrbit, FigureSevenPeriodTwoGaitIsStable) {
  const ReturnMap map = make_map(0.55);
  const double T_set = 1.08752;
  NewtonOptions options;
  options.settle_strides = 50;  // the rollout settles on it within about 50 strides
  const SectionState start = to_section(paper_start_post_impact(map.model(), 1.76674));
  const Orbit orbit = find_orbit(map, start, T_set, 2, options);
  ASSERT_TRUE(orbit.converged()) << orbit.report.message;
  EXPECT_LE(orbit.report.residual, 1e-12);
  ASSERT_EQ(orbit.states.size(), 2u);
  // The orbit may start at either of its two states.
  const int a = orbit.states[0][0] < orbit.states[1][0] ? 0 : 1, b = 1 - a;
  const State& s1 = orbit.states[a];
  const State& s2 = orbit.states[b];
  EXPECT_NEAR(s1[0], -0.2936758, 1e-6);
  EXPECT_NEAR(s1[2], 1.3877550, 1e-6);
  EXPECT_NEAR(s1[3], 0.2264599, 1e-6);
  EXPECT_NEAR(s2[0], -0.2813238, 1e-6);
  EXPECT_NEAR(s2[2], 1.3753721, 1e-6);
  EXPECT_NEAR(s2[3], 0.3850894, 1e-6);
  EXPECT_NEAR(orbit.periods[a], 1.019306, 1e-6);
  EXPECT_NEAR(orbit.periods[b], 0.987836, 1e-6);
  EXPECT_TRUE(orbit.early_contact[0] && orbit.early_contact[1]);
  const Multipliers m = orbit_multipliers(map, orbit);
  for (const std::complex<double>& mu : m.eigenvalues) EXPECT_LT(std::abs(mu), 0.25) << mu;
  EXPECT_GT(std::abs(m.eigenvalues[0]), 0.1);  // a pair of modulus ≈ 0.186
  EXPECT_TRUE(m.stable);
  EXPECT_FALSE(m.multiplier_1d.has_value());  // early contacts: Eq. (19) does not apply
}

TEST(FindOrbit, FigureSevenPeriodOneOrbitFlips) {
  const ReturnMap map = make_map(0.55);
  // Start between the two states of the period-2 orbit.
  const Orbit orbit = find_orbit(map, SectionState(-0.2875, 1.3816, 0.3058), 1.08752, 1);
  ASSERT_TRUE(orbit.converged()) << orbit.report.message;
  EXPECT_NEAR(orbit.states[0][0], -0.2884487, 1e-6);
  EXPECT_NEAR(orbit.states[0][2], 1.3861168, 1e-6);
  EXPECT_NEAR(orbit.states[0][3], 0.2922775, 1e-6);
  const Multipliers m = orbit_multipliers(map, orbit);
  EXPECT_NEAR(m.eigenvalues[0].real(), -1.206, 1e-3);  // a flip: period doubling
  EXPECT_EQ(m.eigenvalues[0].imag(), 0.0);
  EXPECT_LT(std::abs(m.eigenvalues[1]), 1.0);
  EXPECT_FALSE(m.stable);
}

TEST(FindOrbit, PoorGuessReportsFailure) {
  const ReturnMap map = make_map(0.5);
  // Far too fast: the stance tip lifts off in the first stride.
  const Orbit fast = find_orbit(map, SectionState(-0.25, 3.0, 0.0), 1.12842);
  EXPECT_FALSE(fast.converged());
  EXPECT_EQ(fast.report.status, NewtonStatus::kMapFailed);
  EXPECT_NE(fast.report.message.find("lift_off"), std::string::npos) << fast.report.message;
  EXPECT_TRUE(std::isinf(fast.report.residual));
  EXPECT_EQ(fast.report.iterations, 0);
  // A T_set guess in the lift-off range of vector 5.
  const Orbit low = find_orbit_tset(map, 1.5, 0.9);
  EXPECT_FALSE(low.converged());
  EXPECT_EQ(low.report.status, NewtonStatus::kMapFailed);
  // Out of iterations: reported as such, with the residual it reached.
  NewtonOptions one;
  one.max_iterations = 1;
  const Orbit cut = find_orbit(map, SectionState(-0.3, 1.3, 0.2), 1.12842, 1, one);
  EXPECT_FALSE(cut.converged());
  EXPECT_EQ(cut.report.status, NewtonStatus::kMaxIterations);
  EXPECT_EQ(cut.report.iterations, 1);
  EXPECT_GT(cut.report.residual, 1e-12);
  EXPECT_THROW(orbit_multipliers(map, cut), std::invalid_argument);
}

TEST(FindOrbit, TsetSolveRejectsAnOrbitThatIsNotPeriodic) {
  // At α = 0.55 and θ̇⁻ = 1.76674 the 1-D residual θ̇⁻' - θ̇⁻ has a root at T_set ≈ 1.0866 where
  // the stride lands before T_set: the landing is not an Eq. (20) state, so θ̇⁻ returns while the
  // post-impact state does not. That is reported, not passed off as a fixed point.
  const ReturnMap map = make_map(0.55);
  const Orbit orbit = find_orbit_tset(map, 1.76674, 1.10);
  EXPECT_FALSE(orbit.converged());
  EXPECT_EQ(orbit.report.status, NewtonStatus::kNotPeriodic) << orbit.report.message;
  EXPECT_LE(orbit.report.residual, 1e-12);  // the 1-D residual did vanish
  EXPECT_NEAR(orbit.T_set, 1.0866, 1e-3);
  ASSERT_EQ(orbit.early_contact.size(), 1u);
  EXPECT_TRUE(orbit.early_contact[0]);
}

TEST(FindOrbit, RejectsBadArguments) {
  const ReturnMap map = make_map(0.5);
  const SectionState x(-0.25, 1.17, 0.56);
  EXPECT_THROW(find_orbit(map, x, 1.12842, 0), std::invalid_argument);
  EXPECT_THROW(find_orbit(map, x, -1.0), std::invalid_argument);
  EXPECT_THROW(find_orbit(map, SectionState(0, std::nan(""), 0), 1.12842), std::invalid_argument);
  NewtonOptions bad;
  bad.fd_step = 0;
  EXPECT_THROW(find_orbit(map, x, 1.12842, 1, bad), std::invalid_argument);
  EXPECT_THROW(find_orbit_tset(map, std::nan(""), 1.12842), std::invalid_argument);
  EXPECT_EQ(to_string(NewtonStatus::kNoDecrease), "no_decrease");
}

void expect_same_orbit(const Orbit& a, const Orbit& b) {
  EXPECT_EQ(a.report.status, b.report.status);
  EXPECT_EQ(a.report.iterations, b.report.iterations);
  EXPECT_EQ(a.report.residual_history, b.report.residual_history);  // exact: bit for bit
  EXPECT_EQ(a.report.residual, b.report.residual);
  EXPECT_EQ(a.report.message, b.report.message);
  EXPECT_EQ(a.T_set, b.T_set);
  EXPECT_EQ(a.dtheta_minus, b.dtheta_minus);
  EXPECT_EQ(a.states, b.states);
  EXPECT_EQ(a.periods, b.periods);
  EXPECT_EQ(a.early_contact, b.early_contact);
}

// Issue 16: a solve runs one Newton iteration per unit (a server's slice), and two solves run
// unit by unit, interleaved on one map, give the whole solves' results bit for bit.
TEST(OrbitSolve, RunsOneNewtonIterationPerUnitWithTheWholeSolvesResult) {
  const ReturnMap map = make_map(0.5);
  const SectionState guess(-0.25, 1.2, 0.5);
  OrbitSolve a = OrbitSolve::tset(map, 1.5, 1.1);
  OrbitSolve b = OrbitSolve::state(map, guess, 1.12842);
  int a_units = 0;
  while (!a.done() || !b.done()) {
    if (!a.done()) {
      a.iterate();
      ++a_units;
    }
    b.iterate();
  }
  EXPECT_EQ(a.units(), a_units);
  const Orbit oa = a.take(), ob = b.take();
  ASSERT_TRUE(oa.converged()) << oa.report.message;
  ASSERT_TRUE(ob.converged()) << ob.report.message;
  // The start, then one unit per Newton iteration: several slices, not one.
  EXPECT_EQ(a_units, 1 + oa.report.iterations);
  EXPECT_GE(oa.report.iterations, 3);
  EXPECT_EQ(b.units(), 1 + ob.report.iterations);
  expect_same_orbit(oa, find_orbit_tset(map, 1.5, 1.1));
  expect_same_orbit(ob, find_orbit(map, guess, 1.12842));
  // A failing start is one unit too.
  OrbitSolve low = OrbitSolve::tset(map, 1.5, 0.2);
  low.iterate();
  EXPECT_TRUE(low.done());
  expect_same_orbit(low.take(), find_orbit_tset(map, 1.5, 0.2));
  EXPECT_THROW(OrbitSolve::state(map, guess, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace wheelgait
