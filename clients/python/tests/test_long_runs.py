"""Runs at the scale of real training: episodes past 300 strides (strides and episode lengths of
two-byte varints, the replies whose remembered layouts lost info["strides"]: issue 20's KeyError
at generation 44-50 of learn_stride.py), and tick counts past 2^14 (three-byte varints)."""
import numpy as np
import pytest

import wheelgait

T_SET, DTHETA = 1.1284205476, 1.17585175  # Table II's fixed point (SPEC vector 1)


def _deadbeat(obs):
    """T_set corrected by the post-impact rate's error: walks for ever from the paper's start."""
    return np.clip(T_SET - 2.0 * (obs[:, 2] - DTHETA), 0.5, 2.0)[:, None]


def test_eight_walkers_past_300_strides_keep_every_info_key():
    n = 8
    with wheelgait.WheelGaitVectorEnv(n, action_mode="stride", autoreset_mode="disabled",
                                      max_strides=330) as envs:
        obs, _ = envs.reset(seed=0)
        keys = None
        for k in range(330):
            obs, rewards, terminated, truncated, infos = envs.step(_deadbeat(obs))
            assert not terminated.any(), (k, infos["outcome"])
            assert infos["strides"].tolist() == [k + 1] * n  # never missing (KeyError before)
            step_keys = set(infos) - {"episode", "_episode"}
            assert keys is None or step_keys == keys, k
            keys = step_keys
        assert truncated.all()
        assert infos["episode"]["l"].tolist() == [330] * n
        returns = infos["episode"]["r"]
        assert returns == pytest.approx(np.full(n, returns[0]), abs=1e-9)  # the same start
        assert 300 < infos["episode"]["r"][0] <= 330
        assert envs._batches[0]._steps.hits > 100  # and the fast path still served most


def test_tick_counts_past_2_14():
    dt = 1e-4
    with wheelgait.WheelGaitEnv(action_mode="tick", dt=dt, max_seconds=2.0, ticks=4096) as env:
        env.reset(seed=0)
        total = steps = 0
        truncated = terminated = False
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step([0.0])
            total += info["ticks"]
            steps += 1
        assert truncated and not terminated
        assert total == 20000 > 2**14 and info["episode"]["l"] == 20000
        assert abs(info["time"] - 2.0) < 1e-9 and info["strides"] >= 1
