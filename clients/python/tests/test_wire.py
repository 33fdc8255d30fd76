"""The numpy wire codec against protobuf's own encoder and parser."""
import numpy as np
import pytest

from wheelgait import _wire
from wheelgait._proto import pb


def _step_response(rng, n, obs_dim):
    r = pb.Response(request_id=77, session=2**63 + 5, sequence=12)
    s = r.step
    s.observation.extend(rng.normal(size=n * obs_dim).tolist())
    s.reward.extend(rng.normal(size=n).tolist())
    s.terminated.extend((rng.random(n) < 0.3).tolist())
    s.truncated.extend((rng.random(n) < 0.1).tolist())
    s.autoreset.extend((rng.random(n) < 0.2).tolist())
    s.info.outcome.extend(rng.integers(0, 9, n).tolist())
    s.info.flags.extend(rng.integers(0, 8, n).tolist())
    s.info.strides.extend(rng.integers(-5, 100000, n).tolist())  # multi-byte and negative
    s.info.fz_min.extend([np.inf] * n)
    return r


@pytest.mark.parametrize("n", [1, 7, 1024])
def test_decode_matches_protobuf(n):
    rng = np.random.default_rng(n)
    r = _step_response(rng, n, 5)
    d = _wire.decode(pb.Response.DESCRIPTOR, r.SerializeToString())
    assert d["request_id"] == 77 and d["session"] == 2**63 + 5 and d["sequence"] == 12
    s = d["step"]
    assert s["observation"].dtype == np.float64
    assert np.array_equal(s["observation"], np.array(r.step.observation))
    assert np.array_equal(s["reward"], np.array(r.step.reward))
    for name in ("terminated", "truncated", "autoreset"):
        assert s[name].dtype == np.bool_
        assert s[name].tolist() == list(getattr(r.step, name))
    assert s["info"]["outcome"].tolist() == list(r.step.info.outcome)
    assert s["info"]["strides"].dtype == np.int32
    assert s["info"]["strides"].tolist() == list(r.step.info.strides)
    assert s["info"]["flags"].tolist() == list(r.step.info.flags)
    assert np.isinf(s["info"]["fz_min"]).all()
    assert s["info"]["time"].size == 0 and s["final_observation"].size == 0
    assert "final_info" not in s


def test_unpacked_and_split_repeated_fields_are_joined():
    # Two packed chunks of one field, and an unpacked varint element, as a parser must accept.
    obs = pb.ResetResponse(observation=[1.0, 2.0]).SerializeToString() + \
        pb.ResetResponse(observation=[3.0]).SerializeToString()
    assert _wire.decode(pb.ResetResponse.DESCRIPTOR, obs)["observation"].tolist() == [1, 2, 3]
    unpacked = bytes([3 << 3 | 0, 1, 3 << 3 | 0, 0])  # field 3 (reset) as two plain varints
    assert _wire.decode(pb.ResetResponse.DESCRIPTOR, unpacked)["reset"].tolist() == [True, False]


def test_encode_matches_protobuf():
    actions = np.linspace(-1, 1, 33)
    data = _wire.encode(pb.Request.DESCRIPTOR, {
        "request_id": 3, "session": 2**64 - 1, "sequence": 9,
        "step": {"handle": 12, "actions": actions}})
    q = pb.Request.FromString(data)
    assert (q.request_id, q.session, q.sequence, q.step.handle) == (3, 2**64 - 1, 9, 12)
    assert np.array_equal(np.array(q.step.actions), actions)
    reset = _wire.encode(pb.ResetRequest.DESCRIPTOR, {
        "handle": 1, "seeds": np.array([0, 2**64 - 1, 300], dtype=np.uint64),
        "mask": np.array([True, False, True])})
    m = pb.ResetRequest.FromString(reset)
    assert list(m.seeds) == [0, 2**64 - 1, 300] and list(m.mask) == [True, False, True]
    with pytest.raises(KeyError, match="no field 'actionz'"):
        _wire.encode(pb.StepRequest.DESCRIPTOR, {"actionz": actions})


def test_varints_vectorized():
    values = [0, 1, 127, 128, 300, 2**21, 2**35 + 3, 2**63, 2**64 - 1]
    data = b"".join(_wire.varint_bytes(v) for v in values)
    assert _wire.decode_varints(data).tolist() == values
    with pytest.raises(_wire.WireError, match="truncated"):
        _wire.decode_varints(data[:-1])


def test_truncated_messages_are_wire_errors():
    data = _step_response(np.random.default_rng(0), 4, 4).SerializeToString()
    with pytest.raises(_wire.WireError, match="truncated"):
        _wire.decode(pb.Response.DESCRIPTOR, data[:-3])
