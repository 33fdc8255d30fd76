"""The one decoder of the wire format (_decode) against protobuf's generated classes.

A Hypothesis suite makes arbitrary valid messages of every reply type (every payload of
Response, and the envelope), serializes them with protobuf, re-encodes them in ways a valid
writer may (fields in any order, unknown fields of every wire type, packed fields split into
chunks or written unpacked) and holds _decode.decode to the generated class's parse of the same
bytes: every field, dtype and bit. Step replies of 1 to 4,096 sub-environments, with multi-byte
varints and empty or absent repeated fields, must also take the fast path.
"""
import json
import pathlib
import struct

import numpy as np
import pytest
from google.protobuf.descriptor import FieldDescriptor as F
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wheelgait import _decode, _layout, _wire
from wheelgait._proto import pb

STEP = pb.StepResponse.DESCRIPTOR
FRAMES = pathlib.Path(__file__).resolve().parent / "data" / "layout_bug_frames.json"
PAYLOADS = [f.message_type for f in pb.Response.DESCRIPTOR.fields if f.message_type is not None]
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

_INT_RANGES = {
    F.TYPE_INT32: (-2**31, 2**31 - 1), F.TYPE_SINT32: (-2**31, 2**31 - 1),
    F.TYPE_SFIXED32: (-2**31, 2**31 - 1), F.TYPE_UINT32: (0, 2**32 - 1),
    F.TYPE_FIXED32: (0, 2**32 - 1), F.TYPE_INT64: (-2**63, 2**63 - 1),
    F.TYPE_SINT64: (-2**63, 2**63 - 1), F.TYPE_SFIXED64: (-2**63, 2**63 - 1),
    F.TYPE_UINT64: (0, 2**64 - 1), F.TYPE_FIXED64: (0, 2**64 - 1),
}
_DTYPES = {
    F.TYPE_DOUBLE: "<f8", F.TYPE_FLOAT: "<f4", F.TYPE_BOOL: "?", F.TYPE_ENUM: "<i4",
    F.TYPE_INT32: "<i4", F.TYPE_SINT32: "<i4", F.TYPE_SFIXED32: "<i4", F.TYPE_UINT32: "<u4",
    F.TYPE_FIXED32: "<u4", F.TYPE_INT64: "<i8", F.TYPE_SINT64: "<i8", F.TYPE_SFIXED64: "<i8",
    F.TYPE_UINT64: "<u8", F.TYPE_FIXED64: "<u8",
}


def _scalar(field):
    """A strategy of one value of `field`, over its whole range (multi-byte varints)."""
    t = field.type
    if t == F.TYPE_DOUBLE:
        return st.floats(allow_nan=True, allow_infinity=True)
    if t == F.TYPE_FLOAT:
        return st.floats(width=32, allow_nan=True, allow_infinity=True)
    if t == F.TYPE_BOOL:
        return st.booleans()
    if t == F.TYPE_ENUM:
        return st.one_of(st.sampled_from([v.number for v in field.enum_type.values]),
                         st.integers(-2**31, 2**31 - 1))  # unknown values are kept (proto3)
    if t == F.TYPE_STRING:
        return st.text(max_size=12)
    if t == F.TYPE_BYTES:
        return st.binary(max_size=40)
    low, high = _INT_RANGES[t]
    small = st.integers(max(low, -3), min(high, 300))  # one and two bytes, as most are
    return st.one_of(small, st.integers(low, high))


@st.composite
def messages(draw, descriptor, depth=0):
    """An arbitrary valid message of `descriptor`: any subset of its fields set, repeated ones
    empty or with a few elements, sub-messages two levels deep."""
    m = descriptor._concrete_class()
    for field in descriptor.fields:
        if not draw(st.booleans()):
            continue
        if field.type == F.TYPE_MESSAGE:
            if depth >= 2:
                continue
            if field.label == F.LABEL_REPEATED:
                for _ in range(draw(st.integers(0, 2))):
                    getattr(m, field.name).add().CopyFrom(
                        draw(messages(field.message_type, depth + 1)))
            else:
                getattr(m, field.name).CopyFrom(draw(messages(field.message_type, depth + 1)))
        elif field.label == F.LABEL_REPEATED:
            getattr(m, field.name).extend(draw(st.lists(_scalar(field), max_size=6)))
        elif field.containing_oneof is None or draw(st.booleans()):
            setattr(m, field.name, draw(_scalar(field)))
    return m


