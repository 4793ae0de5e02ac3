#!/usr/bin/env python3
"""
The package's import graph, read from the source: every import, at module level or in a function.

Usage (from the repository)::

    python3 tools/import_graph.py             # cycles, shared basenames, each on a line

:func:`import_graph` reads each module of ``gyro_platform/`` with :mod:`ast` (nothing is
imported or run) and resolves every ``import a.b``, ``from a.b import c`` (``c`` a module of its
own when there is one) and ``from . import c`` to the package's modules; :func:`import_cycles`
lists the circles in it and :func:`shared_basenames` the file names used twice.
``test/test_code_map.py`` asserts on them.
"""
from __future__ import annotations

import ast
import os
import re
import sys
from typing import Iterator, NamedTuple

REPO = os.path.abspath(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))
PACKAGE_DIR = os.path.join(REPO, 'gyro_platform')


class Import(NamedTuple):
    """One imported name: where (module, line), what (module imported, name or '')."""

    module: str
    line: int
    target: str
    name: str


def modules(package_dir: str = PACKAGE_DIR) -> dict[str, str]:
    """Return dotted module name -> file path of every ``.py`` file under ``package_dir``."""
    root = os.path.dirname(os.path.abspath(package_dir))
    found = {}
    for folder, dirs, files in os.walk(package_dir):
        dirs[:] = sorted(d for d in dirs if d != '__pycache__')
        for file in sorted(files):
            if file.endswith('.py'):
                path = os.path.join(folder, file)
                parts = os.path.relpath(path, root)[:-len('.py')].split(os.sep)
                if parts[-1] == '__init__':
                    parts = parts[:-1]
                found['.'.join(parts)] = path
    return found


def imports(module: str, path: str) -> Iterator[Import]:
    """Yield every name ``module`` imports, from any statement in it (functions too)."""
    with open(path, encoding='utf-8') as f:
        tree = ast.parse(f.read(), path)
    package = module if path.endswith('__init__.py') else module.rpartition('.')[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(module, node.lineno, alias.name, '')
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                parts = parts[:len(parts) - node.level + 1]
                base = '.'.join(parts + ([base] if base else []))
            for alias in node.names:
                yield Import(module, node.lineno, base, alias.name)


def import_graph(package_dir: str = PACKAGE_DIR) -> dict[str, set[str]]:
    """Return module -> the package's modules it imports (``from pkg import mod``: ``mod``)."""
    known = modules(package_dir)
    graph: dict[str, set[str]] = {name: set() for name in known}
    for module, path in known.items():
        for imp in imports(module, path):
            submodule = f'{imp.target}.{imp.name}' if imp.name else ''
            target = submodule if submodule in known else imp.target
            # ``import a.b.c`` runs a, a.b and a.b.c: the innermost known one stands for them
            while target and target not in known:
                target = target.rpartition('.')[0]
            if target and target != module:
                graph[module].add(target)
    return graph


def import_cycles(package_dir: str = PACKAGE_DIR) -> list[list[str]]:
    """
    Return each import circle as its modules in order, the first one again at the end.

    A package imports its ``__init__`` ancestors implicitly; those edges are not counted (a
    subpackage is always run after its parent), only the statements written.  One circle per
    strongly connected group of modules (Tarjan), traced through it by a shortest path.
    """
    graph = import_graph(package_dir)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph) + 100))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_circle(graph, group) for group in groups]


def _circle(graph: dict[str, set[str]], group: list[str]) -> list[str]:
    """Return a shortest circle from the group's first module back to it, inside the group."""
    start, members = group[0], set(group)
    came_from = {start: ''}
    frontier = [start]
    while frontier:
        following = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while came_from[path[-1]]:
                        path.append(came_from[path[-1]])
                    return [start] + path[::-1][1:] + [start] if v != start else [start, start]
                if w not in came_from:
                    came_from[w] = v
                    following.append(w)
        frontier = following
    return group


def shared_basenames(package_dir: str = PACKAGE_DIR) -> dict[str, list[str]]:
    """Return file name -> the modules with it, for names used by two modules or more."""
    by_name: dict[str, list[str]] = {}
    for module, path in modules(package_dir).items():
        name = os.path.basename(path)
        if name != '__init__.py':
            by_name.setdefault(name, []).append(module)
    return {name: found for name, found in sorted(by_name.items()) if len(found) > 1}


def offenders(package_dir: str, under: str, forbidden: str | re.Pattern,
              names: str | re.Pattern | None = None) -> list[str]:
    """
    Return ``module:line imports target (names)``, a line per statement breaking a boundary.

    Modules named ``under`` (a dotted prefix) that import a module matching ``forbidden`` (a
    regular expression on the dotted target); with ``names``, only imported names matching it.
    """
    found: dict[tuple[str, int, str], list[str]] = {}
    for module, path in modules(package_dir).items():
        if not (module == under or module.startswith(under + '.')):
            continue
        for imp in imports(module, path):
            if not re.match(forbidden, imp.target):
                continue
            if names is not None and not re.match(names, imp.name):
                continue
            found.setdefault((module, imp.line, imp.target), []).append(imp.name)
    return [f'{module}:{line} imports {target}' + (f" ({', '.join(n)})" if any(n) else '')
            for (module, line, target), n in found.items()]


def main() -> int:
    """Print the circles and the shared basenames; exit status 1 if there is any."""
    cycles, shared = import_cycles(), shared_basenames()
    for cycle in cycles:
        print('import circle: ' + ' -> '.join(cycle))
    for name, found in shared.items():
        print(f'basename {name}: ' + ', '.join(found))
    return 1 if cycles or shared else 0


if __name__ == '__main__':
    sys.exit(main())
