"""
The numbers of a bag's report as an engineer reads them: units, periods, the summary table.

* angles in the unit their magnitude calls for: arcsec below 1 arcmin, arcmin below 1 deg,
  degrees above (:func:`angle_unit`); values below :data:`ROUND_OFF_RAD` are shown as 0
  with a note: they are round-off of an exact solution, not a signal;
* the dominant period with the Schuler period 2π√(R/g) beside it, or the reason it could
  not be measured;
* one line each on what the input gate did (:func:`input_summary`) and on what was lost
  (:func:`loss_summary`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from gyro_platform.core.gate import REJECTIONS
from gyro_platform.units import tilt_unit

# |angle| below this is round-off of an exact solution (the tuned platforms hold λ = 1 to
# ~1e-16), shown as 0: far below any instrument (1e-12 rad = 2e-7 arcsec)
ROUND_OFF_RAD = 1e-12
# node /diagnostics integers that are not gate counters (bookkeeping of the node itself)
NODE_BOOKKEEPING = ('received', 'rejected_total', 'published', 'step_errors', 'substeps',
                    'recorded', 'record_dropped')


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
