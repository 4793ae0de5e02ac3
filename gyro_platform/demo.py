"""
``make demo``: the main job on its embedded default, end to end.

1. ``gyro_platform_node`` (config/schuler_pendulum.yaml, starting level, recording on)
   and ``base_motion`` (the ``aircraft`` scenario: 250 m/s, 90° turns, at 100 Hz) as processes;
2. five simulated minutes, five times faster than real time (500 Hz of input on the wire);
3. the node is stopped with SIGINT once its diagnostics count every sample, which finalises the
   bag under ``bags/``;
4. a summary (max tilt, final error, where the bag is), the node's output checked against
   ``simulate()`` on the recorded input, and PNG plots (``gyro-platform report``), plus one
   that sets the tuned platform beside a 1 % detuned pendulum simulated offline on the same
   recorded motion: the tuned one stays level through the turns, the detuned one tilts.

No launch package exists on these wheels, so this module starts the console scripts itself.
The caller sets ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (the Makefile does).
"""
from __future__ import annotations

import argparse
import datetime
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np

SCENARIO, RATE, TIME_SCALE = 'aircraft', 100.0, 5.0
DETUNING = 1.05                 # I1/(lm R) of the offline comparison pendulum


def _config(name: str) -> str:
    """config/<name>.yaml from the installed share/ (ament index), or the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory('gyro_platform')
    except Exception:  # AMENT_PREFIX_PATH unset: the package's own prefix, then the source
        share = os.path.join(sys.prefix, 'share', 'gyro_platform')
    path = os.path.join(share, 'config', f'{name}.yaml')
    if not os.path.exists(path):
        path = os.path.join(os.path.dirname(__file__), '..', 'config', f'{name}.yaml')
    return os.path.abspath(path)


def _script(name: str) -> str:
    return os.path.join(os.path.dirname(sys.executable), name)


class DiagnosticsWatch:
    """Follows the node's ``published`` count on /diagnostics (cheap: 1 Hz)."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        rclpy.init(args=[])
        self._rclpy = rclpy
        self.node = rclpy.create_node('gyro_platform_demo')
        self.published = 0
        self.level = None
        self.message = ''
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 10)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg):
        for status in msg.status:
            if status.name.endswith('simulator'):
                values = {kv.key: kv.value for kv in status.values}
                self.published = int(values.get('published', self.published))
                self.level = int.from_bytes(status.level, 'little') \
                    if isinstance(status.level, bytes) else int(status.level)
                self.message = status.message

    def _spin(self):
        try:
            self._rclpy.spin(self.node)
        except Exception:  # shutdown at the end of the demo
            pass

    def close(self):
        self._rclpy.try_shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='gyro_platform.demo', description=__doc__.split('\n')[0])
    parser.add_argument('--duration', type=float, default=300.0, help='simulated s (300)')
    parser.add_argument('--bags', default='bags', help='folder for the recording (bags/)')
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('MPLBACKEND', 'Agg')
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    bag = os.path.abspath(os.path.join(args.bags, f'demo_{stamp}'))
    os.makedirs(args.bags, exist_ok=True)
    samples = int(round(args.duration * RATE)) + 1
    print(f'demo: {SCENARIO} scenario, {args.duration:g} s at {RATE:g} Hz, {TIME_SCALE:g}x real '
          f'time; schuler_pendulum starting level; recording to {bag}', flush=True)

    node = subprocess.Popen([
        _script('gyro_platform_node'), '--ros-args', '--params-file', _config('schuler_pendulum'),
        '-p', 'record:=true', '-p', f'bag_path:={bag}', '-p', 'initial_latitude:=48.0',
        '-p', 'initial_longitude:=11.0'])
    watch = DiagnosticsWatch()
    motion = None
    try:
        motion = subprocess.Popen([
            _script('base_motion'), '--ros-args', '-p', f'scenario:={SCENARIO}',
            '-p', f'rate:={RATE}', '-p', f'duration:={args.duration}',
            '-p', f'time_scale:={TIME_SCALE}', '-p', 'wait_for_subscribers:=1',
            '-p', 'initial_latitude:=48.0', '-p', 'initial_longitude:=11.0'])
        wall_budget = args.duration / TIME_SCALE + 120.0
        deadline = time.monotonic() + wall_budget
        last, last_change = -1, time.monotonic()
        while time.monotonic() < deadline:
            if node.poll() is not None:
                print(f'demo: the node exited early with code {node.returncode}')
                return 1
            if watch.published != last:
                last, last_change = watch.published, time.monotonic()
                print(f'\r  {last}/{samples} samples simulated', end='', flush=True)
            if last >= samples:
                break
            if motion.poll() is not None and time.monotonic() - last_change > 5.0:
                break  # the source is done and nothing more arrives
            time.sleep(0.2)
        print()
        if motion.wait(timeout=30) != 0:
            print(f'demo: base_motion exited with code {motion.returncode}')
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
        watch.close()
    if node.returncode != 0:
        print(f'demo: the node exited with code {node.returncode}')
        return 1
    return _summarise(bag, samples)


