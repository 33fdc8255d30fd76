"""Step replies decoded at remembered field offsets.

A handle's StepResponses come in a few layouts: the same fields with the same lengths at the same
offsets (num_envs rows each; only the values change). The first reply of a layout is decoded the
general way (_decode.decode, then _replies.finish_step) and its layout remembered:

* its header bytes, every byte outside the arrays' contents (keys, lengths, the Info headers). A
  reply of the same size with the same bytes there has the same layout: read from offset 0 it
  meets the same keys and lengths, so the same offsets.
* a numpy structured dtype with one field per array, at its offset and of its shape, so that
  np.frombuffer(reply, dtype, 1)[0].item() makes every array at once (views of the frame);
* a recipe: where each array goes in the reply and its infos, as _replies.decode_info and
  finish_step put it (outcome names, flag columns, (num_envs, k) blocks, the "episode" and
  "parameters" dicts, key order included).

A later reply of that size has its header bytes compared (one numpy take) and its packed varints
checked to be one byte each (bytes.isascii at C speed; bools 0 or 1, outcomes known values), and
is then built by the recipe; one that fails a check goes the general way. A layout is remembered
only if its varint arrays hold one byte per value (multi-byte values, e.g. an episode_length
over 127 in tick mode, change the lengths from reply to reply: those replies go the general way).
tests/test_layout.py holds this path to the general one, bit for bit, on real server replies.
"""
import numpy as np
from google.protobuf.descriptor import FieldDescriptor as F

from . import _decode, _replies
from ._proto import pb

_STEP = pb.StepResponse.DESCRIPTOR
_INFO_FIELDS = ("info", "final_info")
_MAX_LAYOUTS = 8  # per handle; e.g. with and without episode_parameters, final_* or not
_MAX_REJECTED = 64
_BOOL_BYTES = b"\x00\x01"
_OUTCOME_BYTES = bytes(range(len(_replies._OUTCOMES)))

# What the recipe does with an array.
_AS_IS, _ALIGNED, _ASTYPE, _INFO, _EMPTY, _ZEROS, _NAMES, _BIT = range(8)


class StepDecoder:
    """One handle's step replies: decode(view, keep_parameters) -> what
    _replies.finish_step(_decode.decode(view), ...) returns, at remembered offsets when it
    can."""

    def __init__(self, num_envs, obs_dim, same_step):
        self.num_envs = num_envs
        self.obs_dim = obs_dim
        self.same_step = same_step
        self.layouts = {}  # reply size -> Layout
        self.rejected = set()  # sizes of replies no layout was made of
        self.hits = 0  # replies decoded at a remembered layout

    def decode(self, view, keep_parameters):
        if view.readonly:  # the arrays are writable views, as _decode.decode's
            view = memoryview(bytearray(view))
        size = len(view)
        layout = self.layouts.get(size)
        if layout is not None:
            reply = layout.decode(view, keep_parameters)
            if reply is not None:
                self.hits += 1
                return reply
        reply = self.general(view, keep_parameters)
        if layout is None and size not in self.rejected:
            layout = Layout.make(view, self.num_envs, self.obs_dim, self.same_step)
            if layout is None:
                if len(self.rejected) >= _MAX_REJECTED:
                    self.rejected.clear()
                self.rejected.add(size)
            else:
                if len(self.layouts) >= _MAX_LAYOUTS:
                    del self.layouts[next(iter(self.layouts))]  # the oldest
                self.layouts[size] = layout
        return reply

    def general(self, view, keep_parameters):
        return _replies.finish_step(_decode.decode(_STEP, view, copy=False), self.num_envs,
                                    self.obs_dim, self.same_step, keep_parameters)


def _fields(descriptor, view, start, end):
    """[(FieldDescriptor, start, length)] of the message at view[start:end], in wire order;
    None unless every field is length-delimited, known and present once."""
    spans = _decode.walk(view, start, end)
    if spans is None:
        return None
    by_key = {f.number << 3 | 2: f for f in descriptor.fields}
    out = []
    for key, (s, length) in spans.items():
        field = by_key.get(key)
        if field is None:
            return None
        out.append((field, s, length))
    return out


def _decode_order(descriptor, present):
    """_decode.decode's key order: the present and the repeated fields by field number."""
    return [f.name for f in sorted(descriptor.fields, key=lambda f: f.number)
            if f in present or f.label == F.LABEL_REPEATED]


