"""examples/residual_deadbeat.py: the linearized stride map with a windowed residual, the authority
bound and the deadbeat residual, against a real server (conftest's `endpoint`)."""
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
sys.path.insert(0, str(EXAMPLES))

import learn_tick  # noqa: E402
import residual_deadbeat  # noqa: E402

MULTIPLIER = 3.8439038  # the Table II orbit's multiplier (docs/figures/report.md)
THETA1_DOT = 1.1758517  # its post-impact θ̇1* [rad/s] (SPEC.md, Table II)


def synthetic_linearization():
    rng = np.random.default_rng(3)
    return {"x": [-0.25, 0.25, 1.17, 0.56], "lambda": 3.8, "w": [-4.5, -1.2, 0.13],
            "g": rng.normal(0, 1e-3, 7).tolist(), "hold": 10}


def test_the_saved_policy_is_the_deadbeat_law(tmp_path):
    """load_policy(deadbeat_policy) gives u_j = clip(-sign(g_j) λ z / ‖g‖₁, ±u_max) per window,
    z = w·(x - x*) on (θ1, θ̇1, θ̇2), and 0 past the windows."""
    lin, u_max = synthetic_linearization(), 5.0
    path = tmp_path / "deadbeat.json"
    path.write_text(json.dumps(residual_deadbeat.deadbeat_policy(lin, u_max)))
    act, raw = learn_tick.load_policy(path)
    rng = np.random.default_rng(4)
    post = np.array(lin["x"]) + rng.normal(0, 0.02, (300, 4))
    j = rng.integers(0, 10, 300)
    g = np.array(lin["g"])
    z = (post[:, [0, 2, 3]] - np.array(lin["x"])[[0, 2, 3]]) @ np.array(lin["w"])
    expected = np.where(j < len(g), -np.sign(g[np.minimum(j, len(g) - 1)]) * lin["lambda"] * z /
                        np.abs(g).sum(), 0.0)
    np.testing.assert_allclose(act(post, j)[:, 0], np.clip(expected, -u_max, u_max), rtol=1e-12,
                               atol=1e-12)
    assert raw["segments"] == len(g) + 1 and raw["u_max"] == u_max
    # unsaturated, one stride of it cancels λz to first order: g·u = -λz
    small = np.abs(z) < u_max * np.abs(g).sum() / lin["lambda"]
    U = np.stack([act(post[small], np.full(small.sum(), k))[:, 0] for k in range(len(g))], 1)
    np.testing.assert_allclose(U @ g, -lin["lambda"] * z[small], rtol=1e-10, atol=1e-15)


def test_unstable_mode_is_the_left_eigenvector_scaled_to_the_right_one():
    rng = np.random.default_rng(6)
    V = rng.normal(size=(3, 3))
    A = V @ np.diag([3.8, 0.3, -0.1]) @ np.linalg.inv(V)
    lam, w = residual_deadbeat.unstable_mode(A)
    assert lam == pytest.approx(3.8, rel=1e-12)
    np.testing.assert_allclose(w @ A, lam * w, rtol=0, atol=1e-12 * np.abs(w).max())
    # w·v = 1 for the unit right eigenvector v (of either sign): z = w·δx is the coordinate
    # along v
    v = V[:, 0] / np.linalg.norm(V[:, 0])
    assert abs(w @ v) == pytest.approx(1.0, rel=1e-12)
    assert abs(w @ V[:, 1]) < 1e-12 and abs(w @ V[:, 2]) < 1e-12


def test_second_pass_results_replace_the_lost_starts():
    found = {"best_abs_z1": [0.01, np.inf, 0.5, np.inf], "mean": [[0.0]] * 4, "bound_z": 0.1}
    again = {"best_abs_z1": [0.05, np.inf], "mean": [[1.0], [2.0]], "population": 8,
             "rounds": 5, "impact": 1}
    residual_deadbeat.merge_second_pass(found, [1, 3], again)
    assert found["best_abs_z1"] == [0.01, 0.05, 0.5, np.inf]
    assert (found["impact"], found["inside"]) == (3, 2)
    assert found["mean"] == [[0.0], [1.0], [0.0], [2.0]]
    assert found["second_pass"] == {"population": 8, "rounds": 5, "starts": 2, "impact": 1}


def test_bound_is_where_the_best_residual_stops_holding_z():
    lin = synthetic_linearization()
    radius = residual_deadbeat.bound(lin, 5.0)
    g = np.array(lin["g"])
    for z, grows in ((0.999 * radius, False), (1.001 * radius, True)):
        best = lin["lambda"] * z - 5.0 * np.abs(g).sum()  # the bang-bang residual against z > 0
        assert (best > z) == grows


def test_residual_deadbeat_quick(endpoint, tmp_path):
    done = subprocess.run([sys.executable, str(EXAMPLES / "residual_deadbeat.py"), "--endpoint",
                           endpoint, "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "linearizing" in done.stdout and "| 5 |" in done.stdout
    result = json.loads((tmp_path / "residual_deadbeat.json").read_text())
    lin = result["linearization"]
    # the orbit and its multiplier, found through tick-mode strides at the default tolerance 1e-8
    assert abs(lin["x"][2] - THETA1_DOT) < 1e-6 and lin["residual"] < 1e-9
    assert abs(lin["lambda"] - MULTIPLIER) < 1e-4
    assert lin["windows"] == 13 and lin["stride_ticks"] in range(121, 131)  # a stride ≈ 1.23 s
    # the residual acts mostly early in the stride and just before the impact (docstring)
    g = np.abs(lin["g"])
    assert g[0] > g[5] and g[-2] > g[5]
    row = result["rows"][0]
    assert row["u_max"] == 5.0 and 0 < row["bound_z"] < 0.05
    assert row["starts_within_bound"] == int((np.abs(result["start_z"]) < row["bound_z"]).sum())
    ev = row["evaluation"]
    # from the paper's start the deadbeat residual walks the quick cap; the zero residual lifts
    # off in stride 10 (test_examples_learn)
    assert ev["cap"] == 12 and ev["paper_strides"] == 12
    act, raw = learn_tick.load_policy(tmp_path / row["policy"])
    assert raw["algorithm"].startswith("deadbeat") and raw["hold"] == 10
    found = result["search"][0]
    assert (found["u_max"], found["starts"], found["rounds"], found["population"]) == (5, 4, 2, 4)
    np.testing.assert_allclose(found["z0"], result["start_z"], rtol=0, atol=1e-15)
    best = np.array(found["best_abs_z1"])
    assert found["impact"] == int(np.isfinite(best).sum())
    assert found["bound_z"] == row["bound_z"]
    assert found["inside"] == int((best < row["bound_z"]).sum()) <= found["impact"]
    assert found["lost"] == [residual_deadbeat.EVAL_SEED_BASE + i for i in range(4)
                             if not np.isfinite(best[i])]
    assert "search, u_max 5: of 4 unseen starts" in done.stdout
    assert (tmp_path / "residual_deadbeat.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
