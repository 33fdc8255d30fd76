"""A stand-in for gymnasium.spaces.Box, used when gymnasium is not installed.

It has the part of Box's interface that environments and learners use: low, high, shape, dtype,
np_random, seed(), sample(), contains() / `in`, is_bounded(), equality.
"""
import numpy as np


class Box:
    """The box [low, high] of float arrays of `shape` (from low/high, or scalars with shape)."""

    def __init__(self, low, high, shape=None, dtype=np.float64, seed=None):
        self.dtype = np.dtype(dtype)
        if shape is not None:
            shape = tuple(int(s) for s in shape)
            low = np.broadcast_to(np.asarray(low, dtype=self.dtype), shape)
            high = np.broadcast_to(np.asarray(high, dtype=self.dtype), shape)
        low = np.array(low, dtype=self.dtype)
        high = np.array(high, dtype=self.dtype)
        if low.shape != high.shape:
            raise ValueError("low and high differ in shape: %s vs %s" % (low.shape, high.shape))
        if np.any(low > high):
            raise ValueError("low > high at %s" % (np.argwhere(low > high)[0].tolist(),))
        self.low, self.high = low, high
        self.shape = low.shape
        self._np_random = None
        if seed is not None:
            self.seed(seed)

    @property
    def np_random(self):
        if self._np_random is None:
            self.seed()
        return self._np_random

    def seed(self, seed=None):
        seq = np.random.SeedSequence(seed)
        self._np_random = np.random.Generator(np.random.PCG64(seq))
        return [int(seq.entropy)]

    def is_bounded(self, manner="both"):
        below = bool(np.all(np.isfinite(self.low)))
        above = bool(np.all(np.isfinite(self.high)))
        return {"both": below and above, "below": below, "above": above}[manner]

    def sample(self, mask=None):
        """Uniform in the bounded directions (as gymnasium: normal / exponential elsewhere)."""
        rng = self.np_random
        low, high = self.low, self.high
        out = np.empty(self.shape, dtype=np.float64)
        both = np.isfinite(low) & np.isfinite(high)
        out[both] = rng.uniform(low[both], high[both])
        only_low = np.isfinite(low) & ~np.isfinite(high)
        out[only_low] = low[only_low] + rng.exponential(size=only_low.sum())
        only_high = ~np.isfinite(low) & np.isfinite(high)
        out[only_high] = high[only_high] - rng.exponential(size=only_high.sum())
        neither = ~np.isfinite(low) & ~np.isfinite(high)
        out[neither] = rng.normal(size=neither.sum())
        return out.astype(self.dtype)

    def contains(self, x):
        if not isinstance(x, np.ndarray):
            try:
                x = np.asarray(x, dtype=self.dtype)
            except (TypeError, ValueError):
                return False
        return bool(np.can_cast(x.dtype, self.dtype) and x.shape == self.shape and
                    np.all(x >= self.low) and np.all(x <= self.high))

    def __contains__(self, x):
        return self.contains(x)

    def __eq__(self, other):
        return (isinstance(other, Box) and self.shape == other.shape and
                self.dtype == other.dtype and np.array_equal(self.low, other.low) and
                np.array_equal(self.high, other.high))

    def __repr__(self):
        return "Box(%s, %s, %s, %s)" % (self.low.min() if self.low.size else 0,
                                        self.high.max() if self.high.size else 0,
                                        self.shape, self.dtype)
