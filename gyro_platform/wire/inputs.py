"""
The message types each base-motion input takes, how each is decoded, and the rclpy path.

One table, :data:`INPUT_LAYOUTS`, maps each input (the gate's VELOCITY, ACCELERATION, FIX)
and message type to its :mod:`gyro_platform.wire.cdr` layout.  The node picks the velocity
type with its parameter ``velocity_input`` (:data:`gyro_platform.wire.topics.VELOCITY_INPUTS`);
the replay and the report read the type of each topic from the bag (:func:`input_layout`).

Payloads the kernels do not read (another CDR encapsulation, e.g. big-endian) go through
:func:`foreign_decoder`: rclpy deserialises the message and serialises it again in this
machine's encapsulation, which the same kernel then decodes, so the checks and the rotation of
an Odometry are computed in one place whatever the encapsulation.
"""
from __future__ import annotations

from typing import Callable

from gyro_platform.core.gate import ACCELERATION, FIX, VELOCITY
from gyro_platform.wire.cdr import (ANY_FRAME, BAD_QUATERNION, decode, DECODED, NAVSATFIX,
                                    ODOMETRY, STAMPED_VECTOR, TWIST_WITH_COVARIANCE, WRONG_FRAME)
from gyro_platform.wire.schemas import message_class, SchemaError, split_type
from gyro_platform.wire.topics import (ACCELERATION_TYPE, FIX_TYPE, ODOMETRY_TYPE,
                                       TWIST_WITH_COVARIANCE_TYPE, VELOCITY_INPUTS, VELOCITY_TYPE)
import numpy as np

INPUT_LAYOUTS: dict[int, dict[str, int]] = {
    VELOCITY: {VELOCITY_TYPE: STAMPED_VECTOR, TWIST_WITH_COVARIANCE_TYPE: TWIST_WITH_COVARIANCE,
               ODOMETRY_TYPE: ODOMETRY},
    ACCELERATION: {ACCELERATION_TYPE: STAMPED_VECTOR},
    FIX: {FIX_TYPE: NAVSATFIX},
}
INPUT_NAMES = {VELOCITY: 'velocity', ACCELERATION: 'acceleration', FIX: 'fix'}
VELOCITY_INPUT_OF_TYPE = {msg_type: name for name, msg_type in VELOCITY_INPUTS.items()}


def canonical_type(msg_type: str) -> str:
    """Return ``pkg/msg/Name`` of a type written ``pkg/msg/Name`` or ``pkg/Name``."""
    try:
        pkg, namespace, name = split_type(msg_type)
    except SchemaError:
        return msg_type
    return f'{pkg}/{namespace}/{name}'


def input_layout(kind: int, msg_type: str) -> int | None:
    """Return the cdr layout of input ``kind`` arriving as ``msg_type``; None if not taken."""
    return INPUT_LAYOUTS[kind].get(canonical_type(msg_type))


def accepted_types(kind: int) -> str:
    """Return the types input ``kind`` takes, for error messages: 'A, B or C'."""
    names = list(INPUT_LAYOUTS[kind])
    return names[0] if len(names) == 1 else ', '.join(names[:-1]) + ' or ' + names[-1]


def foreign_decoder(msg_type: str, layout: int, rot: np.ndarray,
                    frames=ANY_FRAME) -> Callable[[bytes], tuple | None]:
    """
    Make ``decode(data) -> (status, stamp ns, x, y, z)`` or None, for foreign CDR payloads.

    ``status`` is DECODED, BAD_QUATERNION (an Odometry whose orientation is unusable) or
    WRONG_FRAME (a frame_id ``frames`` does not allow:
    :func:`~gyro_platform.wire.cdr.input_frames`); None when rclpy cannot read the payload
    either (or the type is not installed).  rclpy is imported on the first call.
    """
    state: dict = {}

    def decode_foreign(data: bytes):
        try:
            if not state:
                from rclpy.serialization import deserialize_message, serialize_message
                state.update(cls=message_class(msg_type), read=deserialize_message,
                             write=serialize_message)
            native = state['write'](state['read'](data, state['cls']))
        except Exception:  # noqa: BLE001 - rclpy raises bare RuntimeError-likes; SchemaError
            return None
        status, ns, x, y, z = decode(np.frombuffer(native, dtype=np.uint8), layout, rot, frames)
        if status not in (DECODED, BAD_QUATERNION, WRONG_FRAME):
            return None
        return status, ns, x, y, z
    return decode_foreign


__all__ = ['INPUT_LAYOUTS', 'INPUT_NAMES', 'VELOCITY_INPUT_OF_TYPE', 'accepted_types',
           'canonical_type', 'foreign_decoder', 'input_layout']
