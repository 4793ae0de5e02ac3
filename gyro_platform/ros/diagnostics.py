"""
The node's /diagnostics status: counters in, one DiagnosticStatus with a level and a sentence.

:func:`assess` decides the level and the human message from a :class:`DiagnosticsSnapshot`
(plain numbers, testable without ROS); :func:`to_message` builds the
``diagnostic_msgs/msg/DiagnosticArray``.

Levels
------
ERROR  the recording failed, the simulator refused a sample, a state was not finite (its
       outputs withheld; this stays), or the quaternion norm error exceeds
       :data:`NORM_ERROR_LIMIT`;
WARN   no base/velocity in the last period, or samples were rejected, gaps seen, samples
       missing between the stamps or the simulation reset during the last period;
OK     otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gyro_platform.core.gate import REJECTIONS

NORM_ERROR_LIMIT = 1e-9  # |  |lambda| - 1 | before renormalisation; 1e-9 means a broken step
STATUS_NAME = 'simulator'

REJECTION_REASONS = {
    'rejected_nonfinite': 'NaN/Inf',
    'rejected_speed': 'speed above max_speed',
    'rejected_acceleration': 'acceleration above max_acceleration',
    'rejected_backwards': 'stamp went backwards',
    'rejected_duplicate': 'duplicate stamp',
    'rejected_fix': 'fix not finite or beyond the latitude limit',
    'rejected_kinematics': 'the simulator cannot take it (see last_rejection)',
    'rejected_stamp': 'stamp before 1970',
    'rejected_orientation': 'odometry orientation not a unit quaternion',
    'rejected_frame': 'header.frame_id not frame_id (odom_frame_id for odometry) nor empty',
}
assert tuple(REJECTION_REASONS) == REJECTIONS


@dataclass
class DiagnosticsSnapshot:
    """
    What the node knows at one diagnostics tick.

    ``counters`` are the gate's cumulative counts; ``previous`` the ones at the last tick.
    """

    node_name: str
    system: str
    period_s: float
    received_in_period: int
    received_total: int
    counters: dict
    previous: dict
    published: int
    step_errors: int
    step_errors_previous: int
    last_step_error: str | None
    integration_step_s: float | None
    substeps: int | None
    norm_error: float | None
    last_sample_time_s: float | None
    last_rejection: str | None
    recording_path: str | None = None
    recording_error: str | None = None
    recorded: int = 0
    record_dropped: int = 0
    withheld: int = 0                   # states not published: a non-finite number
    withheld_why: str | None = None
    wrong_type: str | None = None       # an input's publisher of another type, worded
    extra: dict = field(default_factory=dict)

    def delta(self, key: str) -> int:
        """Increase of a gate counter since the last tick."""
        return int(self.counters.get(key, 0)) - int(self.previous.get(key, 0))

    @property
    def input_rate_hz(self) -> float:
        """base/velocity messages received per second over the last period."""
        return self.received_in_period / self.period_s if self.period_s > 0 else 0.0

    @property
    def rejected_total(self) -> int:
        """All rejected samples so far."""
        return sum(int(self.counters.get(k, 0)) for k in REJECTION_REASONS)


def assess(s: DiagnosticsSnapshot) -> tuple[int, str]:
    """(level, message): DiagnosticStatus.OK/WARN/ERROR as int and one human sentence."""
    if s.recording_error:
        return DiagnosticStatus.ERROR[0], s.recording_error + ' (still simulating and publishing)'
    if s.withheld_why:
        return DiagnosticStatus.ERROR[0], s.withheld_why
    if s.step_errors > s.step_errors_previous:
        return DiagnosticStatus.ERROR[0], f'simulator refused a sample: {s.last_step_error}'
    if s.norm_error is not None and s.norm_error > NORM_ERROR_LIMIT:
        return (DiagnosticStatus.ERROR[0],
                f'quaternion norm error {s.norm_error:.2e} above {NORM_ERROR_LIMIT:g}')
    if s.received_total == 0:
        if s.wrong_type:
            return DiagnosticStatus.ERROR[0], s.wrong_type
        if s.extra.get('velocity_publishers', 1) == 0:
            return DiagnosticStatus.WARN[0], 'waiting for a publisher on base/velocity'
        return DiagnosticStatus.WARN[0], 'waiting for the first base/velocity sample'
    if s.received_in_period == 0:
        return DiagnosticStatus.WARN[0], f'no base/velocity in the last {s.period_s:g} s'
    problems = [f'{s.delta(k)} rejected ({why})' for k, why in REJECTION_REASONS.items()
                if s.delta(k) > 0]
    if s.delta('gaps') > 0:
        problems.append(f"{s.delta('gaps')} gap(s) longer than max_gap")
    if s.delta('missing_estimated') > 0:
        problems.append(f"{s.delta('missing_estimated')} sample(s) missing between the stamps "
                        '(lost before the node)')
    if s.delta('resets') > 0:
        problems.append(f"{s.delta('resets')} reset(s): the simulation restarted (time "
                        'jumped back beyond reset_threshold or forward beyond max_bridge)')
    if problems:
        return DiagnosticStatus.WARN[0], 'bad input in the last period: ' + ', '.join(problems)
    return (DiagnosticStatus.OK[0],
            f'running: {s.input_rate_hz:.1f} Hz in, {s.counters.get("accepted", 0)} accepted, '
            f'{s.rejected_total} rejected so far')


def _fmt(value) -> str:
    if value is None:
        return ''
    if isinstance(value, float):
        return repr(value)
    return str(value)


def to_message(s: DiagnosticsSnapshot, stamp) -> DiagnosticArray:
    """
    Return a DiagnosticArray of one status ``'<node>: simulator'`` (diagnostic_updater style).

    Keys (values are strings): input_rate_hz, received, every gate counter (accepted,
    rejected_nonfinite, rejected_speed, rejected_acceleration, rejected_backwards,
    rejected_duplicate, rejected_fix, rejected_kinematics, gaps, resets, unpaired,
    late_acceleration, unmatched_acceleration, no_fix, rejected_stamp, rejected_orientation,
    rejected_frame,
    missing_estimated: the samples lost before the node, from the stamps), rejected_total,
    published, step_errors, integration_step_s, substeps, quaternion_norm_error,
    last_sample_time_s, last_rejection, withheld (states not published: not finite), and,
    when recording, bag_path, recorded,
    record_dropped; then ``extra`` (the node adds
    velocity_publishers, acceleration_publishers, fix_publishers: writers matched by its
    subscriptions).
    """
    level, message = assess(s)
    status = DiagnosticStatus(level=bytes([level]), name=f'{s.node_name}: {STATUS_NAME}',
                              message=message, hardware_id=f'{s.system} {s.node_name}')
    pairs = [('input_rate_hz', f'{s.input_rate_hz:.3f}'), ('received', s.received_total)]
    pairs += [(k, int(v)) for k, v in s.counters.items()]
    pairs += [('rejected_total', s.rejected_total), ('published', s.published),
              ('step_errors', s.step_errors), ('integration_step_s', s.integration_step_s),
              ('substeps', s.substeps), ('quaternion_norm_error', s.norm_error),
              ('last_sample_time_s', s.last_sample_time_s),
              ('last_rejection', s.last_rejection), ('withheld', s.withheld)]
    if s.recording_path is not None:
        pairs += [('bag_path', s.recording_path), ('recorded', s.recorded),
                  ('record_dropped', s.record_dropped)]
    pairs += list(s.extra.items())
    status.values = [KeyValue(key=k, value=_fmt(v)) for k, v in pairs]
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status]
    return array


def values_of(array: DiagnosticArray) -> dict[str, str]:
    """``{key: value}`` of the first status of a DiagnosticArray (for tests and tools)."""
    return {kv.key: kv.value for kv in array.status[0].values}
