"""
The docs' parameter tables, generated from the tables that declare the parameters.

``python -m gyro_platform.parameter_docs [FILE ...]`` rewrites each generated block, between
``<!-- NAME -->`` and ``<!-- /NAME -->``, of docs/reference.md (the simulator's table) and
docs/node.md (the node's, ``base_motion``'s and ``recorder``'s); ``test/test_readme.py``
checks that they match.  This module imports the executables' tables; they import only the
shared help helpers (:mod:`gyro_platform.ros.usage`), so no import goes back up.
"""
from __future__ import annotations

import re
import sys
from typing import Sequence

from gyro_platform.core.parameters import CORE_PARAMETERS, GATE_PARAMETERS
from gyro_platform.node_parameters import NODE_OWN_PARAMETERS
from gyro_platform.ros.base_motion import BASE_MOTION_PARAMETERS
from gyro_platform.ros.recorder import RECORDER_PARAMETERS
from gyro_platform.ros.usage import default_text, help_row

DOCS = ('docs/reference.md', 'docs/node.md')


def markdown_table(specs: Sequence = CORE_PARAMETERS) -> str:
    """Return the docs' table of these rows (ParamSpec or HelpRow): name, type, default..."""
    rows = ['| name | type | default | unit | allowed | meaning |', '|---|---|---|---|---|---|']
    for row in map(help_row, specs):
        default = default_text(row.default) if isinstance(row.default, bool) or \
            row.default == '' else row.default
        rows.append(f'| `{row.name}` | {row.kind} | `{default}` | {row.unit} | '
                    f'{row.allowed} | {row.description} |')
    return '\n'.join(rows)


def readme_tables() -> dict[str, str]:
    """Return the generated tables of the executables (docs/node.md), by their marker name."""
    return {'NODE_PARAMETERS': markdown_table(GATE_PARAMETERS + NODE_OWN_PARAMETERS),
            'BASE_MOTION_PARAMETERS': markdown_table(BASE_MOTION_PARAMETERS),
            'RECORDER_PARAMETERS': markdown_table(RECORDER_PARAMETERS)}


def docs_tables() -> dict[str, str]:
    """Return every generated table of the docs, by its marker name."""
    return {'PARAMETERS': markdown_table(CORE_PARAMETERS), **readme_tables()}


def update_docs(path: str) -> None:
    """Rewrite every generated block in ``path``; SystemExit if it has none."""
    with open(path, encoding='utf-8') as f:
        text = f.read()
    found = 0
    for name, table in docs_tables().items():
        text, n = re.subn(rf'(<!-- {name} -->\n).*?(<!-- /{name} -->)',
                          lambda m: m.group(1) + table + '\n' + m.group(2), text, flags=re.S)
        found += n
    if not found:
        raise SystemExit(f'{path}: no generated table (<!-- NAME --> ... <!-- /NAME -->)')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)


if __name__ == '__main__':
    for doc in sys.argv[1:] or DOCS:
        update_docs(doc)
