"""
``make demo``: the Schuler period, measured from a live recording, in about two minutes.

1. ``gyro_platform_node`` with ``config/schuler_pendulum.yaml`` as it is (a Schuler-tuned
   pendulum at 45° N, tilted 1 mrad = 3.4 arcmin at the start), recording, and
   ``base_motion`` flying the ``aircraft`` scenario (250 m/s boxes with 90° turns) from the
   same latitude, as processes (no launch package exists on these wheels); base_motion is
   held back until the node has matched its publishers (:class:`DiagnosticsWatch`);
2. two Schuler periods of scenario time (2 × 2π√(R/g) = 10 127 s) at 5 Hz, 100 times faster
   than real time: about 100 s of wall time, 500 samples a second on the wire, stamped from
   the wall clock at the start on (base_motion's ``start_time``: the demo knows every stamp
   sent, so a lost head or tail shows), advancing in scenario time (no sim time: the node
   works from the stamps alone).  The node costs about 40 µs a
   sample; 500 a second (not 1000 at 10 Hz) leave it and base_motion enough room on a
   2-core machine that other work shares, where 1000 a second lost a few hundred samples in
   bursts.  The node takes its input reliably (``input_reliability:=reliable``) from
   base_motion's 2000-sample history (``queue_depth``): a node slowed down by other work
   for up to 4 s catches up instead of losing samples.  5 Hz is plenty for the motion:
   the turns take 60 s, and the acceleration is published, so the cubic Hermite interpolation
   between samples is 4th-order accurate;
3. the node is stopped with SIGINT once its /diagnostics count every sample, which
   finalises the bag under ``bags/``;
4. a first line that says whether any input was lost before the node (how many, the spans
   without input, a lost head among them; the plots shade them), then the summary, side by
   side: the tuned pendulum recorded from the node and a detuned one
   (a physical pendulum with I1 = 1.05 lm R) replayed offline on the same recorded motion
   (:func:`gyro_platform.bag_replay.replay`): max, RMS and final tilt, and the dominant period
   measured from each recording (FFT and zero crossings, :mod:`gyro_platform.bag_report`) next
   to 2π√(I1/(lm g)), which for the tuned one is the Schuler period 84.39 min.  The tuned
   pendulum swings with its initial tilt, untouched by the turns; the detuned one is
   kicked by each turn and swings with its own, longer period.  Then a check that the
   node's outputs are byte-identical to a replay of its recorded inputs, the plots
   (``gyro-platform report`` and one of the two platforms together), where everything is,
   and the next three commands to try.

The caller sets ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (the Makefile does;
LOCALHOST is the default here too).  ``--periods``, ``--rate`` and ``--time-scale`` change the
run (the test runs a short one).
"""
from __future__ import annotations

import argparse
import hashlib
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

from gyro_platform.bag.chunks import MAX_CHANNELS
from gyro_platform.bag.data_section import DataSection, MESSAGE_FIELDS, MESSAGE_HEAD
from gyro_platform.bag.reader import BagReader, BagReadError
from gyro_platform.bag_replay import replay
from gyro_platform.bag_report import write_plots
from gyro_platform.core.systems import schuler_period
from gyro_platform.node_parameters import load_params_file
from gyro_platform.reporting.analysis import analyse
from gyro_platform.reporting.plots import (annotate_period, decimate, mark_no_input, plain_axis,
                                           plot_angle, pyplot, save_figure, time_axis)
from gyro_platform.reporting.text import angle_unit, format_angle, format_period, period_caption
from gyro_platform.wire.chunk_decoder import ChunkDecoder
from gyro_platform.wire.topics import DIAGNOSTICS_TOPIC
import numpy as np

SCENARIO, RATE, TIME_SCALE, PERIODS = 'aircraft', 5.0, 100.0, 2.0
CONFIG = 'schuler_pendulum'
DETUNING = 1.05                 # I1/(lm R) of the detuned pendulum replayed beside it
OUTPUTS = ('/platform/orientation', '/platform/error', '/platform/tilt')
STARTUP_BUDGET_S = 120.0        # wall time allowed on top of the run for start-up and drain