class _Builder:
    """Collects the structured dtype's fields and the checks of a layout being made."""

    def __init__(self, view):
        self.view = view
        self.names, self.formats, self.offsets = [], [], []
        self.checks = []  # (start, end, bytes a value may take, or None: any one-byte varint)
        self.leaves = []  # (start, length) of every array's contents

    def array(self, field, start, length, shape=None):
        """Adds the array of `field` at view[start:start + length]: (its index, its count), or
        None if it cannot be one (not a whole number of elements, a multi-byte varint, ...)."""
        if length == 0:
            return None
        if field.type in _decode.FIXED:
            dtype = _decode.FIXED[field.type]
            if length % dtype.itemsize:
                return None
            count = length // dtype.itemsize
        elif field.type in _decode.VARINTS:
            raw = self.view[start:start + length].tobytes()
            if not raw.isascii():
                return None
            count = length
            if field.type == F.TYPE_BOOL:
                if raw.translate(None, _BOOL_BYTES):
                    return None  # non-canonical bools are converted, not viewed
                dtype = np.dtype(np.bool_)
                self.checks.append((start, start + length, _BOOL_BYTES))
            elif field.name == "outcome":
                dtype = np.dtype(np.uint8)
                self.checks.append((start, start + length, _OUTCOME_BYTES))
            else:
                dtype = np.dtype(np.uint8)
                self.checks.append((start, start + length, None))
        else:
            return None
        if shape is None:
            shape = (count,)
        if int(np.prod(shape)) != count:
            return None
        self.names.append("f%d" % len(self.names))
        self.formats.append((dtype, shape))
        self.offsets.append(start)
        self.leaves.append((start, length))
        return len(self.names) - 1, count


class Layout:
    """One remembered layout (see the module docstring)."""

    __slots__ = ("size", "positions", "headers", "dtype", "checks", "top", "ticks_to_info",
                 "copy_final_info")

    @classmethod
    def make(cls, view, n, obs_dim, same_step):
        """The layout of the step reply `view`, or None if it cannot have one."""
        top = _fields(_STEP, view, 0, len(view))
        if top is None:
            return None
        present = {f.name: (f, s, length) for f, s, length in top}
        if "info" not in present or "observation" not in present:
            return None
        final = "final_observation" in present
        if final != ("final_info" in present) or (final and not same_step):
            return None
        b = _Builder(view)
        recipe = {}
        for field, start, length in top:
            name = field.name
            if name in _INFO_FIELDS:
                info = _info_recipe(b, view, start, start + length, n)
                if info is None:
                    return None
                recipe[name] = (_INFO, None, info)
                continue
            shape = (n, obs_dim) if name in ("observation", "final_observation") else None
            made = b.array(field, start, length, shape)
            if made is None:
                return None
            index, count = made
            if name in ("observation", "final_observation", "reward"):
                op, arg = _ALIGNED, None
            elif field.type in _decode.VARINTS and field.type != F.TYPE_BOOL:
                op, arg = _ASTYPE, _decode.VARINTS[field.type]
            else:
                op, arg = _AS_IS, None
            recipe[name] = (op, index, arg)
        fields = [f for f, _, _ in top]
        absent = [f for f in _STEP.fields if f.label == F.LABEL_REPEATED and f not in fields]
        plan = _decode.plan(_STEP).by_number
        for field in absent:
            recipe[field.name] = (_EMPTY, None, plan[field.number])
        if same_step and not final:  # finish_step's stand-ins when nothing ended
            recipe["final_observation"] = (_ZEROS, None, (n, obs_dim))
        layout = cls()
        layout.top = [(name,) + recipe[name] for name in _decode_order(_STEP, fields)]
        ticks = present.get("ticks")
        layout.ticks_to_info = ticks is not None and recipe["ticks"][0] == _ASTYPE and \
            ticks[2] == n
        layout.copy_final_info = same_step and not final
        layout.size = len(view)
        layout.dtype = np.dtype({"names": b.names, "formats": b.formats, "offsets": b.offsets,
                                 "itemsize": layout.size})
        outside = np.ones(layout.size, dtype=bool)
        for start, length in b.leaves:
            outside[start:start + length] = False
        layout.positions = np.flatnonzero(outside)
        layout.headers = np.frombuffer(view, np.uint8).take(layout.positions).tobytes()
        layout.checks = b.checks
        return layout

    def decode(self, view, keep_parameters):
        """The reply built at this layout, or None if `view` does not have it or a value does
        not fit it."""
        if len(view) != self.size or \
                np.frombuffer(view, np.uint8).take(self.positions).tobytes() != self.headers:
            return None
        for start, end, allowed in self.checks:
            raw = view[start:end].tobytes()
            if (not raw.isascii()) if allowed is None else raw.translate(None, allowed):
                return None
        arrays = np.frombuffer(view, self.dtype, 1)[0].item()
        reply = {}
        for key, op, index, arg in self.top:
            if op == _AS_IS:
                reply[key] = arrays[index]
            elif op == _ALIGNED:
                reply[key] = _replies.aligned(arrays[index])
            elif op == _ASTYPE:
                reply[key] = arrays[index].astype(arg)
            elif op == _INFO:
                reply[key] = _build_info(arg, arrays)
            elif op == _EMPTY:
                reply[key] = arg.empty()
            else:  # _ZEROS
                reply[key] = np.zeros(arg)
        info = reply["info"]
        if self.ticks_to_info:
            info["ticks"] = reply["ticks"]
        keep_parameters(info)
        if self.copy_final_info:
            reply["final_info"] = dict(info)
        return reply


