"""
The node's work without ROS: raw input messages -> the gate -> the output messages of states.

:class:`PlatformPipeline` is a plain class (imu_tools' filter beside its node): the node
hands it each message's CDR bytes as received and publishes and records what it returns;
the offline replay (:mod:`gyro_platform.bag_replay`) runs the same steps a chunk at a time,
with the same decoders (:func:`input_decoders`), gate and encoder frames
(:func:`output_frames`), so both write the same bytes.

The few reads of the kernel's output vector and configuration that the node's diagnostics
need are here, each in one function (:func:`is_finite_state`, :func:`step_figures`,
:func:`tilt_of`); the node's warm-up is :func:`gyro_platform.warm.warm_node`.
"""
from __future__ import annotations

from gyro_platform.core.gate import ACCELERATION, FIX, Gate, Released, VELOCITY
from gyro_platform.core.kernel.face import field_indices, output
from gyro_platform.node_parameters import (core_params, gate_values, imu_covariances,
                                           input_frame_names)
from gyro_platform.wire.cdr import heading_rotation, input_frames, platform_frames, PlatformEncoder
from gyro_platform.wire.inputs import InputDecoder
from gyro_platform.wire.outputs import Output
from gyro_platform.wire.topics import ACCELERATION_TYPE, FIX_TYPE, VELOCITY_INPUTS
import numpy as np

# the numbers of a state the messages carry: checked finite before any is built
_PUBLISHED = field_indices('orientation', 'error', 'tilt', 'error_angles', 'angular_velocity',
                           'specific_force')


def is_finite_state(row: np.ndarray) -> bool:
    """Return True when every number the output messages carry of ``row`` is finite."""
    return bool(np.isfinite(row[_PUBLISHED]).all())


def step_figures(row: np.ndarray) -> tuple[float, int, float]:
    """Return (integration step s, substeps, quaternion norm error) of a state."""
    return (float(output(row, 'step')), int(output(row, 'substeps')),
            float(output(row, 'norm_error')))


def tilt_of(row: np.ndarray) -> float:
    """Return the tilt angle (rad) of a state."""
    return float(output(row, 'tilt'))


def input_types(values: dict) -> dict[int, str]:
    """Return gate kind -> message type of the node's inputs (``velocity_input`` says one)."""
    return {VELOCITY: VELOCITY_INPUTS[values['velocity_input']],
            ACCELERATION: ACCELERATION_TYPE, FIX: FIX_TYPE}


def input_decoders(types: dict[int, str], rot: np.ndarray,
                   frames: tuple) -> dict[int, InputDecoder]:
    """Return gate kind -> :class:`~gyro_platform.wire.inputs.InputDecoder` of each input."""
    return {kind: InputDecoder(kind, msg_type, rot, frames) for kind, msg_type in types.items()}


def output_frames(values: dict) -> tuple:
    """Return the output messages' frames (:func:`~gyro_platform.wire.cdr.platform_frames`)."""
    return platform_frames(values['frame_id'], values['platform_frame_id'],
                           values['ideal_frame_id'])


class PlatformPipeline:
    """
    Decode -> gate -> encode, one message at a time; no ROS.

    ``values`` the node's parameter values (:data:`gyro_platform.node_parameters.
    NODE_PARAMETERS`).  :meth:`event` decodes one input message into its gate event,
    :meth:`push` gives it to the gate, :meth:`messages` encodes a released state.
    """

    def __init__(self, values: dict):
        self.gate = Gate(core_params(values), gate_values(values))
        self.types = input_types(values)
        self.rot = heading_rotation(values['odometry_heading'])
        self.covariances = imu_covariances(values)
        self.set_input_frames(input_frames(*input_frame_names(values)))
        self.set_output_frames(values['frame_id'], values['platform_frame_id'],
                               values['ideal_frame_id'])

    def set_input_frames(self, frames: tuple) -> None:
        """Take the frames the inputs may name (:func:`~gyro_platform.wire.cdr.input_frames`)."""
        self.frames = frames
        self.decoders = input_decoders(self.types, self.rot, frames)

    def set_output_frames(self, frame_id: str, platform_frame_id: str,
                          ideal_frame_id: str) -> None:
        """Take the frames the output messages name (see the node's parameters)."""
        self.encoder = PlatformEncoder(frame_id, platform_frame_id, self.covariances,
                                       ideal_frame_id)

    def event(self, kind: int, data: bytes) -> tuple | None:
        """
        Return the gate event of one input message: (kind, stamp ns, x, y, z), or None.

        None: the message does not decode.  Its kind is BAD_FRAME or BAD_ORIENTATION for a
        message the gate rejects (:func:`gyro_platform.wire.inputs.gate_event`).
        """
        return self.decoders[kind].event(data)

    def push(self, event: tuple) -> Released:
        """Give one event to the gate; return the states it released."""
        return self.gate.push(*event)

    def messages(self, ns: int, row: np.ndarray,
                 wanted) -> list[tuple[Output, bytes]] | None:
        """
        Return (output, CDR bytes) of each of the outputs ``wanted`` of a state, or None.

        None: the state has a non-finite number, and is published nowhere.
        """
        if not is_finite_state(row):
            return None
        encode = self.encoder.encode
        return [(out, encode(out.message, ns, row)) for out in wanted]
