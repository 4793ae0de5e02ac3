"""
``base_motion``: the embedded default source of base motion for gyro_platform_node.

Publishes, at ``rate`` Hz of scenario time, for the scenario ``scenario`` of
:mod:`gyro_platform.core.scenarios`:

* ``base/velocity`` (geometry_msgs/msg/TwistStamped): Earth-relative ENU velocity, m/s;
* ``base/acceleration`` (geometry_msgs/msg/AccelStamped): d/dt of those ENU components, m/s^2;
* ``base/fix`` (sensor_msgs/msg/NavSatFix): latitude/longitude in deg, altitude 0 m;
* ``/clock`` (rosgraph_msgs/msg/Clock) when ``publish_clock`` is true.

Sample k is stamped ``t0 + k / rate``: ``t0`` is the node's ROS clock when the first sample
goes out (the wall clock, or ``/clock`` under ``use_sim_time``), so that the samples mix with
other nodes, TF and Foxglove; ``start_time`` >= 0 sets ``t0`` instead (a reproducible run).
The stamps advance in scenario time, ``time_scale`` times faster than the clock.
Wall-clock pacing is ``rate * time_scale`` samples per second (absolute deadlines, no drift),
except after a stall of this process (a busy machine): then at most
:data:`MAX_BURST_S` of the backlog goes out back to back and the schedule slips by the rest,
because a burst of hundreds of samples overflows the transport of a best-effort subscriber
(the node), which then loses them all; the stamps are unaffected.  ``duration`` > 0 ends the
process after the sample at ``duration`` s of scenario time.
QoS: reliable, depth ``queue_depth`` (10; a best-effort subscriber matches it).

``base_motion --help`` lists every parameter (:data:`BASE_MOTION_PARAMETERS`) and exits
without starting ROS.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

from geometry_msgs.msg import AccelStamped, TwistStamped
from gyro_platform.core.parameters import CORE_BY_NAME, ParamSpec
from gyro_platform.core.scenarios import make_scenario, PositionSource, SCENARIOS
from gyro_platform.ros.messages import nanoseconds_to_stamp
from gyro_platform.ros.params import declare_specs, unknown_overrides
from gyro_platform.ros.process import run_process
from gyro_platform.ros.usage import non_ros_args, parser
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import NavSatFix, NavSatStatus

_P = ParamSpec
BASE_MOTION_PARAMETERS: tuple[ParamSpec, ...] = (
    _P('scenario', 'str', 'stationary', '-', 'Base motion to publish.', choices=SCENARIOS,
       structural=True),
    _P('rate', 'float', 200.0, 'Hz', 'Samples per second of scenario time.', low=0.0,
       high=100000.0, open_low=True, structural=True),
    _P('duration', 'float', 0.0, 's', 'Scenario time to publish, then exit; 0 = forever.',
       low=0.0, high=1e9, structural=True),
    _P('time_scale', 'float', 1.0, '-',
       'Scenario seconds per wall second (> 1 runs faster than real time).', low=0.0,
       high=1e6, open_low=True, structural=True),
    _P('start_time', 'float', -1.0, 's',
       'Stamp of the first sample; negative (the default) = the ROS clock when the first sample '
       'goes out (wall time, or /clock under use_sim_time).', low=-1.0, high=4e9,
       structural=True),
    _P('publish_clock', 'bool', False, '-', 'Publish /clock with the sample stamps.',
       structural=True),
    _P('publish_acceleration', 'bool', True, '-', 'Publish base/acceleration.', structural=True),
    _P('publish_fix', 'bool', True, '-', 'Publish base/fix.', structural=True),
    _P('speed', 'float', 0.0, 'm/s',
       'Speed of circle, ship and aircraft; 0 = the scenario default (20, 10, 250 m/s).',
       low=0.0, high=1e5, structural=True),
    _P('rho', 'float', 0.0157, '-',
       'schuler_circulation: sine of the angular radius of the circle (Zhbanov §5).',
       low=0.0, high=0.99, open_low=True, structural=True),
    _P('wait_for_subscribers', 'int', 0, '-',
       'Before the first sample, wait (up to 30 s) until every sample topic has this many '
       'subscribers.', low=0, high=1000, structural=True),
    _P('settle_time', 'float', 1.0, 's',
       'After wait_for_subscribers is met, wait this long (wall) so that the subscribers, '
       'too, have discovered these publishers: best-effort readers drop samples of writers '
       'they have not matched yet.', low=0.0, high=60.0, structural=True),
    _P('frame_id', 'str', 'enu', '-', 'header.frame_id of the velocity and acceleration.',
       structural=True),
    _P('queue_depth', 'int', 10, '-',
       'History depth of the reliable sample publishers: how many samples a slow reliable '
       'subscriber (the node with input_reliability reliable) may fall behind before the '
       'oldest unacknowledged ones are dropped.', low=1, high=100000, structural=True),
    dataclasses.replace(CORE_BY_NAME['earth_radius'],
                        description='Radius R of the sphere the track runs on.'),
    dataclasses.replace(CORE_BY_NAME['gravity'],
                        description='g, for the Schuler rate of schuler_circulation.'),
    dataclasses.replace(
        CORE_BY_NAME['initial_latitude'],
        description='Latitude of the start of the track and of the first base/fix. The node '
                    'takes its position from the fixes: give it the same initial_latitude, or '
                    'set publish_fix false. Ignored by schuler_circulation (its circle is '
                    'centred on the equator).'),
    dataclasses.replace(
        CORE_BY_NAME['initial_longitude'],
        description='Longitude of the start of the track and of the first base/fix (the '
                    'centre of the circle for schuler_circulation).'),
)
SUBSCRIBER_WAIT_S = 30.0
MAX_BURST_S = 0.05      # wall seconds of backlog published back to back after a stall


def scenario_from_values(values: dict):
    """Build the :class:`~gyro_platform.core.scenarios.Scenario` the parameter values name."""
    name = values['scenario']
    options = {'earth_radius': values['earth_radius'],
               'initial_latitude': values['initial_latitude'],
               'initial_longitude': values['initial_longitude']}
    if name in ('circle', 'ship', 'aircraft') and values['speed'] > 0:
        options['speed'] = values['speed']
    if name == 'schuler_circulation':
        options.update(rho=values['rho'], gravity=values['gravity'],
                       center_longitude=values['initial_longitude'])
    return make_scenario(name, **options)


class BaseMotionNode(Node):
    """Publisher of one scenario; :meth:`run` paces and publishes until done or shut down."""

    def __init__(self):
        super().__init__('base_motion', automatically_declare_parameters_from_overrides=True)
        self.values = declare_specs(self, BASE_MOTION_PARAMETERS)
        for name in unknown_overrides(self, BASE_MOTION_PARAMETERS):
            self.get_logger().warning(f"unknown parameter '{name}' ignored")
        self.scenario = scenario_from_values(self.values)
        self.position = PositionSource(self.scenario)
        qos = QoSProfile(depth=self.values['queue_depth'], reliability=ReliabilityPolicy.RELIABLE)
        self.pub_velocity = self.create_publisher(TwistStamped, 'base/velocity', qos)
        self.pub_acceleration = (self.create_publisher(AccelStamped, 'base/acceleration', qos)
                                 if self.values['publish_acceleration'] else None)
        self.pub_fix = (self.create_publisher(NavSatFix, 'base/fix', qos)
                        if self.values['publish_fix'] else None)
        self.pub_clock = (self.create_publisher(Clock, '/clock', qos)
                          if self.values['publish_clock'] else None)
        self.published = 0
        self.slipped_s = 0.0
        self.t0_ns = (round(self.values['start_time'] * 1e9)
                      if self.values['start_time'] >= 0 else None)

    def _matched(self) -> int:
        """Count the subscribers matched on every sample topic (the least of them)."""
        pubs = [p for p in (self.pub_velocity, self.pub_acceleration, self.pub_fix) if p]
        return min(p.get_subscription_count() for p in pubs)

    def _wait_for_subscribers(self) -> None:
        wanted = self.values['wait_for_subscribers']
        deadline = time.monotonic() + SUBSCRIBER_WAIT_S
        while wanted and rclpy.ok() and self._matched() < wanted and time.monotonic() < deadline:
            time.sleep(0.02)
        if wanted and self._matched() < wanted:
            self.get_logger().warning(
                f'only {self._matched()} of {wanted} subscribers after '
                f'{SUBSCRIBER_WAIT_S:.0f} s; publishing anyway')
        settle_end = time.monotonic() + (self.values['settle_time'] if wanted else 0.0)
        while rclpy.ok() and time.monotonic() < settle_end:
            time.sleep(0.02)

    def publish_sample(self, k: int) -> None:
        """Publish sample k (scenario time k / rate)."""
        rate, frame = self.values['rate'], self.values['frame_id']
        tau = k / rate
        if self.t0_ns is None:          # the ROS clock, read once: then scenario time
            self.t0_ns = max(self.get_clock().now().nanoseconds, 0)
        stamp_ns = self.t0_ns + round(k * 1e9 / rate)
        stamp = nanoseconds_to_stamp(stamp_ns)
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=stamp))
        if self.pub_fix is not None:
            lat, lon = self.position(tau)
            fix = NavSatFix()
            fix.header.stamp, fix.header.frame_id = stamp, frame
            fix.status.status = NavSatStatus.STATUS_FIX
            fix.status.service = NavSatStatus.SERVICE_GPS
            fix.latitude, fix.longitude, fix.altitude = lat, (lon + 180.0) % 360.0 - 180.0, 0.0
            fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
            self.pub_fix.publish(fix)
        if self.pub_acceleration is not None:
            acc = AccelStamped()
            acc.header.stamp, acc.header.frame_id = stamp, frame
            a = self.scenario.acceleration(tau)
            acc.accel.linear.x, acc.accel.linear.y, acc.accel.linear.z = (float(c) for c in a)
            self.pub_acceleration.publish(acc)
        vel = TwistStamped()
        vel.header.stamp, vel.header.frame_id = stamp, frame
        v = self.scenario.velocity(tau)
        vel.twist.linear.x, vel.twist.linear.y, vel.twist.linear.z = (float(c) for c in v)
        self.pub_velocity.publish(vel)
        self.published += 1

    def run(self) -> None:
        """Publish until ``duration`` is reached or ROS shuts down (SIGINT/SIGTERM)."""
        self._wait_for_subscribers()
        rate, duration = self.values['rate'], self.values['duration']
        last = math.floor(duration * rate + 1e-9) if duration > 0 else None
        wall_period = 1.0 / (rate * self.values['time_scale'])
        self.get_logger().info(
            f"scenario {self.values['scenario']} at {rate:g} Hz, time_scale "
            f"{self.values['time_scale']:g}, duration "
            f"{'forever' if last is None else f'{duration:g} s'}")
        start = time.monotonic()
        k = 0
        while rclpy.ok() and (last is None or k <= last):
            delay = start + k * wall_period - time.monotonic()
            if delay > 0:
                time.sleep(min(delay, 0.1))
                continue
            if -delay > MAX_BURST_S:    # stalled: slip the schedule instead of a long burst
                start += -delay - MAX_BURST_S
                self.slipped_s += -delay - MAX_BURST_S
            self.publish_sample(k)
            k += 1
        for pub in (self.pub_velocity, self.pub_acceleration, self.pub_fix):
            if pub is not None and rclpy.ok():
                pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
        slipped = (f'; the schedule slipped {self.slipped_s:.2f} s after stalls'
                   if self.slipped_s > 0 else '')
        self.get_logger().info(f'published {self.published} samples{slipped}')


def _body(_args: list[str]) -> int:
    node = BaseMotionNode()
    try:
        node.run()
    finally:
        node.destroy_node()
    return 0


EXAMPLES = """\
Examples:
  base_motion --ros-args -p scenario:=ship -p rate:=200.0 -p initial_latitude:=45.0
  base_motion --ros-args -p scenario:=aircraft -p rate:=10.0 -p time_scale:=100.0 \\
      -p duration:=600.0 -p wait_for_subscribers:=1

Every option is a ROS parameter after --ros-args; -h/--help is the only other one."""


def build_parser():
    """Return the argument parser of ``base_motion`` (its help lists every parameter)."""
    return parser('base_motion',
                  'Publish a base-motion scenario for gyro_platform_node: base/velocity '
                  '(TwistStamped), base/acceleration (AccelStamped) and base/fix (NavSatFix) '
                  'at the given rate (Hz of scenario time), stamped t0 + k/rate (t0: the ROS '
                  'clock at the first sample, or start_time).',
                  BASE_MOTION_PARAMETERS, EXAMPLES)


def main(argv=None) -> int:
    """Console script ``base_motion`` (``--ros-args -p scenario:=circle -p rate:=200 ...``)."""
    argv = sys.argv if argv is None else argv
    build_parser().parse_args(non_ros_args(argv))   # -h: help, exit 0, before ROS starts
    return run_process('base_motion', _body, argv)


if __name__ == '__main__':
    raise SystemExit(main())
