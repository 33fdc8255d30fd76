"""The fast path of the wire decoder, for the replies a step loop receives.

_wire.decode reads any message field by field with general code (every wire type, a field split
into chunks, unpacked repeated scalars, multi-byte varints). A StepResponse or ResetResponse is
simpler: every field is a packed repeated scalar or a sub-message (Info), each present once, and
nearly every varint (bools, outcomes, flags, small counters) is one byte. So here a message is
first walked for its fields' (offset, length) only, a key and a length varint per field, and
each field then becomes one or two numpy calls on the bytes at its offset: np.frombuffer for a
fixed-width array, and for packed varints bytes.isascii (all < 0x80: one byte each, checked at C
speed) then np.frombuffer and astype. Anything else (another wire type, a field twice, a length
that is not a whole number of elements, a truncated field, a zigzag or multi-byte varint field)
is handed on: a whole message to _wire.decode, a multi-byte varint field to _wire's vectorized
varint decoder. So the result is always what _wire.decode returns (the same dict, keys in the
same order, arrays of the same dtypes bit for bit: tests/test_fastwire.py on made-up messages,
tests/test_layout.py on real server replies), and every error is _wire.decode's.

Zero copy: a writable buffer (such as a ZeroMQ frame received with copy=False) is decoded in
place, the arrays are views of it; read-only bytes are first copied once into a private
bytearray, as _wire.decode does.
"""
import numpy as np
from google.protobuf.descriptor import FieldDescriptor as F

from . import _wire

_LEN = 2
_U8 = np.dtype(np.uint8)
_BOOL = np.dtype(np.bool_)
_BOOL_BYTES = b"\x00\x01"  # bytes.translate(None, _BOOL_BYTES) deletes them


class _Fast:
    """One message type's fields by their length-delimited key (field number << 3 | 2)."""

    __slots__ = ("fields", "repeated")

    def __init__(self, plan):
        _FAST[id(plan)] = self  # before the fields: messages may recurse
        self.fields = {}
        for number, field in plan.by_number.items():
            if field.message is not None:
                kind = "message"
                sub = _fast(field.message)
            elif field.fixed is not None:
                kind, sub = "fixed", None
            elif field.varint is not None and field.type not in _wire._ZIGZAG:
                kind, sub = ("bool" if field.type == F.TYPE_BOOL else "varint"), None
            else:
                kind, sub = None, None  # strings, bytes, zigzag varints: _wire.decode
            self.fields[number << 3 | _LEN] = (field, kind, sub)
        self.repeated = plan.repeated


_FAST = {}


def _fast(plan):
    fast = _FAST.get(id(plan))
    return fast if fast is not None else _Fast(plan)


def decode(descriptor, data, copy=True):
    """_wire.decode(descriptor, data), faster for messages of packed arrays and sub-messages.

    copy=False: decode a writable buffer in place (the arrays are views of it); read-only
    data is copied whatever copy says.
    """
    view = memoryview(data)
    if copy or view.readonly:
        data = bytearray(view)
        view = memoryview(data)
    plan = _wire._plan(descriptor)
    out = _decode(_fast(plan), view, 0, len(view))
    return out if out is not None else _wire._decode(plan, view)


def _walk(view, pos, end):
    """{key: (offset, length)} of the length-delimited fields in view[pos:end], in wire order;
    None if some field has another wire type, appears twice or runs past the end."""
    spans = {}
    while pos < end:
        key = view[pos]
        pos += 1
        if key >= 0x80:  # field numbers 16 to 2047: two-byte keys
            if pos >= end:
                return None
            high = view[pos]
            pos += 1
            if high >= 0x80:
                return None
            key = (key & 0x7F) | high << 7
        if key & 7 != _LEN or key in spans or pos >= end:
            return None
        length = view[pos]
        pos += 1
        if length >= 0x80:
            length &= 0x7F
            shift = 7
            while True:
                if pos >= end or shift > 28:
                    return None
                byte = view[pos]
                pos += 1
                length |= (byte & 0x7F) << shift
                if byte < 0x80:
                    break
                shift += 7
        spans[key] = (pos, length)
        pos += length
    return spans if pos == end else None


def _decode(fast, view, pos, end):
    """The dict _wire._decode makes of view[pos:end], or None to let it do so: sub-messages in
    wire order as they come, then the packed arrays in wire order, then the absent repeated
    fields empty, in declaration order."""
    spans = _walk(view, pos, end)
    if spans is None:
        return None
    out = {}
    packed = []
    fields = fast.fields
    for key, span in spans.items():
        known = fields.get(key)
        if known is None:
            continue  # an unknown field, skipped as protobuf does
        field, kind, sub = known
        if kind == "message":
            value = _decode(sub, view, span[0], span[0] + span[1])
            if value is None:
                return None
            out[field.name] = [value] if field.repeated else value
        elif kind is None:
            return None
        else:
            packed.append((field, kind, span))
    for field, kind, (start, length) in packed:
        if length == 0:
            return None
        if kind == "fixed":
            size = field.fixed.itemsize
            if length % size:
                return None
            out[field.name] = np.frombuffer(view, field.fixed, length // size, start)
            continue
        chunk = view[start:start + length]
        raw = chunk.tobytes()
        if not raw.isascii():  # some value takes more than one byte
            out[field.name] = _wire._typed_varints(_wire.decode_varints(chunk), field.type)
        elif kind == "bool":
            u8 = np.frombuffer(view, _U8, length, start)
            # bytes 0 and 1 are bools as they are; others (non-canonical) are True
            out[field.name] = u8.view(_BOOL) if not raw.translate(None, _BOOL_BYTES) else \
                u8.astype(_BOOL)
        else:
            out[field.name] = np.frombuffer(view, _U8, length, start).astype(field.varint)
    for field in fast.repeated:
        if field.name not in out:
            out[field.name] = field.empty()
    return out
