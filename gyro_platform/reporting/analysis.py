"""
The numbers of a replayed or recorded bag: its tilt, periods, base track, what the gate did.

Reads ``/platform/tilt`` (Vector3Stamped error angles, rad: x, y = tilt about the ideal x0, y0
axes, z = azimuth error), the base track from ``/base/fix`` (NavSatFix) or, without fixes,
dead-reckoned from ``/base/velocity`` on the sphere (any velocity type the replay takes, read as
it does: an Odometry rotated into ENU with the bag's stored ``odometry_heading``), and what the
input gate did: the node's last ``/diagnostics`` status, or the counters a replay stores in its
metadata (``custom_data`` key :data:`COUNTERS_KEY`).  :func:`analyse` returns them as a
:class:`~gyro_platform.reporting.text.Report` and the time series behind it (:class:`Series`).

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

from gyro_platform.bag.data_section import DataSection, MESSAGE_FIELDS, MESSAGE_HEAD
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag.schemas import message_class
from gyro_platform.bag.writer import DEFAULTS_KEY, INCOMPLETE_KEY, LOSSES_KEY, PARAMETERS_KEY
from gyro_platform.core.dead_reckoning import DeadReckoner
from gyro_platform.core.gate import ACCELERATION, FIX, REJECTIONS, STATUS_NO_FIX, VELOCITY
from gyro_platform.core.parameters import CORE_BY_NAME, ParameterError, validate_params
from gyro_platform.core.systems import build_system, schuler_period
from gyro_platform.node_parameters import NODE_BY_NAME
from gyro_platform.params_file import load_yaml_text
from gyro_platform.reporting.text import (format_period, input_summary, loss_summary, Report,
                                          ROUND_OFF_RAD)
from gyro_platform.wire.cdr import (DECODED, heading_rotation, NAVSATFIX, STAMPED_VECTOR,
                                    VECTOR3_STAMPED)
from gyro_platform.wire.chunk_decoder import ChunkDecoder
from gyro_platform.wire.inputs import foreign_decoder, input_layout
from gyro_platform.wire.topics import DIAGNOSTICS_TOPIC
import numpy as np


BAND_S = (600.0, 4 * 3600.0)
# custom_data key of a replay output: the input gate's counters (YAML mapping), written by
# gyro_platform.bag_replay after the run
COUNTERS_KEY = 'gyro_platform.counters'
MIN_PERIODS = 1.5           # record at least this many Schuler periods to measure the period
# Beyond this tilt a pendulum's period grows with its amplitude, T = T0 (1 + θ0²/16 + ...)
# (+0.19 % at 10°), and past 90° it tumbles: no period is claimed from such a record
SMALL_ANGLE_RAD = math.radians(10.0)
# consecutive input stamps farther apart than this many nominal intervals bound a span
# with no input (the gate's own gap test is its max_gap; this is what a plot should show)
GAP_FACTOR = 1.5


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

    A chunk at a time, decoded in compiled code (:mod:`gyro_platform.wire.chunk_decoder`), the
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
                    end = start + int(ev.length[r]) - MESSAGE_FIELDS
                    last_diagnostics = records.data[start:end]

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


def track_east_north(lat_deg: np.ndarray, lon_deg: np.ndarray, earth_radius: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """East and north (m) of each point from the first, on the sphere."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.unwrap(np.radians(np.asarray(lon_deg, dtype=float)))
    east = earth_radius * np.cos(lat) * (lon - lon[0])   # along each parallel: a sinusoidal
    north = earth_radius * (lat - lat[0])                # projection about the start meridian
    return east, north
