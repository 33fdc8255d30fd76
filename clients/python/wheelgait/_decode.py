"""The decoder of the wire format: a reply's bytes -> a dict of numpy arrays, by field name.

The one way to read a message here. A fast path reads what the big replies are made of, and
protobuf's own parser (the generated class's FromString) reads everything else:

* Fast path: every field of the message (and of its sub-messages) is length-delimited and
  appears once, as the server writes step, reset, sweep and state replies. The message is walked
  for its fields' (offset, length) only, and each field becomes one or two numpy calls on the
  bytes at its offset: np.frombuffer for a packed fixed-width array, bytes.isascii (all values
  < 0x80: one byte each, checked at C speed) then np.frombuffer and astype for packed varints,
  and for packed varints of several bytes (strides >= 128, long episodes' lengths, negative
  ints) a vectorized numpy varint decoder. Protobuf's parser would make N Python objects of an
  N-element array, milliseconds a step at batch 1024 (bench/throughput.py).
* Anything else (a singular scalar or string, a field split into chunks or not packed, a zigzag
  varint, a malformed message) is parsed by protobuf and converted to the same dict. Malformed
  bytes raise WireError (a ValueError) with protobuf's message.

The dict: the fields in field-number order; present sub-messages as dicts (repeated ones as
lists of dicts), every repeated scalar field as a numpy array (empty when absent; bool, int32,
int64, uint32, uint64 or float64 as in the .proto), repeated strings/bytes as lists, present
singular scalars as Python values (proto3: a default value is absent). Unknown fields are
skipped. tests/test_decode.py holds the two ways to the generated classes on arbitrary valid
messages (Hypothesis).

Zero copy: a writable buffer (such as a ZeroMQ frame received with copy=False) is decoded in
place, the fast path's arrays are views of it; read-only bytes are first copied once into a
private bytearray, so the arrays are always writable.
"""
import numpy as np
from google.protobuf.descriptor import FieldDescriptor as F
from google.protobuf.message import DecodeError

_LEN = 2
_U8 = np.dtype(np.uint8)
_BOOL = np.dtype(np.bool_)
_BOOL_BYTES = b"\x00\x01"  # bytes.translate(None, _BOOL_BYTES) deletes them

# Fixed-width scalar types: numpy dtype (little endian, as on the wire).
FIXED = {
    F.TYPE_DOUBLE: np.dtype("<f8"), F.TYPE_FLOAT: np.dtype("<f4"),
    F.TYPE_FIXED64: np.dtype("<u8"), F.TYPE_SFIXED64: np.dtype("<i8"),
    F.TYPE_FIXED32: np.dtype("<u4"), F.TYPE_SFIXED32: np.dtype("<i4"),
}
# Varint types: numpy dtype of the decoded values (zigzag ones are left to protobuf).
VARINTS = {
    F.TYPE_BOOL: np.dtype(bool), F.TYPE_ENUM: np.dtype(np.int32),
    F.TYPE_INT32: np.dtype(np.int32), F.TYPE_INT64: np.dtype(np.int64),
    F.TYPE_UINT32: np.dtype(np.uint32), F.TYPE_UINT64: np.dtype(np.uint64),
}
_SIGNED = (F.TYPE_INT32, F.TYPE_INT64, F.TYPE_ENUM)


class WireError(ValueError):
    """The bytes are not a valid encoding of the expected message."""


class _Field:
    """What decoding needs of one field, read once from its descriptor."""

    __slots__ = ("name", "number", "key", "type", "repeated", "message", "fixed", "varint",
                 "text", "kind")

    def __init__(self, field):
        self.name = field.name
        self.number = field.number
        self.key = field.number << 3 | _LEN
        self.type = field.type
        self.repeated = field.label == F.LABEL_REPEATED
        self.message = plan(field.message_type) if field.type == F.TYPE_MESSAGE else None
        self.fixed = FIXED.get(field.type)
        self.varint = VARINTS.get(field.type)
        self.text = field.type in (F.TYPE_BYTES, F.TYPE_STRING)
        if self.message is not None:
            self.kind = "message"
        elif self.repeated and self.fixed is not None:
            self.kind = "fixed"
        elif self.repeated and self.varint is not None:
            self.kind = "bool" if field.type == F.TYPE_BOOL else "varint"
        else:
            self.kind = None  # strings, bytes, zigzag varints, singular scalars: protobuf

    def empty(self):
        if self.fixed is not None:
            return np.zeros(0, dtype=self.fixed)
        if self.varint is not None:
            return np.zeros(0, dtype=self.varint)
        if self.type in (F.TYPE_SINT32, F.TYPE_SFIXED32):
            return np.zeros(0, dtype=np.int32)
        if self.type == F.TYPE_SINT64:
            return np.zeros(0, dtype=np.int64)
        return []


