#!/usr/bin/env python3
"""
Hostile inputs for the surfaces besides bags (issue 17), as data, and one runner.

Usage (from the repository, with the project's venv)::

    .venv/bin/python tools/fuzz_surfaces.py --fast --out /tmp/fuzz-surfaces      # the corpus
    .venv/bin/python tools/fuzz_surfaces.py --count 200 --seed 1 --out /tmp/fuzz-surfaces

Surfaces: the params files of ``budget``, ``sweep``, ``replay`` and ``gyro_platform_node
--ros-args --params-file``; the sizes and options of ``sweep`` and ``budget``; the
``recorder``'s parameters and topics; the node's ``record:=true`` bag path; campaign
directories (damaged batch files, a held lock); tables (``gyro-platform import``).
:func:`fast_cases` are the cases of the issue, each reproduced on the old code;
:func:`mutated_cases` makes seeded random variants of them.  Every case is a subprocess with
a timeout (its process group killed) and an address-space limit (``RLIMIT_AS``), in a folder
of its own.  Classes:

``ok``
    exit 0 where that is allowed (the case's ``expect`` is ``either`` or ``healed``), and its
    check found nothing wrong.
``error``
    exit 2 with exactly one non-empty stderr line of at most :data:`MAX_LINE` characters,
    starting with the program's name (``gyro-platform: error:``, ``gyro_platform_node:``,
    ``recorder:``); for ``either`` cases warnings (``gyro-platform: warning:``) may come
    before it; argparse's refusal of an option's type (its usage lines, then
    ``gyro-platform sweep: error: argument ...``) counts too.
``logged``
    a ROS process that keeps running with one ``[ERROR]`` log line about the input (for the
    node's bag path only, as the README documents); it is then stopped with SIGINT.
``traceback``
    stderr contains ``Traceback`` (or a fatal Python error, a core dump).
``hang``
    the timeout expired.
``memory``
    ``MemoryError`` or killed by a signal under the address-space limit.
``unclear``
    a nonzero exit otherwise: several lines, no program prefix, an over-long line, or an
    exit status other than 2.
``silent_loss``
    exit 0 (or a ROS process that ran on) where the input must be refused, or an exit 0
    whose result is wrong (a campaign that differs from the undamaged one, a table row lost
    without a warning).
``looks_complete_after_failure``
    the run failed but left an output that reads as finished (a bag with ``metadata.yaml``
    and a footer, a campaign ``summary.csv``, a ``budget.csv``).

Writes ``OUT/results.json`` and prints the table of surface x class and the failing cases.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
import contextlib
from dataclasses import dataclass, field
import fcntl
import json
import os
import re
import resource
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from typing import Callable

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test'))
import bag_fuzz  # noqa: E402,I100  (test/ is not a package)

CLASSES = ('ok', 'error', 'logged', 'traceback', 'hang', 'memory', 'unclear', 'silent_loss',
           'looks_complete_after_failure')
GOOD = ('ok', 'error', 'logged')
MAX_LINE = 1000               # characters: a longer "one line" is not a clear message
MEMORY_LIMIT = 6 << 30        # bytes of address space per child (numba and DDS map a lot)
TIMEOUT = 60.0                # s per run; a refused input takes a few seconds at most
ROS_SETTLE = 20.0             # s a ROS process may take to refuse; running after that = took it
READY = ('waiting for samples on', ']: recording ')   # a ROS process logged its start
NODE = 'gyro_platform_node'
PARAMS_DOMAIN = '58'          # ROS_DOMAIN_ID of the children (loopback only)
TRACEBACK_MARKS = ('Traceback', 'Fatal Python error', 'core dumped', 'Segmentation fault')


# =========================================================================== cases
@dataclass
class Case:
    """
    One hostile input: ``argv`` run in the case's folder after ``setup(folder)``.

    ``argv[0]`` is an executable of the venv (``gyro-platform``, ``gyro_platform_node``,
    ``recorder``); ``{dir}`` in an argument is the case's folder.  ``expect``: ``refused``
    (exit 2, one line), ``either`` (refused, or exit 0 and ``check`` finds nothing) or
    ``healed`` (exit 0 and ``check`` finds nothing).  ``check(folder, run)`` returns the
    problems with the result (exit 0: a wrong result; failure: something that looks
    complete).  ``interrupt(folder)``: send SIGINT once it returns True (Ctrl-C cases).
    """

    name: str
    surface: str
    argv: list
    expect: str = 'refused'
    setup: Callable | None = None
    check: Callable | None = None
    interrupt: Callable | None = None
    description: str = ''
    timeout: float = TIMEOUT
    extra: dict = field(default_factory=dict)

    @property
    def ros(self) -> bool:
        return self.argv[0] in (NODE, 'recorder')


def _write(path: str, data: bytes | str) -> None:
    with open(path, 'wb') as f:
        f.write(data.encode() if isinstance(data, str) else data)


def node_yaml(body: str) -> str:
    """Return a params file with ``body`` (YAML lines, 4 spaces in) under the node's block."""
    return f'{NODE}:\n  ros__parameters:\n{body}'


# the params files of the issue: name -> (content maker, expect, description)
def _alias_loop() -> str:
    return f'{NODE}: &n {{again: *n}}\n'


def _nested() -> str:
    return f'{NODE}:\n  ros__parameters:\n    initial_error: ' + '[' * 5000 + ']' * 5000 + '\n'


def _laughs(levels: int = 9) -> str:
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, levels):
        prev, name = chr(ord('a') + i - 1), chr(ord('a') + i)
        lines.append(f'{name}: &{name} [' + ','.join([f'*{prev}'] * 9) + ']')
    last = chr(ord('a') + levels - 1)
    return '\n'.join(lines) + f'\n{NODE}:\n  ros__parameters:\n    frame_id: *{last}\n'


