"""Protocol Buffers wire format, decoded and encoded with numpy for the large, hot messages.

The generated protobuf classes turn a packed repeated double of N entries into N Python floats;
at batch 1024 that costs milliseconds a step. Here a message is walked field by field (a Python
loop over fields, never over elements) and each packed array becomes one numpy array straight
from the bytes. Field numbers and types come from the generated descriptors, so the code follows
the .proto. Unknown fields are skipped, as protobuf does.
"""
import numpy as np
from google.protobuf.descriptor import FieldDescriptor as F

_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5

# Fixed-width scalar types: numpy dtype (little endian, as on the wire).
_FIXED = {
    F.TYPE_DOUBLE: np.dtype("<f8"), F.TYPE_FLOAT: np.dtype("<f4"),
    F.TYPE_FIXED64: np.dtype("<u8"), F.TYPE_SFIXED64: np.dtype("<i8"),
    F.TYPE_FIXED32: np.dtype("<u4"), F.TYPE_SFIXED32: np.dtype("<i4"),
}
# Varint types: numpy dtype of the decoded values.
_VARINTS = {
    F.TYPE_BOOL: np.dtype(bool), F.TYPE_ENUM: np.dtype(np.int32),
    F.TYPE_INT32: np.dtype(np.int32), F.TYPE_INT64: np.dtype(np.int64),
    F.TYPE_UINT32: np.dtype(np.uint32), F.TYPE_UINT64: np.dtype(np.uint64),
    F.TYPE_SINT32: np.dtype(np.int32), F.TYPE_SINT64: np.dtype(np.int64),
}
_ZIGZAG = (F.TYPE_SINT32, F.TYPE_SINT64)


class WireError(ValueError):
    """The bytes are not a valid encoding of the expected message."""


def read_varint(buf, pos):
    """One varint at buf[pos]: (value, next position)."""
    result = shift = 0
    while True:
        if pos >= len(buf):
            raise WireError("truncated varint")
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if byte < 0x80:
            return result, pos
        shift += 7
        if shift >= 70:
            raise WireError("varint longer than 10 bytes")


def decode_varints(data):
    """Every varint packed in `data` (bytes or a uint8 array) as a uint64 array, vectorized."""
    b = np.frombuffer(data, dtype=np.uint8)
    if b.size == 0:
        return np.zeros(0, dtype=np.uint64)
    ends = b < 0x80
    if not ends[-1]:
        raise WireError("truncated packed varints")
    start = np.empty(b.size, dtype=bool)
    start[0] = True
    start[1:] = ends[:-1]
    index = np.arange(b.size)
    shift = (index - np.maximum.accumulate(np.where(start, index, 0))) * 7
    if shift.max() > 63:
        raise WireError("varint longer than 10 bytes")
    total = np.cumsum((b & 0x7F).astype(np.uint64) << shift.astype(np.uint64))
    last = np.flatnonzero(ends)
    out = total[last]
    out[1:] -= total[last[:-1]]
    return out


def _small_varints(data, field):
    """Packed varints that are all one byte (bools, enums, flags, small counters: the usual
    case) decoded in one or two numpy operations; None when some value needs more bytes."""
    b = np.frombuffer(data, dtype=np.uint8)
    if b.size == 0:
        return np.zeros(0, dtype=field.varint)
    if b.max() >= 0x80:
        return None
    if field.type in _ZIGZAG:
        return None
    if field.type == F.TYPE_BOOL:
        return b.view(np.bool_) if b.max() <= 1 else b.astype(np.bool_)
    return b.astype(field.varint)


def _typed_varints(raw, field_type):
    if field_type in _ZIGZAG:
        signed = (raw >> np.uint64(1)).astype(np.int64) ^ -(raw & np.uint64(1)).astype(np.int64)
        return signed.astype(_VARINTS[field_type])
    if field_type in (F.TYPE_INT32, F.TYPE_INT64, F.TYPE_ENUM):
        return raw.view(np.int64).astype(_VARINTS[field_type])
    return raw.astype(_VARINTS[field_type])


class _Field:
    """What decode needs of one field, read once from its descriptor."""

    __slots__ = ("name", "type", "repeated", "message", "fixed", "varint", "text")

    def __init__(self, field):
        self.name = field.name
        self.type = field.type
        self.repeated = field.label == F.LABEL_REPEATED
        self.message = _plan(field.message_type) if field.type == F.TYPE_MESSAGE else None
        self.fixed = _FIXED.get(field.type)
        self.varint = _VARINTS.get(field.type)
        self.text = field.type in (F.TYPE_BYTES, F.TYPE_STRING)

    def empty(self):
        if self.fixed is not None:
            return np.zeros(0, dtype=self.fixed)
        if self.varint is not None:
            return np.zeros(0, dtype=self.varint)
        return []


