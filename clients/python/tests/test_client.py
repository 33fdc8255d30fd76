"""The connection: handshake, status errors, and telling a slow server from a dead one."""
import time

import pytest

import wheelgait
from wheelgait._proto import pb
from conftest import free_endpoint


def test_handshake_reports_the_server(endpoint):
    with wheelgait.Client(endpoint) as client:
        assert client.session != 0
        assert client.limits.max_sessions == 32  # the server's default limits
        assert client.limits.max_batch_size == 4096
        assert "env" in client.capabilities and "state" in client.capabilities


def test_unknown_handle_is_not_found(endpoint):
    with wheelgait.Client(endpoint) as client:
        with pytest.raises(wheelgait.NotFound) as error:
            client.close_handle(123456789)
        assert error.value.code == "STATUS_CODE_NOT_FOUND"
        assert "123456789" in error.value.message
        assert error.value.endpoint == endpoint


def test_nothing_listening_is_server_unavailable_within_the_timeout():
    started = time.monotonic()
    unavailable = r"no connection for \d+\.\d s \(timeout 0\.5 s"
    with pytest.raises(wheelgait.ServerUnavailable, match=unavailable) as error:
        wheelgait.Client(free_endpoint(), timeout=0.5)
    elapsed = time.monotonic() - started
    assert 0.5 <= elapsed < 0.5 + 1.0  # generous: CI machines are loaded
    assert isinstance(error.value, ConnectionError)


def test_killed_server_is_server_unavailable_within_the_timeout(servers):
    server = servers()
    client = wheelgait.Client(server.endpoint, timeout=1.0)
    server.kill()
    started = time.monotonic()
    with pytest.raises(wheelgait.ServerUnavailable):
        client.call("sweep", _sweep(10, 10))
    assert time.monotonic() - started < 1.0 + 1.0  # generous: CI machines are loaded
    client.close()


def test_frozen_server_is_server_unavailable_within_the_timeout(servers):
    """A stopped process keeps its TCP connections open but answers no heartbeat."""
    server = servers()
    client = wheelgait.Client(server.endpoint, timeout=1.0)
    server.freeze()
    started = time.monotonic()
    with pytest.raises(wheelgait.ServerUnavailable, match="connection lost"):
        client.call("sweep", _sweep(10, 10))
    elapsed = time.monotonic() - started
    assert elapsed < 1.0 + 1.0  # generous: CI machines are loaded
    client.close()


def test_slow_server_is_waited_for(servers):
    """A request that takes several times `timeout` succeeds: heartbeats keep the connection.
    timeout 0.5 s (heartbeats every 0.1 s, 0.25 s to answer one): at 0.25 s a loaded machine
    once left a heartbeat unanswered for its 0.125 s; the sweep is twice the usual, about 5 s,
    so that it still lasts over 3 timeouts on a machine twice as fast."""
    server = servers("--threads", "1")
    with wheelgait.Client(server.endpoint, timeout=0.5) as client:
        started = time.monotonic()
        reply = client.call("sweep", _slow_sweep(160))
        elapsed = time.monotonic() - started
        assert elapsed > 3 * 0.5, "the sweep was too quick to show anything (%.2f s)" % elapsed
        assert len(reply.difference) == 160 * 40


def test_request_timeout_on_a_live_server(servers):
    server = servers("--threads", "1")
    with wheelgait.Client(server.endpoint, timeout=2.0, request_timeout=0.2) as client:
        started = time.monotonic()
        with pytest.raises(wheelgait.ServerTimeout, match="alive but sent no sweep reply"):
            client.call("sweep", _slow_sweep())
        assert time.monotonic() - started < 0.2 + 1.0  # generous: CI machines are loaded
        # The session is still busy with the sweep: the next request waits for it, then the
        # sweep's late reply is recognised as stale and dropped, and the session goes on.
        client.request_timeout = 60.0
        with pytest.raises(wheelgait.NotFound, match="unknown handle 42"):
            client.close_handle(42)
        assert time.monotonic() - started > 0.2 + 0.3  # it waited for the sweep to end


def test_a_busy_session_is_waited_for_only_within_the_request_timeout(servers):
    """After a ServerTimeout the session still serves the abandoned request: the next request
    keeps its own request_timeout instead of waiting for that one to end."""
    server = servers("--threads", "1")
    with wheelgait.Client(server.endpoint, timeout=2.0, request_timeout=0.2) as client:
        with pytest.raises(wheelgait.ServerTimeout, match="alive but sent no sweep reply"):
            client.call("sweep", _slow_sweep())
        started = time.monotonic()
        with pytest.raises(wheelgait.ServerTimeout, match="still busy"):
            client.close_handle(42)
        assert time.monotonic() - started < 0.2 + 1.0  # generous: CI machines are loaded
        client.request_timeout = 60.0  # let the sweep end before the session is ended


def test_bad_arguments_are_refused_locally():
    with pytest.raises(ValueError, match="endpoint"):
        wheelgait.Client("127.0.0.1:5555")
    with pytest.raises(ValueError, match="timeout must be a positive"):
        wheelgait.Client("tcp://127.0.0.1:1", timeout=0)
    with pytest.raises(ValueError, match="curve"):
        wheelgait.Client("tcp://127.0.0.1:1", curve=("a", "b"))


def test_closed_client_raises_env_closed(endpoint):
    client = wheelgait.Client(endpoint)
    client.close()
    client.close()
    with pytest.raises(wheelgait.EnvClosed):
        client.close_handle(1)


def _sweep(n1, n2, tol=None):
    request = pb.SweepRequest(dtheta1_first=pb.SweepAxis(min=0.8, max=1.6, n=n1),
                              T_set=pb.SweepAxis(min=0.9, max=1.3, n=n2))
    if tol is not None:
        request.simulation.rtol = request.simulation.atol = tol
    return request


def _slow_sweep(n1=80):
    """A sweep of a few seconds on one thread (about 2.5 s here for n1 = 80): the full model on
    DOPRI5 at 1e-12 (the default zero dynamics would be too quick for the timing tests on a fast
    machine)."""
    request = _sweep(n1, 40, tol=1e-12)
    request.simulation.path = pb.INTEGRATION_PATH_FULL
    request.simulation.stepper = pb.STEPPER_DOPRI5
    return request
