"""The learning examples (examples/learn_stride.py, examples/learn_tick.py) run with --quick
against a real server (conftest's `endpoint`), and their outputs parse and load."""
import json
import pathlib
import subprocess
import sys

import numpy as np

PACKAGE = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = PACKAGE / "examples"
sys.path.insert(0, str(EXAMPLES))

import learn_stride  # noqa: E402
import learn_tick  # noqa: E402


def run_example(script, *args, timeout=300):
    """Runs an example in this interpreter and environment (the installed package, or the
    checkout's through the example's own fallback)."""
    done = subprocess.run([sys.executable, str(EXAMPLES / script)] + [str(a) for a in args],
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, "%s failed:\n%s\n%s" % (script, done.stdout, done.stderr)
    return done.stdout


def test_running_stat_matches_numpy():
    rng = np.random.default_rng(1)
    x = rng.normal([1.0, -2.0, 0.0], [0.5, 2.0, 0.0], size=(57, 3))
    stat = learn_stride.RunningStat(3)
    for chunk in np.array_split(x, [5, 6, 30]):
        stat.push(chunk)
    np.testing.assert_allclose(stat.mean, x.mean(axis=0), rtol=0, atol=1e-12)
    # the constant third column gets std 1 (it is not scaled)
    np.testing.assert_allclose(stat.std, [x[:, 0].std(ddof=1), x[:, 1].std(ddof=1), 1.0],
                               rtol=1e-12)


def test_exported_policy_gives_the_learner_actions():
    policy = learn_stride.LinearPolicy([1.12842, 0.5], [0.5, 0.2], [2.0, 1.2], 4)
    rng = np.random.default_rng(2)
    W = rng.normal(0, 0.3, size=(1,) + policy.shape)
    mean, std = np.array([-0.25, 0.25, 1.17, 0.56]), np.array([1.0, 1.0, 0.05, 0.02])
    obs = mean + std * rng.normal(0, 2, size=(1, 50, 4))
    saved = policy.export(W[0], mean, std, ["T_set", "alpha"], ["a", "b", "c", "d"])
    M, offset = np.array(saved["M"]), np.array(saved["offset"])
    direct = np.clip((obs[0] - mean) / std @ M.T + offset, saved["low"], saved["high"])
    np.testing.assert_allclose(policy.actions(W, obs, mean, std)[0], direct, rtol=0, atol=1e-12)
    # W = 0 is the paper's fixed controller
    zero = policy.actions(np.zeros((1,) + policy.shape), obs, mean, std)[0]
    np.testing.assert_allclose(zero, np.tile([1.12842, 0.5], (50, 1)), rtol=0, atol=1e-15)


def test_learn_stride_quick(endpoint, tmp_path):
    out = run_example("learn_stride.py", "--endpoint", endpoint, "--quick", "--seed", 3,
                      "--out", tmp_path)
    assert "gen   2/2" in out and "elapsed" in out and "left" in out
    results = json.loads((tmp_path / "learn_stride_results.json").read_text())
    for mode, names in (("tset", ["T_set"]), ("tset_alpha", ["T_set", "alpha"])):
        r = results["modes"][mode]
        assert (tmp_path / r["curve"]).stat().st_size > 1000  # a PNG was drawn
        assert (tmp_path / r["curve"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        curve = r["learning_curve"]
        assert [c["generation"] for c in curve] == [1, 2]
        assert 0 < curve[0]["env_steps"] < curve[1]["env_steps"] == r["training"]["env_steps"]
        ev = r["evaluation"]
        assert ev["cap"] == 20 and ev["starts"] == 4 and len(ev["unseen"]["strides"]) == 4
        assert all(0 <= k <= 20 for k in ev["unseen"]["strides"] + ev["paper"]["strides"])
        assert ev["seeds"][0] == learn_stride.EVAL_SEED_BASE
        # the saved policy loads, in the documented formula, and acts within the bounds
        act, raw = learn_stride.load_policy(tmp_path / r["policy"])
        assert raw["action_names"] == names and raw["mode"] == "stride"
        assert raw["gait"] == "table2" and raw["early_contact"] == "impact"
        assert np.array(raw["M"]).shape == (len(names), 4)
        obs = np.array(raw["mean"]) + np.random.default_rng(0).normal(0, 1, (100, 4))
        a = act(obs)
        assert a.shape == (100, len(names))
        assert np.all(a >= np.array(raw["low"])) and np.all(a <= np.array(raw["high"]))
        assert raw["low"][0] == 0.5 and raw["high"][0] == 2.0
    base = results["baselines"]
    # the fixed T_set from the paper's start completes 9 strides and lifts off in the 10th, as
    # the reference rollout does (the environment's default tolerance 1e-8)
    assert base["fixed T_set"]["paper_strides"] == 9
    assert base["fixed T_set"]["paper"]["outcomes"] == ["lift_off"]
    assert base["deadbeat"]["paper_strides"] == 20  # walks to the quick cap


def test_learn_tick_quick(endpoint, tmp_path):
    out = run_example("learn_tick.py", "--endpoint", endpoint, "--quick", "--seed", 4,
                      "--out", tmp_path)
    assert "gen   2/2" in out and "left" in out
    results = json.loads((tmp_path / "learn_tick_results.json").read_text())
    assert (tmp_path / results["curve"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [c["generation"] for c in results["learning_curve"]] == [1, 2]
    assert results["training"]["ticks"] > results["training"]["env_steps"] > 0
    zero = results["evaluation"]["zero residual"]
    # the zero residual from the paper's start completes 9 strides, then lifts off
    assert zero["paper_strides"] == 9 and zero["paper"]["outcomes"] == ["lift_off"]
    ev = results["evaluation"]["ARS residual"]
    assert ev["cap"] == 12 and len(ev["unseen"]["strides"]) == 3
    act, raw = learn_tick.load_policy(tmp_path / results["policy"])
    assert raw["mode"] == "tick" and np.array(raw["W"]).shape == (raw["segments"], 1, 5)
    rng = np.random.default_rng(5)
    post = np.array(raw["mean"]) + rng.normal(0, 3, (200, 4))
    u = act(post, rng.integers(0, 5, 200))
    assert u.shape == (200, 1) and np.all(np.abs(u) <= raw["u_max"]) and raw["u_max"] == 5.0


def test_tick_walker_reports_the_start_states_it_acted_on(endpoint):
    """on_obs receives the starts' post-impact states as they were (a copy: the walker updates
    its post-impact array in place as strides end)."""
    noise = {"dtheta_minus": 0.05, "dtheta": 0.02}
    seen = []
    walker = learn_tick.TickWalker(endpoint, 2, 3, learn_tick.tick_config(4, noise), hold=30)
    try:
        walker.walk(lambda post, j: np.zeros(post.shape[:2] + (1,)), [7, 8, 9],
                    on_obs=seen.append)
        assert walker.ticks > 0
    finally:
        walker.close()
    starts = learn_stride.make_vector_env(endpoint, 6, "tick",
                                          learn_tick.tick_config(4, noise))
    try:
        obs, _ = starts.reset(seed=[7, 8, 9] * 2)
    finally:
        starts.close()
    np.testing.assert_array_equal(seen[0], obs[:, :4])
    np.testing.assert_array_equal(seen[0][:, :2], np.tile([-0.25, 0.25], (6, 1)))  # -α/2, α/2
    assert len(seen) > 1  # and the post-impact states of later strides


def test_output_names_and_defaults_follow_the_algorithm():
    """ARS and PPO share options with their own defaults; outputs name a non-default bound and
    training noise, so runs of several settings can share one results directory."""
    ars, ppo = learn_tick.parse_args([]), learn_tick.parse_args(["--algo", "ppo"])
    assert (ars.hold, ars.train_noise, ars.horizon) == (10, 1.0, 30)
    assert (ppo.hold, ppo.train_noise, ppo.horizon) == (30, 0.05, 200)
    assert learn_tick.parse_args(["--hold", "7"]).hold == 7
    names = {tuple(argv): learn_tick.output_stem("x", learn_tick.parse_args(argv)) for argv in (
        [], ["--u-max", "20"], ["--train-noise", "0.05"], ["--algo", "ppo"],
        ["--algo", "ppo", "--u-max", "40", "--train-noise", "1"])}
    assert list(names.values()) == ["x", "x_umax20", "x_train0.05", "x", "x_umax40_train1"]


def test_learn_tick_and_ppo_tick_share_a_module_not_each_other():
    """Each imported the other (the walker, the config, the summary); both import tick_common
    now, and ppo_tick.py no longer imports learn_tick.py (which still launches it for
    --algo ppo)."""
    import ast

    def imports(script):
        tree = ast.parse((EXAMPLES / script).read_text())
        return {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names} | \
            {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}

    assert "learn_tick" not in imports("ppo_tick.py")
    assert "tick_common" in imports("ppo_tick.py") and "tick_common" in imports("learn_tick.py")
    import tick_common

    assert learn_tick.TickWalker is tick_common.TickWalker