def _config(name: str) -> str:
    """config/<name>.yaml: from the source tree when run from it, else the installed share/."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config')
    for folder in ('config', here):
        path = os.path.join(folder, f'{name}.yaml')
        if os.path.exists(path):
            return os.path.relpath(path) if folder == 'config' else os.path.abspath(path)
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory('gyro_platform')
    except Exception:  # AMENT_PREFIX_PATH unset: the package's own prefix
        share = os.path.join(sys.prefix, 'share', 'gyro_platform')
    return os.path.join(share, 'config', f'{name}.yaml')


def _script(name: str) -> str:
    return os.path.join(os.path.dirname(sys.executable), name)


def _shown(path: str) -> str:
    """Return a path as the user types it: relative to the working directory when under it."""
    rel = os.path.relpath(path)
    return path if rel.startswith('..') else rel


class DiagnosticsWatch:
    """
    Follows the node's /diagnostics (1 Hz); holds base_motion back until the node matched it.

    The node's ``published`` count says how far the run is.  A best-effort reader drops the
    samples of a writer it has not matched yet, and on a busy machine the node matched
    base_motion's writers seconds after base_motion had matched the node (the first 752 s of
    a flight lost).  base_motion runs with ``wait_for_subscribers``
    2: the node is one subscriber, and this watch adds the second on each input topic only
    when the node's /diagnostics say it has matched a publisher on each (its
    ``*_publishers``); once samples flow they are removed.
    """

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        rclpy.init(args=[])
        self._rclpy = rclpy
        self.node = rclpy.create_node('gyro_platform_demo')
        self.published = 0
        self.message = ''
        self.matched = False            # the node has matched base_motion's publishers
        self._holders = []
        self.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on, 10)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg):
        for status in msg.status:
            if status.name.endswith('simulator'):
                values = {kv.key: kv.value for kv in status.values}
                self.published = int(values.get('published', self.published))
                self.message = status.message
                publishers = [values.get(f'{k}_publishers', '0')
                              for k in ('velocity', 'acceleration', 'fix')]
                if not self.matched and all(p.isdigit() and int(p) > 0 for p in publishers):
                    self.matched = True
                    self._release()
                if self.published and self._holders:
                    for sub in self._holders:       # samples flow: no need to hold any more
                        self.node.destroy_subscription(sub)
                    self._holders = []

    def _release(self):
        """Become base_motion's second subscriber on each of its topics: it starts."""
        from geometry_msgs.msg import AccelStamped, TwistStamped
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import NavSatFix
        for topic, msg_type in (('/base/velocity', TwistStamped),
                                ('/base/acceleration', AccelStamped),
                                ('/base/fix', NavSatFix)):
            self._holders.append(self.node.create_subscription(
                msg_type, topic, lambda _msg: None, qos_profile_sensor_data))

    def _spin(self):
        try:
            self._rclpy.spin(self.node)
        except Exception:  # shutdown at the end of the demo
            pass

    def close(self):
        self._rclpy.try_shutdown()
        # joined before the interpreter exits: a spin thread alive then aborts the process
        # ("terminate called without an active exception")
        self._thread.join(timeout=10.0)
        self.node.destroy_node()


def run_live(config: str, values: dict, bag: str, duration: float, rate: float,
             time_scale: float, start_time: float = -1.0) -> tuple[int, int]:
    """
    Run the node and base_motion until the node has simulated every sample; return codes.

    Returns (node exit code, base_motion exit code); the node's recording is in ``bag``.
    Their log lines go to a temporary file, printed when something fails.
    """
    with tempfile.TemporaryFile('w+') as log:
        codes = _run_processes(config, values, bag, duration, rate, time_scale, log,
                               start_time)
        if codes != (0, 0):
            log.seek(0)
            print('demo: the last lines the node and base_motion logged:')
            print(''.join(log.readlines()[-20:]), end='')
    return codes


