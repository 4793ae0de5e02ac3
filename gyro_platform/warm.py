"""
Compile (or load from the cache) every kernel the node, the commands and the tests use.

``python -m gyro_platform.warm`` after installing (the Makefile does it): numba compiles each
kernel on its first use on a machine and caches the machine code next to the installed
source, so later processes load it (well under a second) instead of compiling it (a minute or
two).  Each call below has the argument types the package's own calls have, so nothing is
compiled again at run time.  :func:`warm_node` is the node's own warm-up: the kernels it runs,
loaded before its first input.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
import time

from gyro_platform.bag.writer import BagWriter
from gyro_platform.bag_replay import replay
from gyro_platform.core.dead_reckoning import DeadReckoner
from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.gate import Gate, VELOCITY
from gyro_platform.core.kernel.face import new_rows
from gyro_platform.core.simulator import simulate, Simulator
from gyro_platform.progress import ProgressBar
from gyro_platform.wire.cdr import (decode, DECODED, heading_rotation, input_frames, ODOMETRY,
                                    PlatformEncoder, STAMPED_VECTOR, TF)
from gyro_platform.wire.inputs import gate_event
import numpy as np


def _simulators() -> None:
    t = np.arange(4) * 0.01
    vel = np.array([[10.0, 1.0, 0.0]] * 4)
    for acc in (vel * 0.0, None):
        simulate({}, t, vel, acc, np.full((4, 2), np.nan))
        simulate({}, t, vel, acc)
    sim = Simulator({})
    for i in range(3):
        sim.step(t[i], vel[i], None if i else vel[i], (0.0, 0.0) if i == 1 else None)


def _ensembles() -> None:
    t = np.arange(4) * 0.01
    vel = np.array([[10.0, 1.0, 0.0]] * 4)
    for acc in (vel * 0.0, None):
        simulate_ensemble({}, t, vel, acc, initial_error=np.zeros((2, 3)), keep='all')


def _gate() -> None:
    DeadReckoner().track(np.arange(4) * 0.01, np.array([[10.0, 1.0, 0.0]] * 4))
    gate = Gate({})
    gate.push(VELOCITY, 0, 1.0, 0.0, 0.0)
    gate.flush()


def _encoders() -> None:
    for which in range(TF + 1):
        PlatformEncoder('enu').encode(which, 0, new_rows())


def _cdr() -> None:
    decode(np.zeros(4, dtype=np.uint8), STAMPED_VECTOR)
    # every velocity layout (Odometry rotated by a heading) is the same kernel signature
    decode(np.zeros(4, dtype=np.uint8), ODOMETRY, heading_rotation(30.0))
    _encoders()


def warm_node(params: dict, limits: dict) -> None:
    """
    Run a throw-away gate of the node's parameters and limits, a decoder and the encoders.

    The node calls it before it takes input: on a fresh install the kernels compile here;
    otherwise the first sample would block the executor for up to a second and the
    best-effort input queue would overflow.
    """
    gate = Gate(params, limits)
    for k in range(3):  # moving east at 1 m/s: every trihedron is defined
        gate.push(VELOCITY, k * 10_000_000, 1.0, 0.0, 0.0)
    decode(np.zeros(4, dtype=np.uint8), STAMPED_VECTOR, frames=input_frames('enu', 'odom'))
    gate_event(VELOCITY, DECODED)
    _encoders()


def _bags() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bag = os.path.join(tmp, 'warm')
        with BagWriter(bag) as writer:
            writer.add_topic('/base/velocity', 'geometry_msgs/msg/TwistStamped')
            for k in range(3):
                data = (b'\x00\x01\x00\x00' + k.to_bytes(4, 'little') + bytes(4)
                        + (1).to_bytes(4, 'little') + bytes(4) + np.array(
                            [1.0, 0, 0, 0, 0, 0]).tobytes())
                writer.write('/base/velocity', data, k)
        replay(bag, os.path.join(tmp, 'out'), progress=False)


# (what compiles, the call that compiles it), in the order they run
KERNELS = (('simulator kernels', _simulators), ('ensemble kernels', _ensembles),
           ('input gate and dead reckoning', _gate), ('CDR decoders and encoders', _cdr),
           ('bag writer, chunk decoder and replay', _bags))


def warm(progress: bool = False) -> float:
    """
    Run every kernel once; returns the wall time (s) it took.

    ``progress``: a bar on stderr per kernel group (a line per group when stderr is not a
    terminal), so a first compile of a minute or two is not silent.
    """
    start = time.perf_counter()
    with ProgressBar(len(KERNELS), 'compiling numba kernels', 'group',
                     lines=True) if progress else contextlib.nullcontext() as bar:
        for label, run in KERNELS:
            if bar is not None:
                bar.label(label)
            run()
            if bar is not None:
                bar.step()
    return time.perf_counter() - start


if __name__ == '__main__':
    print(f'gyro_platform: kernels ready ({warm(progress=True):.1f} s)')
