"""A wheelgait-server started from Python: `serve()` and the process's embedded default.

    with wheelgait.serve() as server:            # a private server on an ipc endpoint
        env = wheelgait.WheelGaitEnv(server.endpoint)

    env = wheelgait.WheelGaitEnv()               # no endpoint: the embedded default

Without an endpoint (and without $WHEELGAIT_ENDPOINT) the environments use one private server
per process, started at the first use on an ipc endpoint in a temporary directory and stopped
when the interpreter exits (atexit; on Linux also when the process dies: PR_SET_PDEATHSIG). A
forked child starts its own. `python -m wheelgait serve` runs one in the foreground.

The binary: $WHEELGAIT_SERVER, else `wheelgait-server` on PATH, else the build tree of the
checkout the package was installed from (build/bin/wheelgait-server; WHEELGAIT_BUILD_DIR
overrides the build directory).
"""
import atexit
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from .errors import ServerUnavailable

_HERE = pathlib.Path(__file__).resolve().parent


def _source_trees():
    """Checkouts the package may come from: the one recorded at install time (setup.py writes
    _source.py), then the one this file sits in (run from a checkout)."""
    trees = []
    try:
        from ._source import SOURCE  # written by setup.py's build_py

        trees.append(pathlib.Path(SOURCE))
    except ImportError:
        pass
    trees.append(_HERE.parent.parent.parent)
    return trees


def find_server():
    """The wheelgait-server binary to start (see the module docstring); ServerUnavailable
    naming every place looked at if there is none."""
    looked = []
    explicit = os.environ.get("WHEELGAIT_SERVER")
    if explicit:
        if os.access(explicit, os.X_OK):
            return explicit
        raise ServerUnavailable("$WHEELGAIT_SERVER=%s is not an executable file" % explicit)
    on_path = shutil.which("wheelgait-server")
    if on_path:
        return on_path
    looked.append("$WHEELGAIT_SERVER (unset)")
    looked.append("PATH")
    candidates = []
    if os.environ.get("WHEELGAIT_BUILD_DIR"):
        candidates.append(pathlib.Path(os.environ["WHEELGAIT_BUILD_DIR"]) / "bin")
    candidates += [tree / "build" / "bin" for tree in _source_trees()]
    for directory in candidates:
        binary = directory / "wheelgait-server"
        looked.append(str(binary))
        if os.access(binary, os.X_OK):
            return str(binary)
    raise ServerUnavailable(
        "no wheelgait-server to start: looked in %s. Build it (bash scripts/build.sh), set "
        "WHEELGAIT_SERVER=/path/to/wheelgait-server, or pass an endpoint of a running server"
        % ", ".join(looked))


def _die_with_parent():
    """preexec_fn: the server gets SIGTERM when the thread that started it dies (Linux)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:
        pass


class Server:
    """One wheelgait-server process serving `endpoint` (an ipc endpoint in a private temporary
    directory unless given). args: more command-line options (e.g. ["--threads", "4"])."""

    def __init__(self, endpoint=None, args=(), binary=None, startup_timeout=10.0):
        self.binary = binary or find_server()
        self._directory = None
        if endpoint is None:
            self._directory = tempfile.mkdtemp(prefix="wheelgait-")
            endpoint = "ipc://%s/server.sock" % self._directory
        self.endpoint = endpoint
        self.args = list(args)
        self._log = tempfile.TemporaryFile()
        main_thread = threading.current_thread() is threading.main_thread()
        self.process = subprocess.Popen(
            [self.binary, "--bind", endpoint, "--log-level", "warn"] + self.args,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._log,
            preexec_fn=_die_with_parent if main_thread and sys.platform == "linux" else None)
        self._wait_ready(startup_timeout)

    def _wait_ready(self, timeout):
        from .client import Client

        deadline = time.monotonic() + timeout
        while True:
            if self.process.poll() is not None:
                raise ServerUnavailable("%s exited with status %d at start: %s" % (
                    self.binary, self.process.returncode, self.log().strip()[-2000:]))
            try:
                Client(self.endpoint, timeout=0.5).close()
                return
            except ServerUnavailable:
                if time.monotonic() > deadline:
                    self.stop()
                    raise ServerUnavailable("%s did not answer on %s within %.0f s" %
                                            (self.binary, self.endpoint, timeout))

    def log(self):
        """What the server wrote to stderr so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def stop(self, timeout=5.0):
        """SIGTERM, then SIGKILL after `timeout` s; removes the ipc directory. Idempotent."""
        process = self.process
        if process is not None and process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        STOPPED.add(self.endpoint)
        if self._directory is not None:
            shutil.rmtree(self._directory, ignore_errors=True)
            self._directory = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    def __repr__(self):
        return "wheelgait.embedded.Server(%r, pid %d)" % (self.endpoint, self.process.pid)


def serve(endpoint=None, *, args=(), binary=None, startup_timeout=10.0):
    """A new wheelgait-server (a context manager: stopped when the block ends). endpoint: where
    it binds (default: a private ipc endpoint); args: more server options."""
    return Server(endpoint, args, binary, startup_timeout)


STOPPED = set()  # endpoints of servers stopped here: their clients end no session at close
_DEFAULT = None
_DEFAULT_PID = None
_LOCK = threading.Lock()


def default_endpoint():
    """$WHEELGAIT_ENDPOINT if set, else the endpoint of this process's embedded server
    (started now if it is not running)."""
    global _DEFAULT, _DEFAULT_PID
    if os.environ.get("WHEELGAIT_ENDPOINT"):
        return os.environ["WHEELGAIT_ENDPOINT"]
    with _LOCK:
        if _DEFAULT_PID != os.getpid() or _DEFAULT is None or _DEFAULT.process.poll() is not None:
            if _DEFAULT_PID != os.getpid():
                _DEFAULT = None  # a forked child: the parent's server is the parent's
            _DEFAULT = Server()
            _DEFAULT_PID = os.getpid()
        return _DEFAULT.endpoint


def default_server():
    """The embedded server (None if none was started by this process)."""
    return _DEFAULT if _DEFAULT_PID == os.getpid() else None


@atexit.register
def _stop_default():
    if _DEFAULT is not None and _DEFAULT_PID == os.getpid():
        _DEFAULT.stop()