def _sigint_default() -> None:
    """In a child before exec: take SIGINT's default back (a backgrounded make ignores it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_processes(config, values, bag, duration, rate, time_scale, log,
                   start_time=-1.0) -> tuple[int, int]:
    samples = math.floor(duration * rate + 1e-9) + 1
    node = subprocess.Popen([
        _script('gyro_platform_node'), '--ros-args', '--params-file', config,
        '-p', 'record:=true', '-p', f'bag_path:={bag}',
        # reliable input from base_motion's 2000-deep history: a busy machine slows the
        # node down for seconds without losing samples (best effort loses them)
        '-p', 'input_reliability:=reliable', '-p', 'input_depth:=2000'],
        stdout=log, stderr=log, preexec_fn=_sigint_default)
    watch = DiagnosticsWatch()
    motion = None
    print('  starting the node and base_motion...', end='', flush=True)
    try:
        motion = subprocess.Popen([
            _script('base_motion'), '--ros-args', '-p', f'scenario:={SCENARIO}',
            '-p', f'rate:={rate}', '-p', f'duration:={duration}',
            '-p', f'time_scale:={time_scale}', '-p', 'wait_for_subscribers:=2',
            '-p', 'queue_depth:=2000',
            '-p', f'start_time:={start_time!r}',
            '-p', f"initial_latitude:={values['initial_latitude']}",
            '-p', f"initial_longitude:={values['initial_longitude']}",
            '-p', f"earth_radius:={values['earth_radius']}",
            '-p', f"gravity:={values['gravity']}"], stdout=log, stderr=log,
            preexec_fn=_sigint_default)
        deadline = time.monotonic() + duration / time_scale + STARTUP_BUDGET_S
        last, last_change, started = -1, time.monotonic(), time.monotonic()
        shown, tty = -1, sys.stdout.isatty()
        lead = '\r' if tty else '\n'    # one line updated in place, or a line per 10 %
        while time.monotonic() < deadline:
            if node.poll() is not None:
                print(f'\ndemo: the node exited early with code {node.returncode}')
                return node.returncode or 1, motion.poll() or 0
            if watch.published != last:
                last, last_change = watch.published, time.monotonic()
                step = samples // 10 or 1
                if last and (tty or last >= samples or last // step != shown // step):
                    shown = last
                    print(f'{lead}  {last}/{samples} samples simulated '
                          f'({last / rate:.0f} of {duration:.0f} s of scenario time, '
                          f'{time.monotonic() - started:.0f} s wall)', end='', flush=True)
            if last >= samples:
                break
            if motion.poll() is not None and time.monotonic() - last_change > 5.0:
                break  # the source is done and nothing more arrives
            time.sleep(0.2)
        print()
        motion.wait(timeout=30)
    finally:
        for proc in (motion, node):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in (motion, node):
            if proc is not None:
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        watch.close()
    return node.returncode, motion.returncode


def output_digest(bag: str, topics=OUTPUTS) -> tuple[str, int]:
    """
    SHA-256 of the platform messages of a bag, and their count.

    Three streams are hashed (the topic of each message, the lengths, the bytes), each the
    same whatever the chunks that carry them.
    """
    streams, count = [hashlib.sha256() for _ in range(3)], 0
    for file in BagReader(bag).files:
        decoder = ChunkDecoder({}, {}, file)
        wanted = np.full(MAX_CHANNELS, -1, dtype=np.int64)   # channel -> index in topics
        for records in DataSection(file).buffers():
            ev = decoder.decode(records)
            for cid, topic in decoder.topic_of.items():
                wanted[cid] = topics.index(topic) if topic in topics else -1
            chan = ev.chan[:ev.count]
            which = np.where(chan >= 0, wanted[np.maximum(chan, 0)], -1)
            sel = np.flatnonzero(which >= 0)
            if not sel.size:
                continue
            rec = ev.rec[sel]
            starts = ev.off[rec] + MESSAGE_HEAD
            lengths = ev.length[rec] - MESSAGE_FIELDS
            index = np.repeat(starts - np.cumsum(lengths) + lengths, lengths) + np.arange(
                int(lengths.sum()))
            streams[0].update(which[sel].astype('<i8').tobytes())
            streams[1].update(lengths.astype('<i8').tobytes())
            streams[2].update(ev.buf[index].tobytes())
            count += sel.size
    return '/'.join(h.hexdigest() for h in streams), count


def detuned_params(values: dict) -> dict:
    """Return the node's parameters as a physical pendulum with I1 = I3 = DETUNING lm R."""
    inertia = DETUNING * values['pendulosity'] * values['earth_radius']
    return {**values, 'system': 'physical_pendulum', 'equatorial_inertia': inertia,
            'polar_inertia': inertia}


