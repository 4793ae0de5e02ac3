"""
``gyro-platform report``: summary table and PNG plots of a replayed or recorded bag.

Reads ``/platform/tilt`` (Vector3Stamped error angles, rad: x, y = tilt about the ideal x0, y0
axes, z = azimuth error), the base track from ``/base/fix`` (NavSatFix) or, without fixes,
dead-reckoned from ``/base/velocity`` on the sphere (any velocity type the replay takes, read as
it does: an Odometry rotated into ENU with the bag's stored ``odometry_heading``), and what the
input gate did: the node's
last ``/diagnostics`` status, or the counters a replay stores in its metadata
(``custom_data`` key :data:`COUNTERS_KEY`).  Plots are made headless (Agg backend).

How the numbers are shown, for an engineer to read:

* angles in the unit their magnitude calls for: arcsec below 1 arcmin, arcmin below 1 deg,
  degrees above (:func:`angle_unit`); values below :data:`ROUND_OFF_RAD` are shown as 0
  with a note: they are round-off of an exact solution, not a signal;
* the track in east/north metres (or km beyond 5 km) from the start, equal aspect;
* the dominant period with the Schuler period 2π√(R/g) beside it, on the plot as well, or
  the reason it could not be measured.

Dominant oscillation period: the largest peak in the Schuler band (10 min to 4 h; the
Schuler period is 2π√(R/g) ≈ 84.4 min) of a zero-padded FFT of the tilt component with more
energy, refined by a least-squares fit of one sinusoid with its mean (a floating-mean
periodogram, unbiased even for a record of little more than one cycle), and cross-checked
by the mean spacing of zero crossings (kept when it falls in the same band).  Both need about
one full cycle: record 1.5 Schuler periods or more.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import os

from gyro_platform.bag.chunks import ChunkDecoder
from gyro_platform.bag.data_section import DataSection, MESSAGE_HEAD
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.writer import DEFAULTS_KEY, INCOMPLETE_KEY, LOSSES_KEY, PARAMETERS_KEY
from gyro_platform.core.dead_reckoning import DeadReckoner
from gyro_platform.core.gate import ACCELERATION, FIX, REJECTIONS, STATUS_NO_FIX, VELOCITY
from gyro_platform.core.parameters import CORE_BY_NAME, ParameterError, validate_params
from gyro_platform.core.systems import build_system, schuler_period
from gyro_platform.node_parameters import load_yaml_text, NODE_BY_NAME
from gyro_platform.units import tilt_unit
from gyro_platform.wire.cdr import (DECODED, heading_rotation, NAVSATFIX, STAMPED_VECTOR,
                                    VECTOR3_STAMPED)
from gyro_platform.wire.inputs import foreign_decoder, input_layout
from gyro_platform.wire.schemas import message_class
import numpy as np


BAND_S = (600.0, 4 * 3600.0)
# |angle| below this is round-off of an exact solution (the tuned platforms hold λ = 1 to
# ~1e-16), shown as 0: far below any instrument (1e-12 rad = 2e-7 arcsec)
ROUND_OFF_RAD = 1e-12
# custom_data key of a replay output: the input gate's counters (YAML mapping), written by
# gyro_platform.bag_replay after the run
COUNTERS_KEY = 'gyro_platform.counters'
DIAGNOSTICS_TOPIC = '/diagnostics'
MIN_PERIODS = 1.5           # record at least this many Schuler periods to measure the period
# Beyond this tilt a pendulum's period grows with its amplitude, T = T0 (1 + θ0²/16 + ...)
# (+0.19 % at 10°), and past 90° it tumbles: no period is claimed from such a record
SMALL_ANGLE_RAD = math.radians(10.0)
# consecutive input stamps farther apart than this many nominal intervals bound a span
# with no input (the gate's own gap test is its max_gap; this is what a plot should show)
GAP_FACTOR = 1.5
# node /diagnostics integers that are not gate counters (bookkeeping of the node itself)
NODE_BOOKKEEPING = ('received', 'rejected_total', 'published', 'step_errors', 'substeps',
                    'recorded', 'record_dropped')
KM_FROM_M = 5000.0          # the track is in km beyond this extent
_MAX_PLOT_POINTS = 20_000


def angle_unit(magnitude_rad: float) -> tuple[float, str]:
    """(radians per unit, unit name) for angles of this magnitude: arcsec, arcmin or deg."""
    name, scale = tilt_unit(abs(float(magnitude_rad)))
    return scale, name


def format_angle(value_rad: float, unit: tuple[float, str] | None = None) -> str:
    """``'3.438 arcmin (1.000e-03 rad)'``; ``'0 (round-off: ...)'`` below ROUND_OFF_RAD."""
    value = float(value_rad)
    if value == 0.0:
        return '0'
    if abs(value) < ROUND_OFF_RAD:
        return f'0 (round-off: {abs(value):.1e} rad < {ROUND_OFF_RAD:g} rad)'
    scale, name = unit or angle_unit(value)
    return f'{value / scale:.4g} {name} ({value:.3e} rad)'


def format_period(period_s: float) -> str:
    """``'84.39 min (5063 s)'``; below 10 minutes in seconds only (``'0.921 s'``)."""
    if period_s < 600.0:
        return f'{period_s:.3g} s'
    return f'{period_s / 60:.2f} min ({period_s:.0f} s)'


def format_duration(seconds: float) -> str:
    """``'7595.000 s (2.11 h)'``: seconds, and minutes or hours beyond 10 min."""
    if seconds >= 3 * 3600:
        return f'{seconds:.3f} s ({seconds / 3600:.2f} h)'
    if seconds >= 600:
        return f'{seconds:.3f} s ({seconds / 60:.1f} min)'
    return f'{seconds:.3f} s'


@dataclass
class Report:
    """The numbers of the summary table (SI units: s, rad) and the written plot files."""

    bag: str
    duration_s: float = 0.0
    samples: int = 0
    max_tilt: float = 0.0
    rms_tilt: float = 0.0
    final_tilt: float = 0.0
    period_fft_s: float | None = None
    period_zero_crossings_s: float | None = None
    period_note: str = ''           # why a period is n/a ('' when both were measured)
    crossings_note: str = ''        # why only the zero crossings are n/a
    schuler_period_s: float = 0.0
    predicted_period_s: float | None = None   # the system's own, 2π√(I1/(lm g))
    predicted_note: str = ''        # why there is none
    system: str = ''
    azimuth_final: float = 0.0
    azimuth_max: float = 0.0
    track_source: str = 'none'
    input_summary: str = ''         # what the input gate did: accepted, lost, rejected...
    lost: int | None = None         # input samples lost before the node (from the stamps)
    no_input: list = field(default_factory=list)    # (start, end) s: spans without input
    loss_summary: str = ''          # one line on what was lost ('' when nothing)
    counters: dict | None = None
    incomplete: str | None = None   # the reason, for a bag marked incomplete
    defaults: list = field(default_factory=list)     # defaults the run assumed (metadata)
    unsimulated: list = field(default_factory=list)  # samples that gave no state, and why
    out_dir: str | None = None
    plots: list = field(default_factory=list)

    def period_text(self, period: float | None, note: str = '') -> str:
        """Return a measured period as text, or n/a with the reason (``note`` if given)."""
        if period is not None:
            return format_period(period)
        note = note or self.period_note
        return f'n/a ({note})' if note else 'n/a'

    def predicted_text(self) -> str:
        """Return the system's predicted period, or n/a with the reason."""
        if self.predicted_period_s is None:
            return f'n/a ({self.predicted_note})' if self.predicted_note else 'n/a'
        return f'{format_period(self.predicted_period_s)} ({self.system})'

    def rows(self) -> list[tuple[str, str]]:
        """Return the (name, value) rows of :meth:`table`."""
        rows = [('bag', self.bag)]
        if self.incomplete:
            rows.append(('INCOMPLETE', self.incomplete))
        unit = angle_unit(self.max_tilt)
        rows += [
            ('duration', f'{format_duration(self.duration_s)} of sample time'),
            ('samples', f'{self.samples}'),
            ('max tilt', format_angle(self.max_tilt, unit)),
            ('RMS tilt', format_angle(self.rms_tilt, unit)),
            ('final tilt', format_angle(self.final_tilt, unit)),
            ('dominant period (FFT)', self.period_text(self.period_fft_s)),
            ('dominant period (zero crossings)',
             self.period_text(self.period_zero_crossings_s, self.crossings_note)),
            ('predicted period 2π√(I1/(lm g))', self.predicted_text()),
            ('Schuler period 2π√(R/g)', format_period(self.schuler_period_s)),
            ('azimuth error, final', format_angle(self.azimuth_final)),
            ('azimuth error, max |.|', format_angle(self.azimuth_max)),
            ('input', self.input_summary),
            ('input lost', self.loss_summary or 'none seen in the stamps'),
            *(('default assumed', d) for d in self.defaults),
            *(('not simulated', u) for u in self.unsimulated),
            ('base track from', self.track_source),
        ]
        if self.out_dir:
            rows.append(('plots in', self.out_dir))
        return rows

    def table(self) -> str:
        """Return the summary as an aligned two-column text table."""
        rows = self.rows()
        width = max(len(k) for k, _ in rows)
        return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


