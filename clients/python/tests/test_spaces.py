"""The stand-in Box used without gymnasium."""
import numpy as np
import pytest

from wheelgait.spaces import Box


def test_box_samples_inside_and_seeds_reproducibly():
    box = Box([0.0, -1.0], [1.0, 1.0])
    assert box.shape == (2,) and box.dtype == np.float64 and box.is_bounded()
    box.seed(0)
    first = [box.sample() for _ in range(20)]
    assert all(box.contains(x) for x in first)
    box.seed(0)
    assert np.array_equal(np.array(first), np.array([box.sample() for _ in range(20)]))
    assert not box.contains([2.0, 0.0]) and not box.contains([0.5]) and [0.5, 0.5] in box
    assert not box.contains(np.array([1, 0], dtype=complex))


def test_box_shapes_and_errors():
    batched = Box(-5.0, 5.0, shape=(3, 1))
    assert batched.shape == (3, 1) and batched.sample().shape == (3, 1)
    assert Box([0.0], [1.0]) == Box(np.zeros(1), np.ones(1))
    half = Box([0.0, -np.inf], [np.inf, 0.0])
    assert not half.is_bounded() and half.is_bounded("below") is False
    assert half.contains(half.sample())
    with pytest.raises(ValueError, match="differ in shape"):
        Box([0.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="low > high"):
        Box([1.0], [0.0])
