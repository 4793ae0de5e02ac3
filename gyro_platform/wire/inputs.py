"""
The message types each base-motion input takes, how each is decoded, and what a result means.

One table, :data:`INPUT_LAYOUTS`, maps each input (the gate's VELOCITY, ACCELERATION, FIX)
and message type to its :mod:`gyro_platform.wire.cdr` layout.  The node picks the velocity
type with its parameter ``velocity_input`` (:data:`gyro_platform.wire.topics.VELOCITY_INPUTS`);
the replay and the report read the type of each topic from the bag (:func:`input_layout`).

What a decode status means is decided here only (:func:`gate_event`), for the node's
pipeline (:class:`InputDecoder`), the replay's chunks
(:class:`~gyro_platform.wire.chunk_decoder.ChunkDecoder`) and their rclpy path alike:

* DECODED: the input's own event for the gate;
* BAD_QUATERNION (an Odometry whose orientation is unusable; x is its norm): a
  BAD_ORIENTATION event, which the gate counts (``rejected_orientation``);
* WRONG_FRAME (a frame its numbers cannot be in): a BAD_FRAME event (``rejected_frame``);
* FOREIGN (another encapsulation): decoded by rclpy (:func:`foreign_decoder`), whose status
  means the same;
* CORRUPT, or FOREIGN that rclpy cannot read either: undecodable, not given to the gate
  (counted ``undecodable``; the replay copies the message as it is).

Payloads the kernels do not read (another CDR encapsulation, e.g. big-endian) go through
:func:`foreign_decoder`: rclpy deserialises the message and serialises it again in this
machine's encapsulation, which the same kernel then decodes, so the checks and the rotation of
an Odometry are computed in one place whatever the encapsulation.
"""
from __future__ import annotations

from typing import Callable

from gyro_platform.bag.schemas import message_class, SchemaError, split_type
from gyro_platform.core.gate import ACCELERATION, BAD_FRAME, BAD_ORIENTATION, FIX, VELOCITY
from gyro_platform.jit import jit_inline
from gyro_platform.wire.cdr import (ANY_FRAME, BAD_QUATERNION, decode, DECODED, FOREIGN, NAVSATFIX,
                                    NO_ROTATION, ODOMETRY, STAMPED_VECTOR, TWIST_WITH_COVARIANCE,
                                    WRONG_FRAME)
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


@jit_inline
def gate_event(kind, status):
    """
    Return (gate event kind, status) of an input of gate kind ``kind`` decoded as ``status``.

    The returned status is DECODED when the event goes to the gate (BAD_QUATERNION and
    WRONG_FRAME become the events the gate counts as rejections), else FOREIGN (ask
    :func:`foreign_decoder`) or CORRUPT (undecodable).
    """
    if status == BAD_QUATERNION:
        return BAD_ORIENTATION, DECODED
    if status == WRONG_FRAME:
        return BAD_FRAME, DECODED
    return kind, status


class InputDecoder:
    """
    One input's raw CDR messages -> gate events, one message at a time (the node's path).

    ``kind`` the gate's VELOCITY, ACCELERATION or FIX; ``msg_type`` a type
    :data:`INPUT_LAYOUTS` takes for it; ``rot`` and ``frames`` as :func:`foreign_decoder`.
    :meth:`event` returns (event kind, stamp ns, x, y, z) as :func:`gate_event` says, or None
    for a message that does not decode.
    """

    def __init__(self, kind: int, msg_type: str, rot: np.ndarray = NO_ROTATION,
                 frames=ANY_FRAME):
        self.kind, self.msg_type = kind, msg_type
        self.layout = INPUT_LAYOUTS[kind][canonical_type(msg_type)]
        self.rot, self.frames = rot, frames
        self.foreign = foreign_decoder(msg_type, self.layout, rot, frames)

    def event(self, data: bytes) -> tuple | None:
        """Return the gate event of one message, or None if it does not decode."""
        status, ns, x, y, z = decode(np.frombuffer(data, dtype=np.uint8), self.layout,
                                     self.rot, self.frames)
        if status == FOREIGN:
            status, ns, x, y, z = self.foreign(data) or (status, ns, x, y, z)
        kind, status = gate_event(self.kind, status)
        if status != DECODED:
            return None
        return kind, ns, x, y, z


__all__ = ['INPUT_LAYOUTS', 'INPUT_NAMES', 'InputDecoder', 'VELOCITY_INPUT_OF_TYPE',
           'accepted_types', 'canonical_type', 'foreign_decoder', 'gate_event', 'input_layout']
