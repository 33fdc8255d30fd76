"""Heartbeats of this process's sessions, so that a server ends them within seconds once the
process is gone (issue 20).

A session opened with HandshakeRequest.heartbeats = true ends on the server after
peer_timeout_ms (default 10 s) without a request or a HeartbeatRequest; one of an old client
keeps the idle timeout (600 s). Requests alone cannot keep a session alive: a learner may
compute for minutes between two steps. So one daemon thread per process sends a
HeartbeatRequest for every registered session every peer_timeout / 4, on sockets of its own
(ZeroMQ sockets belong to one thread; the Clients' sockets stay in theirs), one DEALER per
endpoint (and CURVE keys: the server checks the key that owns the session). A SIGKILLed or
vanished process sends nothing more, and its sessions end peer_timeout later.

The thread runs as long as some session is registered, holds the GIL only to send a few bytes,
and is gone in a forked child (whose inherited Clients refuse to work anyway).
"""
import itertools
import os
import threading

import zmq

from . import _wire
from ._proto import pb

_REQUEST = pb.Request.DESCRIPTOR.fields_by_name
_HEAD = _wire.varint_bytes(_REQUEST["request_id"].number << 3 | 0)
_SESSION = _wire.varint_bytes(_REQUEST["session"].number << 3 | 1)
_BODY = _wire.varint_bytes(_REQUEST["heartbeat"].number << 3 | 2) + b"\x00"


class _Beater:
    def __init__(self):
        self.pid = os.getpid()
        self.lock = threading.Lock()
        self.sessions = {}  # key -> (endpoint, curve, session id, interval s)
        self.wake = threading.Condition(self.lock)
        self.thread = None
        self.ids = itertools.count(1)
        self.sent = 0  # heartbeats sent (for tests)

    def register(self, key, endpoint, curve, session, interval):
        with self.lock:
            self.sessions[key] = (endpoint, curve, session, interval)
            if self.thread is None:
                self.thread = threading.Thread(target=self._run, name="wheelgait-heartbeats",
                                               daemon=True)
                self.thread.start()
            self.wake.notify()

    def unregister(self, key):
        with self.lock:
            self.sessions.pop(key, None)

    def _run(self):
        context = zmq.Context.instance()
        sockets = {}
        try:
            while True:
                with self.lock:
                    if not self.sessions:
                        self.thread = None
                        return
                    beats = list(self.sessions.values())
                for endpoint, curve, session, _ in beats:
                    where = (endpoint, curve)
                    socket = sockets.get(where)
                    if socket is None:
                        socket = sockets[where] = _socket(context, endpoint, curve)
                    body = b"".join((_HEAD, _wire.varint_bytes(next(self.ids)), _SESSION,
                                     session.to_bytes(8, "little"), _BODY))
                    try:
                        socket.send(body, zmq.NOBLOCK)
                        self.sent += 1
                    except zmq.ZMQError:
                        pass  # not connected (yet, or any more): the next round tries again
                for socket in sockets.values():  # the replies say nothing we need
                    while True:
                        try:
                            socket.recv(zmq.NOBLOCK)
                        except zmq.ZMQError:
                            break
                with self.lock:
                    if self.sessions:
                        self.wake.wait(min(s[3] for s in self.sessions.values()))
        finally:
            for socket in sockets.values():
                socket.close(linger=0)


def _socket(context, endpoint, curve):
    s = context.socket(zmq.DEALER)
    s.setsockopt(zmq.LINGER, 0)
    s.setsockopt(zmq.SNDHWM, 64)
    s.setsockopt(zmq.RECONNECT_IVL, 100)
    s.setsockopt(zmq.RECONNECT_IVL_MAX, 1000)
    if curve:
        server_key, public, secret = (k.encode() if isinstance(k, str) else k for k in curve)
        s.curve_serverkey = server_key
        s.curve_publickey = public
        s.curve_secretkey = secret
    s.connect(endpoint)
    return s


_BEATER = None
_GLOBAL = threading.Lock()


def beater():
    """This process's heartbeat thread's state (a new one after a fork)."""
    global _BEATER
    with _GLOBAL:
        if _BEATER is None or _BEATER.pid != os.getpid():
            _BEATER = _Beater()
        return _BEATER


def register(client, peer_timeout_ms):
    """Heartbeats for client's session every peer_timeout / 4 (at least every 50 ms)."""
    interval = max(0.05, peer_timeout_ms / 4000.0)
    beater().register(id(client), client.endpoint,
                      tuple(client.curve) if client.curve else None, client.session, interval)


def unregister(client):
    beater().unregister(id(client))
