"""One-line progress on a terminal; silent otherwise or with --quiet."""

from __future__ import annotations

import logging
import sys
import time


class Progress:
    """Rewrites one stderr line at most every ``interval`` seconds."""

    def __init__(self, enabled: bool | None = None, interval: float = 0.2, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.interval = interval
        self._last = 0.0
        self._shown = False
        self._text = ""

    def update(self, text: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if force or now - self._last >= self.interval:
            global _ACTIVE
            _ACTIVE = self
            self._text = text
            self.stream.write("\r\x1b[2K" + text)
            self.stream.flush()
            self._last = now
            self._shown = True

    def done(self) -> None:
        global _ACTIVE
        if _ACTIVE is self:
            _ACTIVE = None
        if self.enabled and self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False


#: the progress line now on screen, if any (log lines step around it)
_ACTIVE: Progress | None = None


class ProgressAwareHandler(logging.StreamHandler):
    """A stderr log handler that never glues a log line onto the progress line.

    It clears the progress line, writes the record on a line of its own, and
    redraws the progress text below it.
    """

    def __init__(self):
        super().__init__(sys.stderr)

    def emit(self, record):
        p = _ACTIVE
        if p is not None and p._shown and p.stream is self.stream:
            self.stream.write("\r\x1b[2K")
            super().emit(record)
            self.stream.write(p._text)
            self.stream.flush()
        else:
            super().emit(record)
