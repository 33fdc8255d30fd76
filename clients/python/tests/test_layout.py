"""Step replies decoded at remembered offsets (_layout) against the general way, on real server
replies: stride and tick mode, batches of 1 to 1024, info detail full and events, the three
autoreset modes, terminations, truncations, randomized parameters and multi-byte varints.

Every step payload a vector env receives is recorded; offline each is decoded by
_decode.decode + _replies.finish_step (the reference), by StepDecoder.general and by the layout
made of the first reply of its size, and the three must agree bit for bit (key order, dtypes,
shapes, strides, writability, bytes). The steps themselves (obs, rewards, terminations,
truncations, infos) must also be those of a run whose layouts are all refused."""
import numpy as np
import pytest

import wheelgait
from wheelgait import _decode, _layout, _replies
from wheelgait._proto import pb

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


WALK, FAIL = 1.12842, 0.9  # stride T_set: Table II walks; 0.9 lifts the stance tip off at once
RANDOM = {"randomization": {"phi": (0.04, 0.06), "a": (0.49, 0.51)},
          "start_noise": {"dtheta": 0.05}}

# name: (num_envs, action mode, autoreset, info detail, config, steps, ticks)
SCENARIOS = {
    "stride-next-full": (5, "stride", "next_step", "full", dict(RANDOM, max_strides=3), 12, 1),
    "stride-same-events": (5, "stride", "same_step", "events", dict(RANDOM, max_strides=3), 12,
                           1),
    "stride-disabled-1": (1, "stride", "disabled", "full", {}, 4, 1),
    # episodes of 136 ticks: episode_length 136 takes two bytes on the truncating step
    "tick-next-130": (130, "tick", "next_step", "full", {"max_seconds": 1.355}, 140, 1),
    "tick-same-1-multi": (1, "tick", "same_step", "full", dict(RANDOM, max_seconds=0.2), 12, 3),
    "tick-next-1024": (1024, "tick", "next_step", "events", {}, 3, 1),
}


def _actions(mode, n, step, rng):
    """Stride mode: the last sub-environment walks (truncated after max_strides), the others
    fail now and then; tick mode: random residual torques."""
    if mode == "stride":
        i = np.arange(n)[:, None]
        return np.where((i < n - 1) & ((i + step) % 3 == 0), FAIL, WALK)
    return rng.uniform(-0.5, 0.5, (n, 1))


def _run(endpoint, scenario, record=None):
    n, mode, autoreset, detail, config, steps, ticks = SCENARIOS[scenario]
    rng = np.random.default_rng(7)
    out = []
    with wheelgait.WheelGaitVectorEnv(n, endpoint, mode, autoreset, info_detail=detail,
                                      config=config, ticks=ticks) as envs:
        batch = envs._batches[0]
        if record is not None:
            decode = batch._steps.decode

            def recorder(view, keep_parameters):
                record.append(bytes(view))
                return decode(view, keep_parameters)

            batch._steps.decode = recorder
        out.append(envs.reset(seed=11))
        for step in range(steps):
            out.append(envs.step(_actions(mode, n, step, rng)))
        return out, batch._steps


def _keep(info):
    """A stand-in for Batch._keep_parameters: the same for every path, so that each path is
    seen to call it before the same-step final info is copied."""
    info.setdefault("parameters", "kept")


