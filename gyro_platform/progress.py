"""
Progress bars of the long runs (sweep, budget, the first numba compile), on stderr.

A tqdm bar when stderr is a terminal; otherwise nothing, or with ``lines=True`` one line per
step (a log then shows where a long silent step is).  Output on stdout is never touched, so a
table piped on stays clean.
"""
from __future__ import annotations

import shutil
import sys
import threading


class ProgressBar:
    """Steps of a run: :meth:`label` (what runs now), :meth:`step` or :meth:`done` (count)."""

    def __init__(self, total: int, desc: str, unit: str = 'it', lines: bool = False,
                 stream=None):
        self.total, self.desc, self.unit = int(total), desc, unit
        self.stream = stream if stream is not None else sys.stderr
        self.count = 0
        self._bar = None
        self._lines = False
        if _isatty(self.stream):
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream,
                             mininterval=0.5, leave=True, **_size())
        else:
            self._lines = lines

    def step(self) -> None:
        """Count one step done."""
        self.done(self.count + 1)

    def label(self, label: str) -> None:
        """Say what runs now (before it runs: a compile may take a minute)."""
        if self._bar is not None:
            self._bar.set_postfix_str(label, refresh=True)
        elif self._lines:
            print(f'{self.desc}: {self.count + 1}/{self.total} {label}', file=self.stream,
                  flush=True)

    def done(self, count: int, total: int | None = None) -> None:
        """Set the steps done to ``count`` (the callback form ``on_batch(done, total)``)."""
        if total is not None and int(total) != self.total:
            self.total = int(total)
            if self._bar is not None:
                self._bar.total = self.total
        delta, self.count = int(count) - self.count, int(count)
        if self._bar is not None:
            self._bar.update(delta)

    def close(self) -> None:
        """End the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _size() -> dict:
    """Return the terminal size for tqdm; 80 x 24 when it reports 0 (tqdm draws nothing)."""
    size = shutil.get_terminal_size((80, 24))
    return {'ncols': size.columns or 80, 'nrows': size.lines or 24}


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def progress_bar(total: int, desc: str, unit: str = 'it', lines: bool = False) -> ProgressBar:
    """Return a :class:`ProgressBar` on stderr (a tqdm bar on a terminal)."""
    return ProgressBar(total, desc, unit, lines)


class ElapsedBar:
    """
    A line on a terminal's stderr counting the seconds of one long compiled call.

    For a run that cannot report its own progress (one ensemble call): it says what runs and
    that it is alive; nothing when stderr is not a terminal.
    """

    def __init__(self, desc: str, stream=None):
        self.desc = desc
        self.stream = stream if stream is not None else sys.stderr
        self._stop = threading.Event()
        self._thread = None

    def __enter__(self) -> ElapsedBar:
        if _isatty(self.stream):
            from tqdm import tqdm
            bar = tqdm(total=None, desc=self.desc, file=self.stream, leave=True,
                       bar_format='{desc}: {elapsed} elapsed', **_size())

            def tick():
                while not self._stop.wait(0.5):
                    bar.refresh()
                bar.close()
            self._thread = threading.Thread(target=tick, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
