"""Ctrl-C that stops a run between steps, so the outputs and the checkpoint agree.

The first SIGINT only sets a flag: the runner finishes the step in progress, writes
its history row, frame and checkpoint, and stops.  A second SIGINT interrupts at once
(KeyboardInterrupt), for a step that takes too long.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading

log = logging.getLogger(__name__)


class StopRequest:
    requested = False


@contextlib.contextmanager
def stop_between_steps():
    """Yield a :class:`StopRequest` whose ``requested`` turns True on the first SIGINT."""
    req = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield req
        return

    def handler(signum, frame):
        if req.requested:
            raise KeyboardInterrupt
        req.requested = True
        log.warning("interrupt: stopping after the current step (press Ctrl-C again to stop now)")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield req
    finally:
        signal.signal(signal.SIGINT, previous)
