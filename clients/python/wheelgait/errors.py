"""Errors raised by the client."""


class WheelgaitError(RuntimeError):
    """The server answered with a Status: `code` is the StatusCode name, `message` its text."""

    def __init__(self, code, message):
        super().__init__("%s: %s" % (code, message))
        self.code = code
        self.message = message


class ServerUnavailable(RuntimeError):
    """No reply within the timeout after every retry."""
