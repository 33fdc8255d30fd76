"""Sessions of a vanished client end within the server's peer timeout (issue 20): heartbeats
from a background thread keep a live client's sessions, a SIGKILLed learner's come back to
the server within the peer timeout instead of the idle timeout (600 s). Old clients (no
heartbeats) keep the idle timeout; resume=True still restores a session that ended."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import wheelgait
from wheelgait import _heartbeat
from wheelgait._proto import pb

LEARNER = r"""
import sys, time, wheelgait
envs = [wheelgait.WheelGaitEnv(sys.argv[1], share_session=False) for _ in range(20)]
print("ready", flush=True)
time.sleep(600)
"""


def _open_sessions(endpoint, most):
    """Opens sessions (without heartbeats: they stay) until the server refuses one."""
    clients = []
    try:
        while len(clients) < most:
            clients.append(wheelgait.Client(endpoint, heartbeats=False))
    except wheelgait.ResourceExhausted:
        pass
    return clients


def test_the_peer_timeout_is_announced(endpoint):
    with wheelgait.Client(endpoint) as client:
        assert client.limits.peer_timeout_ms == 10000  # the default, about 10 s
        assert client.peer_timeout_ms == 10000
    with wheelgait.Client(endpoint, heartbeats=False) as client:
        assert client.peer_timeout_ms == 0


def test_a_sigkilled_learners_sessions_come_back_within_the_peer_timeout(servers):
    """After a learner holding 20 sessions was killed, only 12 new ones were granted (the
    20 stayed for the 600 s idle timeout)."""
    server = servers("--peer-timeout-ms", "2000")
    learner = subprocess.Popen([sys.executable, "-c", LEARNER, server.endpoint],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert learner.stdout.readline().strip() == "ready"
        time.sleep(3)  # longer than the peer timeout: its heartbeats keep all 20 alive
        held = _open_sessions(server.endpoint, 32)
        assert len(held) == 12
        for c in held:
            c.close()
        learner.send_signal(signal.SIGKILL)
        learner.wait()
        killed = time.monotonic()
        while True:
            clients = _open_sessions(server.endpoint, 32)
            count = len(clients)
            for c in clients:
                c.close()
            if count == 32:
                break
            assert time.monotonic() - killed < 2.0 + 3.0, "only %d sessions" % count
            time.sleep(0.2)
        assert time.monotonic() - killed >= 1.5  # the timeout's doing, not the close of a socket
    finally:
        if learner.poll() is None:
            learner.kill()


def test_a_live_idle_client_keeps_its_session_and_an_old_one_the_idle_timeout(servers):
    server = servers("--peer-timeout-ms", "600")
    beating = wheelgait.Client(server.endpoint)
    old = wheelgait.Client(server.endpoint, heartbeats=False)
    silent = wheelgait.Client(server.endpoint)
    _heartbeat.unregister(silent)  # a vanished process: no more heartbeats
    try:
        assert beating.peer_timeout_ms == 600
        handles = [c.create(pb.CreateRequest(num_envs=1)).handle for c in (beating, old, silent)]
        time.sleep(2.0)
        beating.close_handle(handles[0])
        old.close_handle(handles[1])
        with pytest.raises(wheelgait.SessionLost):
            silent.close_handle(handles[2])
    finally:
        for c in (beating, old, silent):
            c.close()


def test_resume_restores_a_session_the_peer_timeout_ended(servers):
    server = servers("--peer-timeout-ms", "500")
    with wheelgait.WheelGaitEnv(server.endpoint, "tick", resume=True,
                                checkpoint_interval=4) as env, \
            wheelgait.WheelGaitEnv(server.endpoint, "tick") as reference:
        env.reset(seed=2)
        reference.reset(seed=2)
        for k in range(6):
            assert np.array_equal(env.step([0.1])[0], reference.step([0.1])[0])
        _heartbeat.unregister(env._batch.client)  # as if this process had been frozen
        time.sleep(1.5)
        for k in range(3):
            assert np.array_equal(env.step([0.1])[0], reference.step([0.1])[0])
        assert env.resumes == 1