def _summarise(bag: str, sent: int) -> int:
    from gyro_platform.bag.reader import BagReader, BagReadError
    from gyro_platform.config import core_params, load_params_file
    from gyro_platform.replay import replay
    from gyro_platform.report import report

    try:
        rep = report(bag, bag + '_report')
    except BagReadError as err:
        print(f'demo: {err}')
        return 1
    print('\n' + rep.table())
    # The node's recorded outputs against a replay of its recorded inputs: the same gate and
    # simulator, and the same CDR encoder, so the same bytes.
    params = load_params_file(_config('schuler_pendulum'))
    params.update(initial_latitude=48.0, initial_longitude=11.0)
    replayed = bag + '_replay'
    replay(bag, replayed, params, progress=False)
    outputs = ['/platform/orientation', '/platform/error', '/platform/tilt']
    node_out = [d for _, _, _, d in BagReader(bag).raw_messages(outputs)]
    replay_out = [d for _, _, _, d in BagReader(replayed).raw_messages(outputs)]
    same = node_out == replay_out
    lost = sent - len(node_out) // 3
    print(f'\nsamples: {sent} published by base_motion, {len(node_out) // 3} simulated by the '
          'node' + (f' ({lost} lost on the best-effort input: a busy machine)' if lost else ''))
    print(f'node outputs vs a replay of the recorded inputs: '
          f"{'byte-identical' if same else 'DIFFERENT'} ({len(node_out)} messages)")
    motion = {}
    for topic, _, _, msg in BagReader(bag).messages(['/base/velocity', '/base/acceleration']):
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        v = msg.twist.linear if topic == '/base/velocity' else msg.accel.linear
        motion.setdefault(ns, {})[topic] = (v.x, v.y, v.z)
    both = sorted(ns for ns, m in motion.items() if len(m) == 2)
    t = (np.array(both) - both[0]) / 1e9
    plot = _comparison_plot(bag + '_report', core_params(params), t,
                            np.array([motion[ns]['/base/velocity'] for ns in both]),
                            np.array([motion[ns]['/base/acceleration'] for ns in both]))
    print(f'bag:   {bag}')
    for path in rep.plots + [plot]:
        print(f'plot:  {path}')
    return 0 if node_out and same else 1


def _comparison_plot(out_dir, core, t, vel, acc) -> str:
    """Plot the Schuler pendulum beside a detuned one, simulated on the same recorded motion."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from gyro_platform import simulate
    lm, R = core['pendulosity'], core['earth_radius']
    tuned = simulate(core, t, vel, acc)
    detuned = simulate({**core, 'system': 'physical_pendulum',
                        'equatorial_inertia': DETUNING * lm * R,
                        'polar_inertia': DETUNING * lm * R}, t, vel, acc)
    arcmin = np.pi / (180 * 60)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.plot(t - t[0], tuned.tilt / arcmin, label='Schuler-tuned, I1/(lm R) = 1 (the node)')
    ax.plot(t - t[0], detuned.tilt / arcmin, label=f'detuned, I1/(lm R) = {DETUNING:g}')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('tilt [arcmin]')
    ax.set_title(f'{SCENARIO}: 250 m/s with 90° turns, same recorded base motion')
    ax.grid(alpha=0.3)
    ax.legend()
    path = os.path.join(out_dir, 'tuned_vs_detuned.png')
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f'detuned pendulum (offline, same motion): max tilt {detuned.tilt.max() / arcmin:.2f} '
          f'arcmin; the tuned one: {tuned.tilt.max():.1e} rad')
    return path


if __name__ == '__main__':
    sys.exit(main())