def _fields(data):
    """The top-level fields of a serialized message as (number, their bytes)."""
    out = []
    pos = 0
    while pos < len(data):
        start = pos
        key, pos = _wire.read_varint(data, pos)
        wire = key & 7
        if wire == 0:
            _, pos = _wire.read_varint(data, pos)
        elif wire == 1:
            pos += 8
        elif wire == 5:
            pos += 4
        else:
            length, pos = _wire.read_varint(data, pos)
            pos += length
        out.append((key >> 3, data[start:pos]))
    return out


def _unknown_value(wire, draw):
    """The bytes after the key of an unknown field of wire type `wire`."""
    if wire == 0:
        return _wire.varint_bytes(draw(st.integers(0, 2**64 - 1)))
    if wire in (1, 5):
        return draw(st.binary(min_size=8 if wire == 1 else 4, max_size=8 if wire == 1 else 4))
    body = draw(st.binary(max_size=9))
    return _wire.varint_bytes(len(body)) + body


def _rewrite(data, descriptor, draw):
    """The same message written another valid way: the fields reordered (those of one number
    keep their order: repeated sub-messages), unknown fields among them, packed arrays split in
    two chunks or unpacked."""
    fields = _fields(data)
    rank = {n: draw(st.integers(0, 99)) for n, _ in fields}
    fields = sorted(fields, key=lambda f: rank[f[0]])  # stable: same-number fields in order
    known = {f.number: f for f in descriptor.fields}
    out = []
    for number, raw in fields:
        field = known[number]
        if field.label == F.LABEL_REPEATED and field.type in _DTYPES and draw(st.booleans()):
            values = list(getattr(descriptor._concrete_class.FromString(raw), field.name))
            cut = draw(st.integers(0, len(values)))
            parts = (values[:cut], values[cut:])
            if draw(st.booleans()):  # unpacked: one key per element
                for v in values:
                    one = descriptor._concrete_class()
                    getattr(one, field.name).append(v)
                    packed = one.SerializeToString()
                    out.append(_unpack(packed, field))
            else:
                for part in parts:
                    one = descriptor._concrete_class()
                    getattr(one, field.name).extend(part)
                    out.append(one.SerializeToString())
        else:
            out.append(raw)
        if draw(st.integers(0, 3)) == 0:
            number = draw(st.integers(100, 2**29 - 1))
            wire = draw(st.sampled_from([0, 1, 2, 5]))
            out.append(_wire.varint_bytes(number << 3 | wire) + _unknown_value(wire, draw))
    return b"".join(out)


def _unpack(packed, field):
    """A packed field of one element -> that element unpacked (its own wire type)."""
    if not packed:
        return b""
    key, pos = _wire.read_varint(packed, 0)
    _, pos = _wire.read_varint(packed, pos)
    body = packed[pos:]
    wire = {8: 1, 4: 5}.get(len(body)) if field.type not in (
        F.TYPE_BOOL, F.TYPE_ENUM, F.TYPE_INT32, F.TYPE_INT64, F.TYPE_UINT32, F.TYPE_UINT64,
        F.TYPE_SINT32, F.TYPE_SINT64) else 0
    return _wire.varint_bytes(field.number << 3 | wire) + body


