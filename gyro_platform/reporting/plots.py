"""
The plots of the report, the demo, the sweep and the budget, and the helpers they share.

The helpers: headless pyplot, plain axes, angles by their size, spans without input shaded, a
measured period marked; the figures: the report's, a campaign's envelope and max tilt, the
error budget's stacked contributions.

Every figure is drawn with the Agg backend (no display) and written as PNG; angles are in the
unit their magnitude calls for (:func:`~gyro_platform.reporting.text.angle_unit`), round-off
drawn as 0.
"""
from __future__ import annotations

import os

from gyro_platform.core.campaign_batches import PERCENTILE_ERROR
from gyro_platform.reporting.analysis import Series, track_east_north
from gyro_platform.reporting.budget_tables import units as budget_units
from gyro_platform.reporting.text import (angle_unit, format_period, period_caption, Report,
                                          ROUND_OFF_RAD)
from gyro_platform.units import tilt_unit
import numpy as np

KM_FROM_M = 5000.0          # the track is in km beyond this extent
MAX_PLOT_POINTS = 20_000
BUDGET_PLOT_POINTS = 2000


def pyplot():
    """Return matplotlib's pyplot on the Agg backend (headless; imported only when plotting)."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    return plt


def decimate(*arrays, limit=MAX_PLOT_POINTS):
    """Return every n-th point of each array, n such that at most about ``limit`` remain."""
    n = len(arrays[0])
    step = max(1, n // limit)
    return [np.asarray(a)[::step] for a in arrays]


def save_figure(fig, path: str) -> str:
    """Write ``fig`` as a PNG at ``path`` (tight layout, 100 dpi); the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches='tight')
    return path


def time_axis(duration_s: float) -> tuple[float, str]:
    """(seconds per unit, unit) for a time axis: s up to 10 min, min up to 5 h, then h."""
    if duration_s > 5 * 3600:
        return 3600.0, 'h'
    if duration_s > 600:
        return 60.0, 'min'
    return 1.0, 's'


def plain_axis(ax) -> None:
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


def note_round_off(ax, peak: float) -> None:
    """Say on ``ax`` that its series is 0 to round-off (below ROUND_OFF_RAD), not a signal."""
    ax.set_ylim(-1.0, 1.0)
    text = 'exactly 0' if peak == 0.0 else (f'0 to round-off (max |value| {peak:.1e} rad < '
                                            f'{ROUND_OFF_RAD:g} rad)')
    ax.text(0.5, 0.56, text, transform=ax.transAxes, ha='center', va='bottom', fontsize=9,
            color='0.3')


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


def report_plots(out_dir: str, r: Report, s: Series) -> list[str]:
    """Write the report's plots of ``s`` into ``out_dir``: tilt, error angles, track; paths."""
    plt = pyplot()
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    td, xd, yd, zd, tiltd = decimate(s.t, s.x, s.y, s.z, s.tilt)
    tscale, tunit = time_axis(float(s.t[-1]))
    td = td / tscale

    fig, ax = plt.subplots(figsize=(10, 5))
    unit = angle_unit(r.max_tilt)
    plot_angle(ax, td, xd, 'tilt about x0', unit)
    plot_angle(ax, td, yd, 'tilt about y0', unit)
    name, round_off, peak = plot_angle(ax, td, tiltd, '|tilt|', unit, color='k', lw=0.8)
    mark_no_input(ax, s.no_input, tscale)
    if round_off:
        note_round_off(ax, peak)
    else:
        main = xd if np.ptp(xd) >= np.ptp(yd) else yd
        annotate_period(ax, td * tscale, main, r.period_fft_s or r.period_zero_crossings_s,
                        tscale, tunit, unit[0])
    ax.set(xlabel=f'time [{tunit}]', ylabel=f'tilt [{name}]')
    ax.set_title('Tilt components', loc='left')
    plain_axis(ax)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='lower right', bbox_to_anchor=(1.0, 1.0), ncol=3, fontsize=9, frameon=False)
    ax.text(0.0, -0.14, period_caption(r) + (f'\ninput lost: {r.loss_summary}'
                                             if r.loss_summary else ''),
            transform=ax.transAxes, fontsize=9, va='top')
    paths.append(save_figure(fig, os.path.join(out_dir, 'tilt.png')))

    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for ax, comp, label in zip(axes, (xd, yd, zd), ('about x0', 'about y0', 'azimuth')):
        name, round_off, peak = plot_angle(ax, td, comp)
        mark_no_input(ax, s.no_input, tscale)
        if round_off:
            note_round_off(ax, peak)
        ax.set_ylabel(f'{label} [{name}]')
        plain_axis(ax)
        ax.grid(True, alpha=0.3)
    axes[0].set_title('Error angles (swing-twist of the error quaternion)')
    axes[-1].set_xlabel(f'time [{tunit}]')
    paths.append(save_figure(fig, os.path.join(out_dir, 'error_angles.png')))

    if s.lat is not None and len(s.lat) > 1:
        east, north = track_east_north(s.lat, s.lon, s.earth_radius)
        east, north = decimate(east, north)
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
        plain_axis(ax)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=9)
        paths.append(save_figure(fig, os.path.join(out_dir, 'track.png')))
    plt.close('all')
    return paths


