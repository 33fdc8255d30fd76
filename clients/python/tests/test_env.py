"""WheelGaitEnv against a real server: Gymnasium 1.x's check_env, written out point by point
(gymnasium itself is not installable here), then the environment's own numbers and errors."""
import copy
import inspect
import time

import numpy as np
import pytest

import wheelgait
from wheelgait._proto import pb
from wheelgait.errors import EnvClosed, InvalidArgument

NOISE = {"start_noise": {"dtheta": 0.05}}  # seeds then change the start
MODES = [("stride", [1.1284205476]), ("tick", [0.0])]


@pytest.fixture(params=MODES, ids=[m for m, _ in MODES])
def env(request, endpoint):
    mode, _ = request.param
    with wheelgait.WheelGaitEnv(endpoint, mode, render_mode="rgb_array", config=NOISE) as e:
        yield e


def _equal(a, b):
    """gymnasium.utils.env_checker.data_equivalence(exact=True)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


# ---- check_env: spaces ---------------------------------------------------------------------

def test_spaces_are_float64_boxes_with_matching_bounds(env):
    for space in (env.observation_space, env.action_space):
        assert space.dtype == np.float64
        assert space.low.shape == space.shape == space.high.shape
        assert np.all(space.low < space.high)
        assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    if env.action_mode == "stride":
        assert env.observation_names == ["theta1", "theta2", "dtheta1", "dtheta2"]
        assert env.action_names == ["T_set"]
        assert env.action_space.low.tolist() == [0.5] and env.action_space.high.tolist() == [2.0]
    else:
        assert env.observation_space.shape == (5,)
        assert env.action_names == ["u_residual"]
        assert env.action_space.low.tolist() == [-5.0] and env.action_space.high.tolist() == [5.0]


# ---- check_env: reset ----------------------------------------------------------------------

def test_reset_signature_and_return_type(env):
    signature = inspect.signature(env.reset)
    assert signature.parameters["seed"].default is None
    assert signature.parameters["options"].default is None
    assert signature.parameters["seed"].kind is inspect.Parameter.KEYWORD_ONLY
    result = env.reset()
    assert isinstance(result, tuple) and len(result) == 2
    obs, info = result
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float64
    assert obs in env.observation_space
    assert isinstance(info, dict)
    env.reset(options={})  # check_reset_options


def test_reset_seed_determinism(env):
    """check_reset_seed_determinism: the same seed gives the same observation and the same
    np_random state, the generator continues without a seed, another seed differs."""
    obs_1, _ = env.reset(seed=123)
    assert env.unwrapped._np_random is not None
    rng_1 = copy.deepcopy(env.unwrapped._np_random)
    obs_2, _ = env.reset()
    obs_3, _ = env.reset(seed=123)
    rng_3 = copy.deepcopy(env.unwrapped._np_random)
    obs_4, _ = env.reset()
    for obs in (obs_1, obs_2, obs_3, obs_4):
        assert obs in env.observation_space
    assert _equal(obs_1, obs_3)
    assert _equal(obs_2, obs_4)
    assert not np.array_equal(obs_1, obs_2)  # the noise stream continued
    assert rng_1.bit_generator.state == rng_3.bit_generator.state
    obs_5, _ = env.reset(seed=456)
    assert obs_5 in env.observation_space
    assert not np.array_equal(obs_5, obs_1)
    assert env.unwrapped._np_random.bit_generator.state != rng_1.bit_generator.state
    assert env.np_random_seed == 456


def test_step_return_types_and_determinism(env):
    """env_step_passive_checker and check_step_determinism."""
    env.action_space.seed(123)
    action = env.action_space.sample()
    if env.action_mode == "stride":
        action = np.array([1.12842])  # a random T_set mostly fails at once; this one walks
    env.reset(seed=123)
    result_0 = env.step(action)
    rng = copy.deepcopy(env.unwrapped._np_random)
    env.reset(seed=123)
    result_1 = env.step(action)
    assert env.unwrapped._np_random.bit_generator.state == rng.bit_generator.state
    for result in (result_0, result_1):
        assert isinstance(result, tuple) and len(result) == 5
        obs, reward, terminated, truncated, info = result
        assert obs in env.observation_space
        assert type(reward) is float and np.isfinite(reward)
        assert type(terminated) is bool and type(truncated) is bool
        assert isinstance(info, dict)
    for a, b in zip(result_0, result_1):
        assert _equal(a, b)
    assert result_0[3] is False  # does not truncate after one step


def test_render_rgb_array(env):
    """env_render_passive_checker: declared modes and fps, an (H, W, 3) uint8 frame."""
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert env.metadata["render_fps"] > 0
    env.reset(seed=1)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[:2] == (360, 480)
    assert (frame < 128).any() and (frame > 200).any()  # a drawing on a light background


def test_render_without_mode_is_none(endpoint):
    with wheelgait.WheelGaitEnv(endpoint) as env:
        env.reset(seed=0)
        assert env.render_mode is None and env.render() is None


def test_spec_makes_the_same_environment_and_close_is_idempotent(env):
    """check_env's close check: spec.make() then close() twice."""
    assert env.spec.id == {"stride": "WheelGait-v0", "tick": "WheelGaitTick-v0"}[env.action_mode]
    assert env.spec.nondeterministic is False
    other = env.spec.make(render_mode=None)
    assert other.render_mode is None and other.action_mode == env.action_mode
    obs_a, _ = other.reset(seed=9)
    obs_b, _ = env.reset(seed=9)
    assert np.array_equal(obs_a, obs_b)
    other.close()
    other.close()
    assert env.unwrapped is env