@dataclass
class Series:
    """The time series behind a :class:`Report`: t (s from the first sample), angles (rad)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    tilt: np.ndarray
    lat: np.ndarray | None = None
    lon: np.ndarray | None = None
    earth_radius: float = CORE_BY_NAME['earth_radius'].default
    no_input: list = field(default_factory=list)    # (start, end) s on the same axis as t


def _least_squares_power(g: np.ndarray, y: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    """Variance of ``y`` explained by a + b cos(2πft) + c sin(2πft), for each f."""
    power = np.empty(len(freqs))
    ones = np.ones_like(g)
    for i, f in enumerate(freqs):
        a = np.stack([ones, np.cos(2 * np.pi * f * g), np.sin(2 * np.pi * f * g)], 1)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        power[i] = np.sum((a @ coef - y.mean()) ** 2)
    return power


def fft_period(t: np.ndarray, x: np.ndarray, band=BAND_S) -> float | None:
    """
    Period (s) of the largest spectral peak of ``x(t)`` inside ``band``, or None.

    ``t`` need not be uniform: the signal is resampled linearly on a uniform grid first.  The
    peak of a Hann-windowed, zero-padded FFT locates the oscillation; a least-squares fit of
    one sinusoid and a mean, scanned within one frequency bin of it, gives the period (the
    window and the mean removal bias the FFT peak by several percent over 1-2 cycles; the
    fit is exact for a sinusoid).  None when the peak is at a band edge or less than about
    one cycle is recorded.
    """
    if len(t) < 16 or t[-1] - t[0] < band[0]:
        return None
    span = float(t[-1] - t[0])
    n = min(len(t), 1 << 16)
    grid = np.linspace(t[0], t[-1], n)
    y = np.interp(grid, t, x)
    y = y - y.mean()
    pad = 8 * n
    spectrum = np.abs(np.fft.rfft(y * np.hanning(n), pad))
    freqs = np.fft.rfftfreq(pad, grid[1] - grid[0])
    in_band = (freqs >= 1.0 / band[1]) & (freqs <= 1.0 / band[0])
    if not in_band.any():
        return None
    idx = np.flatnonzero(in_band)
    k = idx[np.argmax(spectrum[idx])]
    if k in (idx[0], idx[-1]) or spectrum[k] == 0.0:
        return None               # the peak is at a band edge: no oscillation inside it
    # refine: least squares on at most 4096 points (the band is far below their Nyquist)
    step = max(1, n // 4096)
    g, yd = grid[::step] - grid[0], y[::step]
    bin_width = 1.0 / span
    lo = max(freqs[k] - bin_width, 1.0 / band[1])
    hi = min(freqs[k] + bin_width, 1.0 / band[0])
    scan = np.linspace(lo, hi, 81)
    power = _least_squares_power(g, yd, scan)
    j = int(np.argmax(power))
    fine = np.linspace(scan[max(j - 1, 0)], scan[min(j + 1, len(scan) - 1)], 41)
    f = float(fine[int(np.argmax(_least_squares_power(g, yd, fine)))])
    period = 1.0 / f
    if not band[0] <= period <= band[1] or period > span * 1.05:
        return None               # less than one cycle recorded: not a resolved oscillation
    return period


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


def predicted_period(params: dict) -> tuple[float | None, str]:
    """
    Return the system's small-angle period 2π√(I1/(lm g)) (s), or None and why not.

    I1 is the moment of inertia k of C(1.1) and lm the pendulosity: for a Schuler-tuned
    system (k = lm R) the Schuler period 2π√(R/g); for a detuned physical pendulum its own.
    A spinning, unsymmetric rotor couples the two tilt axes gyroscopically (a ≠ 0, r ≠ 0):
    then a single pendulum period is predicted only when tuned; a top has none.
    """
    try:
        p = validate_params(params)
        system = build_system(p)
    except ParameterError as err:
        return None, f'parameters not usable: {err}'
    if system.fixed_base or system.lm <= 0:
        return None, f'{system.name}: a top on a fixed base has no pendulum period'
    tuned = abs(system.k - system.lm * p['earth_radius']) <= 1e-12 * system.k
    if system.a * system.spin_rate != 0.0 and not tuned:
        return None, (f'{system.name}: a spinning rotor (a = {system.a:.3g}, r = '
                      f'{system.spin_rate:.3g} rad/s) couples the tilt axes: no single period')
    return 2 * math.pi * math.sqrt(system.k / (system.lm * p['gravity'])), ''


def period_note(duration_s: float, max_tilt: float, schuler_s: float) -> str:
    """Say why no period could be measured from a record of this length and size."""
    if max_tilt < ROUND_OFF_RAD:
        return 'no tilt above round-off: the platform stayed on its ideal motion'
    if max_tilt > SMALL_ANGLE_RAD:
        return (f'max tilt {math.degrees(max_tilt):.3g}° is beyond the small-angle regime '
                f'(≤ {math.degrees(SMALL_ANGLE_RAD):g}°): the period grows with the amplitude'
                + (' and past 90° the pendulum tumbles' if max_tilt > math.pi / 2 else '')
                + '; no period is claimed')
    need = MIN_PERIODS * schuler_s
    if duration_s < need:
        return (f'record {duration_s:.0f} s is shorter than {MIN_PERIODS:g} Schuler '
                f'periods, {need:.0f} s')
    return (f'no oscillation with a period between {BAND_S[0] / 60:.0f} min and '
            f'{BAND_S[1] / 3600:.0f} h resolved in the record')


def _decimate(*arrays, limit=_MAX_PLOT_POINTS):
    n = len(arrays[0])
    step = max(1, n // limit)
    return [np.asarray(a)[::step] for a in arrays]


def default_output(bag: str) -> str:
    """``bags/<bag name>_report`` under the working directory (before :func:`fresh_path`)."""
    name = os.path.basename(os.fspath(bag).rstrip(os.sep)) or 'bag'
    if name.endswith('.mcap'):
        name = name[:-len('.mcap')]
    return os.path.join('bags', f'{name}_report')


def fresh_path(path: str) -> str:
    """``path`` if free (or an empty folder), else the first free ``path_1``, ``path_2``..."""
    path = os.fspath(path).rstrip(os.sep) or os.sep
    candidate, n = path, 0
    while os.path.lexists(candidate) and not (os.path.isdir(candidate)
                                              and not os.listdir(candidate)):
        n += 1
        candidate = f'{path}_{n}'
    return candidate


def report(bag: str, out_dir: str | None = None, *, orientation_topic: str = '/platform/tilt',
           fix_topic: str = '/base/fix', velocity_topic: str = '/base/velocity') -> Report:
    """
    Compute the summary of ``bag`` and write the PNG plots into a new folder.

    The folder is ``out_dir``, default ``bags/<bag name>_report``; when it is taken (and not
    an empty folder) ``_1``, ``_2``... is appended: an earlier report is never overwritten.
    ``orientation_topic`` is the Vector3Stamped error-angle topic (``/platform/tilt``).

    Raises
    ------
    BagReadError
        If the bag cannot be read or has no message on ``orientation_topic``.

    """
    result, series = analyse(bag, orientation_topic=orientation_topic, fix_topic=fix_topic,
                             velocity_topic=velocity_topic)
    return write_plots(result, series, out_dir if out_dir is not None else default_output(bag))


def write_plots(result: Report, series: Series, out_dir: str) -> Report:
    """Write the plots of an :func:`analyse` result into ``fresh_path(out_dir)``; the result."""
    result.out_dir = fresh_path(out_dir)
    result.plots = _plots(result.out_dir, result, series)
    return result


def analyse(bag: str, *, orientation_topic: str = '/platform/tilt',
            fix_topic: str = '/base/fix', velocity_topic: str = '/base/velocity',
            sent: tuple[int, int, float] | None = None) -> tuple[Report, Series]:
    """
    Compute the summary of ``bag`` and its time series, in one pass over it; no plots.

    ``sent``: (first stamp ns, last stamp ns, interval ns) of the input as its sender
    published it, when known (the demo): a lost head or tail is then a span without input
    too, and the time axis starts at the first stamp sent.
    """
    reader = BagReader(bag)
    tilt_t, tilt_v, fixes, vel_t, vel_v, last_diagnostics = _read_series(
        reader, orientation_topic, fix_topic, velocity_topic)
    if not len(tilt_t):
        raise BagReadError(f"{bag}: no messages on '{orientation_topic}' (replay the base "
                           'motion first: gyro-platform replay INPUT -o OUTPUT)')
    custom = reader.custom_data()
    params = run_parameters(reader)
    t = (tilt_t - tilt_t[0]) / 1e9
    x, y, z = (np.ascontiguousarray(tilt_v[:, i]) for i in range(3))
    tilt = np.hypot(x, y)
    result = Report(bag=str(bag), duration_s=float(t[-1]), samples=len(t),
                    max_tilt=float(tilt.max()), rms_tilt=float(np.sqrt(np.mean(tilt ** 2))),
                    final_tilt=float(tilt[-1]), azimuth_final=float(z[-1]),
                    azimuth_max=float(np.abs(z).max()),
                    schuler_period_s=schuler_period(params),
                    incomplete=custom.get(INCOMPLETE_KEY))
    # the component with more energy carries the oscillation more cleanly
    main_comp = x if np.sum((x - x.mean()) ** 2) >= np.sum((y - y.mean()) ** 2) else y
    result.system = params['system']
    result.predicted_period_s, result.predicted_note = predicted_period(params)
    if ROUND_OFF_RAD <= result.max_tilt <= SMALL_ANGLE_RAD:
        result.period_fft_s = fft_period(t, main_comp)
        crossings = zero_crossing_period(t, main_comp)
        if crossings is not None and BAND_S[0] <= crossings <= BAND_S[1]:
            result.period_zero_crossings_s = crossings   # else not the Schuler-band motion
        elif result.period_fft_s is not None:
            result.crossings_note = (
                f'the mid-level crossings come every {format_period(crossings)}, outside the '
                'Schuler band: a faster motion dominates them' if crossings is not None else
                'fewer than 3 crossings of the mid level')
    if result.period_fft_s is None or result.period_zero_crossings_s is None:
        result.period_note = period_note(result.duration_s, result.max_tilt,
                                         result.schuler_period_s)
    result.defaults = _lines(custom.get(DEFAULTS_KEY))
    result.unsimulated = _lines(custom.get(LOSSES_KEY))
    result.counters, source = gate_counters(custom, last_diagnostics)
    result.input_summary = input_summary(result.counters, source)
    stamps = vel_t if len(vel_t) > 1 else tilt_t
    spans = (no_input_spans(stamps) if sent is None else
             no_input_spans(stamps, sent[2], sent[0], sent[1]))
    origin = tilt_t[0] if sent is None else sent[0]
    result.no_input = [((a - origin) / 1e9, (b - origin) / 1e9) for a, b in spans]
    result.lost = None if result.counters is None else result.counters.get('missing_estimated')
    result.loss_summary = loss_summary(result.lost, result.counters, result.no_input,
                                       velocity_topic if len(vel_t) > 1 else orientation_topic)

    series = Series(t + (tilt_t[0] - origin) / 1e9, x, y, z, tilt,
                    earth_radius=params['earth_radius'], no_input=result.no_input)
    good = (fixes[:, 2] != STATUS_NO_FIX) & np.isfinite(fixes[:, 0]) & np.isfinite(fixes[:, 1])
    if good.any():
        series.lat, series.lon = fixes[good, 0].copy(), fixes[good, 1].copy()
        result.track_source = fix_topic
    else:
        finite = np.isfinite(vel_v[:, 0]) & np.isfinite(vel_v[:, 1])
        vel_t, vel_v = vel_t[finite], vel_v[finite]
        if len(vel_t):   # keep strictly increasing stamps (what the gate would accept)
            before = np.maximum.accumulate(np.concatenate([[np.iinfo(np.int64).min],
                                                           vel_t[:-1]]))
            keep = vel_t > before
            vel_t, vel_v = vel_t[keep], vel_v[keep]
        if len(vel_t) > 1:
            vt = (vel_t - vel_t[0]) / 1e9
            vel = np.stack([vel_v[:, 0], vel_v[:, 1], np.zeros(len(vt))], 1)
            series.lat, series.lon = DeadReckoner(
                params['earth_radius'], params['initial_latitude'],
                params['initial_longitude']).track(vt, vel)
            result.track_source = (f'{velocity_topic} (dead-reckoned from '
                                   f"{params['initial_latitude']:g}, "
                                   f"{params['initial_longitude']:g} deg)")
    return result, series


def _lines(text: str | None) -> list[str]:
    """Return the non-empty lines of a metadata text (None: none)."""
    return [line.strip() for line in (text or '').splitlines() if line.strip()]


# labels of the topics read (ChunkDecoder's kinds are only labels with a CDR layout each)
_TILT, _FIX, _VELOCITY = VELOCITY, FIX, ACCELERATION


def _read_series(reader: BagReader, tilt_topic: str, fix_topic: str, velocity_topic: str):
    """
    Stamps and values of the tilt, fix and velocity topics, and the last /diagnostics.

    A chunk at a time, decoded in compiled code (:mod:`gyro_platform.bag.chunks`), the
    velocity in whatever input type the bag holds it: memory is the series themselves.
    Returns (tilt ns, tilt (N, 3), fixes (M, 3) lat/lon/status, velocity ns, velocity (K, 3),
    the CDR bytes of the last /diagnostics or None).
    """
    types = {t.name: t.type for t in reader.info().topics.values()}
    tilt_type = 'geometry_msgs/msg/Vector3Stamped'
    fix_type = types.get(fix_topic, 'sensor_msgs/msg/NavSatFix')
    vel_type = types.get(velocity_topic, 'geometry_msgs/msg/TwistStamped')
    layouts = {_TILT: (tilt_topic, tilt_type, VECTOR3_STAMPED),
               _FIX: (fix_topic, fix_type, input_layout(FIX, fix_type) or NAVSATFIX),
               _VELOCITY: (velocity_topic, vel_type,
                           input_layout(VELOCITY, vel_type) or STAMPED_VECTOR)}
    rot = heading_rotation(stored_value(reader, 'odometry_heading'))
    kinds = {topic: (kind, layout) for kind, (topic, _, layout) in layouts.items()}
    fallback = {kind: foreign_decoder(msg_type, layout, rot)
                for kind, (_, msg_type, layout) in layouts.items()}
    parts = {_TILT: ([], []), _FIX: ([], []), _VELOCITY: ([], [])}
    last_diagnostics = None
    for file in reader.files:
        decoder = ChunkDecoder(kinds, fallback, file, rot)
        diagnostics_channels = set()
        for records in DataSection(file).buffers():
            ev = decoder.decode(records)
            n = ev.count
            ok = ev.status[:n] == DECODED
            for kind, (stamps, values) in parts.items():
                mine = ok & (ev.kind[:n] == kind)
                if mine.any():
                    stamps.append(ev.ns[:n][mine])
                    values.append(ev.vals[:n][mine])
            diagnostics_channels |= {c for c, t in decoder.topic_of.items()
                                     if t == DIAGNOSTICS_TOPIC}
            if diagnostics_channels:
                hits = np.flatnonzero(np.isin(ev.chan[:n], list(diagnostics_channels)))
                if hits.size:
                    r = int(ev.rec[hits[-1]])
                    start = int(ev.off[r]) + MESSAGE_HEAD
                    last_diagnostics = records.data[start:start + int(ev.length[r]) - 22]

    def joined(kind):
        stamps, values = parts[kind]
        if not stamps:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        return np.concatenate(stamps), np.concatenate(values)
    tilt_t, tilt_v = joined(_TILT)
    _, fixes = joined(_FIX)
    vel_t, vel_v = joined(_VELOCITY)
    return tilt_t, tilt_v, fixes, vel_t, vel_v, last_diagnostics


def stored_value(reader: BagReader, name: str):
    """Return node parameter ``name`` as the bag's metadata stored it, else its default."""
    spec = NODE_BY_NAME[name]
    text = reader.custom_data().get(PARAMETERS_KEY)
    try:
        values = load_yaml_text(text, 'the bag metadata') if text else {}
        return spec.check(values.get(name, spec.default))
    except (AttributeError, ParameterError):
        return spec.default


