"""A synchronous client for wheelgait-server, with timeouts and Lazy-Pirate retries.

Each request carries (session, sequence); a retry repeats the sequence, and the server answers a
repeated sequence from its reply cache, so a retried step steps once.
"""
import itertools
import secrets

import numpy as np
import zmq

from ._proto import pb
from .errors import ServerUnavailable, WheelgaitError

PROTOCOL_VERSION = 1
PROTOCOL_MINOR = 1  # protocol 1.1


class Client:
    """One session with a server.

    endpoint: e.g. "tcp://127.0.0.1:5555". timeout_ms: per attempt. retries: attempts after the
    first. curve: optional (server_public_key, client_public_key, client_secret_key), Z85 text.
    """

    def __init__(self, endpoint, timeout_ms=5000, retries=3, curve=None, name="wheelgait-python"):
        self.endpoint = endpoint
        self.timeout_ms = int(timeout_ms)
        self.retries = int(retries)
        self.curve = curve
        self._context = zmq.Context.instance()
        self._socket = None
        self._ids = itertools.count(1)
        self.session = 0
        self._sequence = 0
        self._connect()
        reply = self._call("handshake", pb.HandshakeRequest(
            protocol_version=PROTOCOL_VERSION, protocol_minor=PROTOCOL_MINOR,
            nonce=secrets.randbits(64) | 1, client_name=name))
        self.session = reply.session
        self.capabilities = list(reply.capabilities)
        self.limits = reply.limits
        self.server_version = reply.server_version

    def _connect(self):
        if self._socket is not None:
            self._socket.close(linger=0)
        s = self._context.socket(zmq.REQ)
        s.setsockopt(zmq.LINGER, 0)
        if self.curve:
            server_key, public, secret = self.curve
            s.curve_serverkey = server_key.encode() if isinstance(server_key, str) else server_key
            s.curve_publickey = public.encode() if isinstance(public, str) else public
            s.curve_secretkey = secret.encode() if isinstance(secret, str) else secret
        s.connect(self.endpoint)
        self._socket = s

    def _call(self, field, payload):
        request = pb.Request(request_id=next(self._ids), session=self.session)
        if field != "handshake":
            self._sequence += 1
            request.sequence = self._sequence
        getattr(request, field).CopyFrom(payload)
        body = request.SerializeToString()
        for _ in range(self.retries + 1):
            self._socket.send(body)
            if self._socket.poll(self.timeout_ms, zmq.POLLIN):
                response = pb.Response()
                response.ParseFromString(self._socket.recv())
                if response.request_id != request.request_id:
                    raise WheelgaitError("MALFORMED", "reply to request %d, expected %d" %
                                         (response.request_id, request.request_id))
                kind = response.WhichOneof("payload")
                if kind == "error":
                    raise WheelgaitError(pb.StatusCode.Name(response.error.code),
                                         response.error.message)
                return getattr(response, kind)
            self._connect()  # Lazy Pirate: a fresh socket, then the same request again
        raise ServerUnavailable("no reply from %s after %d attempts" %
                                (self.endpoint, self.retries + 1))

    def create(self, num_envs=1, action_mode="stride", autoreset_mode="next_step", config=None):
        """Creates a batch; returns the CreateResponse (handle, specs, modes in force).

        config: a pb.EnvConfig, or a dict of its fields (nested dicts for sub-messages).
        """
        if isinstance(config, dict):
            message = pb.EnvConfig()
            _fill(message, config)
            config = message
        request = pb.CreateRequest(
            num_envs=num_envs,
            action_mode=pb.ActionMode.Value("ACTION_MODE_" + action_mode.upper()),
            autoreset_mode=pb.AutoresetMode.Value("AUTORESET_MODE_" + autoreset_mode.upper()))
        if config is not None:
            request.config.CopyFrom(config)
        return self._call("create", request)

    def reset(self, handle, seeds=(), mask=(), dtheta_minus=(), post_impact=()):
        return self._call("reset", pb.ResetRequest(
            handle=handle, seeds=[int(s) for s in seeds], mask=[bool(m) for m in mask],
            dtheta_minus=[float(x) for x in dtheta_minus],
            post_impact=[float(x) for x in np.ravel(post_impact)]))

    def step(self, handle, actions):
        return self._call("step", pb.StepRequest(
            handle=handle, actions=np.asarray(actions, dtype=np.float64).ravel().tolist()))

    def get_state(self, handle):
        return self._call("get_state", pb.GetStateRequest(handle=handle))

    def set_state(self, handle, states):
        return self._call("set_state", pb.SetStateRequest(handle=handle, states=list(states)))

    def close_env(self, handle):
        return self._call("close", pb.CloseRequest(handle=handle))

    def fixed_point(self, **fields):
        request = pb.FixedPointRequest()
        _fill(request, fields)
        return self._call("fixed_point", request)

    def close(self):
        if self._socket is not None:
            if self.session:
                try:  # protocol 1.1: release the session's handles and limits now
                    self.retries, self.timeout_ms = 0, min(self.timeout_ms, 1000)
                    self._call("end_session", pb.EndSessionRequest())
                except (WheelgaitError, ServerUnavailable):
                    pass
                self.session = 0
            self._socket.close(linger=0)
            self._socket = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _fill(message, values):
    for key, value in values.items():
        field = message.DESCRIPTOR.fields_by_name[key]
        if field.message_type is not None and isinstance(value, dict):
            _fill(getattr(message, key), value)
        elif field.label == field.LABEL_REPEATED:
            getattr(message, key).extend(value)
        elif field.enum_type is not None and isinstance(value, str):
            setattr(message, key, field.enum_type.values_by_name[value].number)
        else:
            setattr(message, key, value)
