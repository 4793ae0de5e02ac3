"""
The process around a node: rclpy init, one-line parameter errors, spinning, clean shutdown.

Exit codes of the console scripts: 0 after a normal end, Ctrl-C (SIGINT) or SIGTERM (rclpy turns
both into ``ExternalShutdownException``, so ``finally`` blocks run and recordings are closed);
2 for an invalid parameter (one line on stderr naming it and the allowed values); 1 for anything
unexpected.
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Callable, Sequence

from gyro_platform.core.parameters import ParameterError
from gyro_platform.node_parameters import check_params_file
from gyro_platform.ros import early_interrupt
from gyro_platform.ros.usage import non_ros_args
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import uninstall_signal_handlers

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
        quiet_signals()
        # Detach the node before the executor goes: the EventsExecutor keeps raw handles of
        # its entities, and destroying the node under it can crash the process at exit.
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)


def say(node, level: str, line: str) -> None:
    """
    Log ``line`` at ``level`` ('info', 'warning', 'error'), or print it once ROS is down.

    With the node's logger while its context is up; once it is gone (Ctrl-C, SIGTERM) on
    stderr as rclpy's console does.

    After the shutdown rclpy's loggers still try /rosout and print "Failed to publish log
    message to rosout" beside each line: the shutdown summaries go through here.
    """
    if node.context.ok():
        # one call site per severity: rclpy refuses a call site whose severity changes
        logger = node.get_logger()
        if level == 'error':
            logger.error(line)
        elif level == 'warning':
            logger.warning(line)
        else:
            logger.info(line)
    else:
        print(f'[{level.upper().replace("WARNING", "WARN")}] [{time.time():.9f}] '
              f'[{node.get_logger().name}]: {line}', file=sys.stderr, flush=True)


def _late_signal(signum, _frame) -> None:
    print(f'{signal.Signals(signum).name}: already stopping, finishing the recording first',
          file=sys.stderr, flush=True)


def quiet_signals() -> None:
    """
    Stop rclpy's signal thread before the executor goes; later SIGINT/SIGTERM only say so.

    rclpy's signal thread wakes the executors by triggering their guard conditions from a
    lock-free list (rclpy ``signal_handler.cpp``) while the main thread, woken by the same
    signal, unregisters and destroys them: a use after free that crashed the node with SIGSEGV
    at shutdown in about one stop in ten under load (core dump: ``rcl_trigger_guard_condition``
    in that thread).  Uninstalling rclpy's handlers joins the thread.  A second Ctrl-C while
    the recording closes is then answered with a line, not a KeyboardInterrupt in the middle
    of writing the bag's summary.  Call from the main thread.
    """
    uninstall_signal_handlers()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _late_signal)


def params_files(args: Sequence[str]) -> tuple[list[str], str | None]:
    """Find the ``--params-file`` paths of the ROS arguments and a ``-r __node:=NAME`` remap."""
    files, node_name, ros = [], None, False
    tokens = iter(args)
    for token in tokens:
        if token == '--ros-args':
            ros = True
        elif token == '--':
            ros = False
        elif ros and token == '--params-file':
            files.append(next(tokens, ''))
        elif ros and token in ('-r', '--remap'):
            rule = next(tokens, '')
            if rule.startswith('__node:='):
                node_name = rule.split(':=', 1)[1]
    return files, node_name


def run_process(prog: str, body: Callable[[list[str]], int],
                argv: Sequence[str] | None = None, node_name: str | None = None) -> int:
    """
    Run ``body(non_ros_args)`` inside rclpy init/shutdown; map errors to exit codes.

    ``body`` creates its node(s), spins, and destroys them in its own ``finally``.  With
    ``node_name``, every ``--params-file`` is checked first (rclpy would start silently with
    an empty one, or one with no block for the node).
    """
    args = list(sys.argv if argv is None else argv)
    if node_name is not None:
        files, remapped = params_files(args)
        try:
            for path in files:
                check_params_file(path, remapped or node_name)
        except ParameterError as err:
            print(f'{prog}: invalid {err}', file=sys.stderr)
            return EXIT_PARAMETER
    early_interrupt.restore()           # from here on Ctrl-C ends the node the normal way
    try:
        rclpy.init(args=args)
    except Exception as err:  # e.g. a malformed --ros-args section
        print(f'{prog}: cannot start ROS: {err}'.splitlines()[0], file=sys.stderr)
        return EXIT_PARAMETER
    try:
        return body(non_ros_args(args))
    except ParameterError as err:
        print(f'{prog}: invalid {err}', file=sys.stderr)
        return EXIT_PARAMETER
    except ParameterException as err:  # rclpy's own checks; keep it one line
        print(f'{prog}: invalid parameter: {str(err).splitlines()[0]}', file=sys.stderr)
        return EXIT_PARAMETER
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    except Exception:
        # SIGINT/SIGTERM shut the context down while a callback was publishing: rclpy then
        # raises from publish() (RCLError: context invalid).  That is the shutdown, not a fault.
        if not rclpy.ok():
            return EXIT_OK
        raise
    finally:
        rclpy.try_shutdown()
