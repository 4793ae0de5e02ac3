"""
``gyro-platform report``: summary table and PNG plots of a replayed or recorded bag.

Reads ``/platform/tilt`` (Vector3Stamped error angles, rad: x, y = tilt about the ideal x0, y0
axes, z = azimuth error) and the base track from ``/base/fix`` (NavSatFix) or, without fixes,
dead-reckoned from ``/base/velocity`` on the sphere (any velocity type the replay takes, read as
it does: an Odometry rotated into ENU with the bag's stored ``odometry_heading``).  Plots are
made headless (Agg backend).

Dominant oscillation period: the peak of the Hann-windowed, zero-padded FFT of the tilt
components within the Schuler band (10 min to 4 h; the Schuler period is 2π√(R/g) ≈ 84.4 min),
cross-checked by the mean spacing of zero crossings; "n/a" when the record is shorter than
about one period.
"""
from __future__ import annotations

from array import array
from dataclasses import dataclass, field
import math
import os

from gyro_platform.bag.cdr import (decode, DECODED, FOREIGN, heading_rotation, NAVSATFIX,
                                   STAMPED_VECTOR, VECTOR3_STAMPED)
from gyro_platform.bag.inputs import foreign_decoder, input_layout
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.writer import PARAMETERS_KEY
from gyro_platform.config import NODE_BY_NAME
from gyro_platform.core.dead_reckoning import DeadReckoner
from gyro_platform.core.gate import FIX, STATUS_NO_FIX, VELOCITY
from gyro_platform.core.parameters import CORE_BY_NAME, ParameterError, validate_params
import numpy as np
import yaml


BAND_S = (600.0, 4 * 3600.0)
ARCMIN = math.pi / (180 * 60)
_MAX_PLOT_POINTS = 20_000


