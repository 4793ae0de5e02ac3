"""
A Ctrl-C while a ROS executable is still importing: one line and exit 0, not a traceback.

The console scripts (``gyro_platform_node``, ``base_motion``, ``recorder``) spend their first
second or more importing numpy, numba and rclpy; a SIGINT then raised KeyboardInterrupt in the
middle of some import and printed its traceback (seen up to 1.2 s after the start on a loaded
2-core machine).  :func:`install` runs when the package's ``__init__`` imports this module,
before those imports, and answers a SIGINT of that phase with one line; :func:`restore`,
called by :func:`gyro_platform.ros.process.run_process` just before ``rclpy.init``, gives
Python's own handler back, so that from then on Ctrl-C ends the node the normal way
(recording closed).  It imports only the standard library, and acts only in those scripts.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys

EXECUTABLES = ('gyro_platform_node', 'base_motion', 'recorder')


def _starting(signum, _frame) -> None:
    name = os.path.basename(sys.argv[0]) if sys.argv else 'gyro_platform'
    os.write(2, f'{name}: interrupted while starting; nothing was done\n'.encode())
    os._exit(0)     # nothing to close yet: no ROS context, no bag


def install() -> None:
    """In one of the ROS executables, answer SIGINT with one line until :func:`restore`."""
    if sys.argv and os.path.basename(sys.argv[0]) in EXECUTABLES and \
            signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _starting)


@contextlib.contextmanager
def still_starting():
    """In the ROS executables, answer SIGINT with one line while the kernels load."""
    mine = bool(sys.argv) and os.path.basename(sys.argv[0]) in EXECUTABLES
    previous = signal.signal(signal.SIGINT, _starting) if mine else None
    try:
        yield
    finally:
        if mine:
            signal.signal(signal.SIGINT, previous)


def restore() -> None:
    """Give SIGINT back to Python (KeyboardInterrupt) if :func:`install` took it."""
    if signal.getsignal(signal.SIGINT) is _starting:
        signal.signal(signal.SIGINT, signal.default_int_handler)


install()