def _campaign_time_axis(t: np.ndarray) -> tuple[np.ndarray, str]:
    """Return a campaign's times from its first (a bag's are epoch times) and their label."""
    t = t - t[0]
    if t[-1] > 3 * 3600:
        return t / 3600.0, 'time (h)'
    if t[-1] > 600:
        return t / 60.0, 'time (min)'
    return t, 'time (s)'


def _campaign_figure():
    plt = pyplot()
    return plt, *plt.subplots(figsize=(7.5, 4.5))


def _save_campaign_figure(plt, fig, path: str) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_envelope(path, envelope, title) -> str:
    """Plot a campaign's tilt envelope over time: median, 25-75 % and 5-95 % bands, max."""
    plt, fig, ax = _campaign_figure()
    unit, scale = tilt_unit(float(envelope.maximum.max()))
    t, t_label = _campaign_time_axis(envelope.t)
    p = {q: envelope.percentile(q) / scale for q in (5, 25, 50, 75, 95)}
    ax.fill_between(t, p[5], p[95], color='tab:blue', alpha=0.18, lw=0, label='5-95 %')
    ax.fill_between(t, p[25], p[75], color='tab:blue', alpha=0.35, lw=0, label='25-75 %')
    ax.plot(t, p[50], color='tab:blue', lw=1.6, label='median')
    ax.plot(t, envelope.maximum / scale, color='tab:red', lw=0.8, ls='--', label='max')
    ax.set_xlabel(t_label)
    ax.set_ylabel(f'tilt ({unit})')
    ax.set_ylim(bottom=0.0)
    ax.set_title(f'{title}\npercentiles to {100 * PERCENTILE_ERROR:.1f} % (histogram bins)',
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return _save_campaign_figure(plt, fig, path)


def plot_max_tilt(path, x, x_label, max_tilt, title) -> str:
    """Plot each member's max tilt against the swept parameter."""
    plt, fig, ax = _campaign_figure()
    unit, scale = tilt_unit(float(max_tilt.max()))
    order = np.argsort(x, kind='stable')
    ax.plot(x[order], max_tilt[order] / scale, 'o-', ms=3)
    ax.set_xlabel(x_label)
    ax.set_ylabel(f'max tilt ({unit})')
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    return _save_campaign_figure(plt, fig, path)


def plot_budget(budget, path: str) -> list[str]:
    """
    Stacked contributions over time: the top of the stack is the parts' root-sum-square.

    Each band is a source's share of it, part(t)² / rss(t); the all-sources run is drawn as a
    line on top for comparison.  Two panels: tilt and azimuth error, in the units of the
    table (:func:`~gyro_platform.reporting.budget_tables.units`); returns their axis labels.
    """
    plt = pyplot()
    step = max(1, len(budget.t) // BUDGET_PLOT_POINTS)
    t = budget.t[::step] - budget.t[0]
    hours = t[-1] > 3 * 3600
    tx = t / 3600 if hours else t / 60
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    shown = budget_units(budget)
    for ax, which, title in zip(axes, ('tilt', 'azimuth'), ('tilt', 'azimuth error')):
        rss = budget.rss_over_time(which)[::step]
        total = np.abs(getattr(budget.total, which)[::step])
        unit, scale = shown[which]
        safe = np.where(rss > 0, rss, 1.0)
        shares = [getattr(p, which)[::step] ** 2 / safe / scale for p in budget.parts]
        ax.stackplot(tx, shares, labels=[p.description for p in budget.parts], alpha=0.8)
        ax.plot(tx, total / scale, 'k', lw=1.0, label='all sources together')
        ax.set_ylabel(f'{title} [{unit}]')
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Error budget: each source's share of the root-sum-square")
    axes[0].legend(loc='upper left', fontsize=8)
    axes[-1].set_xlabel('time [h]' if hours else 'time [min]')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    labels = [ax.get_ylabel() for ax in axes]
    plt.close(fig)
    return labels