def assert_matches(decoded, message, path="message"):
    """decoded (a dict from _decode) holds exactly `message`: each field by value and dtype,
    present sub-messages and singular fields only (as ListFields), every repeated field."""
    descriptor = message.DESCRIPTOR
    present = {f.name for f, _ in message.ListFields()}
    expected = [f.name for f in sorted(descriptor.fields, key=lambda f: f.number)
                if f.name in present or f.label == F.LABEL_REPEATED]
    assert list(decoded) == expected, path
    for field in descriptor.fields:
        if field.name not in decoded:
            continue
        value, where = decoded[field.name], path + "." + field.name
        reference = getattr(message, field.name)
        if field.type == F.TYPE_MESSAGE:
            if field.label == F.LABEL_REPEATED:
                assert isinstance(value, list) and len(value) == len(reference), where
                for k, (d, m) in enumerate(zip(value, reference)):
                    assert_matches(d, m, "%s[%d]" % (where, k))
            else:
                assert_matches(value, reference, where)
        elif field.label == F.LABEL_REPEATED and field.type in _DTYPES:
            assert isinstance(value, np.ndarray) and value.ndim == 1, where
            assert value.dtype == np.dtype(_DTYPES[field.type]), where
            assert value.flags.writeable, where
            want = np.array(list(reference), dtype=_DTYPES[field.type])
            assert value.tobytes() == want.tobytes(), where  # bit for bit: NaNs, -0.0
        elif field.label == F.LABEL_REPEATED:
            assert value == list(reference), where
        elif field.type in (F.TYPE_DOUBLE, F.TYPE_FLOAT):
            assert struct.pack("<d", value) == struct.pack("<d", reference), where
        else:
            assert type(value) is type(reference) and value == reference, where


@pytest.mark.parametrize("descriptor", PAYLOADS + [pb.Response.DESCRIPTOR],
                         ids=lambda d: d.name)
@SETTINGS
@given(data=st.data())
def test_every_reply_type_decodes_as_protobuf_parses_it(descriptor, data):
    message = data.draw(messages(descriptor))
    canonical = message.SerializeToString()
    assert_matches(_decode.decode(descriptor, canonical), message)
    rewritten = _rewrite(canonical, descriptor, data.draw)
    reparsed = descriptor._concrete_class.FromString(rewritten)
    known = descriptor._concrete_class()
    known.CopyFrom(reparsed)
    known.DiscardUnknownFields()
    assert known.SerializeToString() == canonical  # the rewrite is the same message
    assert_matches(_decode.decode(descriptor, rewritten), reparsed)
    assert_matches(_decode.decode(descriptor, memoryview(bytearray(rewritten)), copy=False),
                   reparsed)