def _big_integer() -> str:
    return node_yaml('    system: ins_platform\n    drift_rate: [' + '9' * 400 + ', 0.0, 0.0]\n')


def _fifty_megabytes() -> str:
    zeros = ', '.join(['0.0'] * (50_000_000 // 5))
    return node_yaml(f'    initial_error: [{zeros}]\n')


def _many_keys() -> str:
    return node_yaml(''.join(f'    unknown_{i}: {i}\n' for i in range(200_000)))


def _garbage() -> bytes:
    return np.random.default_rng(17).integers(0, 256, 64 * 1024, dtype=np.uint8).tobytes()


def _drift_1000() -> str:
    return node_yaml('    system: ins_platform\n    drift_rate: 1000.0\n')


def _drift_1000_per_axis() -> str:
    return node_yaml('    system: ins_platform\n    drift_rate: [1000.0, 0.0, 0.0]\n')


PARAMS_FILES = {
    'alias_loop': (_alias_loop, 'refused', 'gyro_platform_node: &n {again: *n}'),
    'nested_5000': (_nested, 'refused', '5 000 nested brackets'),
    'billion_laughs': (_laughs, 'refused', 'an alias bomb of 9**9 strings'),
    'integer_400_digits': (_big_integer, 'refused', 'a 400-digit integer in drift_rate'),
    'file_50mb': (_fifty_megabytes, 'refused', 'a 50 MB file (an initial_error of 10 M items)'),
    'keys_200000': (_many_keys, 'either', '200 000 unknown keys (ignored, said in one line)'),
    'binary_garbage': (_garbage, 'refused', '64 KiB of random bytes'),
    'drift_rate_1000': (_drift_1000, 'refused', 'drift_rate: 1000 (as the issue wrote it)'),
    'drift_rate_1000_per_axis': (_drift_1000_per_axis, 'refused',
                                 'drift_rate: [1000, 0, 0] rad/s (a physical range)'),
}


def _params_setup(maker):
    def setup(folder):
        _write(os.path.join(folder, 'params.yaml'), maker())
        _small_bag(folder)
    return setup


def _small_bag(folder: str) -> None:
    bag = os.path.join(folder, 'in_bag')
    if not os.path.isdir(bag):
        bag_fuzz.write_ours(bag, seconds=2.0)


def params_cases(names=None, commands=('budget', 'sweep', 'replay', 'node')) -> list:
    """Return the params files of the issue through every command that reads one."""
    cases = []
    for name, (maker, expect, desc) in PARAMS_FILES.items():
        if names is not None and name not in names:
            continue
        for command in commands:
            argv = {
                'budget': ['gyro-platform', 'budget', '--params', '{dir}/params.yaml',
                           '--duration', '5', '--rate', '10', '-o', '{dir}/out'],
                'sweep': ['gyro-platform', 'sweep', '--params', '{dir}/params.yaml',
                          '--monte-carlo', '3', '--duration', '5', '--rate', '10',
                          '-o', '{dir}/out'],
                'replay': ['gyro-platform', 'replay', '{dir}/in_bag', '--params',
                           '{dir}/params.yaml', '-o', '{dir}/out', '-q'],
                'node': [NODE, '--ros-args', '--params-file', '{dir}/params.yaml'],
            }[command]
            cases.append(Case(f'params.{name}.{command}', 'params', argv, expect,
                              _params_setup(maker), check=_nothing_complete('out'),
                              description=desc))
    return cases


SIZE_ARGS = {
    'monte_carlo_1e9': ['sweep', '--monte-carlo', '1000000000', '--duration', '5'],
    'sweep_duration_1e12': ['sweep', '--monte-carlo', '3', '--duration', '1e12'],
    'budget_duration_1e9': ['budget', '--params', '{errors}', '--duration', '1e9'],
    'sweep_rate_1e9': ['sweep', '--monte-carlo', '3', '--rate', '1e9'],
    'budget_rate_1e9': ['budget', '--params', '{errors}', '--rate', '1e9'],
    'values_inf': ['sweep', '--parameter', 'spin_rate', '--values', '0.01', '0.1', 'inf',
                   '--duration', '5'],
    'tilt_sigma_negative': ['sweep', '--monte-carlo', '3', '--tilt-sigma', '-1',
                            '--duration', '5'],
    'seed_negative': ['sweep', '--monte-carlo', '3', '--seed', '-1', '--duration', '5'],
}
ERRORS_FILE = os.path.join(ROOT, 'config', 'errors', 'ins_platform_errors.yaml')


def size_cases(items=None) -> list:
    """Return the size cases (``items``: name -> args, default the issue's)."""
    cases = []
    for name, args in (items or SIZE_ARGS).items():
        argv = ['gyro-platform'] + [a.replace('{errors}', ERRORS_FILE) for a in args]
        cases.append(Case(f'sizes.{name}', 'sizes', argv + ['-o', '{dir}/out'], 'refused',
                          check=_nothing_complete('out'), description=' '.join(args)))
    return cases


def recorder_cases(items=None) -> list:
    """Return the recorder's flush_period and topic name cases of the issue."""
    items = items or {
        'flush_period_negative': ['-t', '/x', '--ros-args', '-p', 'flush_period:=-1.0'],
        'flush_period_1e300': ['-t', '/x', '--ros-args', '-p', 'flush_period:=1e300'],
        'topic_empty': ['-t', ''],
        'topic_invalid': ['-t', 'not a topic!'],
        'topics_param_empty': ['--ros-args', '-p', "topics:=['']"],
        'topics_param_invalid': ['--ros-args', '-p', "topics:=['/ok', '//bad name']"],
    }
    cases = []
    for name, args in items.items():
        argv = ['recorder', '-o', '{dir}/out'] + args
        cases.append(Case(f'recorder.{name}', 'recorder', argv, 'refused',
                          check=_nothing_complete('out'), description=' '.join(args)))
    return cases


def _read_only_folder(folder: str) -> str:
    """Return a folder nobody can create in: chmod 555, or under /proc for root (no DAC there)."""
    if os.geteuid() == 0:
        return '/proc/gyro_platform_fuzz'
    ro = os.path.join(folder, 'read_only')
    os.makedirs(ro, exist_ok=True)
    os.chmod(ro, stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    return ro


def _record_setup(kind: str):
    def setup(folder):
        if kind == 'existing_folder':
            os.makedirs(os.path.join(folder, 'bag'))
            _write(os.path.join(folder, 'bag', 'keep.txt'), 'keep me\n')
        elif kind in ('existing_file', 'under_a_file'):
            _write(os.path.join(folder, 'bag'), 'keep me\n')
    return setup


def _record_path(kind: str) -> str:
    return {'read_only': '{ro}/bag', 'existing_folder': '{dir}/bag',
            'existing_file': '{dir}/bag', 'under_a_file': '{dir}/bag/inner',
            'name_too_long': '{dir}/' + 'b' * 300}[kind]


def _untouched(folder: str, run: dict) -> list:
    problems = []
    for path in (os.path.join(folder, 'bag'), os.path.join(folder, 'bag', 'keep.txt')):
        if os.path.isfile(path) and open(path).read() != 'keep me\n':
            problems.append(f'{os.path.relpath(path, folder)} was changed')
    if os.path.isdir(os.path.join(folder, 'bag')) and sorted(os.listdir(
            os.path.join(folder, 'bag'))) != ['keep.txt']:
        problems.append('files were written into the existing folder bag/')
    return problems


def node_record_cases(kinds=('read_only', 'existing_folder', 'existing_file', 'under_a_file',
                             'name_too_long')) -> list:
    """Return the node with record:=true and bag paths that cannot be a new bag."""
    return [Case(f'node_record.{kind}', 'node_record',
                 [NODE, '--ros-args', '-p', 'record:=true', '-p',
                  f'bag_path:={_record_path(kind)}'], 'refused', _record_setup(kind),
                 check=_untouched, description=f'record:=true, bag_path {kind}')
            for kind in kinds]


# ------------------------------------------------------------------ campaign directories
CAMPAIGN_ARGS = ['sweep', '--monte-carlo', '40', '--batch-size', '8', '--duration', '20',
                 '--rate', '10', '--envelope-points', '20', '-o', '{dir}/c']
CAMPAIGN_FILES = ('summary.csv', 'envelope.csv')


def _batch(folder: str, k: int) -> str:
    return os.path.join(folder, 'c', 'batches', f'batch_{k:06d}.npz')


def _truncate_at(path: str, fraction: float) -> None:
    with open(path, 'r+b') as f:
        f.truncate(int(os.path.getsize(path) * fraction))


def _flip(path: str, offset_fraction: float, bit: int = 4) -> None:
    data = bytearray(open(path, 'rb').read())
    data[min(len(data) - 1, int(len(data) * offset_fraction))] ^= 1 << bit
    _write(path, bytes(data))


CAMPAIGN_DAMAGES = {
    'truncated': lambda d: _truncate_at(_batch(d, 1), 0.5),
    'zero_length': lambda d: _truncate_at(_batch(d, 2), 0.0),
    'bit_flipped': lambda d: _flip(_batch(d, 3), 0.5),
    'wrong_slot': lambda d: shutil.copyfile(_batch(d, 4), _batch(d, 0)),
}


def _campaign_setup(reference: str, damage: Callable):
    def setup(folder):
        shutil.copytree(os.path.join(reference, 'c'), os.path.join(folder, 'c'))
        damage(folder)
    return setup


def _same_as_reference(reference: str):
    def check(folder: str, run: dict) -> list:
        if run['exit_code'] != 0:
            return ([] if not os.path.exists(os.path.join(folder, 'c', 'summary.csv'))
                    or _file(reference, 'c/summary.csv') == _file(folder, 'c/summary.csv')
                    else ['failed, leaving a summary.csv that differs'])
        problems = [f'{name} differs from the undamaged run' for name in CAMPAIGN_FILES
                    if _file(folder, f'c/{name}') != _file(reference, f'c/{name}')]
        said = [ln for ln in run['stderr'].splitlines() + run['stdout'].splitlines()
                if 'recomput' in ln]
        ran = re.search(r'\((\d+) batches run', run['stdout'])
        wanted = 1 if ran is None or int(ran.group(1)) else 0   # damage that undid itself
        if len(said) != wanted:
            problems.append(f'{len(said)} lines about recomputing ({wanted} wanted)')
        return problems
    return check


def _file(folder: str, name: str) -> bytes | None:
    try:
        return open(os.path.join(folder, name), 'rb').read()
    except OSError:
        return None


def make_campaign_reference(out: str, timeout: float = 300.0) -> str:
    """Make (once) the undamaged campaign every campaign case is compared with."""
    ref = os.path.join(out, '_campaign_reference')
    if os.path.isfile(os.path.join(ref, 'c', 'summary.csv')):
        return ref
    shutil.rmtree(ref, ignore_errors=True)
    os.makedirs(ref)
    r = run_forked(['gyro-platform'] + [a.replace('{dir}', ref) for a in CAMPAIGN_ARGS],
                   timeout, ref)
    if r['exit_code'] != 0:
        raise RuntimeError('the reference campaign failed: ' + r['stderr'][-500:])
    return ref


def _hold_lock(folder: str):
    """Lock the campaign directory as a running campaign does (this process holds it)."""
    path = os.path.join(folder, 'c', 'campaign.lock')
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.ftruncate(fd, 0)
    os.write(fd, f'{os.getpid()}\n'.encode())
    return fd


def campaign_cases(reference: str, damages=None) -> list:
    """Damaged batch files of a finished campaign, resumed: must equal the reference."""
    argv = ['gyro-platform'] + CAMPAIGN_ARGS
    cases = [Case(f'campaign.{name}', 'campaign', argv, 'healed',
                  _campaign_setup(reference, damage), check=_same_as_reference(reference),
                  description=f'a {name} batch file, resumed')
             for name, damage in (damages or CAMPAIGN_DAMAGES).items()]
    if damages is None:
        cases.append(Case('campaign.locked', 'campaign', argv, 'refused',
                          _campaign_setup(reference, lambda d: None),
                          check=_same_as_reference(reference),
                          description='a directory another campaign holds',
                          extra={'hold_lock': True}))
    return cases


# ------------------------------------------------------------------ tables
TABLE_HEAD = 'time,latitude,longitude,ground_speed,track\n'


def _table_rows(n: int, t0: float = 1000.0) -> str:
    return ''.join(f'{t0 + i:.1f},45.0,7.0,5.0,90.0\n' for i in range(n))


def _table_with_time(value: str):
    def setup(folder):
        _write(os.path.join(folder, 'table.csv'),
               TABLE_HEAD + _table_rows(3) + f'{value},45.0,7.0,5.0,90.0\n')
    return setup


def _rows_kept(good: int, bad_row: int):
    """Exit 0 is right only with ``good`` velocity samples and a warning naming the row."""
    def check(folder: str, run: dict) -> list:
        out = os.path.join(folder, 'out')
        if run['exit_code'] != 0:
            return _nothing_complete('out')(folder, run)
        problems = []
        if not any(f'row {bad_row}' in ln or f'{bad_row}:' in ln
                   for ln in run['stderr'].splitlines()):
            problems.append(f'row {bad_row} left out without a warning naming it')
        counts = bag_fuzz.independent_counts(out).per_topic if os.path.isdir(out) else {}
        if counts.get(bag_fuzz.VELOCITY, 0) != good:
            problems.append(f'{counts.get(bag_fuzz.VELOCITY, 0)} velocity messages, '
                            f'{good} good rows')
        return problems
    return check


def _fifo(folder: str) -> None:
    os.mkfifo(os.path.join(folder, 'table.csv'))


CTRL_C_ROWS = 50_000


def _big_table(folder: str) -> None:
    with open(os.path.join(folder, 'table.csv'), 'w') as f:
        f.write(TABLE_HEAD + _table_rows(CTRL_C_ROWS))


def _output_started(folder: str) -> bool:
    """Tell whether the import has begun to write (anything new beside the table)."""
    return bool(set(os.listdir(folder)) - {'table.csv', '.stdout', '.stderr', 'ros_log'})


def table_cases() -> list:
    """Return the tables of the issue through ``gyro-platform import``."""
    argv = ['gyro-platform', 'import', '{dir}/table.csv', '-o', '{dir}/out']
    return [
        Case('table.time_1e1000000', 'table', argv, 'either', _table_with_time('1e1000000'),
             _rows_kept(3, 5), description='a row at time 1e1000000'),
        Case('table.time_1e999990', 'table', argv, 'either', _table_with_time('1e999990'),
             _rows_kept(3, 5), description='a row at time 1e999990'),
        Case('table.fifo_no_writer', 'table', argv, 'refused', _fifo,
             _nothing_complete('out'), description='a FIFO nobody writes to'),
        Case('table.dev_zero', 'table',
             ['gyro-platform', 'import', '/dev/zero', '-o', '{dir}/out'], 'refused',
             check=_nothing_complete('out'), description='/dev/zero'),
        Case('table.ctrl_c', 'table', argv, 'either', _big_table,
             _interrupted_or_whole(CTRL_C_ROWS),
             interrupt=_output_started, description='SIGINT while a 50 000-row table is written'),
    ]


def _interrupted_or_whole(rows: float):
    def check(folder: str, run: dict) -> list:
        out = os.path.join(folder, 'out')
        whole = os.path.isdir(out) and _looks_complete_bag(out)
        n = bag_fuzz.independent_counts(out).per_topic.get(bag_fuzz.VELOCITY, 0) if whole \
            else 0
        if run['exit_code'] == 0:   # it finished before the signal: it must be whole
            return [] if n == rows else [f'exit 0 with {n} of {rows} rows']
        if whole and n != rows:      # a complete bag is fine only when it is the whole table
            return [f'out/ reads as a complete bag of {n} of {rows} rows']
        return []
    return check


# ------------------------------------------------------------------ checks
def _nothing_complete(name: str):
    """After a failure nothing under ``name`` may look finished."""
    def check(folder: str, run: dict) -> list:
        path = os.path.join(folder, name)
        if run['exit_code'] == 0 or not os.path.lexists(path):
            return []
        found = []
        if os.path.isdir(path):
            if _looks_complete_bag(path):
                found.append(f'{name}/ reads as a complete bag')
            for done in ('summary.csv', 'budget.csv', 'budget.png'):
                if os.path.exists(os.path.join(path, done)):
                    found.append(f'{name}/{done}')
        return found
    return check


def _looks_complete_bag(bag_dir: str) -> bool:
    if not os.path.isfile(os.path.join(bag_dir, 'metadata.yaml')):
        return False
    for file in bag_fuzz.mcap_files(bag_dir):
        with open(file, 'rb') as f:
            f.seek(0, 2)
            if f.tell() < 45:
                continue
            f.seek(-37, 2)
            tail = f.read()
        if tail[-8:] == bag_fuzz.MAGIC and tail[0] == bag_fuzz.OP_FOOTER:
            return True
    return False


# =========================================================================== running
def executable(name: str) -> str:
    """Return the venv's executable ``name`` (beside this interpreter), else PATH's."""
    exe = os.path.join(os.path.dirname(sys.executable), name)
    return exe if os.path.exists(exe) else shutil.which(name) or name


def child_env(folder: str, extra: dict | None = None) -> dict:
    """DDS on loopback in a domain of its own, headless plots, ROS logs in the folder."""
    env = dict(os.environ, **(extra or {}))
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg',
               PYTHONUNBUFFERED='1', ROS_LOG_DIR=os.path.join(folder, 'ros_log'),
               AMENT_PREFIX_PATH=env.get('AMENT_PREFIX_PATH', sys.prefix))
    env.setdefault('ROS_DOMAIN_ID', PARAMS_DOMAIN)
    return env


def _limits() -> None:
    """In the child: its own memory ceiling; SIGINT as a terminal's Ctrl-C delivers it."""
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# gyro-platform runs in a child forked from a server that has imported it (a fresh process
# each, with its own limits and process group, without the 2 s of imports each time)
_FORKS = None
_FORKS_LOCK = threading.Lock()


def _forks():
    global _FORKS
    with _FORKS_LOCK:
        if _FORKS is None:
            import multiprocessing
            from multiprocessing import forkserver
            _FORKS = multiprocessing.get_context('forkserver')
            _FORKS.set_forkserver_preload(['gyro_platform.cli'])
            # started from / : its '' on sys.path must not find a source tree's gyro_platform
            # (cold kernels) before the installed, warmed one
            here = os.getcwd()
            os.chdir('/')
            try:
                forkserver.ensure_running()
            finally:
                os.chdir(here)
        return _FORKS


def _cli_child(argv: list, cwd: str, env: dict, stdout: str, stderr: str) -> None:
    """In the forked child: become ``gyro-platform ARGV`` run in ``cwd``; never return."""
    import traceback
    os.setsid()
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    _limits()
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for fd, path in ((1, stdout), (2, stderr)):
        os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
    code = 1
    if os.environ.get('FUZZ_DEBUG'):
        import faulthandler
        faulthandler.dump_traceback_later(float(os.environ['FUZZ_DEBUG']), exit=True)
    try:
        from gyro_platform import cli
        sys.argv = ['gyro-platform'] + list(argv)
        code = cli.main(argv)
    except SystemExit as end:
        code = end.code if isinstance(end.code, int) else (0 if end.code is None else 1)
        if not isinstance(end.code, int) and end.code is not None:
            print(end.code, file=sys.stderr)
    except BaseException:   # noqa: B902 - what an uncaught exception does: a traceback
        traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:   # noqa: B902 - a closed pipe: nothing more to say
                pass
        os._exit(code if isinstance(code, int) else 1)


def run_forked(argv: list, timeout: float, cwd: str, interrupt: Callable | None = None,
               env: dict | None = None) -> dict:
    """Run ``gyro-platform ARGV`` (``argv[0]`` is ``gyro-platform``) in a forked child."""
    t0 = time.monotonic()
    paths = os.path.join(cwd, '.stdout'), os.path.join(cwd, '.stderr')
    proc = _forks().Process(target=_cli_child,
                            args=(argv[1:], cwd, child_env(cwd, env), *paths))
    proc.start()
    timed_out = interrupted = False
    while proc.exitcode is None:
        if interrupt is not None and not interrupted and interrupt():
            os.kill(proc.pid, signal.SIGINT)
            interrupted = True
        if time.monotonic() - t0 > timeout:
            timed_out = True
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.join(10.0)
            break
        proc.join(0.01)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)   # what it started (e.g. Dask workers) goes too
    texts = []
    for path in paths:
        with open(path, 'rb') as f:
            texts.append(f.read().decode('utf-8', 'replace'))
        os.remove(path)
    return {'exit_code': proc.exitcode, 'stdout': texts[0], 'stderr': texts[1],
            'seconds': time.monotonic() - t0, 'timed_out': timed_out, 'ran_on': False,
            'ready': False, 'interrupted': interrupted}


def run_argv(argv: list, timeout: float, cwd: str, settle: float | None = None,
             interrupt: Callable | None = None, env: dict | None = None) -> dict:
    """
    Run ``argv`` (its first item a venv executable) in its own process group.

    ``settle``: a ROS process that logs one of :data:`READY` (it took its input and runs),
    or is still running after ``settle`` s, is stopped with SIGINT (``ran_on``; ``ready``
    tells which).  ``interrupt()``: SIGINT as soon as it returns True.
    """
    t0 = time.monotonic()
    proc = subprocess.Popen([executable(argv[0])] + argv[1:], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, cwd=cwd,
                            env=child_env(cwd, env), start_new_session=True,
                            preexec_fn=_limits)
    out, err = bytearray(), bytearray()
    readers = [threading.Thread(target=_drain, args=(pipe, buf), daemon=True)
               for pipe, buf in ((proc.stdout, out), (proc.stderr, err))]
    for reader in readers:
        reader.start()
    ran_on = timed_out = interrupted = ready = False
    stopped_at = None
    while proc.poll() is None:
        now = time.monotonic() - t0
        if stopped_at is None:
            if interrupt is not None and not interrupted and interrupt():
                proc.send_signal(signal.SIGINT)
                interrupted = True
            ready = ready or (settle is not None
                              and any(m.encode() in err + out for m in READY))
            if settle is not None and (ready or now > settle):
                time.sleep(0.5 if ready else 0.0)   # an error right after the start lines
                ran_on, stopped_at = True, now
                proc.send_signal(signal.SIGINT)
            elif now > timeout:
                timed_out, stopped_at = True, now
                os.killpg(proc.pid, signal.SIGKILL)
        elif now - stopped_at > 10.0:   # SIGINT not obeyed
            os.killpg(proc.pid, signal.SIGKILL)
        time.sleep(0.01)
    for reader in readers:
        reader.join(timeout=10.0)
    return {'exit_code': proc.returncode, 'stdout': out.decode('utf-8', 'replace'),
            'stderr': err.decode('utf-8', 'replace'), 'seconds': time.monotonic() - t0,
            'timed_out': timed_out, 'ran_on': ran_on, 'ready': ready,
            'interrupted': interrupted}


def _drain(pipe, buf: bytearray) -> None:
    for block in iter(lambda: pipe.read1(1 << 16), b''):
        buf.extend(block)


def prefixes(case: Case) -> tuple:
    prog = case.argv[0]
    return ('gyro-platform: error:',) if prog == 'gyro-platform' else (f'{prog}:',)


def classify(case: Case, r: dict, problems: list) -> tuple[str, str]:
    """Return (class, detail) of one run of ``case`` (see the module doc)."""
    err_lines = [ln for ln in r['stderr'].splitlines() if ln.strip()]
    if r['timed_out']:
        return 'hang', f"killed after {r['seconds']:.0f} s"
    if r['ran_on'] and not r['ready']:   # the SIGINT that stopped it may print a traceback
        return 'hang', f'still starting after {ROS_SETTLE:g} s (stopped with SIGINT)'
    if any(m in r['stderr'] for m in TRACEBACK_MARKS):
        kind = 'memory' if 'MemoryError' in r['stderr'] else 'traceback'
        return kind, _exception_line(r['stderr'])
    code = r['exit_code']
    if code is not None and code < 0 and not r['ran_on'] and not r['interrupted']:
        return 'memory', f'killed by {signal.Signals(-code).name}'
    if r['ran_on']:
        errors = [ln for ln in err_lines if '[ERROR]' in ln]
        if case.surface == 'node_record' and len(errors) == 1 and not problems:
            return 'logged', errors[0][:200]
        if case.expect == 'either' and not errors and not problems:
            return 'ok', 'ran on'
        return 'silent_loss', 'ran on: the input was taken' + (
            f'; {problems[0]}' if problems else '')
    if r['interrupted']:
        if problems:
            return 'looks_complete_after_failure', problems[0]
        return 'ok', f'exit {code} after SIGINT'
    if code == 0:
        if case.expect == 'refused':
            return 'silent_loss', 'exit 0: the input was taken' + (
                f'; {problems[0]}' if problems else '')
        if problems:
            return 'silent_loss', problems[0]
        long = [ln for ln in err_lines if len(ln) > MAX_LINE]
        if long:
            return 'unclear', f'exit 0 with a {len(long[0])}-character stderr line'
        return 'ok', ''
    if problems:
        return 'looks_complete_after_failure', problems[0]
    # warnings before the error are fine where the input may be taken in part
    rest = [ln for ln in err_lines if case.expect == 'refused' or ': warning:' not in ln[:40]]
    if code == 2 and rest and _ARGPARSE.match(rest[-1]) and all(
            ln.startswith(('usage:', ' ')) for ln in rest[:-1]):
        return 'error', rest[-1][:200]   # argparse: its usage, then one line
    if (code == 2 and len(rest) == 1 and rest[0].startswith(prefixes(case))
            and len(rest[0]) <= MAX_LINE):
        return 'error', rest[0][:200]
    first = rest[0][:160] if rest else '(no stderr)'
    return 'unclear', f'exit {code}, {len(rest)} stderr lines: {first}'


_ARGPARSE = re.compile(r'^gyro-platform \w+: error: argument ')


def _exception_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    for ln in reversed(lines):
        if not ln[0].isspace() and re.match(r'^[\w.]+(Error|Exception|Interrupt|Exit)', ln):
            return ln[:200]
    return (lines[-1] if lines else '')[:200]


class Runner:
    """Runs cases, each in ``out/runs/<name>``, and keeps every classified result."""

    def __init__(self, out: str, timeout: float = TIMEOUT, env: dict | None = None,
                 fork: bool = True):
        self.out, self.timeout, self.env, self.fork = out, timeout, env, fork
        self.results: list[dict] = []

    def case(self, case: Case) -> dict:
        folder = os.path.join(self.out, 'runs', case.name)
        _clear(folder)
        os.makedirs(folder)
        if case.setup is not None:
            case.setup(folder)
        ro = _read_only_folder(folder) if '{ro}' in ' '.join(case.argv) else ''
        argv = [a.replace('{dir}', folder).replace('{ro}', ro) for a in case.argv]
        held = _hold_lock(folder) if case.extra.get('hold_lock') else None
        try:
            settle = ROS_SETTLE if case.ros else None
            interrupt = (lambda: case.interrupt(folder)) if case.interrupt else None
            timeout = min(case.timeout, self.timeout)
            if argv[0] == 'gyro-platform' and self.fork:
                r = run_forked(argv, timeout, folder, interrupt, self.env)
            else:
                r = run_argv(argv, timeout, folder, settle, interrupt, self.env)
        finally:
            if held is not None:
                os.close(held)
        problems = case.check(folder, r) if case.check is not None else []
        cls, detail = classify(case, r, problems)
        if held is not None and cls == 'error' and f'pid {os.getpid()}' not in detail:
            cls, detail = 'unclear', f'the message does not name the holder: {detail}'
        entry = {'name': case.name, 'surface': case.surface, 'expect': case.expect,
                 'description': case.description, 'class': cls, 'detail': detail,
                 'exit_code': r['exit_code'], 'seconds': round(r['seconds'], 2),
                 'argv': [a.replace(folder, '{dir}') for a in argv],
                 'stderr': r['stderr'].splitlines()[-4:],
                 'max_line': max((len(ln) for ln in r['stderr'].splitlines()), default=0)}
        self.results.append(entry)
        if cls in GOOD:
            _clear(folder)     # keep the failures' folders to look at
        return entry


def _clear(folder: str) -> None:
    if os.path.isdir(folder):
        for sub, dirs, _ in os.walk(folder):
            for d in dirs:   # a read-only folder must become writable to be removed
                with_path = os.path.join(sub, d)
                if not os.path.islink(with_path):
                    os.chmod(with_path, 0o755)
        shutil.rmtree(folder, ignore_errors=True)


# =========================================================================== corpora
def fast_cases(out: str) -> list:
    """Return the cases of the issue, each once (the reference campaign made first)."""
    return fast_cases_without_reference(make_campaign_reference(out))


def fast_cases_without_reference(reference: str = '') -> list:
    """Return the cases of :func:`fast_cases`; with no ``reference``, only to name them."""
    return (params_cases() + size_cases() + recorder_cases() + node_record_cases()
            + campaign_cases(reference) + table_cases())


HOSTILE_NUMBERS = ('nan', 'inf', '-inf', '-1', '0', '-0.0', '1e308', '1e-320', '1e1000',
                   '9' * 40, '-' + '9' * 40, '0x10', '1_000', '', ' ', 'abc', '1e9', '2e9')


def mutated_cases(seed: int, count: int, out: str) -> list:
    """``count`` seeded random variants of the fast cases, over every surface."""
    rng = np.random.default_rng([seed, 17])
    reference = make_campaign_reference(out)
    makers = [_mutated_params, _mutated_size, _mutated_recorder, _mutated_campaign,
              _mutated_table]
    cases = []
    for i in range(count):
        maker = makers[int(rng.integers(len(makers)))]
        case = maker(rng, reference)
        case.name = f'm{i:04d}.{case.name}'
        cases.append(case)
    return cases


def _mutated_params(rng, reference) -> Case:
    """Return a real config file with hostile edits: values, nesting, aliases, bytes."""
    configs = sorted(os.path.join(ROOT, 'config', n) for n in os.listdir(
        os.path.join(ROOT, 'config')) if n.endswith('.yaml'))
    config = configs[int(rng.integers(len(configs)))]
    text = open(config).read()
    kind = ['value', 'nest', 'alias', 'bytes', 'duplicate', 'truncate'][int(rng.integers(6))]
    lines = text.splitlines()
    params = [i for i, ln in enumerate(lines) if re.match(r'^    \w+: ', ln)]
    i = params[int(rng.integers(len(params)))]
    key = lines[i].split(':')[0]
    if kind == 'value':
        lines[i] = f'{key}: {HOSTILE_NUMBERS[int(rng.integers(len(HOSTILE_NUMBERS)))]}'
    elif kind == 'nest':
        depth = int(rng.integers(50, 20000))
        lines[i] = f'{key}: ' + '[' * depth + '0' + ']' * depth
    elif kind == 'alias':
        lines.insert(0, _laughs(int(rng.integers(3, 10))).split(f'\n{NODE}')[0])
        lines[i + 1 if i < len(lines) else i] = f'{key}: *' + 'abcdefghi'[int(
            rng.integers(3))]
    elif kind == 'duplicate':
        lines.insert(i, f'{key}: [1, 2, 3]')   # the same key twice, another type
    data = '\n'.join(lines).encode()
    if kind == 'bytes':
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 20))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
        data = bytes(b)
    elif kind == 'truncate':
        data = data[:int(rng.integers(len(data)))]
    command = ['budget', 'sweep', 'replay', 'node'][int(rng.integers(4))]
    case = params_cases(['alias_loop'], (command,))[0]
    case.setup = _params_setup(lambda: data)
    case.expect = 'either'   # a random edit may leave a valid file
    case.name = f'params_{kind}.{command}'
    case.description = f'{kind} edit of {os.path.basename(config)}'
    return case


