"""The Python client against a real server: handshake, gym-style episodes, errors, state."""
import numpy as np
import pytest

import wheelgait
from wheelgait.spaces import Box


def test_handshake_reports_the_server(endpoint):
    with wheelgait.Client(endpoint) as client:
        assert client.session != 0
        assert client.limits.max_batch_size >= 1
        assert client.capabilities


def test_stride_mode_episode_reproduces_table_ii(endpoint):
    env = wheelgait.WheelGaitEnv(endpoint, action_mode="stride")
    assert env.observation_space.shape == (4,)
    assert env.action_space.shape == (1,)
    obs, info = env.reset(seed=3, options={"dtheta_minus": 1.5})
    # The post-impact state of the paper's Eq. (20) start (SPEC vector 1).
    assert obs == pytest.approx([-0.25, 0.25, 1.175851750, 0.563813983], abs=1e-8)
    obs, reward, terminated, truncated, info = env.step([1.1284205476])
    assert not terminated and not truncated
    assert info["outcome"] == "impact"
    assert obs[2] == pytest.approx(1.175851750, abs=1e-6)  # the fixed point returns (env tol 1e-6)
    assert np.isfinite(reward)
    assert env.observation_space.contains(obs)
    env.close()


def test_bad_actions_are_refused_and_change_nothing(endpoint):
    env = wheelgait.WheelGaitEnv(endpoint, action_mode="stride")
    env.reset(seed=1)
    before = env.get_state()
    for bad in ([np.nan], [np.inf], [99.0], [-1.0]):
        with pytest.raises(wheelgait.WheelgaitError) as error:
            env.step(bad)
        assert error.value.code == "STATUS_CODE_INVALID_ARGUMENT"
    with pytest.raises(wheelgait.WheelgaitError):
        env._batch.client.step(env._batch.handle, [1.0, 1.1])  # wrong size
    assert env.get_state() == before
    obs, *_ = env.step([1.12842])
    assert np.all(np.isfinite(obs))
    env.close()


def test_state_restore_continues_bit_for_bit(endpoint):
    env = wheelgait.WheelGaitEnv(endpoint, action_mode="tick")
    assert env.observation_space.shape == (5,)
    env.reset(seed=5)
    for _ in range(37):
        env.step([0.0])
    blob = env.get_state()
    first = [env.step([0.3])[0] for _ in range(20)]
    env.set_state(blob)
    second = [env.step([0.3])[0] for _ in range(20)]
    assert np.array_equal(np.array(first), np.array(second))
    env.close()


def test_vector_env_autoresets_on_the_next_step(endpoint):
    venv = wheelgait.WheelGaitVectorEnv(4, endpoint, action_mode="stride")
    obs, infos = venv.reset(seed=10)
    assert obs.shape == (4, 4)
    # A too-fast stroke lifts the stance tip off: every episode terminates at once.
    obs, reward, terminated, truncated, infos = venv.step(np.full((4, 1), 0.9))
    assert terminated.all()
    assert list(infos["outcome"]) == ["lift_off"] * 4
    # Next-step autoreset: this step's action is ignored and each env starts again.
    obs, reward, terminated, truncated, infos = venv.step(np.full((4, 1), 1.12842))
    assert not terminated.any()
    assert np.all(reward == 0)
    assert obs[:, 0] == pytest.approx(np.full(4, -0.25), abs=0.05)
    venv.close()


def test_unknown_handle_is_not_found(endpoint):
    with wheelgait.Client(endpoint) as client:
        with pytest.raises(wheelgait.WheelgaitError) as error:
            client.step(123456789, [1.0])
        assert error.value.code == "STATUS_CODE_NOT_FOUND"


def test_fallback_box():
    box = Box([0.0, -1.0], [1.0, 1.0])
    assert box.shape == (2,)
    box.seed(0)
    for _ in range(10):
        assert box.contains(box.sample())
    assert not box.contains([2.0, 0.0])
    with pytest.raises(ValueError):
        Box([0.0], [1.0, 2.0])
