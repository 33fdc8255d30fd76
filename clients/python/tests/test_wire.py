"""The request encoder and the envelope splitter against protobuf's own encoder and parser."""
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


def test_split_reads_the_envelope():
    r = _step_response(np.random.default_rng(2), 3, 4)
    parts = dict(_wire.split(r.SerializeToString()))
    assert parts[1] == 77 and parts[2] == 2**63 + 5 and parts[3] == 12
    assert pb.StepResponse.FromString(bytes(parts[13])) == r.step
    with pytest.raises(_wire.WireError, match="truncated"):
        _wire.split(r.SerializeToString()[:-3])