def _mutated_size(rng, reference) -> Case:
    names = ['--monte-carlo', '--duration', '--rate', '--tilt-sigma', '--seed',
             '--batch-size', '--envelope-points', '--workers']
    name = names[int(rng.integers(len(names)))]
    value = HOSTILE_NUMBERS[int(rng.integers(len(HOSTILE_NUMBERS)))]
    args = ['sweep', '--monte-carlo', '3', '--duration', '5', '--rate', '10', name, value]
    if name in ('--duration', '--rate') and rng.integers(2):
        args = ['budget', '--params', '{errors}', '--duration', '5', '--rate', '10',
                name, value]
    case = size_cases({f'{name.strip("-")}={value}': args})[0]
    case.expect = 'either'   # e.g. --seed 0 is fine; the run must still be bounded and clear
    return case


def _mutated_recorder(rng, reference) -> Case:
    value = HOSTILE_NUMBERS[int(rng.integers(len(HOSTILE_NUMBERS)))] or '0'
    topic = ['', ' ', '/', '//', '/a b', '~/x', '/x/', '/' + 'x' * 300, '/1abc', '/ok'][
        int(rng.integers(10))]
    args = ['-t', topic, '--ros-args', '-p', f'flush_period:={value}']
    case = recorder_cases({f'flush={value}.topic={topic[:12]!r}': args})[0]
    case.expect = 'either'
    return case


