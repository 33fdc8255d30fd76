"""WheelGaitEnv: one wheel-gait environment on a wheelgait-server, with Gymnasium 1.x's Env API.

    env = WheelGaitEnv("tcp://127.0.0.1:5555", action_mode="stride", max_strides=200)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step([1.12842])
    env.close()

It subclasses gymnasium.Env when gymnasium is importable (and is registered as WheelGait-v0 /
WheelGaitTick-v0), and offers the same API without it.
"""
import copy

import numpy as np

from . import _common
from ._batch import Batch
from ._gym import EnvBase, make_spec
from .errors import EnvClosed, FailedPrecondition

RESET_OPTIONS = ("dtheta_minus", "post_impact")


def _deepcopy(env, memo):
    """A new environment (single or vector) with env's arguments at env's state."""
    env._check_open()
    new = type(env)(**env._kwargs)
    try:
        new.set_state(env.get_state())
        _copy_client_state(env, new, memo)
    except BaseException:
        new.close()
        raise
    return new


class WheelGaitEnv(EnvBase):
    """One environment (a handle of one sub-environment on the server).

    endpoint: the server, e.g. "tcp://127.0.0.1:5555"; None (the default): $WHEELGAIT_ENDPOINT,
        else a private wheelgait-server of this process (wheelgait.embedded), started at the
        first use on an ipc endpoint and stopped at exit; or a wheelgait.Client, whose session
        the environment then uses (closing the environment closes its handle only).
    share_session: True (default, without resume): the single environments of a thread share
        sessions per endpoint, up to ServerLimits.max_environments_per_session (8) handles on
        each, so a default server (32 sessions) holds 256 of them; False: a session of its
        own.
    action_mode: "stride" (one action per walking step: [T_set] s, or [T_set, alpha] with
        stride_action_alpha=True) or "tick" (one residual hip torque [N·m] per control period dt).
    config: a wheelgait.EnvConfig or a dict of its keys; further EnvConfig keys may be given as
        keyword arguments (max_strides=200, dt=0.02, reward={"failure": 10}, ...). Unknown keys
        are a ValueError naming the allowed ones.
    render_mode: None or "rgb_array" (a stick drawing of the robot on the slope).
    info_detail: "full" (every info key) or "events" (outcome, flags, strides: smaller replies).
    timeout, request_timeout, heartbeat_interval, curve: see wheelgait.Client.
    resume: on a server restart (or an expired session), open a new session and restore the
        environment from its last checkpoint, replaying the steps since; see README.
    checkpoint_interval: with resume, calls between two state checkpoints.
    unit_actions: offer action_space [-1, 1] per component, mapped linearly onto the physical
        bounds (physical_action_space: T_set_bounds, alpha_bounds or [-u_max, u_max]), as
        SB3-style learners expect.
    ticks: tick mode: hold each action for up to this many control periods, or until a stride
        or the episode ends (a multi-tick step; the reward is the sum, info["ticks"] the count).
    """

    metadata = {"render_modes": list(_common.RENDER_MODES), "render_fps": 30}

    def __init__(self, endpoint=_common.DEFAULT_ENDPOINT, action_mode="stride", *, config=None,
                 render_mode=None, info_detail="full", timeout=5.0, request_timeout=300.0,
                 heartbeat_interval=None, curve=None, resume=False, checkpoint_interval=32,
                 ticks=1, unit_actions=False, share_session=True, **config_keys):
        self._batch = None
        self.closed = False
        self._given_endpoint = endpoint  # None: the embedded server (of whichever process)
        self.render_mode = _common.check_render_mode(render_mode)
        self.action_mode = _common.check_action_mode(action_mode)
        self.ticks = _common.check_ticks(ticks, action_mode)
        requested, request = _common.create_request(1, action_mode, "disabled", config,
                                                    config_keys, info_detail)
        from .client import Client

        client = endpoint if isinstance(endpoint, Client) else None
        if client is not None:
            endpoint = client.endpoint
            self._given_endpoint = client.endpoint  # a pickle or a copy: a session of its own
        self.endpoint = endpoint = _common.resolve_endpoint(endpoint)
        self._kwargs = dict(endpoint=self._given_endpoint, action_mode=action_mode, config=requested,
                            render_mode=render_mode, info_detail=info_detail, timeout=timeout,
                            request_timeout=request_timeout,
                            heartbeat_interval=heartbeat_interval, curve=curve, resume=resume,
                            checkpoint_interval=checkpoint_interval, ticks=ticks,
                            unit_actions=unit_actions, share_session=share_session)
        self._batch = Batch(endpoint, request,
                            _common.connection_options(timeout, request_timeout,
                                                       heartbeat_interval, curve),
                            resume=resume, checkpoint_interval=checkpoint_interval,
                            client=client, share=share_session and not resume and
                            client is None)
        created = self._batch.created
        self.config = _common.resolved_config(created, requested)
        self.observation_space, self.observation_names = _common.spec_box(created.observation_spec)
        physical_space, self.action_names = _common.spec_box(created.action_spec)
        self.physical_action_space = physical_space
        self.action_space, self._scale = _common.unit_scaled(physical_space, unit_actions)
        if created.HasField("reward_spec"):
            self.reward_range = (created.reward_spec.lower[0], created.reward_spec.upper[0])
        self._act_shape = self.action_space.shape
        self.spec = make_spec(action_mode, dict(
            endpoint=self._given_endpoint, action_mode=action_mode, config=requested.to_dict(),
            render_mode=render_mode, info_detail=info_detail, timeout=timeout,
            request_timeout=request_timeout, resume=resume, ticks=ticks,
            unit_actions=unit_actions))
        self._renderer = None
        self._last_obs = None
        self._last_info = {}
        self._episode_parameters = {}
        self._hip_x0 = 0.0

    # ---- Gymnasium API -----------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        """Starts an episode -> (observation, info).

        seed: None (continue the environment's generator) or an int in [0, 2**64): seeds the
            server-side generator (start noise, domain randomization) and self.np_random.
        options: {"dtheta_minus": θ̇⁻ [rad/s] of the Eq. (20) start} or
            {"post_impact": [θ1, θ2, θ̇1, θ̇2]} to start from that post-impact state.
        """
        self._check_open()
        options = _common.check_options(options, RESET_OPTIONS)
        seeds = None if seed is None else [_common.check_seed(seed)]
        super().reset(seed=seed)
        dtheta = options.get("dtheta_minus")
        post = options.get("post_impact")
        if post is not None:
            post = np.asarray(post, dtype=np.float64)
            if post.shape != (4,):
                raise ValueError("reset option post_impact must be [theta1, theta2, dtheta1, "
                                 "dtheta2], got shape %s" % (post.shape,))
        self._batch.begin_reset(seeds=seeds,
                                dtheta_minus=None if dtheta is None else [float(dtheta)],
                                post_impact=post)
        obs, info, _, _ = self._batch.finish_reset()
        self._last_obs = obs[0]
        self._last_info = _common.drop_unmeasured(_common.select(info, 0), self.action_mode)
        self._episode_parameters = self._last_info.get("parameters", {})
        self._hip_x0 = self._hip_x(obs[0])
        return obs[0], dict(self._last_info)

    def step(self, action):
        """One stride (stride mode) or one control tick (tick mode) ->
        (observation, reward, terminated, truncated, info)."""
        self._check_open()
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self._act_shape:
            if action.size == self._act_shape[0] and action.ndim <= 1:
                action = action.reshape(self._act_shape)
            else:
                raise ValueError("action of shape %s; this environment's action_space has shape "
                                 "%s (%s)" % (action.shape, self._act_shape,
                                              ", ".join(self.action_names)))
        self._batch.begin_step(_common.physical(action, self._scale), self.ticks)
        try:
            reply = self._batch.finish_step()
        except FailedPrecondition as error:
            if "reset it by mask" not in error.message:
                raise
            # The server speaks of sub-environments and masks; this is one environment.
            raise FailedPrecondition(error.code, "the episode is over (terminated or "
                                     "truncated): call reset() before step()",
                                     error.endpoint) from None
        obs = reply["observation"][0]
        info = _common.drop_unmeasured(_common.select(reply["info"], 0), self.action_mode)
        terminated, truncated = bool(reply["terminated"][0]), bool(reply["truncated"][0])
        if not (terminated or truncated):
            info.pop("episode", None)  # as RecordEpisodeStatistics: only when an episode ends
        self._last_obs, self._last_info = obs, info
        if "parameters" in info:
            self._episode_parameters = info["parameters"]
        return obs, float(reply["reward"][0]), terminated, truncated, dict(info)

    def render(self):
        """An RGB frame (uint8, height x width x 3) of the current state, with render_mode
        "rgb_array"; None without a render mode."""
        self._check_open()
        if self.render_mode is None:
            return None
        if self._last_obs is None:
            raise RuntimeError("render() before reset()")
        if self._renderer is None:
            from .render import StickFigure

            p = self._geometry()
            self._renderer = StickFigure(p["a"], p["b"], p["phi"])
        p = self._geometry()
        self._renderer.set_geometry(p["a"], p["b"], p["phi"])
        obs, info = self._last_obs, self._last_info
        caption = "%s  strides %d  t %.2f s" % (info.get("outcome", ""), info.get("strides", 0),
                                               info.get("time", 0.0))
        hip_x = self._hip_x0 + info.get("distance", 0.0)
        return self._renderer.frame(obs[0], obs[1], hip_x, caption)

    def close(self):
        """Ends the session on the server (idempotent). Later calls raise EnvClosed."""
        batch = getattr(self, "_batch", None)
        self._batch = None
        self.closed = True
        if batch is not None:
            batch.close()
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ---- Python habits: copy, pickle ------------------------------------------------------

    def __deepcopy__(self, memo):
        """An independent environment at the same state: a new session with the same
        configuration, set_state(get_state()), and the client-side state (last observation and
        info, episode parameters, np_random) copied."""
        return _deepcopy(self, memo)

    def __copy__(self):
        return self.__deepcopy__({})

    def __reduce__(self):
        """Pickled as its configuration, as Gymnasium's EzPickle: unpickling makes a new
        environment (a new session, not reset) with the same arguments, not the state."""
        return (_common.remake, (type(self), self._kwargs))

    # ---- beyond Gymnasium ----------------------------------------------------------------

    def get_state(self):
        """The environment's state blob (opaque bytes); set_state continues bit for bit."""
        self._check_open()
        return self._batch.get_state()[0]

    def set_state(self, blob):
        self._check_open()
        self._batch.set_state([blob])

    def _batches_of(self):
        return [self._batch]

    @property
    def session(self):
        """The server session id (0 after close)."""
        return self._batch.client.session if self._batch is not None else 0

    @property
    def server_limits(self):
        return self._batch.client.limits

    @property
    def resumes(self):
        """How many times the session was restored after the server lost it (resume=True)."""
        return self._batch.resumes if self._batch is not None else 0

    # ---- helpers ------------------------------------------------------------------------

    def _check_open(self):
        if self._batch is None:
            raise EnvClosed("%s was closed; make a new environment" % type(self).__name__)

    def _geometry(self):
        """a, b, φ of the current episode (after domain randomization)."""
        from .config import DEFAULTS

        p = self.config.parameters
        return {k: self._episode_parameters.get(k, getattr(p, k) if getattr(p, k) is not None
                                                else DEFAULTS["parameters"][k])
                for k in ("a", "b", "phi")}

    def _hip_x(self, obs):
        g = self._geometry()
        return (g["a"] + g["b"]) * np.sin(obs[0])

    def __repr__(self):
        return "WheelGaitEnv(%r, action_mode=%r%s)" % (self.endpoint, self.action_mode,
                                                       ", closed" if self._batch is None else "")


def _copy_client_state(old, new, memo):
    for name in ("_last_obs", "_last_info", "_episode_parameters", "_hip_x0", "_geometry",
                 "_geometry_source", "_np_random", "_np_random_seed"):
        if name in old.__dict__:
            setattr(new, name, copy.deepcopy(old.__dict__[name], memo))
    for mine, theirs in zip(old._batches_of(), new._batches_of()):
        theirs._parameters = copy.deepcopy(mine._parameters, memo)