def side_by_side(columns: list[tuple[str, object, float, str]]) -> str:
    """Return the summary table; per column (title, Report, predicted period s, system)."""

    def angle(value, unit):
        return format_angle(value, unit).split(' (')[0]

    def gate(c):
        keys = ('accepted', 'rejected_total', 'gaps', 'resets')
        return ' / '.join(str(c.get(k, 0)) for k in keys) if c else 'n/a'

    def lost(r):
        return 'not counted' if r.lost is None else str(r.lost)
    unit = angle_unit(max(r.max_tilt for _, r, _, _ in columns))
    names = ['', 'system', 'max tilt', 'RMS tilt', 'final tilt', 'period, FFT',
             'period, zero crossings', 'predicted 2π√(I1/(lm g))',
             'accepted/rejected/gaps/resets', 'lost between stamps (gate)']
    cells = [[title, system, angle(r.max_tilt, unit), angle(r.rms_tilt, unit),
              angle(r.final_tilt, unit), r.period_text(r.period_fft_s),
              r.period_text(r.period_zero_crossings_s, r.crossings_note),
              format_period(predicted) if predicted else r.predicted_text(),
              gate(r.counters), lost(r)]
             for title, r, predicted, system in columns]
    width = max(len(n) for n in names)
    col = max(len(cell) for c in cells[:-1] for cell in c) + 3 if len(cells) > 1 else 0
    lines = []
    for i, name in enumerate(names):
        row = f'{name:<{width}}  '
        row += ''.join(f'{c[i]:<{col}}' for c in cells[:-1]) + cells[-1][i]
        lines.append(row.rstrip())
    return '\n'.join(lines)


def comparison_plot(path: str, tuned, detuned, tuned_series, detuned_series) -> str:
    """Plot the tuned and the detuned pendulum's tilt about x0 and |tilt| in one figure."""
    plt = pyplot()
    unit = angle_unit(max(tuned.max_tilt, detuned.max_tilt))
    tscale, tunit = time_axis(float(tuned_series.t[-1]))
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    labels = (f'Schuler-tuned, I1 = lm R (the node): {tuned.period_text(tuned.period_fft_s)}',
              f'detuned, I1 = {DETUNING:g} lm R (replay): '
              f'{detuned.period_text(detuned.period_fft_s)}')
    for series, label in zip((tuned_series, detuned_series), labels):
        t, x, tilt = decimate(series.t, series.x, series.tilt)
        plot_angle(axes[0], t / tscale, x, label, unit)
        plot_angle(axes[1], t / tscale, tilt, label, unit)
    for ax in axes:           # both replay the one recorded input: the same spans
        mark_no_input(ax, tuned_series.no_input, tscale)
    annotate_period(axes[0], tuned_series.t, tuned_series.x, tuned.period_fft_s, tscale, tunit,
                    unit[0])
    axes[0].set_ylabel(f'tilt about x0 [{unit[1]}]')
    axes[1].set_ylabel(f'|tilt| [{unit[1]}]')
    axes[1].set_xlabel(f'time [{tunit}]')
    fig.suptitle(f'{SCENARIO}: 250 m/s boxes with 90° turns; the same recorded base motion '
                 'for both')
    for ax in axes:
        plain_axis(ax)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='lower center', bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=8.5,
                   frameon=False)
    axes[1].text(0.01, 0.97, period_caption(tuned).split('\n')[1], transform=axes[1].transAxes,
                 fontsize=8.5, va='top')
    save_figure(fig, path)
    plt.close(fig)
    return path


