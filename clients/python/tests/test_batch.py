"""Batch: decoding the Info columns, and the resume bookkeeping against a restarted server."""
import numpy as np
import pytest

import wheelgait
from wheelgait import _batch, _common, _replies


def test_outcome_names_follow_the_enum():
    names = _replies.outcome_names(np.array([1, 3, 8, 0]))
    assert names.tolist() == ["impact", "lift_off", "numerical_error", "none"]
    with pytest.raises(ValueError, match="unknown Outcome value 99"):
        _replies.outcome_names([1, 99])


def test_decode_info_flags_and_columns():
    info = {"outcome": np.array([1, 4], dtype=np.int32), "flags": np.array([1, 14], np.uint32),
            "strides": np.array([3, 0], np.int32), "time": np.array([0.5, 0.25]),
            "fz_min": np.zeros(0), "post_impact": np.arange(8.0),
            "episode_parameters": np.arange(10.0), "episode_return": np.array([0.0, 1.5]),
            "episode_length": np.array([0, 7], np.uint32), "episode_time": np.array([0, 2.5])}
    out = _replies.decode_info(info, 2)
    assert out["outcome"].tolist() == ["impact", "fall"]
    assert out["stride_ended"].tolist() == [True, False]
    assert out["early_contact"].tolist() == [False, True]
    assert out["out_of_bounds"].tolist() == [False, True]
    assert out["reset"].tolist() == [False, True]
    assert out["time"].tolist() == [0.5, 0.25] and "fz_min" not in out  # events-only detail
    assert out["post_impact"].shape == (2, 4) and out["post_impact"][1].tolist() == [4, 5, 6, 7]
    assert out["parameters"]["phi"].tolist() == [0.0, 5.0]
    assert out["parameters"]["b"].tolist() == [4.0, 9.0]
    assert out["episode"]["r"].tolist() == [0.0, 1.5] and out["episode"]["l"].tolist() == [0, 7]
    assert "episode_return" not in out and "episode_parameters" not in out


def test_checkpoints_and_replay(servers):
    server = servers()
    _, request = _common.create_request(2, "tick", "next_step", None, {}, "full")
    batch = _batch.Batch(server.endpoint, request, {"timeout": 2.0}, resume=True,
                         checkpoint_interval=3)
    batch.begin_reset(seeds=[1, 2])
    batch.finish_reset()
    for _ in range(4):
        batch.begin_step(np.full((2, 1), 0.5))
        last = batch.finish_step()
    assert batch._checkpoint is not None and len(batch._log) == 2  # 5 calls: 3 + 2
    server.restart()
    batch.begin_step(np.full((2, 1), 0.5))
    resumed = batch.finish_step()
    assert batch.resumes == 1
    assert np.all(resumed["info"]["time"] == pytest.approx(last["info"]["time"] + 0.01))
    batch.close()
    batch.close()


def test_replay_sends_the_actions_that_were_sent(servers):
    """A caller that reuses its action buffer in place: after a restart the replayed steps
    must be the ones sent, so the resumed state is bit for bit the one without a restart."""
    server = servers()
    _, request = _common.create_request(2, "tick", "next_step", None, {}, "full")
    last = []
    for restart in (False, True):
        batch = _batch.Batch(server.endpoint, request, {"timeout": 2.0}, resume=True,
                             checkpoint_interval=100)
        batch.begin_reset(seeds=[3, 4])
        batch.finish_reset()
        actions = np.zeros((2, 1))
        for k in range(5):
            actions[:] = 0.3 * (k % 2) - 0.1
            batch.begin_step(actions)
            batch.finish_step()
        if restart:
            server.restart()
        actions[:] = 0.0
        batch.begin_step(actions)
        last.append(batch.finish_step()["observation"])
        assert batch.resumes == int(restart)
        batch.close()
    assert np.array_equal(last[0], last[1])


def test_close_does_not_wait_for_a_dead_server(servers):
    server = servers()
    _, request = _common.create_request(1, "stride", "next_step", None, {}, "full")
    batch = _batch.Batch(server.endpoint, request, {"timeout": 0.5})
    server.kill()
    with pytest.raises(wheelgait.ServerUnavailable):
        batch.begin_step(np.full((1, 1), 1.1))
        batch.finish_step()
    batch.close()  # the broken batch frees its socket without another wait
    assert batch.client is None
