"""The PPO learner of examples/learn_tick.py --algo ppo (examples/ppo_tick.py): its numpy parts
(GAE, the saved policy, the rollouts' bookkeeping) without torch, the clean exit where torch
cannot be imported, and a --quick run where it can. Nothing here imports torch at import time."""
import argparse
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = PACKAGE / "examples"
sys.path.insert(0, str(EXAMPLES))

import learn_tick  # noqa: E402
import ppo_tick  # noqa: E402


def gae_reference(rewards, values, terminated, truncated, valid, gamma, lam):
    """A_t = Σ_l (γλ)^l δ_{t+l}, summed directly up to the step that ends t's episode (or the
    rollout's last step); 0 for an autoreset step."""
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for i in range(N):
        for t in range(T):
            if not valid[t, i]:
                continue
            for l in range(T - t):
                s = t + l
                delta = rewards[s, i] + gamma * (0.0 if terminated[s, i] else
                                                 values[s + 1, i]) - values[s, i]
                adv[t, i] += (gamma * lam) ** l * delta
                if terminated[s, i] or truncated[s, i]:
                    break
    return adv


def test_gae_by_hand():
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [1.5], [2.0]])
    no = np.zeros((3, 1), dtype=bool)
    # δ = [1 + 0.9 - 0.5, 2 + 1.35 - 1, 3 + 1.8 - 1.5] = [1.4, 2.35, 3.3]; γλ = 0.72
    adv, ret = ppo_tick.gae(r, v, no, no, 0.9, 0.8)
    np.testing.assert_allclose(adv[:, 0], [1.4 + 0.72 * (2.35 + 0.72 * 3.3), 2.35 + 0.72 * 3.3,
                                           3.3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ret, adv + v[:3], rtol=0, atol=1e-12)
    # λ = 1: the return is the discounted sum bootstrapped from V(x_3)
    _, ret = ppo_tick.gae(r, v, no, no, 0.9, 1.0)
    assert ret[0, 0] == pytest.approx(1 + 0.9 * 2 + 0.81 * 3 + 0.729 * 2.0, abs=1e-12)
    # a failure at step 1: no bootstrap there, and step 2 (the autoreset) is left out
    term = np.array([[False], [True], [False]])
    valid = np.array([[True], [True], [False]])
    adv, _ = ppo_tick.gae(r, v, term, no, 0.9, 0.8, valid)
    np.testing.assert_allclose(adv[:, 0], [1.4 + 0.72 * 1.0, 2.0 - 1.0, 0.0], rtol=0,
                               atol=1e-12)
    # a truncation at step 1 bootstraps from that episode's last observation, V(x_2) = 1.5
    adv, _ = ppo_tick.gae(r, v, no, term, 0.9, 0.8, valid)
    np.testing.assert_allclose(adv[:, 0], [1.4 + 0.72 * 2.35, 2.35, 0.0], rtol=0, atol=1e-12)


def test_gae_matches_the_direct_sum():
    rng = np.random.default_rng(3)
    T, N = 60, 7
    rewards = rng.normal(0, 1, (T, N))
    values = rng.normal(0, 2, (T + 1, N))
    ended = rng.random((T, N)) < 0.12
    terminated = ended & (rng.random((T, N)) < 0.6)
    truncated = ended & ~terminated
    valid = np.ones((T, N), dtype=bool)
    valid[1:] = ~ended[:-1]  # next-step autoreset: the step after an ended one resets the row
    terminated &= valid
    truncated &= valid
    rewards[~valid] = 0.0
    assert terminated.sum() > 10 and truncated.sum() > 5 and (~valid).sum() > 15
    for gamma, lam in ((0.995, 0.95), (0.9, 1.0), (0.99, 0.0)):
        adv, ret = ppo_tick.gae(rewards, values, terminated, truncated, gamma, lam, valid)
        expected = gae_reference(rewards, values, terminated, truncated, valid, gamma, lam)
        np.testing.assert_allclose(adv, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ret, adv + values[:T], rtol=0, atol=1e-15)


def test_saved_policy_is_the_documented_formula():
    rng = np.random.default_rng(4)
    W1, b1, W2, b2 = (rng.normal(0, 1, s) for s in ((3, 9), (3,), (1, 3), (1,)))
    mean, std = rng.normal(0, 1, 9), rng.uniform(0.01, 2.0, 9)
    saved = {"format": ppo_tick.POLICY_FORMAT, "mean": mean.tolist(), "std": std.tolist(),
             "clip": 10.0, "u_max": 20.0,
             "layers": [{"W": W1.tolist(), "b": b1.tolist()}, {"W": W2.tolist(), "b": b2.tolist()}]}
    obs, post = rng.normal(0, 1, (500, 5)), rng.normal(0, 1, (500, 4))
    x = np.hstack([obs, post])
    z = np.clip((x - mean) / std, -10, 10)
    f = np.tanh(z @ W1.T + b1) @ W2.T + b2
    u = ppo_tick.policy_act(saved)(obs, post)
    np.testing.assert_allclose(u, 20.0 * np.clip(f, -1, 1), rtol=0, atol=1e-12)
    assert u.shape == (500, 1) and np.abs(u).max() == 20.0  # some saturate at the bound
    assert (np.abs(u) < 20.0).sum() > 10


def small_args(**changes):
    args = argparse.Namespace(envs=3, hold=30, u_max=5.0, horizon=3, train_noise=0.05,
                              failure_penalty=10.0)
    vars(args).update(changes)
    return args


def test_rollouts_track_post_impact_states_and_autoresets(endpoint):
    """A rollout of the zero residual (the sample function is numpy): x carries the stride's
    post-impact state, the step after an episode ends is the autoreset (left out), and the
    reset observation restarts the post-impact state."""
    rollouts = ppo_tick.Rollouts(endpoint, small_args(), np.random.default_rng(0))
    try:
        zero = np.zeros(3)
        batch = rollouts.collect(lambda x: (zero, zero, zero), 40)
    finally:
        rollouts.close()
    x, valid = batch["x"], batch["valid"]
    ended = batch["terminated"] | batch["truncated"]
    np.testing.assert_array_equal(valid[1:], ~ended[:-1])
    assert (~valid).sum() >= 3 and len(batch["ended_strides"]) == int(ended.sum())
    assert set(batch["ended_strides"]) <= {0, 1, 2, 3} and 3 in batch["ended_strides"]
    assert rollouts.ticks > 20 * rollouts.steps and rollouts.steps == int(valid.sum())
    # where an autoreset happened (step t invalid), x[t + 1] is a reset: t = 0, post = state
    reset_rows = np.argwhere(~valid)
    for t, i in reset_rows:
        assert x[t + 1, i, 4] == 0.0
        np.testing.assert_array_equal(x[t + 1, i, 5:], x[t + 1, i, :4])
        assert batch["reward"][t, i] == 0.0
    # within a stride the post-impact part is constant; it changes only after an impact, when
    # the time since impact restarts below one tick
    same = np.all(x[1:, :, 5:] == x[:-1, :, 5:], axis=-1)
    restarted = x[1:, :, 4] < x[:-1, :, 4]
    assert np.all(same | restarted)
    assert np.all(x[1:, :, 4][~same & valid] < 0.01 + 1e-12)  # a new stride's first hold
    assert (~same & valid).sum() > 5
    np.testing.assert_allclose(x[:, :, 5:7][x[:, :, 4] == 0], np.tile([-0.25, 0.25], (
        int((x[:, :, 4] == 0).sum()), 1)), rtol=0, atol=1e-15)  # the start's -α/2, α/2


def test_observing_walker_passes_the_tick_observation(endpoint):
    """ObservingWalker's act sees the observation of the hold it acts on; with u = 0 it walks
    as TickWalker does."""
    noise = {"dtheta_minus": 0.005, "dtheta": 0.0025}
    config = ppo_tick.env_config(4, noise, 5.0)
    seen = []

    def act(obs, post, j):
        seen.append((obs.copy(), post.copy(), j.copy()))
        return np.zeros(post.shape[:2] + (1,))

    walker = ppo_tick.ObservingWalker(endpoint, 1, 3, config, hold=30)
    try:
        _, k, _, n = walker.walk(act, [7, 8, 9])
    finally:
        walker.close()
    plain = learn_tick.TickWalker(endpoint, 1, 3, config, hold=30)
    try:
        _, k0, _, n0 = plain.walk(lambda post, j: np.zeros(post.shape[:2] + (1,)), [7, 8, 9])
    finally:
        plain.close()
    np.testing.assert_array_equal(k, k0)
    assert n == n0
    obs, post, j = seen[0]
    np.testing.assert_array_equal(obs[..., :4], post)
    assert np.all(obs[..., 4] == 0) and np.all(j == 0)
    later = [(o[..., 4], jj) for o, _, jj in seen[1:5]]
    for t, jj in later:  # t since impact: 0.3 s a hold, plus what the impact tick ran past
        assert np.all((t >= 0.3 * jj - 1e-9) & (t < 0.3 * jj + 0.01))


def test_without_torch_the_ppo_example_exits_cleanly(tmp_path):
    script = str(EXAMPLES / "learn_tick.py")
    out = tmp_path / "ppo"
    code = ("import runpy, sys; sys.modules['torch'] = None; "
            "sys.argv = [%r, '--algo', 'ppo', '--quick', '--out', %r]; "
            "runpy.run_path(%r, run_name='__main__')" % (script, str(out), script))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "not installed" in done.stdout and "python3-torch" in done.stdout
    assert not out.exists()  # it exits before writing anything


def test_learn_tick_ppo_quick(endpoint, tmp_path):
    pytest.importorskip("torch")
    done = subprocess.run([sys.executable, str(EXAMPLES / "learn_tick.py"), "--algo", "ppo",
                           "--quick", "--seed", "3", "--endpoint", endpoint, "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "iter   2/2" in done.stdout and "left" in done.stdout
    results = json.loads((tmp_path / "learn_tick_ppo_results.json").read_text())
    assert results["policy"] == "learn_tick_ppo.json"
    assert (tmp_path / results["curve"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    curve = results["learning_curve"]
    assert [c["iteration"] for c in curve] == [1, 2] and all("strides" in c for c in curve)
    assert 0 < curve[0]["env_steps"] < curve[1]["env_steps"] == results["training"]["env_steps"]
    assert results["training"]["ticks"] > 20 * results["training"]["env_steps"]
    zero = results["evaluation"]["zero residual"]
    assert zero["paper_strides"] == 9 and zero["paper"]["outcomes"] == ["lift_off"]
    ev = results["evaluation"]["PPO residual"]
    assert ev["cap"] == 12 and len(ev["unseen"]["strides"]) == 3 and ev["u_max"] == 5.0
    assert len(ev["unseen_small_noise"]["strides"]) == 3
    assert all(0 <= k <= 12 for k in ev["unseen"]["strides"] + ev["paper"]["strides"])
    # the saved policy, run by numpy, gives the torch actor's actions
    act, raw = ppo_tick.load_policy(tmp_path / results["policy"])
    assert raw["mode"] == "tick" and raw["observation_names"] == ppo_tick.OBSERVATION_NAMES
    assert [np.shape(l["W"]) for l in raw["layers"]] == [(8, 9), (8, 8), (1, 8)]
    check = results["export_check"]
    x = np.array(check["x"])
    np.testing.assert_allclose(act(x[:, :5], x[:, 5:])[:, 0], check["u"], rtol=0, atol=1e-9)
    rng = np.random.default_rng(5)
    u = act(rng.normal(0, 5, (200, 5)), rng.normal(0, 5, (200, 4)))
    assert u.shape == (200, 1) and np.all(np.abs(u) <= 5.0)