@dataclass
class Report:
    """The numbers of the summary table (SI units: s, rad) and the written plot files."""

    bag: str
    duration_s: float = 0.0
    samples: int = 0
    max_tilt: float = 0.0
    rms_tilt: float = 0.0
    period_fft_s: float | None = None
    period_zero_crossings_s: float | None = None
    azimuth_final: float = 0.0
    azimuth_max: float = 0.0
    track_source: str = 'none'
    plots: list = field(default_factory=list)

    def table(self) -> str:
        """Return the summary as an aligned two-column text table."""
        def period(p):
            return 'n/a' if p is None else f'{p:.1f} s ({p / 60:.2f} min)'
        rows = [
            ('bag', self.bag),
            ('duration', f'{self.duration_s:.3f} s'),
            ('samples', f'{self.samples}'),
            ('max tilt', f'{self.max_tilt:.6e} rad ({self.max_tilt / ARCMIN:.4f} arcmin)'),
            ('RMS tilt', f'{self.rms_tilt:.6e} rad ({self.rms_tilt / ARCMIN:.4f} arcmin)'),
            ('dominant period (FFT)', period(self.period_fft_s)),
            ('dominant period (zero crossings)', period(self.period_zero_crossings_s)),
            ('azimuth error, final', f'{self.azimuth_final:.6e} rad'),
            ('azimuth error, max |.|', f'{self.azimuth_max:.6e} rad'),
            ('base track from', self.track_source),
        ]
        width = max(len(k) for k, _ in rows)
        return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def fft_period(t: np.ndarray, x: np.ndarray, band=BAND_S) -> float | None:
    """
    Period (s) of the largest spectral peak of ``x(t)`` inside ``band``, or None.

    ``t`` need not be uniform: the signal is resampled linearly on a uniform grid first.
    """
    if len(t) < 16 or t[-1] - t[0] < band[0]:
        return None
    n = min(len(t), 1 << 16)
    grid = np.linspace(t[0], t[-1], n)
    y = np.interp(grid, t, x)
    y = (y - y.mean()) * np.hanning(n)
    pad = 8 * n
    spectrum = np.abs(np.fft.rfft(y, pad))
    freqs = np.fft.rfftfreq(pad, grid[1] - grid[0])
    in_band = (freqs >= 1.0 / band[1]) & (freqs <= 1.0 / band[0])
    if not in_band.any():
        return None
    idx = np.flatnonzero(in_band)
    k = idx[np.argmax(spectrum[idx])]
    if k in (idx[0], idx[-1]) or spectrum[k] == 0.0:
        return None               # the peak is at a band edge: no oscillation inside it
    # parabolic interpolation of the log spectrum around the peak
    a, b, c = np.log(spectrum[k - 1:k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    f = freqs[k] + shift * (freqs[1] - freqs[0])
    period = 1.0 / f
    if period > (t[-1] - t[0]) * 1.05:
        return None               # less than one cycle recorded: not a resolved oscillation
    return float(period)


def zero_crossing_period(t: np.ndarray, x: np.ndarray) -> float | None:
    """
    Twice the mean spacing of the crossings of the mid-range level (needs 3 crossings).

    The mid-range ``(max + min) / 2`` is the centre of an oscillation whatever fraction of a
    cycle is recorded; the mean is biased by an incomplete last cycle.
    """
    if len(t) < 3:
        return None
    y = x - 0.5 * (x.max() + x.min())
    s = np.signbit(y)
    idx = np.flatnonzero(s[1:] != s[:-1])
    if len(idx) < 3:
        return None
    # linear interpolation of each crossing time
    t0, t1, y0, y1 = t[idx], t[idx + 1], y[idx], y[idx + 1]
    tc = t0 - y0 * (t1 - t0) / (y1 - y0)
    return float(2.0 * np.mean(np.diff(tc)))


def _decimate(*arrays, limit=_MAX_PLOT_POINTS):
    n = len(arrays[0])
    step = max(1, n // limit)
    return [np.asarray(a)[::step] for a in arrays]


def report(bag: str, out_dir: str | None = None, *, orientation_topic: str = '/platform/tilt',
           fix_topic: str = '/base/fix', velocity_topic: str = '/base/velocity') -> Report:
    """
    Compute the summary of ``bag`` and write the PNG plots into ``out_dir``.

    ``orientation_topic`` is the Vector3Stamped error-angle topic (``/platform/tilt``).

    Raises
    ------
    BagReadError
        If the bag cannot be read or has no message on ``orientation_topic``.

    """
    reader = BagReader(bag)
    t_ns, ex, ey, ez = array('q'), array('d'), array('d'), array('d')
    fix_lat, fix_lon = array('d'), array('d')
    vel_t, vel_e, vel_n = array('q'), array('d'), array('d')
    rot = heading_rotation(stored_value(reader, 'odometry_heading'))
    foreign: dict = {}
    for topic, msg_type, _, data in reader.raw_messages([orientation_topic, fix_topic,
                                                         velocity_topic]):
        if topic == fix_topic:
            layout = input_layout(FIX, msg_type) or NAVSATFIX
        elif topic == velocity_topic:
            layout = input_layout(VELOCITY, msg_type) or STAMPED_VECTOR
        else:
            layout = VECTOR3_STAMPED
        decoded = _decoded(data, layout, msg_type, rot, foreign)
        if decoded is None:
            continue
        ns, x, y, z = decoded
        if topic == orientation_topic:
            t_ns.append(ns)
            ex.append(x)
            ey.append(y)
            ez.append(z)
        elif topic == fix_topic:
            if z != STATUS_NO_FIX and math.isfinite(x) and math.isfinite(y):
                fix_lat.append(x)
                fix_lon.append(y)
        elif math.isfinite(x) and math.isfinite(y) and (not vel_t or ns > vel_t[-1]):
            vel_t.append(ns)
            vel_e.append(x)
            vel_n.append(y)
    if not t_ns:
        raise BagReadError(f"{bag}: no messages on '{orientation_topic}' (replay the base "
                           'motion first: gyro-platform replay INPUT -o OUTPUT)')
    t = (np.frombuffer(t_ns, dtype=np.int64) - t_ns[0]) / 1e9
    x, y, z = (np.frombuffer(a, dtype=float) for a in (ex, ey, ez))
    tilt = np.hypot(x, y)
    result = Report(bag=str(bag), duration_s=float(t[-1]), samples=len(t),
                    max_tilt=float(tilt.max()), rms_tilt=float(np.sqrt(np.mean(tilt ** 2))),
                    azimuth_final=float(z[-1]), azimuth_max=float(np.abs(z).max()))
    # the component with more energy carries the oscillation more cleanly
    main_comp = x if np.sum((x - x.mean()) ** 2) >= np.sum((y - y.mean()) ** 2) else y
    result.period_fft_s = fft_period(t, main_comp)
    result.period_zero_crossings_s = zero_crossing_period(t, main_comp)

    lat, lon = None, None
    if fix_lat:
        lat, lon = np.frombuffer(fix_lat), np.frombuffer(fix_lon)
        result.track_source = fix_topic
    elif len(vel_t) > 1:
        params = run_parameters(reader)
        vt = (np.frombuffer(vel_t, dtype=np.int64) - vel_t[0]) / 1e9
        vel = np.stack([np.frombuffer(vel_e), np.frombuffer(vel_n), np.zeros(len(vt))], 1)
        lat, lon = DeadReckoner(params['earth_radius'], params['initial_latitude'],
                                params['initial_longitude']).track(vt, vel)
        result.track_source = (f'{velocity_topic} (dead-reckoned from '
                               f"{params['initial_latitude']:g}, "
                               f"{params['initial_longitude']:g} deg)")
    if out_dir is None:
        out_dir = os.path.abspath(str(bag)).rstrip(os.sep) + '_report'
    result.plots = _plots(out_dir, t, x, y, z, tilt, lat, lon)
    return result


def run_parameters(reader: BagReader) -> dict:
    """Return the simulator parameters a bag stored in its metadata, else the defaults."""
    text = reader.custom_data().get(PARAMETERS_KEY)
    try:
        values = yaml.safe_load(text) if text else {}
        return validate_params({k: v for k, v in values.items() if k in CORE_BY_NAME})
    except (yaml.YAMLError, AttributeError, ParameterError):
        return validate_params({})


def stored_value(reader: BagReader, name: str):
    """Return node parameter ``name`` as the bag's metadata stored it, else its default."""
    spec = NODE_BY_NAME[name]
    text = reader.custom_data().get(PARAMETERS_KEY)
    try:
        values = yaml.safe_load(text) if text else {}
        return spec.check(values.get(name, spec.default))
    except (yaml.YAMLError, AttributeError, ParameterError):
        return spec.default


def _decoded(data: bytes, layout: int, msg_type: str, rot: np.ndarray, foreign: dict):
    """
    (stamp ns, x, y, z) of one message, or None when it does not decode (or is rejected).

    ``foreign`` caches the rclpy decoders of other encapsulations by (type, layout).
    """
    status, ns, x, y, z = decode(np.frombuffer(data, dtype=np.uint8), layout, rot)
    if status == DECODED:
        return ns, x, y, z
    if status != FOREIGN:
        return None
    key = (msg_type, layout)
    if key not in foreign:
        foreign[key] = foreign_decoder(msg_type, layout, rot)
    decoded = foreign[key](data)
    if decoded is None or decoded[0] != DECODED:
        return None
    return decoded[1:]


def _plots(out_dir, t, x, y, z, tilt, lat, lon) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    td, xd, yd, zd, tiltd = _decimate(t, x, y, z, tilt)
    scale, unit = (60.0, 'min') if t[-1] > 600 else (1.0, 's')

    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(td / scale, xd / ARCMIN, label='tilt about x0')
    ax.plot(td / scale, yd / ARCMIN, label='tilt about y0')
    ax.plot(td / scale, tiltd / ARCMIN, 'k', lw=0.8, label='|tilt|')
    ax.set(xlabel=f'time [{unit}]', ylabel='tilt [arcmin]', title='Tilt components')
    ax.grid(True, alpha=0.3)
    ax.legend()
    paths.append(_save(fig, out_dir, 'tilt.png'))

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, comp, name in zip(axes, (xd, yd, zd), ('about x0', 'about y0', 'azimuth')):
        ax.plot(td / scale, comp / ARCMIN)
        ax.set_ylabel(f'{name} [arcmin]')
        ax.grid(True, alpha=0.3)
    axes[0].set_title('Error angles (swing-twist of the error quaternion)')
    axes[-1].set_xlabel(f'time [{unit}]')
    paths.append(_save(fig, out_dir, 'error_angles.png'))

    if lat is not None and len(lat) > 1:
        latd, lond = _decimate(lat, lon)
        fig, ax = plt.subplots(figsize=(6, 6))
        ax.plot(lond, latd)
        ax.plot(lond[:1], latd[:1], 'go', label='start')
        ax.plot(lond[-1:], latd[-1:], 'rs', label='end')
        ax.set(xlabel='longitude [deg]', ylabel='latitude [deg]', title='Base track')
        ax.grid(True, alpha=0.3)
        ax.legend()
        paths.append(_save(fig, out_dir, 'track.png'))
    plt.close('all')
    return paths


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