class _Plan:
    __slots__ = ("by_number", "repeated")

    def __init__(self, descriptor):
        self.by_number = {}
        _PLANS[descriptor.full_name] = self  # before the fields: messages may recurse
        for field in descriptor.fields:
            self.by_number[field.number] = _Field(field)
        self.repeated = [f for f in self.by_number.values() if f.repeated]


_PLANS = {}


def _plan(descriptor):
    plan = _PLANS.get(descriptor.full_name)
    return plan if plan is not None else _Plan(descriptor)


def decode(descriptor, data):
    """Decodes `data` as the message `descriptor` into a dict by field name.

    Repeated scalars become numpy arrays (empty when absent), repeated strings/bytes lists,
    sub-messages dicts (present ones only), singular scalars Python values (absent: omitted).
    The bytes are copied once into a private buffer of which the arrays are writable views
    (fixed-width arrays may be unaligned: numpy handles that; copy one to align it).
    """
    if not isinstance(data, bytearray):
        data = bytearray(data)
    return _decode(_plan(descriptor), data)


def _decode(plan, data):
    view = memoryview(data)
    fields = plan.by_number
    out = {}
    chunks = None
    pos, end = 0, len(view)
    while pos < end:
        key = view[pos]
        if key < 0x80:
            pos += 1
        else:
            key, pos = read_varint(view, pos)
        number, wire = key >> 3, key & 7
        field = fields.get(number)
        if wire == _LEN:
            if pos >= end:
                raise WireError("truncated field %d (no length)" % number)
            length = view[pos]
            if length < 0x80:
                pos += 1
            else:
                length, pos = read_varint(view, pos)
            if pos + length > end:
                raise WireError("truncated field %d (%d bytes past the end)" %
                                (number, pos + length - end))
            raw = view[pos:pos + length]
            pos += length
            if field is None:
                continue
            if field.message is not None:
                if field.repeated:
                    out.setdefault(field.name, []).append(_decode(field.message, raw))
                else:
                    out[field.name] = _decode(field.message, raw)
            elif field.text:
                value = bytes(raw) if field.type == F.TYPE_BYTES else str(raw, "utf-8")
                if field.repeated:
                    out.setdefault(field.name, []).append(value)
                else:
                    out[field.name] = value
            else:  # a packed repeated scalar
                if chunks is None:
                    chunks = {}
                chunks.setdefault(number, []).append(("b", raw))
        elif wire == _VARINT:
            value, pos = read_varint(view, pos)
            if field is None:
                continue
            if field.repeated:
                if chunks is None:
                    chunks = {}
                chunks.setdefault(number, []).append(("v", value))
            else:
                out[field.name] = _scalar_varint(value, field.type)
        elif wire == _I64 or wire == _I32:
            width = 8 if wire == _I64 else 4
            if pos + width > end:
                raise WireError("truncated fixed-width field %d" % number)
            raw = view[pos:pos + width]
            pos += width
            if field is None:
                continue
            if field.repeated:
                if chunks is None:
                    chunks = {}
                chunks.setdefault(number, []).append(("b", raw))
            else:
                out[field.name] = np.frombuffer(raw, dtype=field.fixed)[0].item()
        else:
            raise WireError("unsupported wire type %d of field %d" % (wire, number))
    if chunks:
        for number, parts in chunks.items():
            field = fields[number]
            out[field.name] = _join(field, parts)
    for field in plan.repeated:
        if field.name not in out:
            out[field.name] = field.empty()
    return out


def _scalar_varint(value, field_type):
    if field_type == F.TYPE_BOOL:
        return bool(value)
    if field_type in _ZIGZAG:
        return (value >> 1) ^ -(value & 1)
    if field_type in (F.TYPE_INT32, F.TYPE_INT64, F.TYPE_ENUM) and value >= 1 << 63:
        return value - (1 << 64)
    return value


def _join(field, parts):
    if field.fixed is not None:
        if len(parts) == 1:  # a view of the (writable, private) message copy
            return np.frombuffer(parts[0][1], dtype=field.fixed)
        return np.frombuffer(bytearray(b"".join(bytes(p[1]) for p in parts)), dtype=field.fixed)
    if field.varint is None:
        raise WireError("field %s cannot be packed" % field.name)
    if len(parts) == 1 and parts[0][0] == "b":
        small = _small_varints(parts[0][1], field)
        if small is not None:
            return small
    arrays = []
    for kind, value in parts:
        if kind == "b":
            arrays.append(decode_varints(value))
        else:
            arrays.append(np.array([value], dtype=np.uint64))
    raw = arrays[0] if len(arrays) == 1 else np.concatenate(arrays)
    return _typed_varints(raw, field.type)


