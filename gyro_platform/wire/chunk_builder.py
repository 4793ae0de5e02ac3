"""
An output chunk of the replay: the input messages copied and the platform messages of states.

:func:`build_chunk` writes the Message records (heads from :mod:`gyro_platform.bag.chunks`,
the platform messages' data from :func:`gyro_platform.wire.cdr.put_platform`), and notes each
message for the MessageIndex records (:func:`gyro_platform.bag.chunks.message_indexes`).
"""
from __future__ import annotations

from gyro_platform.bag.chunks import note_message, put_message_head
from gyro_platform.bag.data_section import MESSAGE_FIELDS, MESSAGE_HEAD
from gyro_platform.jit import jit
from gyro_platform.little_endian import put_u64
from gyro_platform.wire.cdr import IMU_VALUES, put_platform
import numpy as np


@jit
def build_chunk(buf, off, length, ev_rec, ev_chan, ev_log, n_events, chan_out, st_event,
                st_ns, st_out, n_states, out_channels, frames, cov, out, idx_chan, idx_log,
                idx_off, log_offset):
    """
    Build the output chunk's records in ``out``; return (bytes, message count).

    Event i (input record ev_rec[i]) is copied when chan_out[ev_chan[i]] >= 0 (its channel
    in the output); then come the messages of the states with st_event == i on
    out_channels[which] (-1: not written; which as :func:`put_platform`, with its frames
    and cov), log time = the stamp + ``log_offset`` (0 unless the input logs on another
    clock than its stamps); states with st_event == n_events come last.  idx_* get each
    message's channel, log time and offset.
    """
    tmp8 = np.empty(8, dtype=np.uint8)
    tmpf = tmp8.view(np.float64)
    values = np.empty(IMU_VALUES)
    o = 0
    m = 0
    k = 0
    for i in range(n_events + 1):
        if i < n_events and ev_chan[i] >= 0:
            cid = chan_out[ev_chan[i]]
            if cid >= 0:
                r = ev_rec[i]
                src = off[r] + MESSAGE_HEAD
                data_len = length[r] - MESSAGE_FIELDS
                m = note_message(idx_chan, idx_log, idx_off, m, cid, ev_log[i], o)
                o = put_message_head(out, o, cid, ev_log[i], data_len)
                for j in range(data_len):
                    out[o + j] = buf[src + j]
                o += data_len
        while k < n_states and st_event[k] == i:
            ns = st_ns[k]
            for which in range(out_channels.shape[0]):
                cid = out_channels[which]
                if cid < 0:
                    continue
                m = note_message(idx_chan, idx_log, idx_off, m, cid, ns + log_offset, o)
                start = put_message_head(out, o, cid, ns + log_offset, 0)
                end = put_platform(out, start, ns, frames, cov, st_out[k], which, values, tmp8,
                                   tmpf)
                put_u64(out, o + 1, MESSAGE_FIELDS + end - start)
                o = end
            k += 1
    return o, m


__all__ = ['build_chunk']
