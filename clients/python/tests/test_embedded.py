"""The embedded server: WheelGaitEnv() without an endpoint and no server running, serve(),
`python -m wheelgait serve`, and the binary's lookup."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import wheelgait
from conftest import SERVER, free_endpoint
from wheelgait import embedded

CHILD = r"""
import os, sys, numpy as np, wheelgait
env = wheelgait.WheelGaitEnv()  # no endpoint, no server running
obs, _ = env.reset(seed=0)
reward = env.step([1.12842])[1]
envs = wheelgait.WheelGaitVectorEnv(3, action_mode="tick")
envs.reset(seed=0)
second = wheelgait.WheelGaitEnv()
server = wheelgait.embedded.default_server()
print(env.endpoint, second.endpoint == env.endpoint, envs.endpoints[0] == env.endpoint,
      server.process.pid, "%.6f" % reward)
"""


def _child_env():
    env = dict(os.environ, WHEELGAIT_SERVER=str(SERVER))
    env.pop("WHEELGAIT_ENDPOINT", None)
    return env


def test_an_env_without_endpoint_starts_a_private_server_stopped_at_exit():
    """ServerUnavailable on port 5555 before (issue 20)."""
    started = time.monotonic()
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                         timeout=120, env=_child_env(), cwd="/")
    assert out.returncode == 0, out.stderr
    endpoint, same, same_vector, pid, reward = out.stdout.split()
    assert endpoint.startswith("ipc://") and same == "True" and same_vector == "True"
    assert float(reward) == pytest.approx(1.0, abs=1e-3)  # one stride of Table II's walk
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # the server went with the interpreter
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail("the embedded server %s outlived its process" % pid)
    assert not os.path.exists(endpoint[len("ipc://"):])  # its directory removed
    assert time.monotonic() - started < 60


def test_serve_is_a_context_manager():
    with wheelgait.serve(binary=str(SERVER)) as server:
        assert server.endpoint.startswith("ipc://")
        with wheelgait.WheelGaitEnv(server.endpoint) as env:
            env.reset(seed=1)
            assert env.step([1.12842])[0].shape == (4,)
        process = server.process
    assert process.poll() is not None


def test_python_m_wheelgait_serve_runs_the_server(tmp_path):
    endpoint = free_endpoint()
    process = subprocess.Popen([sys.executable, "-m", "wheelgait", "serve", "--bind", endpoint,
                                "--log-level", "warn"], env=_child_env(),
                               stderr=subprocess.PIPE, cwd=str(tmp_path))
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                with wheelgait.Client(endpoint, timeout=0.5) as client:
                    assert client.session
                break
            except wheelgait.ServerUnavailable:
                assert time.monotonic() < deadline and process.poll() is None
    finally:
        process.terminate()
        process.wait(10)


def test_the_binary_is_found_or_the_places_are_named(monkeypatch, tmp_path):
    monkeypatch.setenv("WHEELGAIT_SERVER", str(SERVER))
    assert embedded.find_server() == str(SERVER)
    monkeypatch.delenv("WHEELGAIT_SERVER")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("WHEELGAIT_BUILD_DIR", str(tmp_path))
    monkeypatch.setattr(embedded, "_source_trees", lambda: [tmp_path])
    with pytest.raises(wheelgait.ServerUnavailable, match="WHEELGAIT_SERVER"):
        embedded.find_server()
    (tmp_path / "build" / "bin").mkdir(parents=True)
    fake = tmp_path / "build" / "bin" / "wheelgait-server"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    assert embedded.find_server() == str(fake)  # the build tree installed from
