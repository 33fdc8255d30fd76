"""One session with a wheelgait-server, over a ZeroMQ DEALER socket.

Liveness: the socket sends ZMTP heartbeats (PING) every `heartbeat_interval`; libzmq answers them
in the server's I/O thread even while its workers are busy, so a slow server stays connected and
is waited for (up to `request_timeout`), while a dead one (killed: the connection drops at once;
frozen or unreachable: heartbeats go unanswered) is reported as ServerUnavailable within
`timeout` seconds. A socket monitor tells the client when the connection drops and comes back.

Retries: each request carries (session, sequence); after the connection comes back the pending
request is sent again with the same sequence, and the server answers a repeated sequence from
its reply cache, so a retried step steps once.
"""
import itertools
import math
import os
import secrets
import time

import numpy as np
import zmq
from zmq.utils.monitor import recv_monitor_message

from . import _decode, _heartbeat, _wire
from ._proto import pb
from .errors import (EnvClosed, ProtocolError, ServerTimeout, ServerUnavailable, SessionLost,
                     server_error)

PROTOCOL_VERSION = 1
PROTOCOL_MINOR = 1  # protocol 1.1

_RESPONSE_FIELDS = {f.number: f.name for f in pb.Response.DESCRIPTOR.fields}
_RESPONSE_CLASSES = {f.name: f.message_type._concrete_class
                     for f in pb.Response.DESCRIPTOR.fields if f.message_type is not None}
_RESPONSE_DESCRIPTORS = {f.name: f.message_type
                         for f in pb.Response.DESCRIPTOR.fields if f.message_type is not None}
_F_REQUEST_ID = pb.Response.DESCRIPTOR.fields_by_name["request_id"].number
_F_SESSION = pb.Response.DESCRIPTOR.fields_by_name["session"].number
_STATUS_NAMES = {v.number: v.name for v in pb.StatusCode.DESCRIPTOR.values}
_REQUEST_FIELDS = pb.Request.DESCRIPTOR.fields_by_name
_TAG_REQUEST_ID = _wire.varint_bytes(_REQUEST_FIELDS["request_id"].number << 3 | 0)
_TAG_SESSION = _wire.varint_bytes(_REQUEST_FIELDS["session"].number << 3 | 1)
_TAG_SEQUENCE = _wire.varint_bytes(_REQUEST_FIELDS["sequence"].number << 3 | 0)
_PAYLOAD_TAGS = {f.name: _wire.varint_bytes(f.number << 3 | 2)
                 for f in pb.Request.DESCRIPTOR.fields if f.message_type is not None}
_SLICE_MS = 50  # longest wait between two looks at the connection's state
_MONITORED = (zmq.EVENT_HANDSHAKE_SUCCEEDED | zmq.EVENT_DISCONNECTED | zmq.EVENT_CLOSED |
              zmq.EVENT_CONNECT_RETRIED | zmq.EVENT_MONITOR_STOPPED |
              getattr(zmq, "EVENT_HANDSHAKE_FAILED_NO_DETAIL", 0) |
              getattr(zmq, "EVENT_HANDSHAKE_FAILED_PROTOCOL", 0) |
              getattr(zmq, "EVENT_HANDSHAKE_FAILED_AUTH", 0))
_FAILED = (getattr(zmq, "EVENT_HANDSHAKE_FAILED_NO_DETAIL", 0) |
           getattr(zmq, "EVENT_HANDSHAKE_FAILED_PROTOCOL", 0) |
           getattr(zmq, "EVENT_HANDSHAKE_FAILED_AUTH", 0))


