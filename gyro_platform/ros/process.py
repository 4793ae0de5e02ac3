"""The process around a node: rclpy init, one-line parameter errors, spinning, clean shutdown.

Exit codes of the console scripts: 0 after a normal end, Ctrl-C (SIGINT) or SIGTERM (rclpy turns
both into ``ExternalShutdownException``, so ``finally`` blocks run and recordings are closed);
2 for an invalid parameter (one line on stderr naming it and the allowed values); 1 for anything
unexpected.
"""
from __future__ import annotations

import sys
from typing import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from gyro_platform.core.parameters import ParameterError

EXIT_OK, EXIT_FAILURE, EXIT_PARAMETER = 0, 1, 2


def make_executor(use_events_executor: bool):
    """A SingleThreadedExecutor, or rclpy's experimental EventsExecutor when asked for."""
    if use_events_executor:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def spin(node, use_events_executor: bool = False) -> None:
    """Spin ``node`` until shutdown (SIGINT/SIGTERM raise ExternalShutdownException here)."""
    executor = make_executor(use_events_executor)
    executor.add_node(node)
    try:
        executor.spin()
    finally:
        executor.shutdown(timeout_sec=1.0)


def run_process(prog: str, body: Callable[[list[str]], int],
                argv: Sequence[str] | None = None) -> int:
    """Run ``body(non_ros_args)`` inside rclpy init/shutdown; map errors to exit codes.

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
