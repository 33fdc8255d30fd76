"""WheelGaitVectorEnv against real servers: Gymnasium 1.x VectorEnv semantics (spaces, seeding,
info masks, the three autoreset modes), several servers, and resume after a restart."""
import numpy as np
import pytest

import wheelgait
from wheelgait import AutoresetMode

NOISE = {"start_noise": {"dtheta": 0.05}}
WALK, FAIL = 1.12842, 0.9  # stride T_set: Table II walks; 0.9 lifts the stance tip off at once


def _tree_equal(a, b):
    """Exact equality of nested tuples / dicts / arrays / object arrays."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_tree_equal, a, b))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(
            _tree_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray) and a.dtype == object:
        return b.dtype == object and a.shape == b.shape and all(
            (x is None and y is None) or (x is not None and y is not None and
                                           np.array_equal(x, y)) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and \
            np.array_equal(a, b)
    return a == b


def test_spaces_metadata_and_return_types(endpoint):
    with wheelgait.WheelGaitVectorEnv(3, endpoint, "tick", config=NOISE) as envs:
        assert envs.num_envs == 3
        assert envs.single_observation_space.shape == (5,)
        assert envs.observation_space.shape == (3, 5)
        assert envs.action_space.shape == (3, 1)
        assert np.array_equal(envs.action_space.low, np.full((3, 1), -5.0))
        assert np.array_equal(envs.observation_space.high[2], envs.single_observation_space.high)
        assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        obs, infos = envs.reset(seed=7)
        assert obs.dtype == np.float64 and obs in envs.observation_space
        assert infos["_outcome"].tolist() == [True] * 3
        obs, rewards, terminations, truncations, infos = envs.step(np.zeros((3, 1)))
        assert obs in envs.observation_space
        assert rewards.dtype == np.float64 and rewards.shape == (3,)
        assert terminations.dtype == np.bool_ and truncations.dtype == np.bool_
        assert set(infos) >= {"outcome", "_outcome", "time", "_time", "strides", "_strides"}
        assert infos["time"] == pytest.approx([0.01] * 3, abs=1e-12)
        assert all(infos["_" + k].all() for k in infos if not k.startswith("_") and
                   k != "episode")
        assert not (terminations | truncations).any() and "episode" not in infos


def test_seeds_give_each_sub_env_what_a_single_env_gives(endpoint):
    with wheelgait.WheelGaitVectorEnv(3, endpoint, "stride", config=NOISE) as envs:
        obs, _ = envs.reset(seed=40)
        stepped = envs.step(np.full(3, WALK))[0]
        assert envs.np_random_seed == 40
        listed, _ = envs.reset(seed=[40, 41, 42])
        assert np.array_equal(listed, obs)
    for i in range(3):
        with wheelgait.WheelGaitEnv(endpoint, "stride", config=NOISE) as env:
            single, _ = env.reset(seed=40 + i)
            assert np.array_equal(single, obs[i])
            assert np.array_equal(env.step([WALK])[0], stepped[i])
    assert not np.array_equal(obs[0], obs[1])


def test_next_step_autoreset(endpoint):
    with wheelgait.WheelGaitVectorEnv(4, endpoint, "stride", reward={"failure": 2.0}) as envs:
        start, _ = envs.reset(seed=10)
        actions = np.array([FAIL, WALK, FAIL, WALK])
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        assert terminated.tolist() == [True, False, True, False]
        assert infos["outcome"].tolist() == ["lift_off", "impact", "lift_off", "impact"]
        assert rewards[[0, 2]].tolist() == [-2.0, -2.0]
        assert "final_obs" not in infos
        # The next step resets 0 and 2 (their action ignored, reward 0) and steps 1 and 3.
        obs, rewards, terminated, truncated, infos = envs.step(np.full(4, WALK))
        assert not terminated.any() and not truncated.any()
        assert rewards[[0, 2]].tolist() == [0.0, 0.0]
        assert np.array_equal(obs[[0, 2]], start[[0, 2]])  # no noise: the same start again
        assert infos["strides"].tolist() == [0, 2, 0, 2]


def test_same_step_autoreset(endpoint):
    with wheelgait.WheelGaitVectorEnv(4, endpoint, "stride", "same_step",
                                      reward={"failure": 2.0}) as envs:
        assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        start, _ = envs.reset(seed=10)
        obs, rewards, terminated, truncated, infos = envs.step(np.full(4, WALK))
        assert "final_obs" not in infos and "final_info" not in infos
        obs, rewards, terminated, truncated, infos = envs.step(np.array([FAIL, WALK, FAIL, WALK]))
        assert terminated.tolist() == [True, False, True, False]
        assert rewards[[0, 2]].tolist() == [-2.0, -2.0]
        assert np.array_equal(obs[[0, 2]], start[[0, 2]])  # already reset
        assert infos["_final_obs"].tolist() == [True, False, True, False]
        assert infos["_final_info"].tolist() == [True, False, True, False]
        assert infos["final_obs"].dtype == object
        assert infos["final_obs"][1] is None and infos["final_obs"][3] is None
        final = np.stack(infos["final_obs"][[0, 2]])
        assert final.shape == (2, 4) and not np.array_equal(final, start[[0, 2]])
        assert infos["final_info"]["outcome"][[0, 2]].tolist() == ["lift_off"] * 2
        assert infos["final_info"]["_outcome"].tolist() == [True, False, True, False]
        assert infos["final_info"]["strides"][[0, 2]].tolist() == [1, 1]
        assert infos["strides"].tolist() == [0, 2, 0, 2]  # the reset info of 0 and 2
    # The terminal observation is what the same episode gives without autoreset.
    with wheelgait.WheelGaitVectorEnv(4, endpoint, "stride", "disabled") as envs:
        envs.reset(seed=10)
        envs.step(np.full(4, WALK))
        obs, *_ = envs.step(np.array([FAIL, WALK, FAIL, WALK]))
        assert np.array_equal(obs[[0, 2]], final)


def test_disabled_autoreset_and_reset_mask(endpoint):
    with wheelgait.WheelGaitVectorEnv(3, endpoint, "stride", "disabled", config=NOISE) as envs:
        assert envs.metadata["autoreset_mode"] == AutoresetMode.DISABLED
        first, _ = envs.reset(seed=1)
        obs, _, terminated, _, _ = envs.step(np.array([FAIL, WALK, WALK]))
        assert terminated.tolist() == [True, False, False]
        with pytest.raises(wheelgait.FailedPrecondition):
            envs.step(np.full(3, WALK))
        mask = np.array([True, False, False])
        reset_obs, infos = envs.reset(seed=1, options={"reset_mask": mask})
        assert np.array_equal(reset_obs[0], first[0])  # seed 1 + 0 again
        assert np.array_equal(reset_obs[1:], obs[1:])  # untouched
        assert infos["_outcome"].tolist() == [True, False, False]
        envs.step(np.full(3, WALK))
        for bad, error in (([True, False], ValueError), ([1, 0, 0], TypeError),
                           ([False, False, False], ValueError)):
            with pytest.raises(error, match="reset_mask"):
                envs.reset(options={"reset_mask": np.array(bad)})


def test_bad_input_is_refused_before_sending(endpoint):
    with pytest.raises(ValueError, match="num_envs"):
        wheelgait.WheelGaitVectorEnv(0, endpoint)
    with pytest.raises(ValueError, match="autoreset_mode 'same'"):
        wheelgait.WheelGaitVectorEnv(2, endpoint, autoreset_mode="same")
    with pytest.raises(ValueError, match="3 endpoints for 2"):
        wheelgait.WheelGaitVectorEnv(2, endpoints=[endpoint] * 3)
    with wheelgait.WheelGaitVectorEnv(2, endpoint, max_strides=5) as envs:
        envs.reset(seed=0)
        with pytest.raises(ValueError, match=r"actions of shape \(3, 1\).*\(2, 1\)"):
            envs.step(np.full((3, 1), WALK))
        with pytest.raises(ValueError, match="seed as a list must have num_envs = 2"):
            envs.reset(seed=[1])
        with pytest.raises(ValueError, match="unknown reset option 'mask'"):
            envs.reset(options={"mask": np.ones(2, bool)})
        with pytest.raises(wheelgait.InvalidArgument, match="T_set"):
            envs.step(np.array([WALK, 7.0]))


def test_render_close_and_errors_after_close(endpoint):
    envs = wheelgait.WheelGaitVectorEnv(2, endpoint, "tick", render_mode="rgb_array")
    envs.reset(seed=0)
    envs.step(np.zeros(2))
    frames = envs.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    assert all(f.shape == (360, 480, 3) and f.dtype == np.uint8 for f in frames)
    envs.close()
    envs.close()
    assert envs.closed
    with pytest.raises(wheelgait.EnvClosed):
        envs.step(np.zeros(2))


def _rollout(envs, steps, seed):
    """Seeded random tick-mode residuals with same-step autoreset; every return of every step."""
    rng = np.random.default_rng(seed)
    out = [envs.reset(seed=seed)]
    for _ in range(steps):
        out.append(envs.step(rng.uniform(-4, 4, size=(envs.num_envs, 1))))
    return out


def test_two_servers_give_what_one_server_gives(endpoint, servers):
    second = servers()
    kwargs = dict(action_mode="tick", autoreset_mode="same_step", dt=0.05, max_seconds=1.0,
                  config=NOISE)
    with wheelgait.WheelGaitVectorEnv(5, endpoint, **kwargs) as one, \
            wheelgait.WheelGaitVectorEnv(5, endpoints=[endpoint, second.endpoint],
                                         **kwargs) as two:
        assert len(set(two.sessions)) == 2
        a, b = _rollout(one, 60, seed=3), _rollout(two, 60, seed=3)
    assert any("final_obs" in step[-1] for step in a)  # episodes ended and were reset
    for x, y in zip(a, b):
        assert _tree_equal(x, y)


def test_resume_after_a_server_kill_and_restart(servers):
    reference, victim = servers(), servers()
    kwargs = dict(action_mode="tick", autoreset_mode="next_step", dt=0.05, max_seconds=1.0,
                  config=NOISE)
    with wheelgait.WheelGaitVectorEnv(3, reference.endpoint, **kwargs) as ref, \
            wheelgait.WheelGaitVectorEnv(3, victim.endpoint, resume=True,
                                         checkpoint_interval=7, **kwargs) as envs:
        rng = np.random.default_rng(0)
        assert _tree_equal(ref.reset(seed=5), envs.reset(seed=5))
        for step in range(40):
            if step in (17, 31):
                victim.restart()  # SIGKILL, then a new process on the same port
            actions = rng.uniform(-4, 4, size=(3, 1))
            expected, got = ref.step(actions), envs.step(actions)
            assert _tree_equal(expected, got), step
        assert envs.resumes == 2


@pytest.mark.parametrize("mode", ["stride", "tick"])
def test_resume_restores_a_full_default_batch(servers, mode):
    """resume=True at the maximum batch (4,096, the default max_batch_size): the checkpoint of
    all 4,096 sub-environments (in tick mode taken mid-stride) is restored in one set_state after
    a server restart, and the continuation equals, bit for bit, the run of a server that was
    never restarted."""
    n = 4096
    reference, victim = servers(), servers()
    with wheelgait.WheelGaitVectorEnv(n, reference.endpoint, mode, config=NOISE) as ref, \
            wheelgait.WheelGaitVectorEnv(n, victim.endpoint, mode, resume=True,
                                         checkpoint_interval=3, config=NOISE) as envs:
        rng = np.random.default_rng(1)
        assert _tree_equal(ref.reset(seed=11), envs.reset(seed=11))
        for step in range(5):
            if step == 3:
                checkpoint = envs._batches[0]._checkpoint  # after the reset and two steps
                assert checkpoint is not None and len(checkpoint) == n
                assert sum(map(len, checkpoint)) < 16 << 20  # the default max_message_bytes
                victim.restart()
            if mode == "stride":
                actions = WALK + rng.uniform(-0.02, 0.02, size=n)
            else:
                actions = rng.uniform(-2, 2, size=(n, 1))
            expected, got = ref.step(actions), envs.step(actions)
            assert _tree_equal(expected, got), step
        assert envs.resumes == 1


def test_without_resume_a_restart_is_session_lost(servers):
    server = servers()
    with wheelgait.WheelGaitVectorEnv(2, server.endpoint) as envs:
        envs.reset(seed=0)
        server.restart()
        with pytest.raises(wheelgait.SessionLost, match="unknown session"):
            envs.step(np.full(2, WALK))


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_episode_statistics_where_episodes_end(endpoint, mode):
    with wheelgait.WheelGaitVectorEnv(3, endpoint, "stride", mode, reward={"failure": 2.0}) as envs:
        envs.reset(seed=0)
        _, first, _, _, infos = envs.step(np.full(3, WALK))
        assert "episode" not in infos and "_episode" not in infos
        _, second, terminated, _, infos = envs.step(np.array([FAIL, WALK, FAIL]))
        assert terminated.tolist() == [True, False, True]
        assert infos["_episode"].tolist() == [True, False, True]
        assert infos["episode"]["l"][[0, 2]].tolist() == [2, 2]
        assert infos["episode"]["r"][[0, 2]] == pytest.approx(first[[0, 2]] + second[[0, 2]],
                                                               abs=1e-12)
        assert infos["episode"]["_r"].tolist() == [True, False, True]


def test_randomized_parameters_and_multi_tick_steps(endpoint):
    with wheelgait.WheelGaitVectorEnv(4, endpoint, "tick", ticks=5, render_mode="rgb_array",
                                      randomization={"phi": (0.03, 0.07)}) as envs:
        _, infos = envs.reset(seed=8)
        phi = infos["parameters"]["phi"]
        assert phi.shape == (4,) and np.all((phi >= 0.03) & (phi <= 0.07))
        assert len(set(phi.tolist())) == 4  # each sub-env draws its own
        assert infos["reset"].all() and (infos["outcome"] == "none").all()
        _, _, _, _, infos = envs.step(np.zeros(4))
        assert infos["ticks"].tolist() == [5] * 4
        assert infos["time"] == pytest.approx([0.05] * 4, abs=1e-12)
        assert np.array_equal(infos["parameters"]["phi"], phi)  # the same episodes go on
        assert envs._geometry["phi"].tolist() == phi.tolist()  # drawn on their own slopes
        assert len(envs.render()) == 4


def test_no_server_is_server_unavailable():
    """Construction against an endpoint nobody serves raises ServerUnavailable (close() on the
    half-built env must not hide it behind an AttributeError)."""
    import socket
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens on it
        s.bind(("127.0.0.1", 0))
        endpoint = "tcp://127.0.0.1:%d" % s.getsockname()[1]
    for make in (lambda: wheelgait.WheelGaitVectorEnv(2, endpoint, action_mode="tick",
                                                      timeout=0.3),
                 lambda: wheelgait.WheelGaitEnv(endpoint, "tick", timeout=0.3)):
        with pytest.raises(wheelgait.ServerUnavailable):
            make()


def test_deepcopy_and_pickle_of_a_vector_env(endpoint):
    import copy
    import pickle

    with wheelgait.WheelGaitVectorEnv(3, endpoint, "stride", max_strides=50) as envs:
        envs.reset(seed=1)
        envs.step(np.full((3, 1), 1.12842))
        twin = copy.deepcopy(envs)
        try:
            assert twin.sessions != envs.sessions
            a = envs.step(np.full((3, 1), 1.12842))
            b = twin.step(np.full((3, 1), 1.12842))
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        finally:
            twin.close()
        again = pickle.loads(pickle.dumps(envs))
        try:
            assert again.num_envs == 3 and again.config.max_strides == 50
        finally:
            again.close()


def test_episode_comes_only_on_steps_where_an_episode_ended(endpoint):
    """It came on every step, zeros under all-False masks (issue 20)."""
    actions = np.array([[0.9], [1.12842], [1.12842]])  # the first fails at once, now and then
    with wheelgait.WheelGaitVectorEnv(3, endpoint, "stride", max_strides=4) as envs:
        envs.reset(seed=0)
        seen = 0
        for _ in range(12):
            _, _, terminated, truncated, infos = envs.step(actions)
            ended = terminated | truncated
            assert ("episode" in infos) == bool(ended.any())
            if ended.any():
                seen += 1
                assert infos["_episode"].tolist() == ended.tolist()
                assert (infos["episode"]["l"][ended] >= 1).all()
        assert seen >= 3


def test_a_vector_env_has_a_spec_and_unit_scaled_actions(endpoint):
    with wheelgait.WheelGaitVectorEnv(2, endpoint, "tick", unit_actions=True, u_max=8.0) as envs:
        assert envs.spec is not None and envs.spec.id == "WheelGaitTick-v0"
        assert envs.spec.kwargs["u_max"] == 8.0 and envs.spec.kwargs["unit_actions"]
        assert envs.single_action_space.low.tolist() == [-1.0]
        assert envs.single_physical_action_space.high.tolist() == [8.0]
        envs.reset(seed=1)
        with wheelgait.WheelGaitVectorEnv(2, endpoint, "tick", u_max=8.0) as raw:
            raw.reset(seed=1)
            scaled = envs.step(np.array([[0.5], [-1.0]]))
            physical = raw.step(np.array([[4.0], [-8.0]]))
        assert np.array_equal(scaled[0], physical[0]) and np.array_equal(scaled[1], physical[1])
