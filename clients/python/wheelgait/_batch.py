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
import numpy as np

from . import _wire
from ._proto import pb
from .client import Client
from .errors import EnvClosed, ServerUnavailable, SessionLost

_RESET = pb.ResetRequest.DESCRIPTOR
_STEP = pb.StepRequest.DESCRIPTOR
_OUTCOMES = np.array([v.name[len("OUTCOME_"):].lower() if v.number else "unspecified"
                      for v in sorted(pb.Outcome.DESCRIPTOR.values, key=lambda v: v.number)])
_OUTCOME_NUMBERS = sorted(v.number for v in pb.Outcome.DESCRIPTOR.values)
assert _OUTCOME_NUMBERS == list(range(len(_OUTCOME_NUMBERS))), "Outcome numbers are not dense"

# Info flag bits (Info.flags): name -> bit.
FLAG_BITS = {"stride_ended": 1, "early_contact": 2, "out_of_bounds": 4}


def outcome_names(values):
    """Outcome enum values -> names ("impact", "lift_off", ...), vectorized."""
    values = np.asarray(values, dtype=np.int64)
    if values.size and (values.min() < 0 or values.max() >= len(_OUTCOMES)):
        bad = values[(values < 0) | (values >= len(_OUTCOMES))][0]
        raise ValueError("unknown Outcome value %d from the server" % bad)
    return _OUTCOMES[values]


def decode_info(info, num_envs):
    """An Info message (as decoded by _wire) -> dict of arrays, num_envs entries each."""
    out = {}
    for name, values in info.items():
        if name == "outcome":
            out["outcome"] = outcome_names(values)
        elif name == "flags":
            flags = values.astype(np.uint32)
            for flag, bit in FLAG_BITS.items():
                out[flag] = (flags & bit) != 0
        elif isinstance(values, np.ndarray):
            if len(values) == num_envs:
                out[name] = values
            elif len(values) and len(values) % num_envs == 0:
                out[name] = values.reshape(num_envs, -1)
        elif isinstance(values, dict):
            sub = decode_info(values, num_envs)
            if sub:
                out[name] = sub
    return out


class Batch:
    """`create` (a pb.CreateRequest) on the server at `endpoint`, with its own session."""

    def __init__(self, endpoint, create, connection, resume=False, checkpoint_interval=32):
        self.endpoint = endpoint
        self._create_request = create
        self.resume = bool(resume)
        self.checkpoint_interval = int(checkpoint_interval)
        self.client = Client(endpoint, **connection)
        self.resumes = 0  # how many times the session was restored
        self._checkpoint = None
        self._log = []
        self._op = None
        self._broken = False
        try:
            self._make_handle()
        except BaseException:
            self.client.close()
            raise

    def _make_handle(self):
        reply = self.client.create(self._create_request)
        self.handle = reply.handle
        self.created = reply
        self.num_envs = reply.num_envs
        self.obs_dim = len(reply.observation_spec.lower)
        self.act_dim = len(reply.action_spec.lower)

    # ---- requests ------------------------------------------------------------------------

    def _payload(self, kind, args):
        values = dict(args)
        values["handle"] = self.handle
        return _wire.encode(_RESET if kind == "reset" else _STEP, values)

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

    def _finish(self):
        kind, args = self._op
        self._op = None
        try:
            reply = self.client.finish(fast=True)
        except SessionLost:
            if not self.resume:
                raise
            self._restore()
            reply = self.client.call(kind, self._payload(kind, args), fast=True)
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
            self.client.set_state(self.handle, self._checkpoint)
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
        """-> (observations (n, obs_dim), info dict, reset mask)."""
        reply = self._finish()
        n = self.num_envs
        obs = reply["observation"].reshape(n, self.obs_dim)
        return obs, decode_info(reply.get("info", {}), n), reply["reset"], reply

    def begin_step(self, actions):
        self._begin("step", {"actions": actions})

    def finish_step(self):
        """-> the decoded StepResponse dict with arrays shaped per sub-environment."""
        reply = self._finish()
        n = self.num_envs
        reply["observation"] = reply["observation"].reshape(n, self.obs_dim)
        reply["info"] = decode_info(reply.get("info", {}), n)
        if self._create_request.autoreset_mode == pb.AUTORESET_MODE_SAME_STEP:
            if len(reply.get("final_observation", ())):
                reply["final_observation"] = reply["final_observation"].reshape(n, self.obs_dim)
                reply["final_info"] = decode_info(reply.get("final_info", {}), n)
            else:  # nothing ended: the same layout, masked out by autoreset
                reply["final_observation"] = np.zeros((n, self.obs_dim))
                reply["final_info"] = dict(reply["info"])
        return reply

    def get_state(self):
        if self.client is None:
            raise EnvClosed("the environment was closed")
        return list(self.client.get_state(self.handle).states)

    def set_state(self, states):
        if self.client is None:
            raise EnvClosed("the environment was closed")
        self.client.set_state(self.handle, states)
        if self.resume:
            self._checkpoint = list(states)
            self._log = []

    def close(self):
        """Closes the handle and the session (idempotent; a dead server is not waited for)."""
        client, self.client = self.client, None
        if client is None:
            return
        try:
            if not client.closed and not self._broken:
                client.close_handle(self.handle)
        except Exception:
            pass  # the server is gone or forgot us: nothing left to free
        finally:
            client.close()
