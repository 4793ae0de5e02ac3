"""
What the node says on its console: at start, every ``status_period``, and at shutdown.

Plain functions of numbers (testable without ROS); the node logs the lines with its logger.

* start: the system and trihedron, the input topics with their types, the outputs, and what
  it waits for;
* status: the input rate over the period, accepted and rejected samples, the current tilt
  (or what it is waiting for);
* shutdown: samples received and accepted, rejections by reason, gaps, resets, the samples
  estimated lost before the node, and the bag with what reached its disk.
"""
from __future__ import annotations

from gyro_platform.core.gate import REJECTIONS
from gyro_platform.units import angle_text


def start_lines(system: str, trihedron: str, inputs: list[tuple[str, str]],
                outputs: list[str], recording: str | None) -> list[str]:
    """Return the start-up lines: ``inputs`` (topic, type), ``outputs``, the bag path."""
    lines = [f'system {system} in the {trihedron} trihedron',
             'inputs: ' + ', '.join(f'{topic} ({msg_type})' for topic, msg_type in inputs),
             'outputs: ' + ', '.join(outputs)]
    if recording:
        lines.append(f'recording into {recording}')
    lines.append(f'waiting for samples on {inputs[0][0]}')
    return lines


def status_line(period_s: float, received: int, publishers: int, counters: dict,
                tilt: float | None) -> str:
    """Return one status line: the period's input rate, the counts, the current tilt."""
    if counters.get('accepted', 0) == 0:
        who = 'no publisher yet' if publishers == 0 else f'{publishers} publisher(s)'
        return f'waiting for the first sample ({who}, {received} message(s) received)'
    rejected = sum(counters.get(k, 0) for k in REJECTIONS)
    text = (f'{received / period_s:.1f} Hz in, {counters["accepted"]} accepted, '
            f'{rejected} rejected')
    if counters.get('resets'):
        text += f', {counters["resets"]} reset(s)'
    return text + ('' if tilt is None else f'; tilt {angle_text(tilt)}')


def summary_lines(received: int, counters: dict, recording: str | None,
                  recorded: int = 0, dropped: int = 0) -> list[str]:
    """Return the lines of the shutdown summary."""
    lines = [f'{received} velocity message(s) received, {counters.get("accepted", 0)} '
             'sample(s) simulated']
    bad = {k: counters[k] for k in REJECTIONS if counters.get(k)}
    if bad:
        lines.append('rejected: ' + ', '.join(f'{k}={v}' for k, v in bad.items()))
    events = {k: counters[k] for k in ('gaps', 'resets', 'unpaired', 'late_acceleration',
                                       'unmatched_acceleration', 'no_fix', 'missing_estimated')
              if counters.get(k)}
    if events:
        lines.append(', '.join(f'{k}={v}' for k, v in events.items()))
    if recording:
        lines.append(f'bag {recording}: {recorded} message(s) on disk'
                     + (f', {dropped} lost' if dropped else ''))
    return lines