def _latest_link(bag: str) -> str | None:
    """Point ``bags/demo_latest`` at this demo's bag (a relative symlink); its path."""
    link = os.path.join(os.path.dirname(bag), 'demo_latest')
    try:
        if os.path.islink(link):
            os.unlink(link)
        elif os.path.lexists(link):
            return None          # something of the user's: leave it
        os.symlink(os.path.basename(bag), link)
    except OSError:
        return None
    return link


def loss_line(samples: int, tuned, sent_span_s: float) -> str:
    """Return the summary's first line: whether any input was lost, and where."""
    lost = samples - tuned.samples
    if lost <= 0 and not tuned.no_input:
        return f'demo: all {samples} samples reached the node (none lost)'
    spans = tuned.no_input
    head = [b - a for a, b in spans if a <= 0.0]
    where = (f', the first {head[0]:.0f} s of the {sent_span_s:.0f} s among them'
             if head else '')
    return (f'demo: LOST {lost} of {samples} samples ({100.0 * lost / samples:.1f} %) before '
            f'the node{where}: {len(spans)} spans without input, '
            f'{sum(b - a for a, b in spans):.0f} s in all, shaded in the plots (the node fell '
            'more than the 2000 samples of its reliable queue behind: a busy machine)')


def summarise(bag: str, values: dict, samples: int,
              sent: tuple[int, int, float] | None = None) -> int:
    """
    Replay, measure, compare, plot and print where everything is; the exit status.

    ``sent``: (first stamp ns, last stamp ns, interval ns) base_motion published, for the
    spans without input (a lost head among them).
    """
    try:
        tuned, tuned_series = analyse(bag, sent=sent)
    except BagReadError as err:
        print()
        print(f'demo: LOST all {samples} samples before the node: it simulated none (the '
              'best-effort input dropped them: on a busy machine the node can match '
              "base_motion's publishers after they are done); nothing to measure")
        print(f'demo: {err}')
        return 1
    detuned_bag = bag + '_detuned'
    replay(bag, detuned_bag, detuned_params(values), progress=False)
    detuned, detuned_series = analyse(detuned_bag, sent=sent)
    with tempfile.TemporaryDirectory(prefix='gyro_platform_demo_') as tmp:
        replay(bag, os.path.join(tmp, 'replay'), values, progress=False)
        (recorded, messages), (replayed, _) = (output_digest(bag),
                                               output_digest(os.path.join(tmp, 'replay')))
    same = messages > 0 and recorded == replayed
    plots = write_plots(tuned, tuned_series, bag + '_report')
    compare = comparison_plot(os.path.join(plots.out_dir, 'tuned_vs_detuned.png'), tuned,
                              detuned, tuned_series, detuned_series)
    latest = _latest_link(bag)

    print()
    print(loss_line(samples, tuned, (sent[1] - sent[0]) / 1e9 if sent else tuned.duration_s))
    print(side_by_side([
        ('Schuler-tuned (the node)', tuned, tuned.predicted_period_s, values['system']),
        (f'detuned, I1 = {DETUNING:g} lm R (replay)', detuned,
         detuned.predicted_period_s, 'physical_pendulum')]))
    print()
    measured = [p for p in (tuned.period_fft_s, tuned.period_zero_crossings_s) if p]
    if measured:
        print(f'Schuler period measured from the recording: '
              f'{tuned.period_text(tuned.period_fft_s)} (FFT), '
              f'{tuned.period_text(tuned.period_zero_crossings_s, tuned.crossings_note)} '
              '(zero crossings);\n'
              f'2π√(R/g) = {format_period(tuned.schuler_period_s)}')
    else:
        print(f'Schuler period: {tuned.period_text(None)}; 2π√(R/g) = '
              f'{format_period(tuned.schuler_period_s)}')
    simulated = tuned.samples
    lost = samples - simulated
    print(f'samples: {samples} published by base_motion, {simulated} simulated by the node'
          + (f' ({lost} lost on the best-effort input: a busy machine)' if lost else
             ' (none lost)'))
    verdict = 'byte-identical' if same else 'DIFFERENT'
    print(f'node outputs vs a replay of the recorded inputs: {verdict} ({messages} messages '
          'compared)')
    print()
    also = f' (also {_shown(latest)})' if latest else ''
    print(f"bag:    {_shown(bag)}   the node's recording{also}")
    print(f'bag:    {_shown(detuned_bag)}   the detuned pendulum, replayed')
    print(f'plots:  {_shown(plots.out_dir)}/  ' + '  '.join(
        os.path.basename(p) for p in plots.plots + [compare]))
    _next_commands(bag)
    return 0 if same else 1