_ONE_BYTE = [bytes((v,)) for v in range(0x80)]


def varint_bytes(value):
    """The varint of `value` (taken mod 2^64, so negatives are ten bytes, as protobuf's)."""
    if 0 <= value < 0x80:
        return _ONE_BYTE[value]
    if 0 < value < 0x4000:
        return bytes((value & 0x7F | 0x80, value >> 7))
    out = bytearray()
    value &= (1 << 64) - 1
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def encode(descriptor, values):
    """Encodes a dict by field name as the message `descriptor`.

    Supported: singular varint, fixed-width, string/bytes and (dict or bytes) sub-message fields;
    repeated fixed-width fields from numpy arrays or sequences (packed); repeated varints from
    sequences of ints/bools (packed). Fields are written in field-number order.
    """
    parts = []
    for name, value in values.items():
        field = descriptor.fields_by_name.get(name)
        if field is None:
            raise KeyError("%s has no field %r" % (descriptor.full_name, name))
        parts.append((field.number, field, value))
    parts.sort(key=lambda p: p[0])
    out = []
    for number, field, value in parts:
        if field.label == F.LABEL_REPEATED:
            if field.type in _FIXED:
                payload = np.ascontiguousarray(value, dtype=_FIXED[field.type]).tobytes()
            elif field.type in _VARINTS:
                payload = b"".join(varint_bytes(int(v)) for v in value)
            else:
                raise TypeError("repeated %s is not supported by encode" % name)
            if payload:
                out.append(varint_bytes(number << 3 | _LEN) + varint_bytes(len(payload)) +
                           payload)
        elif field.type in _FIXED:
            out.append(varint_bytes(number << 3 | (_I64 if _FIXED[field.type].itemsize == 8
                                                     else _I32)))
            out.append(np.array([value], dtype=_FIXED[field.type]).tobytes())
        elif field.type in _VARINTS:
            if field.type in _ZIGZAG:
                value = (value << 1) ^ (value >> 63)
            out.append(varint_bytes(number << 3 | _VARINT) + varint_bytes(int(value)))
        elif field.type in (F.TYPE_BYTES, F.TYPE_STRING, F.TYPE_MESSAGE):
            if field.type == F.TYPE_MESSAGE and isinstance(value, dict):
                value = encode(field.message_type, value)
            elif field.type == F.TYPE_STRING:
                value = value.encode("utf-8")
            out.append(varint_bytes(number << 3 | _LEN) + varint_bytes(len(value)) +
                       bytes(value))
        else:
            raise TypeError("field %s of type %d is not supported by encode" % (name, field.type))
    return b"".join(out)


def split(data):
    """The top-level fields of a message: a list of (field number, value), where a
    length-delimited value is a memoryview of its bytes and any other the integer read.
    (Every reply passes here: keys and varints of up to three bytes are read inline.)"""
    view = memoryview(data)
    pos, end = 0, len(view)
    out = []
    while pos < end:
        key = view[pos]
        if key < 0x80:
            pos += 1
        else:
            key, pos = read_varint(view, pos)
        number, wire = key >> 3, key & 7
        if wire == _VARINT or wire == _LEN:
            if pos + 3 <= end and view[pos] < 0x80:
                value = view[pos]
                pos += 1
            elif pos + 3 <= end and view[pos + 1] < 0x80:
                value = (view[pos] & 0x7F) | view[pos + 1] << 7
                pos += 2
            elif pos + 3 <= end and view[pos + 2] < 0x80:
                value = (view[pos] & 0x7F) | (view[pos + 1] & 0x7F) << 7 | view[pos + 2] << 14
                pos += 3
            else:
                value, pos = read_varint(view, pos)
            if wire == _LEN:
                if pos + value > end:
                    raise WireError("truncated field %d" % number)
                value, pos = view[pos:pos + value], pos + value
        elif wire == _I64 or wire == _I32:
            width = 8 if wire == _I64 else 4
            if pos + width > end:
                raise WireError("truncated fixed-width field %d" % number)
            value = int.from_bytes(view[pos:pos + width], "little")
            pos += width
        else:
            raise WireError("unsupported wire type %d of field %d" % (wire, number))
        out.append((number, value))
    return out
