"""Protocol Buffers wire format: the envelope of a reply split into its fields, and the
encoder of the requests (the hot step request is written by hand in _batch). Replies' payloads
are read by _decode, the one decoder.
"""
import numpy as np
from google.protobuf.descriptor import FieldDescriptor as F

from ._decode import FIXED as _FIXED
from ._decode import VARINTS, WireError  # noqa: F401 (WireError re-exported)

_VARINT, _I64, _LEN, _I32 = 0, 1, 2, 5
_ZIGZAG = (F.TYPE_SINT32, F.TYPE_SINT64)
_VARINTS = set(VARINTS) | set(_ZIGZAG)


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
