"""Ctrl-C and SIGTERM during training: the first one asks the run to stop at the next step (so a checkpoint is
saved); a second Ctrl-C interrupts at once."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class StopRequest:
    """Set by the signal handlers; polled by :class:`biped.rl.callbacks.StopFlagCallback`."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self) -> bool:
        return self.signal is not None


@contextmanager
def graceful_stop() -> Iterator[StopRequest]:
    """Install the handlers for the duration of a training run and restore the previous ones after."""
    request = StopRequest()

    def handler(signum: int, frame: FrameType | None) -> None:
        if request.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        request.signal = signum

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
