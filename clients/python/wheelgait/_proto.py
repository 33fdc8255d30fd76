"""Loads the generated protocol module `wheelgait_pb2`.

Looked up, in order: the directory in $WHEELGAIT_PB2_DIR, the build tree of this checkout
(build/python, written by CMake), then a copy generated with `protoc` into a cache directory.
"""
import importlib
import os
import pathlib
import subprocess
import sys
import tempfile

_HERE = pathlib.Path(__file__).resolve().parent
_REPO = _HERE.parent.parent.parent
_PROTO = _REPO / "proto" / "wheelgait" / "v1" / "wheelgait.proto"


def _candidates():
    if os.environ.get("WHEELGAIT_PB2_DIR"):
        yield pathlib.Path(os.environ["WHEELGAIT_PB2_DIR"])
    if os.environ.get("WHEELGAIT_BUILD_DIR"):
        yield pathlib.Path(os.environ["WHEELGAIT_BUILD_DIR"]) / "python"
    yield _REPO / "build" / "python"


def _generate():
    if not _PROTO.exists():
        raise ImportError("wheelgait_pb2 not found and %s is missing" % _PROTO)
    out = pathlib.Path(tempfile.gettempdir()) / ("wheelgait-pb2-%d" % os.getuid())
    out.mkdir(parents=True, exist_ok=True)
    target = out / "wheelgait_pb2.py"
    if not target.exists() or target.stat().st_mtime < _PROTO.stat().st_mtime:
        subprocess.run(["protoc", "--python_out=%s" % out, "-I", str(_PROTO.parent), str(_PROTO)],
                       check=True)
    return out


def load():
    for directory in _candidates():
        if (directory / "wheelgait_pb2.py").exists():
            break
    else:
        directory = _generate()
    if str(directory) not in sys.path:
        sys.path.insert(0, str(directory))
    return importlib.import_module("wheelgait_pb2")


pb = load()