def run_parameters(reader: BagReader) -> dict:
    """Return the simulator parameters a bag stored in its metadata, else the defaults."""
    text = reader.custom_data().get(PARAMETERS_KEY)
    try:
        values = load_yaml_text(text, 'the bag metadata') if text else {}
        return validate_params({k: v for k, v in values.items() if k in CORE_BY_NAME})
    except (AttributeError, ParameterError):
        return validate_params({})


def gate_counters(custom: dict, last_diagnostics) -> tuple[dict | None, str]:
    """Return the gate's counters: a replay's metadata, else the node's last /diagnostics."""
    text = custom.get(COUNTERS_KEY)
    if text:
        try:
            values = load_yaml_text(text, 'the bag metadata')
            if isinstance(values, dict):
                values = {str(k): int(v) for k, v in values.items()}
                values.setdefault('rejected_total', sum(values.get(k, 0) for k in REJECTIONS))
                return values, 'the replay'
        except (ParameterError, TypeError, ValueError):
            pass
    if last_diagnostics is not None:
        from rclpy.serialization import deserialize_message   # heavy: only when needed
        try:
            msg = deserialize_message(last_diagnostics,
                                      message_class('diagnostic_msgs/msg/DiagnosticArray'))
        except Exception:  # noqa: BLE001 - rclpy raises bare RuntimeError-likes
            return None, ''
        for status in msg.status:
            if status.name.endswith(': simulator'):
                values = {}
                for kv in status.values:
                    try:
                        values[kv.key] = int(kv.value)
                    except ValueError:
                        continue
                return values, "the node's last /diagnostics"
    return None, ''


