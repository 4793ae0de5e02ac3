"""
The process around a node: rclpy init, one-line parameter errors, spinning, clean shutdown.

Exit codes of the console scripts: 0 after a normal end, Ctrl-C (SIGINT) or SIGTERM (rclpy turns
both into ``ExternalShutdownException``, so ``finally`` blocks run and recordings are closed);
2 for an invalid parameter (one line on stderr naming it and the allowed values); 1 for anything
unexpected.
"""
from __future__ import annotations

import sys
from typing import Callable, Sequence

from gyro_platform.core.parameters import ParameterError
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXIT_OK, EXIT_FAILURE, EXIT_PARAMETER = 0, 1, 2


# EventsExecutor: the longest one spin_once() may wait for an event; bounds how late a
# shutdown that wakes nothing is noticed (rclpy's own shutdown hook does wake it).
EVENTS_SPIN_SLICE_S = 0.5


def make_executor(use_events_executor: bool, context=None):
    """
    Make a SingleThreadedExecutor, or rclpy's experimental EventsExecutor when asked for.

    ``context``: the rclpy Context (None = the default one).  An EventsExecutor must be
    spun with :func:`spin_events_executor`, not its own ``spin()``.
    """
    if use_events_executor:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_events_executor(executor, context) -> None:
    """
    Run an EventsExecutor until ``context`` shuts down, with bounded waits.

    Why not ``executor.spin()``: in rclpy 7.1.6 (the Jazzy wheels) it waits on its event queue
    with the deadline ``steady_clock::time_point::max()``, which makes the wait return at once:
    the spinning thread busy-loops holding the queue's mutex.  Timer and DDS listener threads
    then starve on that mutex, so timers never fire, best-effort samples are dropped, and
    SIGINT/SIGTERM (which shut the context down and post a wake-up to that queue) never end
    the spin.  ``spin_once(timeout_sec)`` waits with a finite deadline and behaves (checked:
    timers on every clock type fire, SIGTERM raises ExternalShutdownException, SIGINT
    KeyboardInterrupt, both within milliseconds).
    """
    while context.ok():
        executor.spin_once(timeout_sec=EVENTS_SPIN_SLICE_S)
    raise ExternalShutdownException()


def spin(node, use_events_executor: bool = False) -> None:
    """Spin ``node`` until shutdown (SIGINT/SIGTERM raise ExternalShutdownException here)."""
    executor = make_executor(use_events_executor, node.context)
    executor.add_node(node)
    try:
        if use_events_executor:
            spin_events_executor(executor, node.context)
        else:
            executor.spin()
    finally:
        # Detach the node before the executor goes: the EventsExecutor keeps raw handles of
        # its entities, and destroying the node under it can crash the process at exit.
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)


def run_process(prog: str, body: Callable[[list[str]], int],
                argv: Sequence[str] | None = None) -> int:
    """
    Run ``body(non_ros_args)`` inside rclpy init/shutdown; map errors to exit codes.

    ``body`` creates its node(s), spins, and destroys them in its own ``finally``.
    """
    args = list(sys.argv if argv is None else argv)
    try:
        rclpy.init(args=args)
    except Exception as err:  # e.g. a malformed --ros-args section
        print(f'{prog}: cannot start ROS: {err}'.splitlines()[0], file=sys.stderr)
        return EXIT_PARAMETER
    try:
        non_ros = rclpy.utilities.remove_ros_args(args=args)[1:]
        return body(non_ros)
    except ParameterError as err:
        print(f'{prog}: invalid {err}', file=sys.stderr)
        return EXIT_PARAMETER
    except ParameterException as err:  # rclpy's own checks; keep it one line
        print(f'{prog}: invalid parameter: {str(err).splitlines()[0]}', file=sys.stderr)
        return EXIT_PARAMETER
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    finally:
        rclpy.try_shutdown()
