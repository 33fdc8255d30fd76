"""One environment handle on one server: its session, its requests, decoding, and resume.

A Batch owns a Client (a session of its own) and one handle of `num_envs` sub-environments.
Requests are split into begin_*() (send) and finish_*() (wait and decode), so that a vector env
spread over several servers sends to all of them before waiting for any.

Resume (resume=True): the batch keeps a checkpoint (every sub-environment's state blob, taken
every `checkpoint_interval` calls) and the resets and steps made since. When the server has lost
the session (it restarted, or the session expired) the batch opens a new session, creates the
handle again with the same request, restores the checkpoint, replays the calls since (the
environment is deterministic, so this is bit for bit the lost state) and then makes the call
that failed.
"""
import os
import threading

import numpy as np

from . import _layout, _wire
from ._proto import pb
from ._replies import aligned, decode_info
from .client import Client
from .errors import EnvClosed, InvalidArgument, ProtocolError, ServerUnavailable, SessionLost

_RESET = pb.ResetRequest.DESCRIPTOR
_STEP = pb.StepRequest.DESCRIPTOR.fields_by_name
_TAG_HANDLE = _wire.varint_bytes(_STEP["handle"].number << 3 | 0)
_TAG_ACTIONS = _wire.varint_bytes(_STEP["actions"].number << 3 | 2)
_TAG_TICKS = _wire.varint_bytes(_STEP["ticks"].number << 3 | 0) if "ticks" in _STEP else None
_F8 = np.dtype("<f8")


class SharedSessions:
    """The sessions that this thread's single environments share, per endpoint and connection
    options: each carries up to ServerLimits.max_environments_per_session handles (8 by
    default), a new one is opened when all are full and ended when its last handle closes. So
    256 single environments take 32 sessions (a default server's all), not 256. Per thread, as
    a Client is not thread-safe; per process (a forked child starts afresh)."""

    def __init__(self):
        self.pools = {}  # key -> [[client, handles], ...]

    @staticmethod
    def key(endpoint, connection):
        return endpoint, tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                      for k, v in connection.items()))

    def acquire(self, endpoint, connection):
        pool = self.pools.setdefault(self.key(endpoint, connection), [])
        for entry in pool:
            client = entry[0]
            room = client.limits.max_environments_per_session or 1
            if not client.closed and not getattr(client, "lost", False) and entry[1] < room:
                entry[1] += 1
                return client
        client = Client(endpoint, **connection)
        pool.append([client, 1])
        return client

    def release(self, client, end_session=True):
        for pool in self.pools.values():
            for k, entry in enumerate(pool):
                if entry[0] is client:
                    entry[1] -= 1
                    if entry[1] <= 0:
                        del pool[k]
                        client.close(end_session=end_session)
                    return


_SHARED = threading.local()


def shared_sessions():
    """This thread's SharedSessions (new in a forked child)."""
    mine = getattr(_SHARED, "sessions", None)
    if mine is None or _SHARED.pid != os.getpid():
        _SHARED.sessions, _SHARED.pid = SharedSessions(), os.getpid()
    return _SHARED.sessions


