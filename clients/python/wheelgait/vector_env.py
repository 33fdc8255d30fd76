"""WheelGaitVectorEnv: N wheel-gait environments stepped as batches on one or more servers, with
Gymnasium 1.x's VectorEnv API and autoreset modes.

    envs = WheelGaitVectorEnv(1024, "tcp://127.0.0.1:5555", action_mode="tick")
    envs = WheelGaitVectorEnv(1024, endpoints=["tcp://host-a:5555", "tcp://host-b:5555"])
    obs, infos = envs.reset(seed=0)          # sub-env i seeded with 0 + i
    obs, rewards, terminations, truncations, infos = envs.step(actions)   # actions (N, act_dim)

With several endpoints the sub-environments are split into contiguous blocks, one handle per
server, and every step is sent to all servers before any reply is awaited. Sub-environment i
gets the same seed wherever it runs, so the results are bit for bit those of one server.
"""
import numpy as np

from . import _common
from ._batch import Batch
from ._gym import VectorEnvBase, autoreset_mode, make_spec
from .errors import EnvClosed

RESET_OPTIONS = ("reset_mask", "dtheta_minus", "post_impact")


class WheelGaitVectorEnv(VectorEnvBase):
    """`num_envs` sub-environments on `endpoint` (or spread over `endpoints`).

    autoreset_mode: "next_step" (default), "same_step" or "disabled" (or a
        gymnasium.vector.AutoresetMode); metadata["autoreset_mode"] says which is in force.
    Every other argument is as for WheelGaitEnv (unit_actions: single_action_space [-1, 1]).
    spec: the EnvSpec of WheelGait-v0 / WheelGaitTick-v0 with these arguments.
    """

    def __init__(self, num_envs, endpoint=_common.DEFAULT_ENDPOINT, action_mode="stride",
                 autoreset_mode="next_step", *, endpoints=None, config=None, render_mode=None,
                 info_detail="full", timeout=5.0, request_timeout=300.0, heartbeat_interval=None,
                 curve=None, resume=False, checkpoint_interval=32, ticks=1, unit_actions=False,
                 **config_keys):
        self._batches = []
        self._renderers = {}  # before anything can fail: close() runs on a failed construction
        self.closed = False
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or \
                num_envs < 1:
            raise ValueError("num_envs must be a positive int, got %r" % (num_envs,))
        self.num_envs = int(num_envs)
        self.render_mode = _common.check_render_mode(render_mode)
        self.action_mode = _common.check_action_mode(action_mode)
        self.ticks = _common.check_ticks(ticks, action_mode)
        mode, mode_name = autoreset_mode_of(autoreset_mode)
        self.autoreset_mode = mode
        self._autoresets = mode.value != "Disabled"
        given, given_endpoints = endpoint, endpoints
        if endpoints is None:
            endpoints = [_common.resolve_endpoint(endpoint)]
        endpoints = list(endpoints)
        if not endpoints:
            raise ValueError("endpoints must name at least one server")
        if len(endpoints) > self.num_envs:
            raise ValueError("%d endpoints for %d sub-environments: each server needs at least "
                             "one" % (len(endpoints), self.num_envs))
        self.endpoints = endpoints
        self._kwargs = dict(num_envs=num_envs, endpoint=given, action_mode=action_mode,
                            autoreset_mode=mode_name, endpoints=given_endpoints, config=config,
                            render_mode=render_mode, info_detail=info_detail, timeout=timeout,
                            request_timeout=request_timeout,
                            heartbeat_interval=heartbeat_interval, curve=curve, resume=resume,
                            checkpoint_interval=checkpoint_interval, ticks=ticks,
                            unit_actions=unit_actions, **config_keys)
        base, extra = divmod(self.num_envs, len(endpoints))
        sizes = [base + (i < extra) for i in range(len(endpoints))]
        self._bounds = np.cumsum([0] + sizes)
        requested, _ = _common.create_request(1, action_mode, mode_name, config, config_keys,
                                              info_detail)
        connection = _common.connection_options(timeout, request_timeout, heartbeat_interval,
                                                curve)
        try:
            for where, size in zip(endpoints, sizes):
                _, request = _common.create_request(size, action_mode, mode_name, requested,
                                                    {}, info_detail)
                self._batches.append(Batch(where, request, connection, resume=resume,
                                           checkpoint_interval=checkpoint_interval))
        except BaseException:
            self.close()
            raise
        created = self._batches[0].created
        self.config = _common.resolved_config(created, requested)
        self.single_observation_space, self.observation_names = _common.spec_box(
            created.observation_spec)
        physical_space, self.action_names = _common.spec_box(created.action_spec)
        self.single_physical_action_space = physical_space
        self.single_action_space, self._scale = _common.unit_scaled(physical_space,
                                                                    unit_actions)
        self.observation_space = _common.batch_box(self.single_observation_space, self.num_envs)
        self.action_space = _common.batch_box(self.single_action_space, self.num_envs)
        self._act_dim = self.single_action_space.shape[0]
        self._all_envs = _common.frozen(np.ones(self.num_envs, dtype=bool))
        self.metadata = {"autoreset_mode": mode, "render_modes": list(_common.RENDER_MODES),
                         "render_fps": 30}
        self.spec = make_spec(action_mode, {k: v for k, v in self._kwargs.items()
                                            if k not in ("num_envs",)}, vector=True)
        self._last_obs = None
        self._last_info = {}
        self._hip_x0 = np.zeros(self.num_envs)
        g = self._default_geometry()
        self._geometry = {k: np.full(self.num_envs, v) for k, v in g.items()}
        self._geometry_source = None

    # ---- Gymnasium API -----------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        """Resets every sub-environment (or those in options["reset_mask"]) -> (obs, infos).

        seed: None (each continues its generator), an int s (sub-env i gets s + i) or a list of
            num_envs ints / Nones.
        options: "reset_mask" (bool array of num_envs, at least one True: reset only those),
            "dtheta_minus" (a number or num_envs numbers), "post_impact" (4 numbers, or
            num_envs x 4).
        """
        self._check_open()
        n = self.num_envs
        options = _common.check_options(options, RESET_OPTIONS)
        seeds = self._seeds(seed)
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            super().reset(seed=int(seed))
        mask = options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (n,):
                raise ValueError("options['reset_mask'] must have shape (%d,), got %s" %
                                 (n, mask.shape))
            if mask.dtype != np.bool_:
                raise TypeError("options['reset_mask'] must have dtype bool, got %s" % mask.dtype)
            if not mask.any():
                raise ValueError("options['reset_mask'] must contain at least one True value")
        dtheta = options.get("dtheta_minus")
        if dtheta is not None:
            dtheta = np.broadcast_to(np.asarray(dtheta, dtype=np.float64), (n,)) \
                if np.ndim(dtheta) == 0 else np.asarray(dtheta, dtype=np.float64)
            if dtheta.shape != (n,):
                raise ValueError("options['dtheta_minus'] must be a number or %d numbers, got "
                                 "shape %s" % (n, dtheta.shape))
        post = options.get("post_impact")
        if post is not None:
            post = np.asarray(post, dtype=np.float64)
            if post.shape == (4,):
                post = np.tile(post, (n, 1))
            if post.shape != (n, 4):
                raise ValueError("options['post_impact'] must have shape (4,) or (%d, 4), got %s"
                                 % (n, post.shape))
        for k, batch in enumerate(self._batches):
            part = slice(self._bounds[k], self._bounds[k + 1])
            batch.begin_reset(seeds=None if seeds is None else seeds[part],
                              mask=None if mask is None else mask[part],
                              dtheta_minus=None if dtheta is None else dtheta[part],
                              post_impact=None if post is None else post[part])
        parts = [batch.finish_reset() for batch in self._batches]
        obs = _concat([p[0] for p in parts])
        info = _common.drop_unmeasured(_concat_info([p[1] for p in parts]), self.action_mode)
        reset = _concat([p[2] for p in parts]).astype(bool) if len(parts[0][2]) else \
            np.ones(n, dtype=bool)
        self._last_obs = obs
        self._last_info = info
        self._track_geometry(info, reset, obs)
        return obs, _common.with_masks(info, _common.frozen(reset))

    def step(self, actions):
        """Steps every sub-environment -> (obs, rewards, terminations, truncations, infos).

        actions: (num_envs, act_dim), or (num_envs,) when act_dim is 1.
        Next-step mode: a sub-environment whose episode ended in the previous step is reset
        instead (its action ignored, reward 0). Same-step mode: it is reset in the step its
        episode ends; infos["final_obs"], infos["final_info"] (with "_final_obs",
        "_final_info" masks) hold its last observation and info. Disabled: reset it with
        options["reset_mask"] before stepping again.
        """
        self._check_open()
        actions = np.asarray(actions, dtype=np.float64)
        shape = (self.num_envs, self._act_dim)
        if actions.shape != shape:
            if self._act_dim == 1 and actions.shape == (self.num_envs,):
                actions = actions.reshape(shape)
            else:
                raise ValueError("actions of shape %s; this vector env's action_space has shape "
                                 "%s (%s per sub-environment)" %
                                 (actions.shape, shape, ", ".join(self.action_names)))
        actions = _common.physical(actions, self._scale)
        batches = self._batches
        if len(batches) == 1:
            batches[0].begin_step(actions, self.ticks)
            r = batches[0].finish_step()
        else:
            for k, batch in enumerate(batches):
                batch.begin_step(actions[self._bounds[k]:self._bounds[k + 1]], self.ticks)
            r = _concat_replies([batch.finish_step() for batch in batches])
        obs = r["observation"]
        info = _common.drop_unmeasured(r["info"], self.action_mode)
        if "final_info" in r:
            _common.drop_unmeasured(r["final_info"], self.action_mode)
        all_envs = self._all_envs
        ended = r["terminated"] | r["truncated"]  # a new array: frozen without a copy
        ended.flags.writeable = False
        autoreset = r["autoreset"]
        same_step = "final_info" in r
        if same_step and "episode" in r["final_info"]:
            # The episode statistics of the rows reset in this step are in their final info.
            info["episode"] = {k: np.where(autoreset, r["final_info"]["episode"][k], v)
                               for k, v in info["episode"].items()}
        if ended.any():  # the statistics of the episodes that ended, masked by `ended`
            masks = {"episode": ended}
        else:  # no episode ended: no "episode" key (as RecordEpisodeStatistics)
            info.pop("episode", None)
            masks = None
        infos = _common.with_masks(info, all_envs, masks)
        if same_step and autoreset.any():
            done = np.flatnonzero(autoreset)
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_obs[done] = list(r["final_observation"][done])
            infos["final_obs"] = final_obs
            done_mask = _common.frozen(autoreset)
            infos["_final_obs"] = done_mask
            infos["final_info"] = _common.with_masks(r["final_info"], done_mask)
            infos["_final_info"] = done_mask
        self._last_obs = obs
        self._last_info = info
        fresh = autoreset if self._autoresets else ~all_envs
        self._track_geometry(info, fresh, obs)
        return obs, r["reward"], r["terminated"], r["truncated"], infos

    def render(self):
        """A tuple of num_envs RGB frames (render_mode "rgb_array"), else None."""
        self._check_open()
        if self.render_mode is None:
            return None
        if self._last_obs is None:
            raise RuntimeError("render() before reset()")
        from .render import StickFigure

        g = self._geometry
        frames = []
        distance = self._last_info.get("distance", np.zeros(self.num_envs))
        for i in range(self.num_envs):  # one picture per sub-environment, as SyncVectorEnv
            if i not in self._renderers:
                self._renderers[i] = StickFigure(g["a"][i], g["b"][i], g["phi"][i])
            self._renderers[i].set_geometry(g["a"][i], g["b"][i], g["phi"][i])
            obs = self._last_obs[i]
            frames.append(self._renderers[i].frame(obs[0], obs[1],
                                                   self._hip_x0[i] + distance[i], "env %d" % i))
        return tuple(frames)

    def close_extras(self, **kwargs):
        """Ends every session (idempotent)."""
        batches, self._batches = self._batches, []
        for batch in batches:
            batch.close()
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ---- Python habits: copy, pickle ------------------------------------------------------

    def __deepcopy__(self, memo):
        """Independent sub-environments at the same states: new sessions with the same
        configuration, set_state(get_state()), the client-side state copied."""
        from .env import _deepcopy

        return _deepcopy(self, memo)

    def __copy__(self):
        return self.__deepcopy__({})

    def __reduce__(self):
        """Pickled as its configuration (see WheelGaitEnv.__reduce__)."""
        return (_common.remake, (type(self), self._kwargs))

    def _batches_of(self):
        return list(self._batches)

    # ---- beyond Gymnasium ----------------------------------------------------------------

    def get_state(self):
        """Every sub-environment's state blob, in order."""
        self._check_open()
        return [blob for batch in self._batches for blob in batch.get_state()]

    def set_state(self, blobs):
        self._check_open()
        blobs = list(blobs)
        if len(blobs) != self.num_envs:
            raise ValueError("set_state needs %d blobs, got %d" % (self.num_envs, len(blobs)))
        for k, batch in enumerate(self._batches):
            batch.set_state(blobs[self._bounds[k]:self._bounds[k + 1]])

    @property
    def resumes(self):
        return sum(b.resumes for b in self._batches)

    @property
    def sessions(self):
        return [b.client.session for b in self._batches]

    # ---- helpers ------------------------------------------------------------------------

    def _check_open(self):
        if self.closed or not self._batches:
            raise EnvClosed("WheelGaitVectorEnv was closed; make a new one")

    def _seeds(self, seed):
        n = self.num_envs
        if seed is None:
            return None
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            first = _common.check_seed(seed)
            _common.check_seed(first + n - 1, "seed + num_envs - 1")
            return np.arange(n, dtype=np.uint64) + np.uint64(first)
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError("seed as a list must have num_envs = %d entries, got %d" %
                             (n, len(seeds)))
        if any(s is None for s in seeds):
            if not all(s is None for s in seeds):
                raise ValueError("a seed list mixing ints and None is not supported: the "
                                 "protocol seeds all sub-environments or none")
            return None
        return np.array([_common.check_seed(s) for s in seeds], dtype=np.uint64)

    def _default_geometry(self):
        from .config import DEFAULTS

        p = self.config.parameters
        return {k: getattr(p, k) if getattr(p, k) is not None else DEFAULTS["parameters"][k]
                for k in ("a", "b", "phi")}

    def _track_geometry(self, info, fresh, obs):
        """Per sub-environment a, b, φ of the episode (randomized ones from the info) and the
        hip's start along the slope, for render()."""
        parameters = info.get("parameters")
        if parameters is not None and parameters is not self._geometry_source:
            self._geometry_source = parameters  # the batches keep the same dict until a reset
            for k in self._geometry:
                self._geometry[k] = parameters[k].astype(np.float64)
        if fresh.any():
            r = self._geometry["a"] + self._geometry["b"]
            self._hip_x0 = np.where(fresh, r * np.sin(obs[:, 0]), self._hip_x0)

    def __repr__(self):
        return "WheelGaitVectorEnv(%d, endpoints=%r, action_mode=%r, autoreset_mode=%s)" % (
            self.num_envs, self.endpoints, self.action_mode, self.autoreset_mode.name)


def autoreset_mode_of(value):
    return autoreset_mode(value)


def _concat(arrays):
    return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)


def _concat_info(infos):
    if len(infos) == 1:
        return infos[0]
    out = {}
    for key, value in infos[0].items():
        if not all(key in i for i in infos):
            continue  # e.g. episode parameters that one server has not sent since a set_state
        if isinstance(value, dict):
            out[key] = _concat_info([i[key] for i in infos])
        else:
            out[key] = np.concatenate([i[key] for i in infos])
    return out


def _concat_replies(replies):
    out = {}
    for key, value in replies[0].items():
        if isinstance(value, dict):
            out[key] = _concat_info([r[key] for r in replies])
        elif isinstance(value, np.ndarray):
            out[key] = np.concatenate([r[key] for r in replies])
    return out
