"""
Ctrl-C and SIGTERM while a bag is written: a flag the write loop checks, never an exception.

An exception raised by a signal handler can land anywhere (inside a compression thread's
wait, the writer's close, a rename) and leave an output that looks complete or none at all.
:class:`StopSignals` only records the signal; the writer checks :attr:`StopSignals.signal`
between chunks or messages, then finishes its bag as ``<output>.incomplete`` with the
``INCOMPLETE_KEY`` mark (:func:`finish_incomplete`), which every reader honours.  A second
signal during that finish is recorded too, so nothing is half-renamed.
"""
from __future__ import annotations

import os
import signal
import threading

from gyro_platform.bag.writer import free_name, INCOMPLETE_KEY


class StopSignals:
    """Within ``with``: SIGINT and SIGTERM set :attr:`signal` (main thread only)."""

    def __init__(self):
        self.signal: int | None = None
        self._previous: dict = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._set)
        return self

    def _set(self, signum, frame) -> None:
        self.signal = signum

    def __exit__(self, *exc) -> bool:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        return False


def finish_incomplete(writer, partial: str, output: str, why: str) -> str:
    """Mark ``writer``'s bag incomplete (``why``), close it, rename ``partial``; the new name."""
    writer.custom_data[INCOMPLETE_KEY] = why
    writer.close()
    kept = free_name(output + '.incomplete')
    os.rename(partial, kept)
    return kept


__all__ = ['StopSignals', 'finish_incomplete']