def _info_recipe(b, view, start, end, n):
    """(entries, parameters, episode) that build what _replies.decode_info makes of the Info at
    view[start:end]: entries (key, op, index, arg) in its key order, then the index of the
    (n, 5) episode_parameters (or None), then the (short name, entry) of info["episode"]."""
    fields = _fields(pb.Info.DESCRIPTOR, view, start, end)
    if fields is None:
        return None
    names = [f.name for f, _, _ in fields]
    if "outcome" not in names or "flags" not in names:
        return None  # absent ones decode to empty columns: left to the general way
    entries = []
    for field, s, length in fields:
        name = field.name
        if field.type in _decode.FIXED:
            size = _decode.FIXED[field.type].itemsize
            count = length // size if length % size == 0 else -1
        elif view[s:s + length].tobytes().isascii():
            count = length  # one byte a value
        else:
            return None  # multi-byte varints: lengths that vary from reply to reply
        if name in ("outcome", "flags"):
            shape = None
        elif count == n:
            shape = (n,)
        elif count > 0 and count % n == 0:
            shape = (n, count // n)
        else:
            continue  # decode_info drops it
        made = b.array(field, s, length, shape)
        if made is None:
            return None
        index = made[0]
        if name == "outcome":
            entries.append(("outcome", _NAMES, index, None))
        elif name == "flags":
            for flag, bit in _replies.FLAG_BITS.items():
                entries.append((flag, _BIT, index, bit.bit_length() - 1))
        elif field.type in _decode.VARINTS and field.type != F.TYPE_BOOL:
            entries.append((name, _ASTYPE, index, _decode.VARINTS[field.type]))
        else:
            entries.append((name, _AS_IS, index, None))
    parameters = None
    for k, entry in enumerate(entries):
        if entry[0] == "episode_parameters":
            del entries[k]
            if len(b.formats[entry[2]][1]) == 2:
                parameters = entry[2]
            break
    episode = None
    keys = [e[0] for e in entries]
    if "episode_return" in keys:
        episode = [(short, entries[keys.index(name)])
                   for name, short in _replies.EPISODE_STATISTICS.items() if name in keys]
        taken = {e[1][0] for e in episode}
        entries = [e for e in entries if e[0] not in taken]
    return entries, parameters, episode


def _build_info(recipe, arrays):
    entries, parameters, episode = recipe
    out = {}
    bits = None
    for key, op, index, arg in entries:
        if op == _AS_IS:
            out[key] = arrays[index]
        elif op == _ASTYPE:
            out[key] = arrays[index].astype(arg)
        elif op == _NAMES:
            out[key] = _replies._OUTCOMES.take(arrays[index])
        else:  # _BIT: one column of the flags' bits
            if bits is None:
                bits = _replies.BITS.take(arrays[index], axis=0)
            out[key] = bits[:, arg]
    if parameters is not None:
        p = arrays[parameters]
        out["parameters"] = {k: p[:, j] for j, k in enumerate(_replies.EPISODE_PARAMETERS)}
    if episode is not None:
        sub = {}
        for short, (_, op, index, arg) in episode:
            sub[short] = arrays[index] if op == _AS_IS else arrays[index].astype(arg)
        out["episode"] = sub
    return out
