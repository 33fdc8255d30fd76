"""Builds the wheelgait package; the protocol module is generated from the .proto by protoc.

The generated `wheelgait/wheelgait_pb2.py` is written into the build tree only (never into the
source tree, never committed). The .proto is looked up in $WHEELGAIT_PROTO, then in
proto/ beside this file (an sdist), then in the repository's proto/ two levels up.
"""
import os
import pathlib
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = pathlib.Path(__file__).resolve().parent
RELATIVE = pathlib.Path("proto") / "wheelgait" / "v1" / "wheelgait.proto"


def find_proto():
    candidates = []
    if os.environ.get("WHEELGAIT_PROTO"):
        candidates.append(pathlib.Path(os.environ["WHEELGAIT_PROTO"]))
    candidates += [HERE / RELATIVE, HERE.parent.parent / RELATIVE]
    for path in candidates:
        if path.is_file():
            return path
    raise SystemExit("wheelgait: wheelgait.proto not found in %s" % ", ".join(map(str, candidates)))


def protoc(proto, out_dir):
    compiler = shutil.which("protoc")
    if compiler is None:
        raise SystemExit("wheelgait: protoc not found (Debian: apt-get install protobuf-compiler)")
    out_dir.mkdir(parents=True, exist_ok=True)
    subprocess.run([compiler, "--python_out=%s" % out_dir, "-I", str(proto.parent), proto.name],
                   check=True)


class BuildPy(build_py):
    """Runs protoc into the build directory after copying the sources."""

    def run(self):
        super().run()
        protoc(find_proto(), pathlib.Path(self.build_lib) / "wheelgait")
        # The checkout installed from, where the embedded server looks for build/bin.
        checkout = HERE.parent.parent
        if (checkout / "CMakeLists.txt").is_file():
            (pathlib.Path(self.build_lib) / "wheelgait" / "_source.py").write_text(
                "SOURCE = %r  # the checkout this package was built from\n" % str(checkout))


class Sdist(sdist):
    """Puts a copy of the .proto into the source distribution."""

    def make_release_tree(self, base_dir, files):
        super().make_release_tree(base_dir, files)
        target = pathlib.Path(base_dir) / RELATIVE
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(find_proto(), target)


setup(cmdclass={"build_py": BuildPy, "sdist": Sdist})
