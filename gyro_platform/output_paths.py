"""
Where the apps write: fresh folders and paths, never over an earlier output.

``bags/<prefix>_<YYYYmmdd-HHMMSS>`` for a sweep or a budget (:func:`fresh_directory`), and
``path``, ``path_1``, ``path_2``... for a report's plots (:func:`fresh_path`).
"""
from __future__ import annotations

import os
import time

BAGS = 'bags'


def fresh_directory(parent: str = BAGS, prefix: str = 'sweep') -> str:
    """Create and return ``parent/prefix_<YYYYmmdd-HHMMSS>`` (``_1``, ``_2``... if taken)."""
    base = os.path.join(parent, f'{prefix}_{time.strftime("%Y%m%d-%H%M%S")}')
    os.makedirs(parent, exist_ok=True)
    n, path = 0, base
    while True:
        try:
            os.mkdir(path)
            return path
        except FileExistsError:
            n += 1
            path = f'{base}_{n}'


def fresh_path(path: str) -> str:
    """``path`` if free (or an empty folder), else the first free ``path_1``, ``path_2``..."""
    path = os.fspath(path).rstrip(os.sep) or os.sep
    candidate, n = path, 0
    while os.path.lexists(candidate) and not (os.path.isdir(candidate)
                                              and not os.listdir(candidate)):
        n += 1
        candidate = f'{path}_{n}'
    return candidate


def remove_if_empty(path: str, keep: bool) -> None:
    """Remove a directory this command created for a campaign that never started."""
    if not keep and os.path.isdir(path) and not os.listdir(path):
        os.rmdir(path)
