"""
ROS 2 message definitions and type hashes, read offline from ``<prefix>/share``.

rosbag2 stores, for every topic type, the *complete* ``ros2msg`` definition: the root ``.msg``
text verbatim, then each dependency once, depth-first in sorted order, each preceded by a line
of 80 ``=`` and a line ``MSG: <type as written in the field>`` (rosbag2_cpp
``LocalMessageDefinitionSource::get_full_text``).  This module rebuilds exactly that text, and
the ``RIHS01_`` type hash from the ``.json`` type description next to the ``.msg`` file.

Prefixes searched: every entry of ``AMENT_PREFIX_PATH``, then ``sys.prefix`` (the venv when the
wheels are installed without a ROS underlay).
"""
from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys

DELIMITER = '=' * 80 + '\n'
PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
# Same pattern as rosbag2's MSG_FIELD_TYPE_REGEX: the type at the start of a field line.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?'
                        r'([a-zA-Z][a-zA-Z0-9_]*)$')


class SchemaError(LookupError):
    """A message type's definition or hash could not be found; ``str`` is one line."""


def share_prefixes() -> list[str]:
    """Install prefixes to search, in order: ``AMENT_PREFIX_PATH`` entries, then ``sys.prefix``."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    return prefixes


def split_type(msg_type: str) -> tuple[str, str, str]:
    """``'pkg/msg/Name'`` or ``'pkg/Name'`` -> ``(pkg, 'msg', Name)``."""
    match = _TYPE_NAME.match(msg_type)
    if not match:
        raise SchemaError(f"message type '{msg_type}' is not of the form pkg/msg/Name")
    pkg, namespace, name = match.groups()
    return pkg, namespace or 'msg', name


def _find_file(msg_type: str, extension: str) -> str:
    pkg, namespace, name = split_type(msg_type)
    tried = []
    for prefix in share_prefixes():
        path = os.path.join(prefix, 'share', pkg, namespace, name + extension)
        if os.path.isfile(path):
            return path
        tried.append(path)
    raise SchemaError(f"no {extension} file for '{msg_type}' (looked in: {', '.join(tried)})")


@functools.lru_cache(maxsize=None)
def _msg_text(msg_type: str) -> str:
    with open(_find_file(msg_type, '.msg'), encoding='utf-8', newline='') as f:
        return f.read()


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def full_definition(msg_type: str, root_text: str | None = None) -> str:
    """
    Return the complete ``ros2msg`` definition of ``msg_type`` as rosbag2 writes it.

    ``root_text``: the type's own ``.msg`` text when it is not installed here (its
    dependencies must be), e.g. tf2_msgs/msg/TFMessage.

    Raises
    ------
    SchemaError
        If a ``.msg`` file of the type or one of its dependencies is missing.

    """
    seen: set[str] = set()

    def expand(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"definition of '{msg_type}' nests too deeply")
        text = root_text if type_name == msg_type and root_text is not None else \
            _msg_text(type_name)
        out = [text]
        for dep in _dependencies(text, split_type(type_name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append('\n' + DELIMITER + 'MSG: ' + dep + '\n' + expand(dep, depth - 1))
        return ''.join(out)

    return expand(msg_type, 50)


@functools.lru_cache(maxsize=None)
def type_hash(msg_type: str) -> str:
    """Return ``msg_type``'s ``RIHS01_...`` type description hash, or ``''`` if not installed."""
    pkg, namespace, name = split_type(msg_type)
    canonical = f'{pkg}/{namespace}/{name}'
    try:
        with open(_find_file(msg_type, '.json'), encoding='utf-8') as f:
            hashes = json.load(f).get('type_hashes', [])
    except (SchemaError, OSError, ValueError):
        return ''
    for entry in hashes:
        if entry.get('type_name') == canonical:
            return entry.get('hash_string', '')
    return ''


@functools.lru_cache(maxsize=None)
def message_class(msg_type: str):
    """
    Return rclpy's message class of ``msg_type`` (as ``rosidl_runtime_py.utilities.get_message``).

    rosidl_runtime_py is not published as a wheel, so this is the same import done directly.
    """
    pkg, namespace, name = split_type(msg_type)
    try:
        module = importlib.import_module(f'{pkg}.{namespace}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise SchemaError(f"message type '{msg_type}' is not installed "
                          f'(no Python module {pkg}.{namespace}.{name})') from None