def _rejection_kinds(counters: dict) -> dict:
    """Every nonzero ``rejected_*`` counter: the gate's order, then any new kind by name."""
    names = list(REJECTIONS) + sorted(k for k in counters if k.startswith('rejected_')
                                      and k != 'rejected_total' and k not in REJECTIONS)
    return {k: int(counters[k]) for k in names if counters.get(k)}


def input_summary(counters: dict | None, source: str) -> str:
    """
    One line: accepted, lost before the node, rejected (by kind), gaps, resets, and from where.

    Any other nonzero gate counter follows by its name, so a counter the gate adds shows
    without this code changing; the node's own bookkeeping (published, ...) does not.
    """
    if counters is None:
        return 'not recorded (no /diagnostics and no replay counters in this bag)'
    rejected = _rejection_kinds(counters)
    total = counters.get('rejected_total', sum(rejected.values()))
    kinds = (' (' + ', '.join(f"{k.replace('rejected_', '')} {v}"
                              for k, v in rejected.items()) + ')') if rejected else ''
    lost = counters.get('missing_estimated')
    lost_text = 'lost: not counted' if lost is None else f'{lost} lost before the node'
    text = (f"{counters.get('accepted', 0)} accepted, {lost_text}, {total} rejected{kinds}, "
            f"{counters.get('gaps', 0)} gaps, {counters.get('resets', 0)} resets")
    shown = {'accepted', 'missing_estimated', 'gaps', 'resets'} | set(NODE_BOOKKEEPING)
    others = [f'{k} {v}' for k, v in counters.items() if v and k not in shown
              and not k.startswith('rejected_') and not k.endswith('_publishers')]
    if others:
        text += ', ' + ', '.join(others)
    if counters.get('record_dropped'):
        text += f", {counters['record_dropped']} not recorded (disk)"
    return f'{text} (from {source})'