def _mutated_campaign(rng, reference) -> Case:
    steps = []
    for _ in range(int(rng.integers(1, 4))):
        k = int(rng.integers(5))
        what = ['truncate', 'flip', 'swap', 'zero', 'remove', 'device', 'manifest'][
            int(rng.integers(7))]
        steps.append((what, k, float(rng.uniform(0, 1)), int(rng.integers(8)),
                      int(rng.integers(5))))

    def damage(folder):
        for what, k, frac, bit, other in steps:
            path = _batch(folder, k)
            if not os.path.exists(path) or os.path.islink(path):
                continue    # gone, or an earlier step put a device in its place
            if what == 'truncate':
                _truncate_at(path, frac)
            elif what == 'flip':
                _flip(path, frac, bit)
            elif what == 'swap' and other != k and os.path.exists(_batch(folder, other)):
                tmp = path + '.swap'
                os.rename(path, tmp)
                os.rename(_batch(folder, other), path)
                os.rename(tmp, _batch(folder, other))
            elif what == 'zero':
                _truncate_at(path, 0.0)
            elif what == 'remove':
                os.remove(path)
            elif what == 'device':      # a symlink to /dev/zero in the batch's place
                os.remove(path)
                os.symlink('/dev/zero', path)
            elif what == 'manifest':
                _truncate_at(os.path.join(folder, 'c', 'manifest.json'), frac)
    name = '+'.join(f'{w}{k}' for w, k, *_ in steps)
    return campaign_cases(reference, {name: damage})[0]


