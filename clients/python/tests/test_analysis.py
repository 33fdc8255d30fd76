"""The analysis wrappers against a real server: the SPEC's numbers as numpy results."""
import numpy as np
import pytest

import wheelgait
from wheelgait import analysis


def test_fixed_point_solves_table_ii(endpoint):
    fp = analysis.fixed_point(endpoint, solve_T_set=True, dtheta_minus=1.5)
    assert fp.converged and fp.status == "converged" and fp.period == 1
    assert fp.T_set == pytest.approx(1.1284205476, abs=1e-9)
    assert fp.states.shape == (1, 4)
    assert fp.states[0] == pytest.approx([-0.25, 0.25, 1.175851750, 0.563813983], abs=1e-8)
    assert fp.periods == pytest.approx([1.228447], abs=1e-6)
    assert fp.early_contact.tolist() == [False]


def test_multipliers_of_the_period_1_gait(endpoint):
    with wheelgait.Client(endpoint) as client:  # a client's session can be reused
        m = analysis.multipliers(client, solve_T_set=True, dtheta_minus=1.5)
    assert m.jacobian.shape == (3, 3) and m.eigenvalues.dtype == np.complex128
    assert m.multiplier_1d == pytest.approx(3.8439038, abs=1e-5)
    assert m.spectral_radius == pytest.approx(3.8439038, abs=1e-4)
    assert not m.stable


def test_sweep_grid_as_2d_arrays(endpoint):
    s = analysis.sweep(endpoint, dtheta1_first=(1.175851750, 1.175851750, 1),
                       T_set=(1.0, 1.2, 21))
    assert s.difference.shape == (1, 21) and s.outcome.shape == (1, 21)
    assert s.T_set[0] == pytest.approx(np.linspace(1.0, 1.2, 21), abs=1e-12)
    # SPEC vector 5: lift-off below T_set 1.0766, early contact above 1.17028.
    assert (s.outcome[0, s.T_set[0] < 1.0766] == "lift_off").all()
    assert (s.outcome[0, (s.T_set[0] > 1.08) & (s.T_set[0] < 1.17)] == "impact").all()
    assert s.early_contact[0, s.T_set[0] > 1.171].all()
    at_fixed_point = np.argmin(np.abs(s.T_set[0] - 1.13))
    assert abs(s.difference[0, at_fixed_point]) < 0.05


def test_bad_arguments_are_value_errors(endpoint):
    with pytest.raises(ValueError, match="needs T_set"):
        analysis.fixed_point(endpoint)
    with pytest.raises(ValueError, match="unknown newton option 'tol'"):
        analysis.fixed_point(endpoint, T_set=1.1, newton={"tol": 1e-9})
    with pytest.raises(ValueError, match="unknown config key 'parameters.ph'"):
        analysis.sweep(endpoint, dtheta1_first=(1, 2, 2), T_set=(1, 2, 2),
                       parameters={"ph": 0.05})
    with pytest.raises(ValueError, match="T_set must be \\(min, max, n\\)"):
        analysis.sweep(endpoint, dtheta1_first=(1, 2, 2), T_set=(1, 2))