# ---- beyond check_env: the environment's numbers ------------------------------------------

def test_stride_mode_reproduces_table_ii(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        obs, info = env.reset(seed=3, options={"dtheta_minus": 1.5})
        start = obs[2]
        # The post-impact state of the paper's Eq. (20) start (SPEC vector 1).
        assert obs == pytest.approx([-0.25, 0.25, 1.175851750, 0.563813983], abs=1e-8)
        assert info["strides"] == 0 and info["time"] == 0.0
        obs, reward, terminated, truncated, info = env.step([1.1284205476])
        assert (terminated, truncated, info["outcome"]) == (False, False, "impact")
        assert obs[2] == pytest.approx(1.175851750, abs=1e-6)  # the fixed point returns
        assert info["stride_time"] == pytest.approx(1.228447, abs=1e-5)
        assert info["fz_min"] == pytest.approx(1.7061, abs=1e-3)
        # reward = survival - velocity_change * |Δθ̇1⁺| with both weights 1
        assert reward == pytest.approx(1.0 - abs(obs[2] - start), abs=1e-12)


def test_post_impact_option_starts_there(endpoint):
    start = [-0.2936758, 0.2936758 + 0.55, 1.3877550, 0.2264599]
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        obs, _ = env.reset(options={"post_impact": start})
        assert obs.tolist() == start


def test_config_keys_reach_the_server(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "tick", dt=0.02, u_max=2.0, max_seconds=0.1) as env:
        assert env.action_space.high.tolist() == [2.0]
        env.reset(seed=0)
        times = []
        truncated = False
        while not truncated:
            _, _, terminated, truncated, info = env.step([0.0])
            assert not terminated
            times.append(info["time"])
        assert times == pytest.approx([0.02, 0.04, 0.06, 0.08, 0.10], abs=1e-12)


def test_state_restore_continues_bit_for_bit(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "tick") as env:
        env.reset(seed=5)
        for _ in range(37):
            env.step([0.0])
        blob = env.get_state()
        first = [env.step([0.3])[0] for _ in range(20)]
        env.set_state(blob)
        second = [env.step([0.3])[0] for _ in range(20)]
        assert np.array_equal(np.array(first), np.array(second))


# ---- errors --------------------------------------------------------------------------------

def test_unknown_config_key_names_it_and_the_allowed(endpoint):
    with pytest.raises(ValueError,
                       match=r"unknown config key 'max_stride'; allowed: .*max_strides"):
        wheelgait.WheelGaitEnv(endpoint, max_stride=3)
    with pytest.raises(ValueError, match=r"'reward.failur'; allowed: reward.survival"):
        wheelgait.WheelGaitEnv(endpoint, config={"reward": {"failur": 1}})
    with pytest.raises(ValueError, match="action_mode 'ticks'"):
        wheelgait.WheelGaitEnv(endpoint, "ticks")
    with pytest.raises(ValueError, match="render_mode 'human'"):
        wheelgait.WheelGaitEnv(endpoint, render_mode="human")


def test_out_of_range_config_is_invalid_argument_from_the_server(endpoint):
    with pytest.raises(InvalidArgument, match="dt") as error:
        wheelgait.WheelGaitEnv(endpoint, "tick", dt=0.5)
    assert isinstance(error.value, ValueError)
    assert error.value.code == "STATUS_CODE_INVALID_ARGUMENT"


def test_unknown_reset_option_is_a_value_error(endpoint):
    with wheelgait.WheelGaitEnv(endpoint) as env:
        with pytest.raises(ValueError,
                           match=r"unknown reset option 'dtheta'; allowed: dtheta_minus"):
            env.reset(options={"dtheta": 1.5})
        with pytest.raises(ValueError, match="seed must be an int"):
            env.reset(seed=-1)
        with pytest.raises(ValueError, match="post_impact"):
            env.reset(options={"post_impact": [0.1, 0.2]})


def test_bad_actions_are_refused_and_change_nothing(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        env.reset(seed=1)
        before = env.get_state()
        for bad in ([np.nan], [np.inf], [99.0], [-1.0]):
            with pytest.raises(InvalidArgument):
                env.step(bad)
        with pytest.raises(ValueError, match=r"action of shape \(2,\).*shape \(1,\) \(T_set\)"):
            env.step([1.0, 1.1])
        with pytest.raises(ValueError, match=r"shape \(1, 2\)"):
            env.step([[1.0, 1.1]])
        assert env.get_state() == before
        obs, *_ = env.step(1.12842)  # a scalar is taken for a one-element action
        assert np.all(np.isfinite(obs))


def test_step_before_reset_is_failed_precondition(endpoint):
    with wheelgait.WheelGaitEnv(endpoint) as env:
        with pytest.raises(wheelgait.FailedPrecondition):
            env.step([1.1])


def test_calls_after_close_raise_env_closed(endpoint):
    env = wheelgait.WheelGaitEnv(endpoint)
    env.reset(seed=0)
    env.close()
    env.close()
    for call in (lambda: env.step([1.1]), lambda: env.reset(), env.render, env.get_state):
        with pytest.raises(EnvClosed, match="closed"):
            call()
    assert env.session == 0


# ---- protocol 1.1: sessions, resolved config, statistics, multi-tick steps ----------------

def test_close_frees_the_session_2000_times_with_default_limits(endpoint):
    with wheelgait.Client(endpoint) as client:
        assert client.limits.max_sessions == 32  # the shared server runs the default limits
    for i in range(2000):
        env = wheelgait.WheelGaitEnv(endpoint, "stride")
        if i % 400 == 0:
            env.reset(seed=i)
            assert env.step([1.12842])[4]["outcome"] == "impact"
        session = env.session
        env.close()
    with wheelgait.Client(endpoint) as client:
        own = client.session
        client.session = session  # speak for the closed environment's session
        try:
            with pytest.raises(wheelgait.NotFound, match="it was ended"):
                client.close_handle(1)
        finally:
            client.session = own  # so that leaving the block ends this client's own session


def test_the_integration_path_is_chosen_over_the_wire(endpoint):
    """The full model (the reference, on DOPRI5; and on its Taylor series) and the default zero
    dynamics give the same strides to well within the tolerance in force, and the echo names what
    was asked."""
    observations = []
    for path, stepper in (("auto", "dop853"), ("full", "dopri5"), ("full", "taylor")):
        with wheelgait.WheelGaitEnv(endpoint, "stride", simulation={
                "rtol": 1e-10, "atol": 1e-10, "path": path, "stepper": stepper}) as env:
            assert (env.config.simulation.path, env.config.simulation.stepper) == (path, stepper)
            env.reset(seed=0)
            observations.append(np.array([env.step([1.12842])[0] for _ in range(3)]))
    assert np.max(np.abs(observations[0] - observations[1])) < 1e-7
    assert np.max(np.abs(observations[2] - observations[1])) < 1e-7
    with pytest.raises(ValueError, match="simulation.path"):
        wheelgait.WheelGaitEnv(endpoint, "stride", simulation={"path": "exact"})


def test_the_resolved_config_is_echoed(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "tick", dt=0.02, reward={"failure": 3.0}) as env:
        cfg = env.config
        assert cfg.dt == 0.02 and cfg.reward.failure == 3.0  # as asked
        assert cfg.max_strides == 100 and cfg.u_max == 5.0 and cfg.parameters.phi == 0.05
        assert cfg.simulation.rtol == 1e-8 and cfg.parameters.gait == "wheel"
        assert cfg.reward.torque == 0.001 and cfg.T_set_bounds == (0.5, 2.0)
        assert env.reward_range == (-np.inf, np.inf)


def test_the_documented_defaults_are_the_servers(endpoint):
    """wheelgait.DEFAULTS (and the README's table) is what a default environment runs with."""
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        echoed = env.config.to_dict()
    for key, default in wheelgait.DEFAULTS.items():
        if isinstance(default, dict):
            for sub, value in default.items():
                if value is not None:
                    assert echoed[key][sub] == value, (key, sub)
        else:
            got = echoed[key]
            assert (tuple(got) if isinstance(default, tuple) else got) == default, key


def test_episode_statistics_and_parameters_in_the_info(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride", reward={"failure": 2.0},
                                randomization={"phi": (0.04, 0.06)}) as env:
        _, info = env.reset(seed=4)
        assert 0.04 <= info["parameters"]["phi"] <= 0.06
        assert info["parameters"]["m_H"] == 1.0 and info["outcome"] == "none"
        assert info["reset"] is True and "episode" not in info
        _, reward_1, terminated, _, info = env.step([1.12842])
        assert not terminated and "episode" not in info and info["reset"] is False
        _, reward_2, terminated, _, info = env.step([0.9])
        assert terminated and info["outcome"] == "lift_off"
        assert info["episode"]["r"] == pytest.approx(reward_1 + reward_2, abs=1e-12)
        assert info["episode"]["l"] == 2
        assert info["episode"]["t"] == pytest.approx(info["time"], abs=1e-12)


def test_a_start_outside_the_bounds_is_reported_terminated(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride", max_rate=10.0) as env:
        _, info = env.reset(options={"post_impact": [-0.25, 0.25, 12.0, 0.5]})
        assert info["terminated"] is True and info["out_of_bounds"] is True
        with pytest.raises(wheelgait.FailedPrecondition):
            env.step([1.1])


def test_multi_tick_steps_equal_single_ticks(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "tick", ticks=10) as multi, \
            wheelgait.WheelGaitEnv(endpoint, "tick") as single:
        multi.reset(seed=2)
        single.reset(seed=2)
        obs, reward, _, _, info = multi.step([0.5])
        assert info["ticks"] == 10 and info["time"] == pytest.approx(0.1, abs=1e-12)
        rewards = [single.step([0.5]) for _ in range(10)]
        assert np.array_equal(obs, rewards[-1][0])
        assert reward == sum(r[1] for r in rewards)  # summed in order: bit for bit
    with pytest.raises(ValueError, match="multi-tick steps are for action_mode='tick'"):
        wheelgait.WheelGaitEnv(endpoint, "stride", ticks=3)


def test_resume_after_the_server_was_down(servers):
    """resume=True: a step while the server is down is ServerUnavailable within the timeout;
    once it is back, the same step continues the episode as if nothing happened."""
    server = servers()
    with wheelgait.WheelGaitEnv(server.endpoint, "tick", resume=True, timeout=1.0,
                                checkpoint_interval=4) as env:
        env.reset(seed=21)
        for _ in range(6):
            env.step([0.2])
        server.kill()
        started = time.monotonic()
        with pytest.raises(wheelgait.ServerUnavailable):
            env.step([0.2])
        assert time.monotonic() - started < 1.0 + 1.0  # generous: CI machines are loaded
        server.start()
        obs, reward, *_ = env.step([0.2])
        assert env.resumes == 1
    with wheelgait.WheelGaitEnv(server.endpoint, "tick") as again:
        again.reset(seed=21)
        for _ in range(6):
            again.step([0.2])
        expected, expected_reward, *_ = again.step([0.2])
    assert np.array_equal(obs, expected) and reward == expected_reward


def test_deepcopy_is_an_independent_env_at_the_same_state(endpoint):
    """The copy shared the socket and session: collecting it broke the original (ZMQError)."""
    import copy
    import gc

    env = wheelgait.WheelGaitEnv(endpoint, "stride")
    env.reset(seed=3)
    env.step([1.12842])
    twin = copy.deepcopy(env)
    assert (twin.session, twin._batch.handle) != (env.session, env._batch.handle)
    a = [env.step([1.12842])[0] for _ in range(3)]
    b = [twin.step([1.12842])[0] for _ in range(3)]
    assert np.array_equal(a, b)  # bit for bit the same continuation
    del twin
    gc.collect()
    obs, *_ = env.step([1.12842])  # the original still works
    assert obs.shape == (4,)
    env.close()


def test_pickle_makes_the_env_again_from_its_configuration(endpoint):
    import pickle

    with wheelgait.WheelGaitEnv(endpoint, "tick", dt=0.02, max_seconds=3.0) as env:
        again = pickle.loads(pickle.dumps(env))
        try:
            assert again._batch.handle != env._batch.handle
            assert again.config.dt == 0.02 and again.config.max_seconds == 3.0
            assert again.action_mode == "tick"
            first = env.reset(seed=5)[0]
            assert np.array_equal(again.reset(seed=5)[0], first)
        finally:
            again.close()


def test_a_single_env_error_speaks_of_reset_not_masks(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        env.reset(seed=0)
        terminated = False
        for _ in range(5):
            terminated = env.step([0.9])[2] or terminated
            if terminated:
                break
        assert terminated
        with pytest.raises(wheelgait.FailedPrecondition) as error:
            env.step([1.12842])
        assert "call reset()" in error.value.message and "mask" not in error.value.message


def test_u_max_is_bounded_with_the_reason(endpoint):
    with pytest.raises(ValueError, match=r"u_max.*196\.2.*lifts the stance tip off"):
        wheelgait.WheelGaitEnv(endpoint, "tick", u_max=1e6)
    with wheelgait.WheelGaitEnv(endpoint, "tick", u_max=150.0) as env:
        assert env.action_space.high.tolist() == [150.0]


def test_unit_scaled_actions_map_onto_the_bounds(endpoint):
    with wheelgait.WheelGaitEnv(endpoint, "stride", unit_actions=True) as env:
        assert env.action_space.low.tolist() == [-1.0] and env.action_space.high.tolist() == [1.0]
        low, high = env.physical_action_space.low[0], env.physical_action_space.high[0]
        x = 2 * (1.12842 - low) / (high - low) - 1  # Table II's T_set, unit-scaled
        env.reset(seed=0)
        with wheelgait.WheelGaitEnv(endpoint, "stride") as raw:
            raw.reset(seed=0)
            for _ in range(3):
                a, b = env.step([x]), raw.step([1.12842])
                assert np.allclose(a[0], b[0], rtol=0, atol=1e-9) and a[2] == b[2]


def test_stride_mode_infos_have_no_unmeasured_loads(endpoint):
    """u, fx, fz were always 0 in stride mode (issue 20); tick mode measures them."""
    with wheelgait.WheelGaitEnv(endpoint, "stride") as env:
        _, info = env.reset(seed=0)
        obs, _, _, _, info = env.step([1.12842])
        assert not {"u", "fx", "fz"} & set(info)
        assert info["fz_min"] > 0 and obs[0] == pytest.approx(-0.25, abs=1e-9)  # θ1 = -α/2
    with wheelgait.WheelGaitEnv(endpoint, "tick") as env:
        env.reset(seed=0)
        info = env.step([0.0])[4]
        assert info["fz"] > 0 and info["u"] != 0.0


def test_256_single_envs_on_a_default_server(servers):
    """Each WheelGaitEnv was a session: the 33rd of 200 was refused (issue 20). They share
    sessions now, 8 handles on each (the default limits)."""
    server = servers()
    envs = [wheelgait.WheelGaitEnv(server.endpoint, "stride") for _ in range(256)]
    try:
        assert len({env.session for env in envs}) == 32
        for k, env in enumerate(envs[::17]):
            obs, _ = env.reset(seed=k)
            assert env.step([1.12842])[2] is False
        with pytest.raises(wheelgait.ResourceExhausted, match="maximum of 32 sessions"):
            wheelgait.WheelGaitEnv(server.endpoint, "stride")
    finally:
        for env in envs:
            env.close()
    clients = [wheelgait.Client(server.endpoint) for _ in range(32)]  # every slot came back
    for client in clients:
        client.close()


def test_envs_made_from_one_client_share_its_session(endpoint):
    with wheelgait.Client(endpoint) as client:
        envs = [wheelgait.WheelGaitEnv(client, "stride") for _ in range(3)]
        assert {env.session for env in envs} == {client.session}
        envs[0].reset(seed=0)
        envs[1].reset(seed=0)
        assert np.array_equal(envs[0].step([1.12842])[0], envs[1].step([1.12842])[0])
        for env in envs:
            env.close()
        assert not client.closed
        client.create(pb.CreateRequest(num_envs=1))  # the session lives on
    with pytest.raises(ValueError, match="resume=True needs a session of its own"):
        wheelgait.WheelGaitEnv(wheelgait.Client(endpoint), resume=True)