def _mutated_table(rng, reference) -> Case:
    values = list(HOSTILE_NUMBERS) + ['1e1000000', '1e999990', '2024-13-45T99:99:99Z']
    column = int(rng.integers(5))
    value = values[int(rng.integers(len(values)))]
    row = ['1003.0', '45.0', '7.0', '5.0', '90.0']
    row[column] = value

    def setup(folder):
        _write(os.path.join(folder, 'table.csv'),
               TABLE_HEAD + _table_rows(3) + ','.join(row) + '\n')
    return Case(f'table_col{column}={value[:12]}', 'table',
                ['gyro-platform', 'import', '{dir}/table.csv', '-o', '{dir}/out'], 'either',
                setup, _table_kept_or_warned(5), description=f'row 5 column {column} {value}')


def _table_kept_or_warned(row: int):
    """Exit 0: the row is imported (4 samples) or left out with a warning naming it."""
    def check(folder: str, run: dict) -> list:
        if run['exit_code'] != 0:
            return _nothing_complete('out')(folder, run)
        n = bag_fuzz.independent_counts(os.path.join(folder, 'out')).per_topic.get(
            bag_fuzz.VELOCITY, 0)
        warned = any(f'row {row}' in ln for ln in run['stderr'].splitlines())
        if n == 4 or (n == 3 and warned):
            return []
        return [f'{n} velocity messages from 3 good rows and row {row}, warned: {warned}']
    return check