class Plan:
    """One message type: its fields in field-number order, by number and by key."""

    __slots__ = ("descriptor", "fields", "by_key", "by_number", "cls")

    def __init__(self, descriptor):
        _PLANS[descriptor.full_name] = self  # before the fields: messages may recurse
        self.descriptor = descriptor
        self.cls = descriptor._concrete_class
        self.fields = [_Field(f) for f in sorted(descriptor.fields, key=lambda f: f.number)]
        self.by_key = {f.key: f for f in self.fields}
        self.by_number = {f.number: f for f in self.fields}


_PLANS = {}


def plan(descriptor):
    p = _PLANS.get(descriptor.full_name)
    return p if p is not None else Plan(descriptor)


def decode(descriptor, data, copy=True):
    """The dict of the message `descriptor` encoded in `data` (see the module docstring).

    copy=False: decode a writable buffer in place (the arrays are views of it); read-only
    data is copied whatever copy says.
    """
    view = memoryview(data)
    if copy or view.readonly:
        data = bytearray(view)
        view = memoryview(data)
    p = plan(descriptor)
    out = fast(p, view, 0, len(view))
    return out if out is not None else parse(p, view)


def parse(p, view):
    """protobuf's parse of view, converted to the dict."""
    try:
        message = p.cls.FromString(view.tobytes() if isinstance(view, memoryview) else view)
    except DecodeError as error:
        raise WireError("%s: %s" % (p.descriptor.full_name, error)) from None
    return convert(p, message)


def convert(p, message):
    """A generated protobuf message -> the dict."""
    present = {f.number: v for f, v in message.ListFields()}
    out = {}
    for field in p.fields:
        value = present.get(field.number)
        if field.repeated:
            if field.message is not None:
                out[field.name] = [convert(field.message, m) for m in value or ()]
            elif value is None:
                out[field.name] = field.empty()
            elif field.text:
                out[field.name] = list(value)
            else:
                out[field.name] = np.fromiter(value, field.empty().dtype, len(value))
        elif value is not None:
            out[field.name] = convert(field.message, value) if field.message is not None \
                else value
    return out


def walk(view, pos, end):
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


def fast(p, view, pos, end):
    """The dict of view[pos:end] by the fast path, or None to let protobuf parse it."""
    spans = walk(view, pos, end)
    if spans is None:
        return None
    out = {}
    for field in p.fields:
        span = spans.get(field.key)
        if span is None:
            if field.repeated:
                out[field.name] = field.empty()
            continue
        kind = field.kind
        start, length = span
        if kind == "message":
            value = fast(field.message, view, start, start + length)
            if value is None:
                return None
            out[field.name] = [value] if field.repeated else value
        elif kind is None or length == 0:
            return None  # protobuf writes no empty packed field
        elif kind == "fixed":
            size = field.fixed.itemsize
            if length % size:
                return None
            out[field.name] = np.frombuffer(view, field.fixed, length // size, start)
        else:
            raw = view[start:start + length].tobytes()
            if not raw.isascii():  # some value takes more than one byte
                values = varints(raw, field.type)
                if values is None:
                    return None
                out[field.name] = values
            elif kind == "bool":
                u8 = np.frombuffer(view, _U8, length, start)
                # bytes 0 and 1 are bools as they are; others (non-canonical) are True
                out[field.name] = u8.view(_BOOL) if not raw.translate(None, _BOOL_BYTES) else \
                    u8.astype(_BOOL)
            else:
                out[field.name] = np.frombuffer(view, _U8, length, start).astype(field.varint)
    return out


def varints(raw, field_type):
    """The packed varints `raw` (bytes) as an array of the field type's dtype, vectorized; None
    if they are truncated or one is longer than 10 bytes."""
    if len(raw) <= _SHORT:
        return _short_varints(raw, field_type)
    b = np.frombuffer(raw, dtype=np.uint8)
    ends = b < 0x80
    if not ends[-1]:
        return None
    start = np.empty(b.size, dtype=bool)
    start[0] = True
    start[1:] = ends[:-1]
    index = np.arange(b.size)
    shift = (index - np.maximum.accumulate(np.where(start, index, 0))) * 7
    if shift.max() > 63:
        return None
    total = np.cumsum((b & 0x7F).astype(np.uint64) << shift.astype(np.uint64))
    last = np.flatnonzero(ends)
    values = total[last]
    values[1:] -= total[last[:-1]]
    return _typed(values, field_type)


_SHORT = 48  # bytes: below, a Python loop beats numpy's per-call overhead


def _short_varints(raw, field_type):
    out = []
    value = shift = 0
    for byte in raw:
        value |= (byte & 0x7F) << shift
        if byte < 0x80:
            out.append(value)
            value = shift = 0
        else:
            shift += 7
            if shift > 63:
                return None
    if shift:
        return None  # truncated
    return _typed(np.array(out, dtype=np.uint64), field_type)


def _typed(values, field_type):
    """uint64 varint values -> the field type's dtype (int32/int64/enum: two's complement)."""
    dtype = VARINTS[field_type]
    if field_type == F.TYPE_BOOL:
        return values != 0
    if field_type in _SIGNED:
        return values.view(np.int64).astype(dtype)
    return values.astype(dtype)
