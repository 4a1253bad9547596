"""Exceptions that the command line turns into exit codes.

``InputError`` (exit 2) is bad input: one line, no traceback.
``NumericalFailure`` (exit 1) says where and why a solve failed; what was
computed before it has been saved by whoever raised it.
"""


class InputError(ValueError):
    """Bad user input: a scene key, a value, a file.  Exit code 2."""


class NumericalFailure(RuntimeError):
    """A solve that failed; the message says where (time, cell, quantity) and why.  Exit code 1."""

    def __init__(self, message: str, where: dict | None = None):
        super().__init__(message)
        self.where = dict(where or {})
