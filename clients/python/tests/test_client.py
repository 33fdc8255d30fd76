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


def _big_set_state(client, handle, count, size):
    return lambda: client.set_state(handle, [bytes(size)] * count)


def test_an_unreadable_request_gets_its_error_at_once(servers):
    """A set_state larger than the server reads (max_message_bytes) is answered with
    request_id 0 (the server could not read the id): that error is the request's. The old client
    dropped it as stale and waited the whole request_timeout (issue 20: 3,500 envs, 300 s)."""
    server = servers("--max-message-bytes", "200000")
    with wheelgait.Client(server.endpoint, request_timeout=30) as client:
        handle = client.create(pb.CreateRequest(num_envs=1)).handle
        client.limits = pb.ServerLimits()  # no local size check: the server's answer counts
        started = time.monotonic()
        with pytest.raises(wheelgait.ResourceExhausted, match="could not read"):
            client.set_state(handle, [bytes(100000)] * 3)
        assert time.monotonic() - started < 10  # not request_timeout (30 s)
        client.close_handle(handle)  # the session still works


def test_an_oversized_request_is_refused_before_it_is_sent(servers):
    server = servers("--max-message-bytes", "200000")
    with wheelgait.Client(server.endpoint, request_timeout=30) as client:
        handle = client.create(pb.CreateRequest(num_envs=1)).handle
        with pytest.raises(wheelgait.ResourceExhausted, match="--max-message-bytes"):
            client.set_state(handle, [bytes(100000)] * 3)


def test_a_forked_child_gets_an_error_at_once(endpoint):
    """The child of a fork must not use the parent's socket (it hung); the parent's session
    survives the child's exit."""
    import os

    client = wheelgait.Client(endpoint)
    handle = client.create(pb.CreateRequest(num_envs=1)).handle
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        code = 3
        try:
            client.close_handle(handle)
        except wheelgait.EnvClosed as error:
            code = 0 if "forked child" in str(error) else 4
        except BaseException:
            code = 5
        finally:
            os.write(write, bytes([code]))
            os._exit(code)
    os.close(write)
    started = time.monotonic()
    _, status = os.waitpid(pid, 0)
    assert os.read(read, 1) == bytes([0]) and os.WEXITSTATUS(status) == 0
    assert time.monotonic() - started < 10
    client.close_handle(handle)  # the parent's session and handle are intact
    client.close()


def test_a_client_cannot_be_pickled_or_copied(endpoint):
    import copy
    import pickle

    with wheelgait.Client(endpoint) as client:
        with pytest.raises(TypeError, match="factory"):
            pickle.dumps(client)
        with pytest.raises(TypeError, match="cannot be copied"):
            copy.deepcopy(client)