def no_input_spans(stamps_ns: np.ndarray, nominal_ns: float | None = None,
                   start_ns: int | None = None, end_ns: int | None = None) -> list:
    """
    Return the spans (start ns, end ns) without input.

    Consecutive stamps more than GAP_FACTOR nominal intervals apart bound one.

    ``nominal_ns``: the stream's interval (default: the median step of the stamps).  With
    ``start_ns``/``end_ns`` (when the sender's first and last stamps are known) a missing
    head or tail counts too.
    """
    t = np.asarray(stamps_ns, dtype=np.int64)
    t = t[np.concatenate([[True], t[1:] > np.maximum.accumulate(t)[:-1]])] if len(t) else t
    if len(t) < 2 and nominal_ns is None:
        return []
    steps = np.diff(t)
    if not nominal_ns and not (steps > 0).any():
        return []
    nominal = float(nominal_ns) if nominal_ns else float(np.median(steps[steps > 0]))
    limit = GAP_FACTOR * nominal
    spans = [(int(t[i]), int(t[i + 1])) for i in np.flatnonzero(steps > limit)]
    if start_ns is not None and len(t) and t[0] - start_ns > limit - nominal:
        spans.insert(0, (int(start_ns), int(t[0])))
    if end_ns is not None and len(t) and end_ns - t[-1] > limit - nominal:
        spans.append((int(t[-1]), int(end_ns)))
    return spans


