"""
``--help`` of the ROS executables: their options and every ROS parameter, without starting ROS.

``gyro_platform_node``, ``base_motion`` and ``recorder`` take their settings as ROS parameters
(``--ros-args -p name:=value`` or ``--params-file``); their help lists each one with its
default, unit, allowed values and meaning, from the same table that declares it
(:class:`~gyro_platform.core.parameters.ParamSpec`), and ``-h``/``--help`` prints it and exits
0 before ``rclpy.init`` (no DDS participant, nothing published).  The tables of docs/node.md come
from the same rows (:func:`markdown_table`, checked by ``test/test_readme.py``).
"""
from __future__ import annotations

import argparse
import re
import sys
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


def _default_text(value) -> str:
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
        lines.append(f'  {row.name} ({row.kind}) = {_default_text(row.default)}{unit}')
        lines += textwrap.wrap(f'{row.description} Allowed: {row.allowed}.', WIDTH,
                               initial_indent=' ' * 6, subsequent_indent=' ' * 6)
    return '\n'.join(lines)


def markdown_table(specs: Sequence) -> str:
    """Return the documentation's table of these parameters (the core table's columns)."""
    rows = ['| name | type | default | unit | allowed | meaning |', '|---|---|---|---|---|---|']
    for row in map(help_row, specs):
        default = _default_text(row.default) if isinstance(row.default, bool) or \
            row.default == '' else row.default
        rows.append(f'| `{row.name}` | {row.kind} | `{default}` | {row.unit} | '
                    f'{row.allowed} | {row.description} |')
    return '\n'.join(rows)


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


def readme_tables() -> dict[str, str]:
    """Return the generated tables of the executables (docs/node.md), by their marker name."""
    from gyro_platform.core.parameters import GATE_PARAMETERS
    from gyro_platform.node_parameters import NODE_OWN_PARAMETERS
    from gyro_platform.ros.base_motion import BASE_MOTION_PARAMETERS
    from gyro_platform.ros.recorder import RECORDER_PARAMETERS
    return {'NODE_PARAMETERS': markdown_table(GATE_PARAMETERS + NODE_OWN_PARAMETERS),
            'BASE_MOTION_PARAMETERS': markdown_table(BASE_MOTION_PARAMETERS),
            'RECORDER_PARAMETERS': markdown_table(RECORDER_PARAMETERS)}


def update_readme(path: str) -> None:
    """Rewrite the blocks between ``<!-- NAME -->`` and ``<!-- /NAME -->`` in ``path``."""
    with open(path, encoding='utf-8') as f:
        text = f.read()
    for name, table in readme_tables().items():
        text, n = re.subn(rf'(<!-- {name} -->\n).*?(<!-- /{name} -->)',
                          lambda m: m.group(1) + table + '\n' + m.group(2), text, flags=re.S)
        if n != 1:
            raise SystemExit(f'{path}: no <!-- {name} --> block')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)


if __name__ == '__main__':  # python -m gyro_platform.ros.usage docs/node.md: refresh the tables
    from gyro_platform.ros import usage   # the package's module, whose HelpRow the rows use
    usage.update_readme(sys.argv[1] if len(sys.argv) > 1 else 'docs/node.md')
