"""A tiny stand-in for gymnasium 1.x, only the names wheelgait uses, for test_gym.py: it lets
the tests take the subclass-and-register path on a machine without gymnasium."""
import importlib

import numpy as np

from . import envs, spaces, vector  # noqa: F401
from .envs.registration import EnvSpec, registry


class Env:
    metadata = {"render_modes": []}
    render_mode = None
    spec = None
    _np_random = None
    _np_random_seed = None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seq = np.random.SeedSequence(seed)
            self._np_random = np.random.Generator(np.random.PCG64(seq))
            self._np_random_seed = seed

    @property
    def np_random(self):
        if self._np_random is None:
            self.reset(seed=int(np.random.SeedSequence().entropy % 2**32))
        return self._np_random

    @property
    def unwrapped(self):
        return self

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def register(id, entry_point, vector_entry_point=None, kwargs=None, nondeterministic=False):
    registry[id] = EnvSpec(id=id, entry_point=entry_point, vector_entry_point=vector_entry_point,
                           kwargs=dict(kwargs or {}), nondeterministic=nondeterministic)


def _load(entry_point):
    module, name = entry_point.split(":")
    return getattr(importlib.import_module(module), name)


def make(id, **kwargs):
    spec = registry[id]
    env = _load(spec.entry_point)(**{**spec.kwargs, **kwargs})
    env.unwrapped.spec = spec
    return env


def make_vec(id, num_envs=1, **kwargs):
    spec = registry[id]
    return _load(spec.vector_entry_point)(num_envs, **{**spec.kwargs, **kwargs})
