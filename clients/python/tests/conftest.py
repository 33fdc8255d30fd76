"""Starts a wheelgait-server on a free loopback port for the tests."""
import os
import pathlib
import socket
import subprocess
import sys
import time

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "clients" / "python"))
BUILD = pathlib.Path(os.environ.get("WHEELGAIT_BUILD_DIR", REPO / "build"))


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def endpoint():
    binary = BUILD / "bin" / "wheelgait-server"
    if not binary.exists():
        pytest.fail("%s is not built" % binary)
    endpoint = "tcp://127.0.0.1:%d" % _free_port()
    server = subprocess.Popen([str(binary), "--bind", endpoint], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE)
    import wheelgait

    deadline = time.time() + 10
    while True:
        try:
            wheelgait.Client(endpoint, timeout_ms=500, retries=0).close()
            break
        except wheelgait.ServerUnavailable:
            if time.time() > deadline or server.poll() is not None:
                server.kill()
                pytest.fail("server did not start: %s" % server.stderr.read().decode())
    yield endpoint
    server.terminate()
    try:
        server.wait(timeout=5)
    except subprocess.TimeoutExpired:
        server.kill()
        pytest.fail("server did not stop within 5 s of SIGTERM")