def _step_reply(rng, n, obs_dim, absent, multi_byte, same_step):
    """A StepResponse of n sub-environments as the server writes it, some repeated fields
    absent, varints of one byte or (multi_byte) of up to five."""
    s = pb.StepResponse()
    high = 2**32 if multi_byte else 128
    arrays = {
        "observation": rng.normal(size=n * obs_dim).tolist(),
        "reward": rng.normal(size=n).tolist(),
        "terminated": (rng.random(n) < 0.3).tolist(), "truncated": (rng.random(n) < 0.1).tolist(),
        "autoreset": (rng.random(n) < 0.2).tolist(),
        "ticks": rng.integers(0, high, n).tolist(),
    }
    if same_step:
        arrays["final_observation"] = rng.normal(size=n * obs_dim).tolist()
    for name, values in arrays.items():
        if name not in absent:
            getattr(s, name).extend(values)
    infos = [s.info] + ([s.final_info] if same_step else [])
    for info in infos:
        info.outcome.extend(rng.integers(0, 9, n).tolist())
        info.flags.extend(rng.integers(0, 16, n).tolist())
        columns = {"strides": rng.integers(0, high // 2, n), "episode_length":
                   rng.integers(0, high, n), "episode_return": rng.normal(size=n),
                   "episode_time": rng.random(n), "post_impact": rng.normal(size=4 * n),
                   "episode_parameters": rng.random(5 * n), "fz_min": rng.normal(size=n)}
        for name, values in columns.items():
            if name not in absent:
                getattr(info, name).extend(values.tolist())
    return s


@SETTINGS
@given(n=st.integers(1, 4096), obs_dim=st.sampled_from([4, 7]), seed=st.integers(0, 2**32),
       absent=st.sets(st.sampled_from(["reward", "ticks", "strides", "episode_parameters",
                                       "episode_length", "autoreset", "fz_min"])),
       multi_byte=st.booleans(), same_step=st.booleans())
def test_step_replies_of_1_to_4096_envs_take_the_fast_path(n, obs_dim, seed, absent,
                                                           multi_byte, same_step):
    message = _step_reply(np.random.default_rng(seed), n, obs_dim, absent, multi_byte,
                          same_step)
    data = bytearray(message.SerializeToString())
    fast = _decode.fast(_decode.plan(STEP), memoryview(data), 0, len(data))
    assert fast is not None  # not handed to protobuf
    assert_matches(fast, message)
    if not multi_byte:  # views of the frame, not copies
        assert np.shares_memory(fast["observation"], np.frombuffer(data, np.uint8))


def test_the_fast_path_hands_on_what_it_does_not_read():
    """Singular scalars, strings, split or unpacked arrays go to protobuf, with its result."""
    plan = _decode.plan(STEP)
    two = pb.StepResponse(reward=[1.0]).SerializeToString() * 2
    assert _decode.fast(plan, memoryview(bytearray(two)), 0, len(two)) is None
    assert _decode.decode(STEP, two)["reward"].tolist() == [1.0, 1.0]
    unpacked = bytes([3 << 3 | 0, 1, 3 << 3 | 0, 0])
    assert _decode.decode(STEP, unpacked)["terminated"].tolist() == [True, False]
    non_canonical = bytes([3 << 3 | 2, 3, 0, 2, 1])  # a bool 2 is True, stored as 1
    out = _decode.decode(STEP, non_canonical)
    assert out["terminated"].tolist() == [False, True, True]
    assert out["terminated"].view(np.uint8).tolist() == [0, 1, 1]
    status = _decode.decode(pb.Status.DESCRIPTOR, pb.Status(code=3, message="bad")
                            .SerializeToString())
    assert status == {"code": 3, "message": "bad"}


def test_malformed_replies_are_wire_errors():
    data = _step_reply(np.random.default_rng(0), 4, 4, (), True, False).SerializeToString()
    for cut in (len(data) - 3, 1, 2, 40):
        with pytest.raises(_decode.WireError, match="StepResponse"):
            _decode.decode(STEP, data[:cut])
    odd = bytes([2 << 3 | 2, 7]) + bytes(7)  # 7 bytes of doubles
    with pytest.raises(_decode.WireError):
        _decode.decode(STEP, odd)


def test_copies_and_views():
    data = _step_reply(np.random.default_rng(1), 8, 4, (), False, False).SerializeToString()
    buffer = bytearray(data)
    view = _decode.decode(STEP, memoryview(buffer), copy=False)
    assert np.shares_memory(view["observation"], np.frombuffer(buffer, np.uint8))
    copied = _decode.decode(STEP, memoryview(buffer))
    assert not np.shares_memory(copied["observation"], np.frombuffer(buffer, np.uint8))
    read_only = _decode.decode(STEP, data, copy=False)  # bytes: copied whatever copy says
    assert read_only["reward"].flags.writeable


# ---- the captured frames of issue 20 --------------------------------------------------------

def _captured():
    frames = json.loads(FRAMES.read_text())
    return bytes.fromhex(frames["first"]), bytes.fromhex(frames["failing"])


def test_captured_frames_keep_multi_byte_strides():
    """Two 1,400-byte step replies of StepDecoder(8, 4, False) with info.strides =
    [128, 128, 128, 0, 128, 0, 128, 128]: the second, of the first one's size, lost its strides
    when decoded at the first one's remembered layout (KeyError: 'strides' in learn_stride.py)."""
    first, failing = _captured()
    assert len(first) == len(failing) == 1400
    decoder = _layout.StepDecoder(8, 4, False)
    for frame in (first, failing):
        expected = list(pb.StepResponse.FromString(frame).info.strides)
        assert expected == [128, 128, 128, 0, 128, 0, 128, 128]
        reply = decoder.decode(memoryview(bytearray(frame)), lambda info: None)
        assert reply["info"]["strides"].tolist() == expected


def test_captured_frames_at_a_layout_equal_the_general_way():
    first, failing = _captured()
    decoder = _layout.StepDecoder(8, 4, False)
    decoder.decode(memoryview(bytearray(first)), lambda info: None)
    layout = decoder.layouts.get(len(first))
    general = decoder.general(memoryview(bytearray(failing)), lambda info: None)
    if layout is not None:  # a layout of multi-byte varints must not be made, or must hold
        at_layout = layout.decode(memoryview(bytearray(failing)), lambda info: None)
        assert at_layout is None or sorted(at_layout["info"]) == sorted(general["info"])
    assert_matches(_decode.decode(STEP, failing), pb.StepResponse.FromString(failing))
