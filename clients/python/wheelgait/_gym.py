"""Gymnasium when it can be imported, the same API without it.

With gymnasium (1.x) importable, the environments subclass gymnasium.Env and
gymnasium.vector.VectorEnv, use gymnasium.spaces.Box, gymnasium.vector.AutoresetMode, and
register "WheelGait-v0" (stride mode) and "WheelGaitTick-v0" (tick mode). Without it they
subclass the small stand-ins below, which offer the same attributes and methods (np_random,
np_random_seed, spec, render_mode, metadata, unwrapped, close, context manager).
"""
import enum

import numpy as np

try:
    import gymnasium
    from gymnasium.spaces import Box  # noqa: F401 (re-exported)
    from gymnasium.vector import AutoresetMode

    HAVE_GYMNASIUM = True
    EnvBase = gymnasium.Env
    VectorEnvBase = gymnasium.vector.VectorEnv
except ImportError:
    gymnasium = None
    HAVE_GYMNASIUM = False
    from .spaces import Box  # noqa: F401 (re-exported)

    class AutoresetMode(enum.Enum):
        """gymnasium.vector.AutoresetMode: how a vector env restarts finished sub-environments."""

        NEXT_STEP = "NextStep"
        SAME_STEP = "SameStep"
        DISABLED = "Disabled"

    def _np_random(seed=None):
        if seed is not None and not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise ValueError("seed must be a non-negative int or None, got %r" % (seed,))
        seed_seq = np.random.SeedSequence(None if seed is None else int(seed))
        return np.random.Generator(np.random.PCG64(seed_seq)), int(seed_seq.entropy)

    class _Seeded:
        _np_random = None
        _np_random_seed = None

        @property
        def np_random(self):
            """The environment's own numpy Generator (seeded by reset(seed=...))."""
            if self._np_random is None:
                self._np_random, self._np_random_seed = _np_random()
            return self._np_random

        @np_random.setter
        def np_random(self, value):
            self._np_random = value
            self._np_random_seed = -1

        @property
        def np_random_seed(self):
            if self._np_random_seed is None:
                self._np_random, self._np_random_seed = _np_random()
            return self._np_random_seed

        @property
        def unwrapped(self):
            return self

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()
            return False

    class EnvBase(_Seeded):
        """Stand-in for gymnasium.Env."""

        metadata = {"render_modes": []}
        render_mode = None
        spec = None

        def reset(self, *, seed=None, options=None):
            if seed is not None:
                self._np_random, self._np_random_seed = _np_random(seed)

        def close(self):
            pass

        def __str__(self):
            return "<%s%s>" % (type(self).__name__,
                               "<%s>" % self.spec.id if self.spec is not None else "")

    class VectorEnvBase(_Seeded):
        """Stand-in for gymnasium.vector.VectorEnv."""

        metadata = {}
        spec = None
        render_mode = None
        closed = False

        def reset(self, *, seed=None, options=None):
            if seed is not None:
                self._np_random, self._np_random_seed = _np_random(seed)

        def close(self, **kwargs):
            if self.closed:
                return
            self.close_extras(**kwargs)
            self.closed = True

        def close_extras(self, **kwargs):
            pass


def autoreset_mode(name):
    """'next_step' | 'same_step' | 'disabled' (or an AutoresetMode) -> (AutoresetMode, name)."""
    names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
             "disabled": AutoresetMode.DISABLED}
    if isinstance(name, AutoresetMode) or (hasattr(name, "value") and hasattr(name, "name")):
        for key, mode in names.items():
            if mode.value == getattr(name, "value", None):
                return mode, key
    if name in names:
        return names[name], name
    raise ValueError("autoreset_mode %r; allowed: %s (or gymnasium.vector.AutoresetMode)" %
                     (name, ", ".join(names)))


class EnvSpec:
    """Stand-in for gymnasium.envs.registration.EnvSpec (without gymnasium): the id, the entry
    point and the keyword arguments that make this environment again."""

    def __init__(self, id, entry_point, kwargs=None, max_episode_steps=None,
                 nondeterministic=False):
        self.id = id
        self.entry_point = entry_point
        self.kwargs = dict(kwargs or {})
        self.max_episode_steps = max_episode_steps
        self.nondeterministic = nondeterministic

    def make(self, **kwargs):
        """A new environment from this spec, `kwargs` overriding the spec's."""
        module, name = self.entry_point.split(":")
        import importlib

        cls = getattr(importlib.import_module(module), name)
        return cls(**{**self.kwargs, **kwargs})

    def __repr__(self):
        return "EnvSpec(id=%r, entry_point=%r, kwargs=%r)" % (self.id, self.entry_point,
                                                              self.kwargs)


ENV_IDS = {"stride": "WheelGait-v0", "tick": "WheelGaitTick-v0"}
ENTRY_POINT = "wheelgait.env:WheelGaitEnv"
VECTOR_ENTRY_POINT = "wheelgait.vector_env:WheelGaitVectorEnv"


def make_spec(action_mode, kwargs, vector=False):
    """The spec of an environment made directly (gym.make sets its own afterwards); vector:
    a vector env's (its entry point the vector one)."""
    env_id = ENV_IDS[action_mode]
    if HAVE_GYMNASIUM:
        from gymnasium.envs.registration import EnvSpec as GymSpec

        return GymSpec(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                       kwargs=dict(kwargs), nondeterministic=False)
    return EnvSpec(env_id, VECTOR_ENTRY_POINT if vector else ENTRY_POINT, kwargs)


def register_envs():
    """Registers WheelGait-v0 and WheelGaitTick-v0 with gymnasium (idempotent); returns the ids.
    Called on `import wheelgait` when gymnasium is importable."""
    if not HAVE_GYMNASIUM:
        return []
    registry = getattr(gymnasium.envs.registration, "registry", {})
    for mode, env_id in ENV_IDS.items():
        if env_id in registry:
            continue
        gymnasium.register(id=env_id, entry_point=ENTRY_POINT,
                           vector_entry_point=VECTOR_ENTRY_POINT,
                           kwargs={"action_mode": mode}, nondeterministic=False)
    return list(ENV_IDS.values())
