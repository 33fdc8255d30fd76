"""The fast path of the wire decoder (_fastwire) gives what _wire.decode gives, bit for bit, and
hands everything it does not read itself to _wire.decode (same results, same errors)."""
import numpy as np
import pytest

from wheelgait import _fastwire, _wire
from wheelgait._proto import pb

STEP = pb.StepResponse.DESCRIPTOR


def assert_same(a, b, path="reply"):
    """Same types, dict keys in the same order, arrays of the same dtype, shape, strides,
    writability, alignment and bytes."""
    assert type(a) is type(b), path
    if isinstance(a, dict):
        assert list(a) == list(b), path
        for key in a:
            assert_same(a[key], b[key], path + "/" + key)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, "%s[%d]" % (path, k))
    elif isinstance(a, np.ndarray) and a.dtype == object:  # e.g. infos["final_obs"]
        assert a.shape == b.shape, path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, "%s[%d]" % (path, k))
    elif isinstance(a, np.ndarray):
        assert (a.dtype, a.shape, a.strides) == (b.dtype, b.shape, b.strides), path
        for flag in ("writeable", "aligned", "c_contiguous"):
            assert getattr(a.flags, flag) == getattr(b.flags, flag), (path, flag)
        assert a.tobytes() == b.tobytes(), path
    else:
        assert a == b, path


def _step(rng, n, obs_dim=5, strides_high=100):
    s = pb.StepResponse()
    s.observation.extend(rng.normal(size=n * obs_dim).tolist())
    s.reward.extend(rng.normal(size=n).tolist())
    s.terminated.extend((rng.random(n) < 0.3).tolist())
    s.truncated.extend((rng.random(n) < 0.1).tolist())
    s.autoreset.extend((rng.random(n) < 0.2).tolist())
    s.ticks.extend(rng.integers(0, 3, n).tolist())
    i = s.info
    i.outcome.extend(rng.integers(0, 9, n).tolist())
    i.flags.extend(rng.integers(0, 16, n).tolist())
    i.strides.extend(rng.integers(0, strides_high, n).tolist())
    i.episode_return.extend(rng.normal(size=n).tolist())
    i.episode_length.extend(rng.integers(0, 100, n).tolist())
    i.episode_time.extend(rng.random(n).tolist())  # field 16: a two-byte key
    i.post_impact.extend(rng.normal(size=4 * n).tolist())
    i.episode_parameters.extend(rng.random(5 * n).tolist())  # field 17
    i.fz_min.extend([np.inf, -np.inf, np.nan, -0.0][k % 4] for k in range(n))
    return s.SerializeToString()


def _fast_path(data, descriptor=STEP):
    """What the fast path alone makes of `data` (None: it hands the message on)."""
    fast = _fastwire._fast(_wire._plan(descriptor))
    return _fastwire._decode(fast, memoryview(bytearray(data)), 0, len(data))


def _both(data, descriptor=STEP):
    reference = _wire.decode(descriptor, data)
    fast = _fastwire.decode(descriptor, data)
    assert_same(reference, fast)
    return fast


@pytest.mark.parametrize("n", [1, 7, 16, 1024])
def test_step_replies_decode_as_wire_decodes_them(n):
    data = _step(np.random.default_rng(n), n)
    assert _fast_path(data) is not None
    out = _both(data)
    assert out["info"]["episode_time"].size == n and out["final_observation"].size == 0
    assert out["terminated"].dtype == np.bool_ and out["info"]["outcome"].dtype == np.int32


def test_multi_byte_and_negative_varints():
    rng = np.random.default_rng(3)
    _both(_step(rng, 64, strides_high=100000))  # two- and three-byte strides
    s = pb.StepResponse()
    s.info.strides.extend([-1, 5, -(2**31)])  # ten-byte varints
    s.info.episode_length.extend([2**32 - 1, 0, 300])
    out = _both(s.SerializeToString())
    assert out["info"]["strides"].tolist() == [-1, 5, -(2**31)]
    assert out["info"]["episode_length"].tolist() == [2**32 - 1, 0, 300]


def test_what_the_fast_path_hands_on():
    key_terminated = bytes([3 << 3 | 2])
    # A non-canonical bool (2): converted to True, as protobuf does, not viewed as a byte 2.
    out = _both(key_terminated + bytes([3, 0, 2, 1]))
    assert out["terminated"].tolist() == [False, True, True]
    assert out["terminated"].view(np.uint8).tolist() == [0, 1, 1]
    # A field in two chunks, an unpacked varint, an empty packed field, an unknown field.
    two = pb.StepResponse(reward=[1.0]).SerializeToString() * 2
    assert _fast_path(two) is None
    assert _both(two)["reward"].tolist() == [1.0, 1.0]
    assert _both(bytes([3 << 3 | 0, 1, 3 << 3 | 0, 0]))["terminated"].tolist() == [True, False]
    assert _both(bytes([2 << 3 | 2, 0]))["reward"].size == 0
    key_30 = _wire.varint_bytes(30 << 3 | 2)  # an unknown field, skipped
    unknown = key_30 + bytes([2, 7, 7]) + pb.StepResponse(reward=[2.0]).SerializeToString()
    assert _both(unknown)["reward"].tolist() == [2.0] and _fast_path(unknown) is not None
    # Scalars and strings (a CreateResponse, a Status) go the general way.
    _both(pb.Status(code=3, message="bad").SerializeToString(), pb.Status.DESCRIPTOR)
    created = pb.CreateResponse(handle=2**40, num_envs=3, discount=1.0)
    created.observation_spec.lower.extend([-1.0, -2.0])
    created.observation_spec.names.extend(["a", "b"])
    _both(created.SerializeToString(), pb.CreateResponse.DESCRIPTOR)


def test_errors_are_wire_decodes():
    data = _step(np.random.default_rng(0), 4)
    for cut in (len(data) - 3, 1, 2, 40):
        with pytest.raises(_wire.WireError, match="truncated") as fast:
            _fastwire.decode(STEP, data[:cut])
        with pytest.raises(_wire.WireError) as reference:
            _wire.decode(STEP, data[:cut])
        assert str(fast.value) == str(reference.value)
    with pytest.raises(_wire.WireError, match="truncated field 1"):  # a key, then nothing
        _fastwire.decode(STEP, data[:1])
    odd = bytes([2 << 3 | 2, 7]) + bytes(7)  # 7 bytes of doubles
    with pytest.raises(ValueError, match="multiple of element size"):
        _wire.decode(STEP, odd)
    with pytest.raises(ValueError, match="multiple of element size"):
        _fastwire.decode(STEP, odd)


def test_copies_and_views():
    data = _step(np.random.default_rng(1), 8)
    buffer = bytearray(data)
    view = _fastwire.decode(STEP, memoryview(buffer), copy=False)
    assert np.shares_memory(view["observation"], np.frombuffer(buffer, np.uint8))
    assert view["observation"].flags.writeable and view["terminated"].flags.writeable
    copied = _fastwire.decode(STEP, memoryview(buffer))
    assert not np.shares_memory(copied["observation"], np.frombuffer(buffer, np.uint8))
    read_only = _fastwire.decode(STEP, data, copy=False)  # bytes: copied whatever copy says
    assert read_only["reward"].flags.writeable
    assert_same(view, read_only)