def _next_commands(bag: str) -> None:
    venv_bin = os.path.dirname(sys.executable)
    on_path = shutil.which('gyro-platform') == os.path.join(venv_bin, 'gyro-platform')
    pendulum = bag + '_pendulum'
    print()
    print('next, try' + ('' if on_path else
                         f' (first: source {_shown(os.path.join(venv_bin, "activate"))})') + ':')
    print(f'  gyro-platform info {_shown(bag)}')
    print(f'  gyro-platform replay {_shown(bag)} --params {_config("physical_pendulum")} '
          f'-o {_shown(pendulum)}')
    print(f'  gyro-platform report {_shown(pendulum)}')


def new_bag_path(folder: str) -> str:
    """``<folder>/demo_<YYYYmmdd-HHMMSS>`` (``_1``, ``_2``... if it or its siblings exist)."""
    os.makedirs(folder, exist_ok=True)
    base = os.path.abspath(os.path.join(folder, f"demo_{time.strftime('%Y%m%d-%H%M%S')}"))
    path, n = base, 0
    while any(os.path.lexists(path + s) for s in ('', '_detuned', '_report', '_pendulum')):
        n += 1
        path = f'{base}_{n}'
    return path


def main(argv=None) -> int:
    """Run the demo; 0 when the node's outputs match a replay of its recorded inputs."""
    parser = argparse.ArgumentParser(prog='gyro_platform.demo',
                                     description=__doc__.strip().split('\n')[0])
    parser.add_argument('--periods', type=float, default=PERIODS,
                        help='Schuler periods of scenario time (default: %(default)s)')
    parser.add_argument('--rate', type=float, default=RATE,
                        help='samples per second of scenario time (default: %(default)s)')
    parser.add_argument('--time-scale', type=float, default=TIME_SCALE,
                        help='scenario seconds per wall second (default: %(default)s)')
    parser.add_argument('--bags', default='bags', help='folder for the bags (default: bags)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('MPLBACKEND', 'Agg')

    config = _config(CONFIG)
    values = load_params_file(config)
    period = schuler_period(values)
    duration = float(math.ceil(args.periods * period))
    bag = new_bag_path(args.bags)
    samples = math.floor(duration * args.rate + 1e-9) + 1
    tilt = float(np.linalg.norm(values['initial_error'][:2]))
    lat, lon = values['initial_latitude'], values['initial_longitude']
    print(f"demo: {values['system']} ({config}), tilted {format_angle(tilt).split(' (')[0]} "
          f'at the start,\n      on an {SCENARIO} flying 250 m/s boxes from {lat:g}° N, '
          f'{lon:g}° E: {duration:.0f} s of scenario time\n      ({args.periods:g} Schuler '
          f'periods of {format_period(period).split(" (")[0]}) at {args.rate:g} Hz, '
          f'{args.time_scale:g}x real time (~{duration / args.time_scale:.0f} s); the node '
          f'records into\n      {_shown(bag)}', flush=True)
    # the stamps base_motion sends, t0 + k/rate, known here: a lost head shows as lost too
    start_time = float(math.floor(time.time()))
    node_code, motion_code = run_live(config, values, bag, duration, args.rate, args.time_scale,
                                      start_time)
    if motion_code:
        print(f'demo: base_motion exited with code {motion_code}')
    if node_code != 0:
        print(f'demo: the node exited with code {node_code}')
        return 1
    last = math.floor(duration * args.rate + 1e-9)
    sent = (int(start_time * 1e9), int(start_time * 1e9) + round(last * 1e9 / args.rate),
            1e9 / args.rate)
    return summarise(bag, values, samples, sent)


if __name__ == '__main__':
    sys.exit(main())