class Batch:
    """`create` (a pb.CreateRequest) on the server at `endpoint`: on a session of its own, on
    `client`'s (a wheelgait.Client, not owned: closing the batch closes its handle only), or
    (share=True) on one of this thread's shared sessions (see SharedSessions)."""

    def __init__(self, endpoint, create, connection, resume=False, checkpoint_interval=32,
                 client=None, share=False):
        self.endpoint = endpoint
        self._create_request = create
        self.resume = bool(resume)
        self.checkpoint_interval = int(checkpoint_interval)
        if (client is not None or share) and self.resume:
            raise ValueError("resume=True needs a session of its own (a restore opens a new "
                             "one): pass an endpoint, not a Client, or share_session=False")
        self._shared = None
        if client is not None:
            self.client, self._owned = client, False
        elif share:
            self._shared = shared_sessions()
            self.client, self._owned = self._shared.acquire(endpoint, connection), False
        else:
            self.client, self._owned = Client(endpoint, **connection), True
        self.resumes = 0  # how many times the session was restored
        self._parameters = None
        self._checkpoint = None
        self._log = []
        self._op = None
        self._broken = False
        try:
            self._make_handle()
        except BaseException:
            self._release()
            raise

    def _make_handle(self):
        reply = self.client.create(self._create_request)
        if reply.num_envs != self._create_request.num_envs:
            raise ProtocolError("%s created %d sub-environments, %d were asked for" %
                                (self.endpoint, reply.num_envs, self._create_request.num_envs))
        self.handle = reply.handle
        self.created = reply
        self.num_envs = reply.num_envs
        self.obs_dim = len(reply.observation_spec.lower)
        self.act_dim = len(reply.action_spec.lower)
        self._step_head = _TAG_HANDLE + _wire.varint_bytes(self.handle) + _TAG_ACTIONS
        self._steps = _layout.StepDecoder(
            self.num_envs, self.obs_dim,
            self._create_request.autoreset_mode == pb.AUTORESET_MODE_SAME_STEP)

    # ---- requests ------------------------------------------------------------------------

    def _payload(self, kind, args):
        if kind == "step":  # the hot one, by hand: handle, packed actions, ticks
            actions = np.ascontiguousarray(args["actions"], dtype=_F8)
            parts = [self._step_head, _wire.varint_bytes(actions.nbytes), actions]
            if "ticks" in args:
                parts += [_TAG_TICKS, _wire.varint_bytes(args["ticks"])]
            return b"".join(parts)  # the array's bytes, read through the buffer protocol
        values = dict(args)
        values["handle"] = self.handle
        return _wire.encode(_RESET, values)

    def _begin(self, kind, args):
        if self.client is None:
            raise EnvClosed("the environment was closed")
        if self._broken and self.resume:
            self._restore()
        self._op = (kind, args)
        try:
            self.client.begin(kind, self._payload(kind, args))
        except BaseException:
            self._op = None
            raise

    def _finish(self, decode=True):
        """The reply of the pending request, decoded by `decode` (a function of the payload's
        bytes) or (True) by _wire."""
        kind, args = self._op
        self._op = None
        try:
            reply = self.client.finish(fast=decode)
        except SessionLost:
            if not self.resume:
                self.client.lost = True  # a shared session: no new handles on it
                raise
            self._restore()
            reply = self.client.call(kind, self._payload(kind, args), fast=decode)
        except ServerUnavailable:
            self._broken = True  # with resume, the next call opens a new session
            raise
        if self.resume:
            self._log.append((kind, args))
            if len(self._log) >= self.checkpoint_interval:
                self._take_checkpoint()
        return reply

    def _take_checkpoint(self):
        self._checkpoint = list(self.client.get_state(self.handle).states)
        self._log = []

    def _restore(self):
        """A new session with the same handle contents (see the module docstring)."""
        self.client.reconnect()
        self._make_handle()
        if self._checkpoint is not None:
            try:
                self.client.set_state(self.handle, self._checkpoint)
            except InvalidArgument as error:
                raise SessionLost(error.code, "the new session refused the checkpoint: %s. A "
                                  "server authenticates state blobs with a secret of its own "
                                  "unless it runs with --state-key FILE: start every instance "
                                  "with the same key file to resume across restarts" %
                                  error.message, self.endpoint) from error
        for kind, args in self._log:
            self.client.call(kind, self._payload(kind, args), fast=True)
        self._broken = False
        self.resumes += 1

    def begin_reset(self, seeds=None, mask=None, dtheta_minus=None, post_impact=None):
        args = {}
        if seeds is not None:
            args["seeds"] = np.asarray(seeds, dtype=np.uint64)
        if mask is not None:
            args["mask"] = np.asarray(mask, dtype=bool)
        if dtheta_minus is not None:
            args["dtheta_minus"] = np.asarray(dtheta_minus, dtype=np.float64)
        if post_impact is not None:
            args["post_impact"] = np.asarray(post_impact, dtype=np.float64).ravel()
        self._begin("reset", args)

    def finish_reset(self):
        """-> (observations (n, obs_dim), info dict, reset mask, the decoded reply)."""
        reply = self._finish()
        n = self.num_envs
        obs = aligned(reply["observation"]).reshape(n, self.obs_dim)
        info = decode_info(reply.get("info", {}), n)
        info.pop("episode", None)  # statistics belong to steps that end an episode
        self._keep_parameters(info)
        for name in ("terminated", "truncated"):  # a start that is already over
            if len(reply.get(name, ())) == n:
                info[name] = reply[name]
        return obs, info, reply["reset"], reply

    def begin_step(self, actions, ticks=1):
        # Resume replays the logged steps: their actions as sent, not as the caller's buffer
        # (often reused in place) holds them by then.
        args = {"actions": np.array(actions, dtype=_F8) if self.resume else actions}
        if ticks != 1:
            args["ticks"] = int(ticks)
        self._begin("step", args)

    def finish_step(self):
        """-> the decoded StepResponse dict with arrays shaped per sub-environment (see
        _replies.finish_step; _layout decodes it)."""
        return self._finish(self._decode_step)

    def _decode_step(self, view):
        return self._steps.decode(view, self._keep_parameters)

    def _keep_parameters(self, info):
        """The server sends the episode parameters only when some sub-environment was reset;
        every info here carries them (they change only at resets), so infos of batches on
        several servers line up."""
        if "parameters" in info:
            self._parameters = info["parameters"]
        elif getattr(self, "_parameters", None) is not None:
            info["parameters"] = self._parameters

    def get_state(self):
        if self.client is None:
            raise EnvClosed("the environment was closed")
        return list(self.client.get_state(self.handle).states)

    def set_state(self, states):
        if self.client is None:
            raise EnvClosed("the environment was closed")
        self.client.set_state(self.handle, states)
        self._parameters = None  # the restored episodes may have others
        if self.resume:
            self._checkpoint = list(states)
            self._log = []

    def close(self):
        """Ends the session, which closes the handle, or on a shared session closes the handle
        (idempotent; a dead server is not waited for)."""
        if self.client is not None:
            if not self._owned and not self._broken and not self.client.closed and \
                    not getattr(self.client, "lost", False) and getattr(self, "handle", None):
                try:
                    self.client.call("close", pb.CloseRequest(handle=self.handle),
                                     limit=min(1.0, self.client.timeout))
                except Exception:
                    pass  # the server is gone or the session ended: nothing left to free
            self._release()

    def _release(self):
        client, self.client = self.client, None
        if client is None:
            return
        if self._owned:
            client.close(end_session=not self._broken)
        elif self._shared is not None:
            self._shared.release(client, end_session=not self._broken)