def _reference_info(info, n):
    """_replies.decode_info as it was, with np.unpackbits and fancy indexing."""
    out = {}
    for name, values in info.items():
        if name == "outcome":
            values = np.asarray(values, dtype=np.int64)
            out["outcome"] = _replies._OUTCOMES[values]
        elif name == "flags":
            bits = np.unpackbits(values.astype(np.uint8)[:, None], axis=1, bitorder="little")
            bits = bits.view(np.bool_)
            for flag, bit in _replies.FLAG_BITS.items():
                out[flag] = bits[:, bit.bit_length() - 1]
        elif len(values) == n:
            out[name] = values
        elif len(values) and len(values) % n == 0:
            out[name] = values.reshape(n, -1)
    parameters = out.pop("episode_parameters", None)
    if parameters is not None and parameters.ndim == 2:
        out["parameters"] = {k: parameters[:, j]
                             for j, k in enumerate(_replies.EPISODE_PARAMETERS)}
    if "episode_return" in out:
        out["episode"] = {short: out.pop(name)
                          for name, short in _replies.EPISODE_STATISTICS.items() if name in out}
    return out


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_layouts_decode_as_the_general_way(endpoint, scenario, monkeypatch):
    n, mode, autoreset, _, _, steps, _ = SCENARIOS[scenario]
    payloads = []
    stepped, decoder = _run(endpoint, scenario, payloads)
    assert len(payloads) == steps
    hits = decoder.hits
    with monkeypatch.context() as m:  # the same run, every layout refused
        m.setattr(_layout.Layout, "make", classmethod(lambda cls, *args: None))
        general, refused = _run(endpoint, scenario)
    assert refused.hits == 0 and not refused.layouts
    assert_same(stepped, general, scenario)

    obs_dim = stepped[0][0].shape[1]
    same_step = autoreset == "same_step"
    decoded = [_decode.decode(pb.StepResponse.DESCRIPTOR, p) for p in payloads]
    if mode == "stride" and n > 1:  # what the scenarios are for
        for name in ("terminated", "truncated", "autoreset"):
            assert any(d[name].any() for d in decoded), name
        assert any(len(d["info"]["episode_parameters"]) for d in decoded)
        assert any(not len(d["info"]["episode_parameters"]) for d in decoded) or same_step
    if same_step:
        assert all(len(d["final_observation"]) for d in decoded)
        # This server always sends final_*; one that sends them only when some episode ended
        # takes finish_step's other branch (a copy of the info as final_info):
        stripped = []
        for p in payloads:
            message = pb.StepResponse.FromString(p)
            message.ClearField("final_observation")
            message.ClearField("final_info")
            stripped.append(message.SerializeToString())
        payloads = payloads + stripped
    layouts = {}
    at_layout = 0
    for k, payload in enumerate(payloads):
        decoded = _decode.decode(pb.StepResponse.DESCRIPTOR, payload)
        assert_same(_replies.decode_info(decoded["info"], n),
                    _reference_info(decoded["info"], n), "info %d" % k)
        reference = _replies.finish_step(decoded, n, obs_dim, same_step, _keep)
        assert_same(reference, decoder.general(memoryview(bytearray(payload)), _keep))
        size = len(payload)
        if size not in layouts:
            layouts[size] = _layout.Layout.make(memoryview(bytearray(payload)), n, obs_dim,
                                                same_step)
        if layouts[size] is not None:
            reply = layouts[size].decode(memoryview(bytearray(payload)), _keep)
            if reply is not None:
                at_layout += 1
                assert_same(reference, reply, "step %d at a layout" % k)
    # Most replies of a run have a layout seen before (all but each layout's first).
    assert at_layout >= len(payloads) - len(layouts) - 2
    assert hits >= steps - len(decoder.layouts) - len(decoder.rejected) - 2
    if scenario == "tick-next-130":  # the truncating step's two-byte episode lengths
        multi = [p for p in payloads if layouts[len(p)] is None]
        assert multi, "no reply with multi-byte varints"
        lengths = _decode.decode(pb.StepResponse.DESCRIPTOR, multi[0])["info"]["episode_length"]
        assert lengths.max() > 127
    if same_step and mode == "stride":
        assert any("final_obs" in r[4] for r in stepped[1:])


def test_a_layout_refuses_what_does_not_fit(endpoint):
    payloads = []
    _run(endpoint, "stride-next-full", payloads)
    payload = bytearray(payloads[-1])
    layout = _layout.Layout.make(memoryview(payload), 5, 4, False)  # stride mode: 4 observations
    assert layout is not None and layout.decode(memoryview(payload), _keep) is not None
    start, end, allowed = layout.checks[0]  # a bool array: terminated
    payload[start] = 2  # a non-canonical bool: converted by the general way, not viewed
    assert layout.decode(memoryview(payload), _keep) is None
    payload[start] = 0x81  # a two-byte varint
    assert layout.decode(memoryview(payload), _keep) is None
    payload[start] = 1
    assert layout.decode(memoryview(payload), _keep) is not None
    payload[layout.positions[3]] ^= 0x40  # a header byte
    assert layout.decode(memoryview(payload), _keep) is None
    assert layout.decode(memoryview(payload[:-1]), _keep) is None
