"""
Little-endian integers and floats in uint8 arrays: the byte helpers of MCAP and CDR alike.

Kernels (numba where installed, :mod:`gyro_platform.jit`), inlined into their callers: the
MCAP container (:mod:`gyro_platform.bag`) reads record heads with them, the CDR layouts
(:mod:`gyro_platform.wire.cdr`) read and write payloads with them.
"""
from __future__ import annotations

from gyro_platform.jit import jit_inline
import numpy as np


@jit_inline
def u16(b, o):
    """uint16 at b[o]."""
    return np.int64(b[o]) | (np.int64(b[o + 1]) << 8)


@jit_inline
def u32(b, o):
    """uint32 at b[o]."""
    return (np.int64(b[o]) | (np.int64(b[o + 1]) << 8) | (np.int64(b[o + 2]) << 16)
            | (np.int64(b[o + 3]) << 24))


@jit_inline
def i32(b, o):
    """int32 at b[o]."""
    v = u32(b, o)
    return v - (np.int64(1) << 32) if v >= (np.int64(1) << 31) else v


@jit_inline
def u64(b, o):
    """uint64 at b[o] (as int64: lengths and times below 2^63)."""
    return u32(b, o) | (u32(b, o + 4) << 32)


@jit_inline
def f64(b, o, tmp8, tmpf):
    """float64 at b[o]; tmpf is a float64 view of the 8-byte scratch tmp8."""
    for j in range(8):
        tmp8[j] = b[o + j]
    return tmpf[0]


@jit_inline
def put_u32(b, o, v):
    """Write uint32 v at b[o]."""
    for j in range(4):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_u64(b, o, v):
    """Write uint64 v at b[o]."""
    for j in range(8):
        b[o + j] = (v >> (8 * j)) & 0xFF


@jit_inline
def put_f64(b, o, x, tmp8, tmpf):
    """Write float64 x at b[o]."""
    tmpf[0] = x
    for j in range(8):
        b[o + j] = tmp8[j]
