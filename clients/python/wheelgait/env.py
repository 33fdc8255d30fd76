"""Gymnasium-style environments backed by a wheelgait-server.

`WheelGaitEnv` is one environment with Gymnasium's Env API (reset -> (obs, info), step -> (obs,
reward, terminated, truncated, info)); it subclasses gymnasium.Env when gymnasium is importable.
`WheelGaitVectorEnv` is a batch of N with the arrays of Gymnasium's VectorEnv and its autoreset
modes (next_step by default, same_step, disabled).
"""
import numpy as np

from ._proto import pb
from .client import Client

try:  # pragma: no cover - depends on the machine
    import gymnasium
    from gymnasium.spaces import Box

    _EnvBase = gymnasium.Env
except ImportError:  # no PyPI here: offer the same API without it
    from .spaces import Box

    _EnvBase = object


def _outcome_name(value):
    return pb.Outcome.Name(int(value))[len("OUTCOME_"):].lower()


def _space(spec):
    return Box(np.array(spec.lower, dtype=np.float64), np.array(spec.upper, dtype=np.float64))


class _Batch:
    """One handle on the server; closes its client too if it opened it."""

    def __init__(self, endpoint, client, client_options, num_envs, action_mode, autoreset_mode,
                 config):
        self._own_client = client is None
        client = client or Client(endpoint, **client_options)
        self.client = client
        created = client.create(num_envs, action_mode, autoreset_mode, config)
        self.handle = created.handle
        self.num_envs = created.num_envs
        self.single_observation_space = _space(created.observation_spec)
        self.single_action_space = _space(created.action_spec)
        self.observation_names = list(created.observation_spec.names)
        self.action_names = list(created.action_spec.names)
        self.obs_dim = len(self.observation_names)
        self.act_dim = len(self.action_names)

    def infos(self, info):
        """The Info message's packed columns as a dict of arrays, one entry per sub-env."""
        out = {"outcome": np.array([_outcome_name(v) for v in info.outcome])}
        flags = np.asarray(info.flags, dtype=np.uint32)
        out["stride_ended"] = (flags & 1).astype(bool)
        out["early_contact"] = (flags & 2).astype(bool)
        out["out_of_bounds"] = (flags & 4).astype(bool)
        out["strides"] = np.asarray(info.strides, dtype=np.int64)
        for name in ("stride_time", "fz_min", "hip_work", "distance", "time"):
            values = getattr(info, name)
            if len(values):
                out[name] = np.asarray(values, dtype=np.float64)
        return out

    def observations(self, flat):
        return np.asarray(flat, dtype=np.float64).reshape(self.num_envs, self.obs_dim)

    def reset(self, seed=None, options=None):
        options = options or {}
        if seed is None:
            seeds = []
        elif np.isscalar(seed):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
        dtheta = options.get("dtheta_minus", ())
        if np.isscalar(dtheta):
            dtheta = [float(dtheta)] * self.num_envs
        post = options.get("post_impact", ())
        if len(post) and np.ndim(post) == 1:
            post = np.tile(np.asarray(post, dtype=np.float64), self.num_envs)
        reply = self.client.reset(self.handle, seeds=seeds, mask=options.get("reset_mask", ()),
                                  dtheta_minus=dtheta, post_impact=post)
        return self.observations(reply.observation), self.infos(reply.info)

    def step(self, actions):
        reply = self.client.step(self.handle, actions)
        infos = self.infos(reply.info)
        if len(reply.final_observation):
            infos["final_observation"] = self.observations(reply.final_observation)
            infos["final_info"] = self.infos(reply.final_info)
            infos["_final_observation"] = np.array(reply.autoreset, dtype=bool)
        return (self.observations(reply.observation), np.asarray(reply.reward, dtype=np.float64),
                np.asarray(reply.terminated, dtype=bool), np.asarray(reply.truncated, dtype=bool),
                infos)

    def close(self):
        if self.client is not None:
            self.client.close_env(self.handle)
            if self._own_client:
                self.client.close()
            self.client = None


class WheelGaitEnv(_EnvBase):
    """One wheel-gait environment on a server.

    action_mode: "stride" (action [T_set] or [T_set, alpha]) or "tick" (action [u_residual]).
    config: an EnvConfig message or a dict of its fields.
    """

    metadata = {"render_modes": []}

    def __init__(self, endpoint="tcp://127.0.0.1:5555", action_mode="stride", config=None,
                 client=None, **client_options):
        self._batch = _Batch(endpoint, client, client_options, 1, action_mode, "disabled", config)
        self.observation_space = self._batch.single_observation_space
        self.action_space = self._batch.single_action_space
        self.observation_names = self._batch.observation_names
        self.action_names = self._batch.action_names

    def reset(self, *, seed=None, options=None):
        obs, infos = self._batch.reset(seed, options)
        return obs[0], {k: v[0] for k, v in infos.items()}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(self._batch.act_dim)
        obs, reward, terminated, truncated, infos = self._batch.step(action)
        info = {k: v[0] for k, v in infos.items()}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def get_state(self):
        return self._batch.client.get_state(self._batch.handle).states[0]

    def set_state(self, blob):
        self._batch.client.set_state(self._batch.handle, [blob])

    def close(self):
        self._batch.close()


class WheelGaitVectorEnv:
    """N environments stepped as one batch on the server (Gymnasium VectorEnv-style arrays)."""

    def __init__(self, num_envs, endpoint="tcp://127.0.0.1:5555", action_mode="stride",
                 autoreset_mode="next_step", config=None, client=None, **client_options):
        self._batch = _Batch(endpoint, client, client_options, num_envs, action_mode,
                             autoreset_mode, config)
        self.num_envs = self._batch.num_envs
        self.single_observation_space = self._batch.single_observation_space
        self.single_action_space = self._batch.single_action_space

    def reset(self, *, seed=None, options=None):
        return self._batch.reset(seed, options)

    def step(self, actions):
        return self._batch.step(np.asarray(actions, dtype=np.float64).reshape(
            self.num_envs, self._batch.act_dim))

    def close(self):
        self._batch.close()
