"""
What the node says on its console: at start, every ``status_period``, and at shutdown.

Plain functions of numbers (testable without ROS); the node logs the lines with its logger.

* start: the system and trihedron, the input topics with their types, the outputs, and what
  it waits for;
* status: the input rate over the period, accepted, rejected and missing samples (lost
  before the node, estimated from the stamps), the current tilt (or what it is waiting for,
  naming a publisher of the wrong type and the parameter to set);
* shutdown: samples received, accepted, rejected and missing, rejections by reason, gaps,
  resets, and the bag with what reached its disk;
* once, the defaults that change the physics (:func:`assumption_lines`).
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


def assumption_lines(values: dict) -> dict[str, str]:
    """Return the lines saying a default that changes the physics, by what it stands for."""
    return {
        'position': ('no base/fix before the first sample: the position starts at '
                     f"initial_latitude {values['initial_latitude']:g} deg, initial_longitude "
                     f"{values['initial_longitude']:g} deg and is dead-reckoned from the "
                     'velocity'),
        'odometry_heading': (f"odometry_heading {values['odometry_heading']:g} deg: the odom "
                             "frame's x axis is taken to point "
                             + ('east' if values['odometry_heading'] == 0 else
                                f"{values['odometry_heading']:g} deg counter-clockwise from "
                                'east')
                             + ' (REP 105 only says odom is world-fixed; set '
                             'odometry_heading to its true heading)'),
    }


def wrong_type_line(topic: str, offered: list[str], expected: str,
                    parameter: str | None) -> str:
    """Return a line naming an input's publishers of another type and the parameter to set."""
    from gyro_platform.wire.topics import VELOCITY_INPUTS
    text = (f"{topic} has a publisher of {', '.join(offered)}, the node subscribes "
            f'{expected}: it cannot match')
    fits = [name for name, t in VELOCITY_INPUTS.items() if t in offered]
    if parameter and fits:
        return text + f'; set {parameter}:={fits[0]}'
    return text + (f' ({parameter} takes ' + ', '.join(VELOCITY_INPUTS) + ')' if parameter
                   else '')


def status_line(period_s: float, received: int, publishers: int, counters: dict,
                tilt: float | None, wrong_type: str | None = None) -> str:
    """Return one status line: the period's input rate, the counts, the current tilt."""
    if counters.get('accepted', 0) == 0:
        who = 'no publisher yet' if publishers == 0 else f'{publishers} publisher(s)'
        if wrong_type and publishers == 0:
            who = wrong_type
        return f'waiting for the first sample ({who}, {received} message(s) received)'
    rejected = sum(counters.get(k, 0) for k in REJECTIONS)
    text = (f'{received / period_s:.1f} Hz in, {counters["accepted"]} accepted, '
            f'{rejected} rejected, {counters.get("missing_estimated", 0)} missing')
    if counters.get('resets'):
        text += f', {counters["resets"]} reset(s)'
    return text + ('' if tilt is None else f'; tilt {angle_text(tilt)}')


def summary_lines(received: int, counters: dict, recording: str | None,
                  recorded: int = 0, dropped: int = 0) -> list[str]:
    """Return the lines of the shutdown summary."""
    rejected = sum(counters.get(k, 0) for k in REJECTIONS)
    lines = [f'{received} velocity message(s) received: {counters.get("accepted", 0)} '
             f'accepted (simulated), {rejected} rejected, '
             f'{counters.get("missing_estimated", 0)} missing (lost before the node, from the '
             'stamps)']
    bad = {k: counters[k] for k in REJECTIONS if counters.get(k)}
    if bad:
        lines.append('rejected: ' + ', '.join(f'{k}={v}' for k, v in bad.items()))
    events = {k: counters[k] for k in ('gaps', 'resets', 'unpaired', 'late_acceleration',
                                       'unmatched_acceleration', 'no_fix')
              if counters.get(k)}
    if events:
        lines.append(', '.join(f'{k}={v}' for k, v in events.items()))
    if recording:
        lines.append(f'bag {recording}: {recorded} message(s) on disk'
                     + (f', {dropped} lost' if dropped else ''))
    return lines
