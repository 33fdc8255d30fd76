"""The exceptions of the wheelgait client.

    WheelgaitError                      every error of this package
    ├── ServerError                     the server answered with a Status (.code, .message)
    │   ├── InvalidArgument (ValueError)    bad sizes, NaN, out of range, bad configuration
    │   ├── NotFound (LookupError)          unknown session or handle
    │   │   └── SessionLost                 the server no longer knows the session (restarted,
    │   │                                   ended or idle-expired) and resume=False
    │   ├── ResourceExhausted               a server limit would be exceeded
    │   └── FailedPrecondition              e.g. a step before reset, version mismatch
    ├── ServerUnavailable (ConnectionError) no connection to the server for `timeout` seconds
    ├── ServerTimeout (TimeoutError)        connected and alive, but no reply in request_timeout
    ├── EnvClosed                           a call on a closed environment
    └── ProtocolError                       a reply that does not parse or does not match

Client-side validation (unknown config keys or reset options, wrong action shapes) raises plain
ValueError / TypeError before anything is sent.
"""


class WheelgaitError(Exception):
    """Base class of every error raised by the wheelgait client."""


class ServerError(WheelgaitError):
    """The server answered with a Status.

    code: the StatusCode name, e.g. "STATUS_CODE_INVALID_ARGUMENT"; message: the server's text,
    which names the offending values; endpoint: the server that answered.
    """

    def __init__(self, code, message, endpoint=""):
        where = " (%s)" % endpoint if endpoint else ""
        super().__init__("%s: %s%s" % (code, message, where))
        self.code = code
        self.message = message
        self.endpoint = endpoint


class InvalidArgument(ServerError, ValueError):
    """STATUS_CODE_INVALID_ARGUMENT: the server refused a value (it changed nothing)."""


class NotFound(ServerError, LookupError):
    """STATUS_CODE_NOT_FOUND: unknown session or handle."""


class ResourceExhausted(ServerError):
    """STATUS_CODE_RESOURCE_EXHAUSTED: a server limit (sessions, sub-environments) is reached."""


class FailedPrecondition(ServerError):
    """STATUS_CODE_FAILED_PRECONDITION: e.g. a step before the first reset."""


class SessionLost(NotFound):
    """The server no longer knows this session: it restarted or closed the idle session.

    Create the environment with resume=True to have the client open a new session and restore
    every sub-environment instead.
    """


class ServerUnavailable(WheelgaitError, ConnectionError):
    """No connection to the server (refused, dropped, or heartbeats unanswered) for `timeout` s."""


class ServerTimeout(WheelgaitError, TimeoutError):
    """The server is alive (it answers heartbeats) but sent no reply within request_timeout."""


class EnvClosed(WheelgaitError, RuntimeError):
    """A call on an environment (or client) after close()."""


class ProtocolError(WheelgaitError):
    """A reply that does not parse, or that answers another request."""


_BY_CODE = {
    "INVALID_ARGUMENT": InvalidArgument,
    "NOT_FOUND": NotFound,
    "RESOURCE_EXHAUSTED": ResourceExhausted,
    "FAILED_PRECONDITION": FailedPrecondition,
}


def server_error(code_name, message, endpoint=""):
    """The ServerError subclass for a StatusCode name."""
    suffix = code_name[len("STATUS_CODE_"):] if code_name.startswith("STATUS_CODE_") else code_name
    return _BY_CODE.get(suffix, ServerError)(code_name, message, endpoint)
