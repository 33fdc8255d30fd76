"""Real wheelgait-server processes on free loopback ports for the tests.

The server binary is $WHEELGAIT_BUILD_DIR/bin/wheelgait-server (default: the checkout's build/).
`endpoint` is one server shared by the whole run (default limits); `servers` starts more, each
of which can be killed, frozen and restarted on the same port.
"""
import atexit
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import tempfile
import time

import pytest

import wheelgait

REPO = pathlib.Path(__file__).resolve().parents[3]
BUILD = pathlib.Path(os.environ.get("WHEELGAIT_BUILD_DIR", REPO / "build"))
SERVER = BUILD / "bin" / "wheelgait-server"


def _state_key_args():
    """A server keys its state blobs with a per-process secret unless given --state-key FILE
    (when the build has that option): the servers here share one key file, so a restarted
    server accepts the blobs of the one before, as resume needs."""
    global _STATE_KEY
    if _STATE_KEY is None:
        help_text = subprocess.run([str(SERVER), "--help"], capture_output=True, text=True,
                                   timeout=30).stdout
        _STATE_KEY = []
        if "--state-key" in help_text:
            directory = tempfile.mkdtemp(prefix="wheelgait-test-")
            atexit.register(shutil.rmtree, directory, True)
            path = pathlib.Path(directory) / "state.key"
            path.write_bytes(os.urandom(64))
            _STATE_KEY = ["--state-key", str(path)]
    return _STATE_KEY


_STATE_KEY = None


def free_endpoint():
    """tcp://127.0.0.1:PORT with a port the kernel just reported free."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return "tcp://127.0.0.1:%d" % s.getsockname()[1]


class Server:
    """One wheelgait-server process; restart() brings it back on the same endpoint."""

    def __init__(self, args=()):
        if not SERVER.exists():
            pytest.fail("%s is not built" % SERVER)
        self.endpoint = free_endpoint()
        self.args = list(args)
        self.process = None
        self.start()

    def start(self):
        self.process = subprocess.Popen(
            [str(SERVER), "--bind", self.endpoint, "--log-level", "warn"] + _state_key_args() +
            self.args,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 10
        while True:
            try:
                wheelgait.Client(self.endpoint, timeout=0.3).close()
                return
            except wheelgait.ServerUnavailable:
                if time.monotonic() > deadline or self.process.poll() is not None:
                    self.process.kill()
                    pytest.fail("server did not start: %s" % self.process.stderr.read().decode())

    def kill(self):
        """SIGKILL: the process dies without closing anything."""
        self.process.kill()
        self.process.wait()

    def freeze(self):
        os.kill(self.process.pid, signal.SIGSTOP)

    def thaw(self):
        os.kill(self.process.pid, signal.SIGCONT)

    def restart(self):
        self.kill()
        self.start()

    def stop(self):
        if self.process is None or self.process.poll() is not None:
            return
        self.thaw()
        self.process.terminate()
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            pytest.fail("server did not stop within 5 s of SIGTERM")


@pytest.fixture(scope="session")
def endpoint():
    """A server with default limits, shared by every test of the run."""
    server = Server()
    yield server.endpoint
    server.stop()


@pytest.fixture
def servers():
    """start(*args) -> a new Server, stopped at the end of the test."""
    started = []

    def start(*args):
        server = Server(args)
        started.append(server)
        return server

    yield start
    for server in started:
        server.stop()