class Client:
    """A session with one server.

    endpoint: e.g. "tcp://127.0.0.1:5555" or "ipc:///tmp/wheelgait.sock"; None: the process's
        embedded server ($WHEELGAIT_ENDPOINT if set).
    timeout: seconds without a connection (refused, dropped, heartbeats unanswered) after which
        a call raises ServerUnavailable; also the wait for the first connection. Default 5.
    request_timeout: the longest wait for one reply from a live server [s]; None: no limit.
        Default 300 (a 100 x 100 sweep takes about 5 s on one thread).
    heartbeat_interval: seconds between ZMTP heartbeats; default timeout / 5 (at most 1 s).
    curve: optional (server_public_key, client_public_key, client_secret_key), Z85 text.
    name: the client name in the server's log.
    heartbeats: opt in to the server's peer timeout (ServerLimits.peer_timeout_ms, about 10 s):
        a background thread of this process sends heartbeats for the session, and the server
        ends it within the peer timeout once this process is gone (killed, frozen, unplugged)
        instead of after the idle timeout (600 s). False: the idle timeout, as old clients.

    A Client is not thread-safe; use one per thread.
    """

    def __init__(self, endpoint=None, *, timeout=5.0, request_timeout=300.0,
                 heartbeat_interval=None, curve=None, name="wheelgait-python",
                 heartbeats=True):
        if endpoint is None:  # the process's embedded server (wheelgait.embedded)
            from .embedded import default_endpoint

            endpoint = default_endpoint()
        if not isinstance(endpoint, str) or "://" not in endpoint:
            raise ValueError("endpoint must be a ZeroMQ endpoint such as 'tcp://127.0.0.1:5555', "
                             "got %r" % (endpoint,))
        self.endpoint = endpoint
        self.timeout = _positive("timeout", timeout)
        self.request_timeout = (None if request_timeout is None else
                                _positive("request_timeout", request_timeout))
        if heartbeat_interval is None:
            heartbeat_interval = min(1.0, self.timeout / 5)
        self.heartbeat_interval = _positive("heartbeat_interval", heartbeat_interval)
        if curve is not None and len(curve) != 3:
            raise ValueError("curve must be (server_public_key, client_public_key, "
                             "client_secret_key)")
        self.curve = curve
        self.name = name
        self.heartbeats = bool(heartbeats)
        self.peer_timeout_ms = 0
        self._context = zmq.Context.instance()
        self._socket = None
        self._monitor = None
        self._ids = itertools.count(1)
        self._sequence = 0
        self._pending = None
        self.session = 0
        self.closed = False
        self._pid = os.getpid()
        self._open_socket()
        self.handshake()

    # ---- connection ---------------------------------------------------------------------

    def _open_socket(self):
        s = self._context.socket(zmq.DEALER)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.RECONNECT_IVL, 100)
        s.setsockopt(zmq.RECONNECT_IVL_MAX, 500)
        ivl = max(1, int(self.heartbeat_interval * 1000))
        s.setsockopt(zmq.HEARTBEAT_IVL, ivl)
        s.setsockopt(zmq.HEARTBEAT_TIMEOUT, max(ivl, int(self.timeout * 500)))
        s.setsockopt(zmq.HEARTBEAT_TTL, max(ivl, int(self.timeout * 500)) // 100 * 100 or 100)
        s.setsockopt(zmq.HANDSHAKE_IVL, max(100, int(self.timeout * 1000)))
        s.setsockopt(zmq.RCVTIMEO, _SLICE_MS)  # finish()'s first wait
        if self.curve:
            server_key, public, secret = (k.encode() if isinstance(k, str) else k
                                          for k in self.curve)
            s.curve_serverkey = server_key
            s.curve_publickey = public
            s.curve_secretkey = secret
        self._monitor = s.get_monitor_socket(_MONITORED)
        s.connect(self.endpoint)
        self._socket = s
        self._poller = zmq.Poller()  # kept: Socket.poll() would build one per call
        self._poller.register(s, zmq.POLLIN)
        self._slow_poller = zmq.Poller()  # replies and connection events, for long waits
        self._slow_poller.register(s, zmq.POLLIN)
        self._slow_poller.register(self._monitor, zmq.POLLIN)
        self._up = False
        self._ever_up = False
        self._down_since = time.monotonic()
        self._epoch = 0  # connections lost since the socket was opened
        self._last_event = "connecting"

    def _close_socket(self):
        if self._socket is not None:
            try:
                self._socket.disable_monitor()
            except zmq.ZMQError:
                pass
            self._monitor.close(linger=0)
            self._socket.close(linger=0)
            self._socket = self._monitor = None

    def _drain_monitor(self):
        while True:
            try:
                event = recv_monitor_message(self._monitor, zmq.NOBLOCK)
            except zmq.Again:
                return
            kind = event["event"]
            if kind == zmq.EVENT_HANDSHAKE_SUCCEEDED:
                self._up = True
                self._ever_up = True
                self._last_event = "connected"
            elif kind in (zmq.EVENT_DISCONNECTED, zmq.EVENT_CLOSED) or kind & _FAILED:
                if self._up:
                    self._epoch += 1
                    self._down_since = time.monotonic()
                self._up = False
                self._last_event = ("connection lost" if kind == zmq.EVENT_DISCONNECTED else
                                    "handshake failed" if kind & _FAILED else "closed")
            elif kind == zmq.EVENT_CONNECT_RETRIED:
                if not self._up:
                    self._last_event = ("connection lost, reconnecting" if self._ever_up else
                                        "connection refused, retrying")

    def _unavailable_deadline(self):
        if self._up:
            return None
        # The first connection may take the whole timeout; after a drop, half of it went to
        # the heartbeats that found the server gone.
        return self._down_since + (self.timeout if not self._ever_up else self.timeout / 2)

    # ---- requests -----------------------------------------------------------------------

    def begin(self, field, payload=b""):
        """Sends a request (payload: a protobuf message or its serialized bytes) and returns at
        once; finish() waits for its reply. One request at a time."""
        if self.closed:
            raise EnvClosed("this wheelgait client was closed")
        self._check_process()
        if self._pending is not None:
            raise RuntimeError("a request is already pending; call finish() first")
        if not isinstance(payload, (bytes, bytearray, memoryview)):
            payload = payload.SerializeToString()
        limit = getattr(getattr(self, "limits", None), "max_message_bytes", 0)
        if limit and len(payload) + 64 > limit:
            from .errors import ResourceExhausted

            raise ResourceExhausted(
                "STATUS_CODE_RESOURCE_EXHAUSTED",
                "the %s request is %d bytes, above the server's max_message_bytes of %d "
                "(ServerLimits): split it (fewer sub-environments per handle or server) or start "
                "the server with a larger --max-message-bytes" % (field, len(payload), limit),
                self.endpoint)
        request_id = next(self._ids)
        # The envelope by hand (Request: request_id, session, sequence, then the payload).
        varint = _wire.varint_bytes
        if field != "handshake":
            self._sequence += 1
            body = b"".join((_TAG_REQUEST_ID, varint(request_id), _TAG_SESSION,
                             self.session.to_bytes(8, "little"), _TAG_SEQUENCE,
                             varint(self._sequence), _PAYLOAD_TAGS[field],
                             varint(len(payload)), payload))
        else:
            body = b"".join((_TAG_REQUEST_ID, varint(request_id), _TAG_SESSION,
                             self.session.to_bytes(8, "little"), _PAYLOAD_TAGS[field],
                             varint(len(payload)), payload))
        self._socket.send(body, copy=len(body) < 65536)
        self._pending = (request_id, body, field, time.monotonic(), self._epoch)
        return request_id

    def finish(self, fast=False, limit=None):
        """Waits for the pending request's reply and returns its payload: the protobuf message,
        or (fast=True) a dict of numpy arrays decoded by _decode (views of the received frame),
        or (fast a function) what fast(the payload's bytes, a memoryview) returns. Raises
        ServerError subclasses on a Status reply, ServerUnavailable, ServerTimeout. limit: at
        most this many seconds in all (for requests that must not hold the caller up, such as
        ending a session)."""
        request_id, body, field, started, epoch = self._pending
        hard = None if limit is None else started + limit
        socket = self._socket
        poll = self._poller.poll
        wait_ms = _SLICE_MS
        first = True
        try:
            while True:
                # The usual case costs one recv, which waits up to a slice (RCVTIMEO). Without
                # a reply within a slice, the connection's state (monitor events, deadlines) is
                # looked at, and the client then sleeps until a reply, a connection event or
                # the next deadline.
                frame = None
                if first:
                    first = False
                    try:
                        frame = socket.recv(copy=False)
                    except zmq.Again:
                        pass
                elif poll(wait_ms):
                    frame = socket.recv(copy=False)
                if frame is not None:
                    result = self._parse(frame.buffer, request_id, field, fast)
                    if result is _BUSY:
                        # The session still serves an earlier request that we gave up on
                        # (ServerTimeout): ask again shortly, within this request's limit.
                        waited = time.monotonic() - started
                        most = min(x for x in (limit, self.request_timeout, math.inf)
                                   if x is not None)
                        if waited >= most:
                            raise ServerTimeout("%s: the session was still busy after %.1f s"
                                                " (the %s request was not served)" %
                                                (self.endpoint, waited, field))
                        time.sleep(0.02)
                        socket.send(body, copy=len(body) < 65536)
                    elif result is not _STALE:
                        return result
                    continue
                self._drain_monitor()
                now = time.monotonic()
                if hard is not None and now >= hard:
                    if not self._up:
                        raise ServerUnavailable("%s: no connection (%s) within %.1f s for the %s"
                                                " reply" % (self.endpoint, self._last_event,
                                                            limit, field))
                    raise ServerTimeout("%s: no %s reply within %.1f s" %
                                        (self.endpoint, field, limit))
                if not self._up:
                    if now >= self._unavailable_deadline():
                        raise ServerUnavailable(
                            "%s: no connection for %.1f s (timeout %.1f s; %s) while waiting for"
                            " the %s reply" % (self.endpoint, now - self._down_since,
                                               self.timeout, self._last_event, field))
                elif epoch != self._epoch:  # the connection came back: send again
                    socket.send(body, copy=len(body) < 65536)
                    epoch = self._epoch
                    self._pending = (request_id, body, field, started, epoch)
                if self.request_timeout is not None and now - started >= self.request_timeout:
                    raise ServerTimeout(
                        "%s: the server is alive but sent no %s reply within %.1f s "
                        "(request_timeout)" % (self.endpoint, field, self.request_timeout))
                deadlines = [now + 1.0]
                if not self._up:
                    deadlines.append(self._unavailable_deadline())
                if self.request_timeout is not None:
                    deadlines.append(started + self.request_timeout)
                if hard is not None:
                    deadlines.append(hard)
                wait_ms = max(1, int((min(deadlines) - now) * 1000) + 1)
                poll = self._slow_poll
        finally:
            if self._pending is not None and self._pending[0] == request_id:
                self._pending = None

    def _slow_poll(self, timeout_ms):
        """Waits for a reply or a connection event; True if a reply is ready."""
        events = dict(self._slow_poller.poll(timeout_ms))
        return self._socket in events

    def call(self, field, payload=b"", fast=False, limit=None):
        """begin() then finish()."""
        self.begin(field, payload)
        return self.finish(fast, limit)

    def _parse(self, data, request_id, field, fast):
        try:
            parts = _wire.split(data)
        except _wire.WireError as error:
            raise ProtocolError("%s: unreadable reply: %s" % (self.endpoint, error))
        got_id = 0
        kind = raw = None
        for number, value in parts:
            if number == _F_REQUEST_ID:
                got_id = value
            elif number in _RESPONSE_FIELDS and isinstance(value, memoryview):
                kind, raw = _RESPONSE_FIELDS[number], value
        if got_id != request_id:
            if got_id == 0 and kind == "error":
                # The server could not read the request (too large, malformed) and so could not
                # echo its id: with one request in flight, the error is that request's.
                status = pb.Status.FromString(bytes(raw))
                raise server_error(_STATUS_NAMES.get(status.code, str(status.code)),
                                   "%s (the reply to the %s request, which the server could "
                                   "not read)" % (status.message, field), self.endpoint)
            return _STALE  # a late duplicate of an earlier request's reply
        if kind is None:
            raise ProtocolError("%s: reply to request %d has no payload" %
                                (self.endpoint, request_id))
        if kind == "error":
            status = pb.Status.FromString(bytes(raw))
            name = _STATUS_NAMES.get(status.code, str(status.code))
            if (name.endswith(("RESOURCE_EXHAUSTED", "ABORTED")) and
                    "still in flight" in status.message):
                return _BUSY  # the session's queue is full (servers before 1.1.x: ABORTED)
            error = server_error(name, status.message, self.endpoint)
            if name.endswith("NOT_FOUND") and status.message.startswith("unknown session"):
                error = SessionLost(name, status.message, self.endpoint)
            raise error
        if kind != field:
            raise ProtocolError("%s: a %s reply to a %s request" % (self.endpoint, kind, field))
        if callable(fast):
            return fast(raw)
        if fast:  # in place: a frame received with copy=False is this reply's own memory
            return _decode.decode(_RESPONSE_DESCRIPTORS[kind], raw, copy=False)
        return _RESPONSE_CLASSES[kind].FromString(bytes(raw))

    # ---- the protocol -------------------------------------------------------------------

    def handshake(self):
        """Opens a session (protocol 1.1) with a fresh random nonce, so that a resent handshake
        returns the same session; returns the HandshakeResponse."""
        _heartbeat.unregister(self)
        self.session = 0
        self._sequence = 0
        self.nonce = secrets.randbits(64) | 1
        reply = self.call("handshake", pb.HandshakeRequest(
            protocol_version=PROTOCOL_VERSION, protocol_minor=PROTOCOL_MINOR, nonce=self.nonce,
            client_name=self.name, heartbeats=self.heartbeats))
        self.session = reply.session
        self.peer_timeout_ms = reply.peer_timeout_ms  # 0: an old server, or not opted in
        if self.peer_timeout_ms:
            _heartbeat.register(self, self.peer_timeout_ms)
        self.protocol_version = (reply.protocol_version, reply.protocol_minor)
        self.capabilities = list(reply.capabilities)
        self.limits = reply.limits
        self.server_version = reply.server_version
        return reply

    def end_session(self, limit=None):
        """Ends the session: the server closes its handles and frees its slot at once."""
        if not self.session:
            return None
        try:
            return self.call("end_session", pb.EndSessionRequest(), limit=limit)
        finally:
            _heartbeat.unregister(self)
            self.session = 0

    def reconnect(self):
        """A fresh socket and a new session (after ServerUnavailable or SessionLost)."""
        self._pending = None
        self._close_socket()
        self._open_socket()
        return self.handshake()

    def create(self, request):
        """CreateRequest -> CreateResponse."""
        return self.call("create", request)

    def close_handle(self, handle):
        return self.call("close", pb.CloseRequest(handle=handle))

    def get_state(self, handle):
        return self.call("get_state", pb.GetStateRequest(handle=handle))

    def set_state(self, handle, states):
        return self.call("set_state", pb.SetStateRequest(handle=handle, states=list(states)))

    def fixed_point(self, request):
        return self.call("fixed_point", request)

    def multipliers(self, request):
        return self.call("multipliers", request)

    def sweep(self, request):
        return self.call("sweep", request)

    def _check_process(self):
        if os.getpid() != self._pid:
            raise EnvClosed(
                "this wheelgait client (session %#x) was made in process %d; a forked child "
                "(process %d) cannot use its socket or session. Make the environment in the "
                "child (pass a factory such as functools.partial(wheelgait.WheelGaitEnv, ...) "
                "or use multiprocessing's 'spawn' or 'forkserver' start method)" %
                (self.session, self._pid, os.getpid()))

    def __reduce__(self):
        raise TypeError("a wheelgait.Client holds a ZeroMQ socket and a server session and "
                        "cannot be pickled; pass a factory that makes one (e.g. "
                        "functools.partial(wheelgait.Client, %r)) instead" % (self.endpoint,))

    def __deepcopy__(self, memo):
        raise TypeError("a wheelgait.Client is one server session and cannot be copied; make "
                        "another with wheelgait.Client(%r)" % (self.endpoint,))

    def close(self, end_session=True):
        """Ends the session (waiting at most about a second, so a dead server does not hold
        the caller up) and closes the socket. Idempotent. In a forked child it only forgets
        the parent's socket (the parent's session is the parent's)."""
        if self.closed:
            return
        if os.getpid() != getattr(self, "_pid", os.getpid()):
            self.closed = True
            self._socket = self._monitor = None  # the parent's: never closed from here
            return
        self._pending = None
        from .embedded import STOPPED

        if self.endpoint in STOPPED:
            end_session = False  # the embedded server is gone: nobody to tell
        try:
            if end_session and self.session and self._socket is not None:
                self.end_session(limit=min(1.0, self.timeout))
        except Exception:
            pass  # the server is gone or already forgot us: nothing left to free
        finally:
            _heartbeat.unregister(self)
            self.closed = True
            self._close_socket()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass

    def __repr__(self):
        return "Client(%r, session=%#x%s)" % (self.endpoint, self.session,
                                              ", closed" if self.closed else "")


_STALE = object()
_BUSY = object()


def _positive(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise TypeError("%s must be a number of seconds, got %r" % (name, value))
    if not value > 0 or not np.isfinite(value):
        raise ValueError("%s must be a positive number of seconds, got %r" % (name, value))
    return value