# =========================================================================== report
def table(results: list) -> str:
    """Return the counts per surface x class as a markdown table."""
    surfaces = list(dict.fromkeys(r['surface'] for r in results))
    used = [c for c in CLASSES if any(r['class'] == c for r in results)]
    lines = ['| surface | ' + ' | '.join(used) + ' | total |',
             '|---|' + '---:|' * (len(used) + 1)]
    for s in surfaces:
        rows = [r for r in results if r['surface'] == s]
        lines.append(f'| {s} | ' + ' | '.join(str(sum(r['class'] == c for r in rows))
                                              for c in used) + f' | {len(rows)} |')
    return '\n'.join(lines)


def figures(results: list) -> str:
    """Return the issue's figures: runs, tracebacks, hangs, silent losses, unclear errors."""
    n = {c: sum(r['class'] == c for r in results) for c in CLASSES}
    return (f"runs {len(results)}, tracebacks {n['traceback']}, hangs {n['hang']}, "
            f"memory {n['memory']}, silent losses {n['silent_loss']}, unclear errors "
            f"{n['unclear']}, looks complete after failure {n['looks_complete_after_failure']}"
            f"; fine: ok {n['ok']}, error {n['error']}, logged {n['logged']}")


def main(argv=None) -> int:
    """Build the cases, run them, print the table, the figures and the failures."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', required=True, help='work folder (runs, results.json)')
    p.add_argument('--fast', action='store_true', help='the cases of the issue, each once')
    p.add_argument('--count', type=int, default=200, help='random variants (default 200)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--timeout', type=float, default=TIMEOUT, help='seconds per run')
    p.add_argument('--jobs', type=int, default=2, help='cases run in parallel (default 2)')
    p.add_argument('--only', default='', help='run only cases whose name contains this')
    p.add_argument('--exec', action='store_true',
                   help='run gyro-platform as a new process each time (default: forked from '
                        'a server that has imported it)')
    args = p.parse_args(argv)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    shutil.rmtree(os.path.join(out, 'runs'), ignore_errors=True)
    t0 = time.monotonic()
    cases = fast_cases(out) if args.fast else mutated_cases(args.seed, args.count, out)
    cases = [c for c in cases if args.only in c.name]
    runner = Runner(out, args.timeout, fork=not args.exec)
    print(f'{len(cases)} cases', flush=True)
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for k, _ in enumerate(pool.map(runner.case, cases), 1):
            if k % 25 == 0:
                print(f'  {k}/{len(cases)}, {time.monotonic() - t0:.0f} s', flush=True)
    order = {c.name: i for i, c in enumerate(cases)}
    runner.results.sort(key=lambda r: order[r['name']])
    with open(os.path.join(out, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump({'seed': args.seed, 'fast': args.fast, 'runs': runner.results}, f, indent=1)
    print(table(runner.results))
    print(figures(runner.results))
    for r in runner.results:
        if r['class'] not in GOOD:
            print(f"  {r['name']}: {r['class']}: {r['detail']} ({r['seconds']} s)")
    print(f"{time.monotonic() - t0:.0f} s; {os.path.join(out, 'results.json')}")
    return 1 if any(r['class'] not in GOOD for r in runner.results) else 0


if __name__ == '__main__':
    sys.exit(main())
