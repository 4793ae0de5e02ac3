"""
ROS parameter files read without ROS, within bounds: a hostile or mistaken file costs little.

:func:`load_yaml_text` parses YAML with the limits of a params file (no aliases, bounded
nesting, node count, integer size and length); :func:`read_params_document` reads a file of
at most :data:`MAX_FILE_BYTES` bytes through it, and :func:`ros_parameters` merges the
``ros__parameters`` blocks that apply to a node (``/**`` first, then its own).  What the
values mean and which are allowed is the node's table
(:func:`gyro_platform.node_parameters.load_params_file`).
"""
from __future__ import annotations

import os
import stat
from typing import Any

from gyro_platform.core.parameters import ParameterError
import yaml

# The limits of a params file (and of any YAML text the package reads): a ROS params file of
# this package is a few kB; these bound the time and memory a hostile or mistaken file costs.
MAX_FILE_BYTES = 1 << 20        # 1 MiB
MAX_DEPTH = 32                  # nesting of mappings and sequences
MAX_NODES = 20_000              # scalars, mappings and sequences together
INT_LIMIT = 2 ** 63             # |integer| below this (the int64 of a ROS integer parameter)


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases and bounds nesting, node count and integer size."""

    source = '<text>'

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0

    def _refuse(self, what: str):
        mark = self.peek_event().start_mark if self.check_event() else None
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise ParameterError('params', f'{self.source}{where}: {what}')

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            # an alias can expand exponentially ("billion laughs") or loop: refused outright
            self._refuse(f'YAML alias *{self.peek_event().anchor} refused (aliases and anchors '
                         'are not allowed in a parameters file)')
        self._nodes += 1
        if self._nodes > MAX_NODES:
            self._refuse(f'more than {MAX_NODES} YAML nodes (limit {MAX_NODES})')
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            self._depth += 1
            if self._depth > MAX_DEPTH:
                self._refuse(f'nested deeper than {MAX_DEPTH} levels (limit {MAX_DEPTH})')
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def construct_yaml_int(self, node):
        """Return an int, refusing one beyond int64 (float() of it would overflow)."""
        value = super().construct_yaml_int(node)
        if abs(value) >= INT_LIMIT:
            key = getattr(self, '_key_of', {}).get(id(node), '')
            raise ParameterError(key or 'params', f'{self.source} (line '
                                 f'{node.start_mark.line + 1}): integer of {len(str(abs(value)))} '
                                 f'digits out of range (limit |value| < 2^63)')
        return value

    def construct_mapping(self, node, deep=False):
        """Note which key each value belongs to, so that an error can name it."""
        self._key_of = getattr(self, '_key_of', {})
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                self._key_of[id(value_node)] = str(key_node.value)[:80]
                if isinstance(value_node, yaml.SequenceNode):
                    for item in value_node.value:
                        self._key_of[id(item)] = str(key_node.value)[:80]
        return super().construct_mapping(node, deep=deep)


_BoundedLoader.add_constructor('tag:yaml.org,2002:int', _BoundedLoader.construct_yaml_int)


def load_yaml_text(text: str, source: str = '<text>'):
    """
    Parse YAML ``text`` with the limits of a params file; ParameterError (one line) if not.

    No aliases (an alias loop or an alias bomb), at most :data:`MAX_DEPTH` levels and
    :data:`MAX_NODES` nodes, integers below 2^63; ``source`` names the text in the errors.
    """
    if len(text) > MAX_FILE_BYTES:
        raise ParameterError('params', f'{source}: {len(text)} characters, more than the limit '
                                       f'of {MAX_FILE_BYTES} bytes (1 MiB)')
    loader = _BoundedLoader(text)
    loader.source = source
    try:
        return loader.get_single_data()
    except yaml.YAMLError as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ParameterError('params', f'{source}: invalid YAML ({first})') from None
    except RecursionError:       # not reached within MAX_DEPTH; a last guard, still one line
        raise ParameterError('params', f'{source}: nested too deeply') from None
    finally:
        loader.dispose()


def _read_text_file(path: str, limit: int = MAX_FILE_BYTES, what: str = 'file') -> str:
    """
    Return the UTF-8 text of a regular file of at most ``limit`` bytes, else ParameterError.

    Reads at most ``limit + 1`` bytes whatever the file claims, so a growing file, a device
    or a huge file cost bounded time and memory.
    """
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError('params', f'{path}: not a regular file: expected a {what}')
        if st.st_size > limit:
            raise ParameterError('params', f'{path}: {st.st_size} bytes, more than the limit '
                                           f'of {limit} bytes for a {what}')
        with open(path, 'rb') as f:
            data = f.read(limit + 1)
    except OSError as err:
        raise ParameterError('params', f'cannot read {path}: {err.strerror or err}') from None
    if len(data) > limit:
        raise ParameterError('params', f'{path}: more than the limit of {limit} bytes for a '
                                       f'{what}')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError:
        raise ParameterError('params', f'{path}: not a text file (not UTF-8): expected a '
                                       f'{what}') from None


def read_params_document(path: str):
    """Read the YAML document of a params file; ParameterError (one line) for any problem."""
    text = _read_text_file(path, what='ROS parameters YAML file')
    return load_yaml_text(text, str(path))


def ros_parameters(doc: Any, path: str, node_name: str) -> dict:
    """Merge the ``ros__parameters`` blocks that apply to the node: ``/**`` first, then it."""
    if doc is None:
        raise ParameterError('params', f'{path}: the file is empty (expected '
                                       f'{node_name}: {{ros__parameters: {{...}}}})')
    if not isinstance(doc, dict):
        raise ParameterError('params', f'{path}: not a ROS parameters file (top level is not a '
                                       'mapping)')
    blocks = []

    def walk(node: dict, names: tuple) -> None:
        for key, value in node.items():
            if key == 'ros__parameters':
                if not isinstance(value, dict):
                    raise ParameterError('params', f"{path}: 'ros__parameters' under "
                                         f"{'/'.join(names) or 'the top'} is not a mapping")
                blocks.append((names, value))
            elif isinstance(value, dict):
                walk(value, names + (str(key),))
    walk(doc, ())
    if not blocks:
        raise ParameterError('params', f'{path}: no ros__parameters block')
    wildcard = [b for n, b in blocks if n and n[-1] in ('/**', '**')]
    ours = [b for n, b in blocks if n and n[-1].strip('/') == node_name]
    others = [b for n, b in blocks if b not in wildcard and b not in ours]
    merged: dict = {}
    for block in wildcard + (ours or (others if len(others) == 1 else [])):
        merged.update(block)
    return merged