def loss_summary(lost: int | None, counters: dict | None, spans: list, topic: str) -> str:
    """One line on the input lost: the count before the node and the spans without input."""
    parts = []
    if lost:
        accepted = int(counters.get('accepted', 0)) if counters else 0
        seen = accepted + int(counters.get('rejected_total', 0)) if counters else 0
        share = f' of {lost + seen} ({100.0 * lost / (lost + seen):.1f} %)' if seen else ''
        parts.append(f'{lost} samples{share} lost before the node (from the stamps)')
    if spans:
        total = sum(b - a for a, b in spans)
        longest = max(spans, key=lambda s: s[1] - s[0])
        parts.append(f'{len(spans)} spans without input on {topic}, {total:.3g} s in all, the '
                     f'longest {longest[1] - longest[0]:.3g} s from t = {longest[0]:.3g} s')
    return '; '.join(parts)


def time_axis(duration_s: float) -> tuple[float, str]:
    """(seconds per unit, unit) for a time axis: s up to 10 min, min up to 5 h, then h."""
    if duration_s > 5 * 3600:
        return 3600.0, 'h'
    if duration_s > 600:
        return 60.0, 'min'
    return 1.0, 's'


def track_east_north(lat_deg: np.ndarray, lon_deg: np.ndarray, earth_radius: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """East and north (m) of each point from the first, on the sphere."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.unwrap(np.radians(np.asarray(lon_deg, dtype=float)))
    east = earth_radius * np.cos(lat) * (lon - lon[0])   # along each parallel: a sinusoidal
    north = earth_radius * (lat - lat[0])                # projection about the start meridian
    return east, north


def _plain_axis(ax) -> None:
    """No offset and no scientific multiplier on either axis: the tick labels are the values."""
    from matplotlib.ticker import MaxNLocator, ScalarFormatter
    for axis in (ax.xaxis, ax.yaxis):
        formatter = ScalarFormatter(useOffset=False)
        formatter.set_scientific(False)
        axis.set_major_formatter(formatter)
        axis.set_major_locator(MaxNLocator(nbins=6))


def plot_angle(ax, t, values, label=None, unit=None, **style):
    """Plot an angle series in ``unit`` (default: by its magnitude); round-off drawn as 0."""
    peak = float(np.max(np.abs(values))) if len(values) else 0.0
    scale, name = unit or angle_unit(peak)
    shown = np.where(np.abs(values) < ROUND_OFF_RAD, 0.0, values) / scale
    ax.plot(t, shown, label=label, **style)
    return name, peak < ROUND_OFF_RAD, peak


def mark_no_input(ax, spans, tscale: float = 1.0) -> list:
    """Shade each span without input on ``ax`` (time in s / ``tscale``); the artists."""
    artists = []
    for i, (a, b) in enumerate(spans):
        artists.append(ax.axvspan(a / tscale, b / tscale, color='tab:red', alpha=0.15, lw=0,
                                  label='no input' if i == 0 else None))
    return artists


def _note_round_off(ax, peak: float) -> None:
    ax.set_ylim(-1.0, 1.0)
    text = 'exactly 0' if peak == 0.0 else (f'0 to round-off (max |value| {peak:.1e} rad < '
                                            f'{ROUND_OFF_RAD:g} rad)')
    ax.text(0.5, 0.56, text, transform=ax.transAxes, ha='center', va='bottom', fontsize=9,
            color='0.3')


def period_caption(r: Report) -> str:
    """Two lines for a plot: the measured period (or why n/a) and the Schuler period."""
    if r.period_fft_s is None and r.period_zero_crossings_s is None:
        measured = f'dominant period: n/a ({r.period_note})'
    else:
        measured = (f'dominant period: {r.period_text(r.period_fft_s)} (FFT), '
                    f'{r.period_text(r.period_zero_crossings_s, r.crossings_note)} '
                    '(zero crossings)')
    return (f'{measured}\npredicted 2π√(I1/(lm g)) = {r.predicted_text()}; Schuler period '
            f'2π√(R/g) = {format_period(r.schuler_period_s)}')


def _plots(out_dir: str, r: Report, s: Series) -> list[str]:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    td, xd, yd, zd, tiltd = _decimate(s.t, s.x, s.y, s.z, s.tilt)
    tscale, tunit = time_axis(float(s.t[-1]))
    td = td / tscale

    fig, ax = plt.subplots(figsize=(10, 5))
    unit = angle_unit(r.max_tilt)
    plot_angle(ax, td, xd, 'tilt about x0', unit)
    plot_angle(ax, td, yd, 'tilt about y0', unit)
    name, round_off, peak = plot_angle(ax, td, tiltd, '|tilt|', unit, color='k', lw=0.8)
    mark_no_input(ax, s.no_input, tscale)
    if round_off:
        _note_round_off(ax, peak)
    else:
        main = xd if np.ptp(xd) >= np.ptp(yd) else yd
        annotate_period(ax, td * tscale, main, r.period_fft_s or r.period_zero_crossings_s,
                        tscale, tunit, unit[0])
    ax.set(xlabel=f'time [{tunit}]', ylabel=f'tilt [{name}]')
    ax.set_title('Tilt components', loc='left')
    _plain_axis(ax)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', bbox_to_anchor=(1.0, 1.0), ncol=3, fontsize=9, frameon=False)
    ax.text(0.0, -0.14, period_caption(r) + (f'\ninput lost: {r.loss_summary}'
                                             if r.loss_summary else ''),
            transform=ax.transAxes, fontsize=9, va='top')
    paths.append(_save(fig, out_dir, 'tilt.png'))

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for ax, comp, label in zip(axes, (xd, yd, zd), ('about x0', 'about y0', 'azimuth')):
        name, round_off, peak = plot_angle(ax, td, comp)
        mark_no_input(ax, s.no_input, tscale)
        if round_off:
            _note_round_off(ax, peak)
        ax.set_ylabel(f'{label} [{name}]')
        _plain_axis(ax)
        ax.grid(True, alpha=0.3)
    axes[0].set_title('Error angles (swing-twist of the error quaternion)')
    axes[-1].set_xlabel(f'time [{tunit}]')
    paths.append(_save(fig, out_dir, 'error_angles.png'))

    if s.lat is not None and len(s.lat) > 1:
        east, north = track_east_north(s.lat, s.lon, s.earth_radius)
        east, north = _decimate(east, north)
        extent = float(max(np.abs(east).max(), np.abs(north).max()))
        scale, dunit = (1000.0, 'km') if extent >= KM_FROM_M else (1.0, 'm')
        fig, ax = plt.subplots(figsize=(6.5, 6.5))
        ax.plot(east / scale, north / scale, lw=1)
        ax.plot(east[:1] / scale, north[:1] / scale, 'go', label='start')
        ax.plot(east[-1:] / scale, north[-1:] / scale, 'rs', label='end')
        lat0, lon0 = float(s.lat[0]), float(s.lon[0])
        ax.set(xlabel=f'east [{dunit}]', ylabel=f'north [{dunit}]',
               title=f'Base track from {r.track_source.split()[0]}\nstart '
                     f"{abs(lat0):.4f}° {'N' if lat0 >= 0 else 'S'}, "
                     f"{abs(lon0):.4f}° {'E' if lon0 >= 0 else 'W'}")
        ax.set_aspect('equal', adjustable='datalim')
        _plain_axis(ax)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=9)
        paths.append(_save(fig, out_dir, 'track.png'))
    plt.close('all')
    return paths


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches='tight')
    return path


def annotate_period(ax, t_s, values, period_s, tscale: float, tunit: str, vscale: float):
    """Mark one measured period on a plot: an arrow from the first maximum one period on."""
    if period_s is None or not len(t_s) or t_s[-1] - t_s[0] < period_s:
        return
    first = np.flatnonzero(t_s < t_s[0] + 0.9 * period_s)
    start = float(t_s[first[int(np.argmax(values[first]))]])
    if start + period_s > t_s[-1] + 0.01 * period_s:
        return
    low, high = ax.get_ylim()        # above everything drawn so far
    level = max(float(np.max(np.abs(values))) / vscale * 1.12, high + 0.04 * (high - low))
    ax.set_ylim(low, level + 0.08 * (high - low))
    ax.annotate('', xy=((start + period_s) / tscale, level), xytext=(start / tscale, level),
                arrowprops={'arrowstyle': '<->', 'color': '0.25', 'lw': 1.0},
                annotation_clip=False)
    ax.text((start + period_s / 2) / tscale, level, format_period(period_s).split(' (')[0],
            ha='center',
            va='center', fontsize=9, color='0.25',
            bbox={'facecolor': 'white', 'edgecolor': 'none', 'pad': 1.0})
