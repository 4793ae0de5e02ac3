"""
``--help`` of the ROS executables: their options and every ROS parameter, without starting ROS.

``gyro_platform_node``, ``base_motion`` and ``recorder`` take their settings as ROS parameters
(``--ros-args -p name:=value`` or ``--params-file``); their help lists each one with its
default, unit, allowed values and meaning, from the same table that declares it
(:class:`~gyro_platform.core.parameters.ParamSpec`), and ``-h``/``--help`` prints it and exits
0 before ``rclpy.init`` (no DDS participant, nothing published).  The tables of docs/node.md come
from the same rows (:mod:`gyro_platform.parameter_docs`, checked by ``test/test_readme.py``).
"""
from __future__ import annotations

import argparse
import textwrap
from typing import NamedTuple, Sequence


WIDTH = 79
PARAMETERS_TITLE = 'ROS parameters (--ros-args -p NAME:=VALUE, or --params-file FILE):'


class HelpRow(NamedTuple):
    """A parameter documented like a :class:`ParamSpec` row, for kinds ParamSpec lacks."""

    name: str
    kind: str
    default: object
    unit: str
    allowed: str
    description: str


def help_row(spec) -> HelpRow:
    """Return a :class:`HelpRow` for a :class:`ParamSpec` (a HelpRow as it is)."""
    if isinstance(spec, HelpRow):
        return spec
    default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return HelpRow(spec.name, spec.kind, default, spec.unit, spec.allowed(), spec.description)


def default_text(value) -> str:
    """Return a default as it is written in a params file: ``true``, ``'text'``, ``1.5``."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    return str(value)


def parameters_help(specs: Sequence, title: str = PARAMETERS_TITLE) -> str:
    """Return plain text for a terminal: each parameter, its default, unit, range, meaning."""
    lines = [title]
    for row in map(help_row, specs):
        unit = '' if row.unit in ('-', '') else f' [{row.unit}]'
        lines.append(f'  {row.name} ({row.kind}) = {default_text(row.default)}{unit}')
        lines += textwrap.wrap(f'{row.description} Allowed: {row.allowed}.', WIDTH,
                               initial_indent=' ' * 6, subsequent_indent=' ' * 6)
    return '\n'.join(lines)


class _Parser(argparse.ArgumentParser):
    """Errors point at --ros-args, where the settings of a ROS executable go."""

    def error(self, message: str):
        self.print_usage()
        self.exit(2, f'{self.prog}: error: {message} (settings are ROS parameters: '
                     f'{self.prog} --ros-args -p NAME:=VALUE; {self.prog} --help lists them)\n')


def parser(prog: str, description: str, specs: Sequence, epilog: str = ''
           ) -> argparse.ArgumentParser:
    """Return an argparse parser whose help ends with the parameter list (and ``epilog``)."""
    text = parameters_help(specs) + ('\n\n' + epilog if epilog else '')
    return _Parser(prog=prog, description=textwrap.fill(description, WIDTH), epilog=text,
                   formatter_class=argparse.RawDescriptionHelpFormatter)


def non_ros_args(argv: Sequence[str]) -> list[str]:
    """
    Return the arguments after the program name outside ``--ros-args ... [--]``.

    rcl's rule, without rcl: rclpy's ``remove_ros_args`` also parses every ``--params-file``
    and raises on a bad one before the node could say which file is wrong and why.
    """
    kept, inside = [], False
    for arg in list(argv)[1:]:
        if arg == '--ros-args':
            inside = True
        elif inside and arg == '--':
            inside = False
        elif not inside:
            kept.append(arg)
    return kept
