#!/usr/bin/env python3
"""
Fuzz the ``gyro-platform`` command line with damaged bags and classify every run.

Usage (from the repository, with the project's venv)::

    .venv/bin/python tools/fuzz_cli.py --count 300 --seed 1 --out /tmp/fuzz
    .venv/bin/python tools/fuzz_cli.py --fast --out /tmp/fuzz-fast      # ~47 chosen cases

The corpus comes from ``test/bag_fuzz.py`` (deterministic in ``--seed``).  Each bag goes
through ``info``, ``replay B -o OUT``, ``report B -o DIR`` and ``bag repair`` (on a copy), each
a subprocess with a timeout.  Classes:

``ok``
    exit 0 (for ``replay``: and no silent loss, see below).
``error``
    nonzero exit, exactly one non-empty stderr line, starting with ``gyro-platform: error:``.
``traceback``
    stderr contains ``Traceback``.
``hang``
    the timeout expired (the process group is killed).
``messy``
    nonzero exit otherwise (several lines, no prefix, or nothing).
``silent_loss``
    ``replay`` exited 0 but lost data without saying so. The reference is
    :func:`bag_fuzz.independent_counts`: an own record parser (no CRC checks, chunks that do not
    decompress skipped, a file read until its framing breaks) and rosbags' CDR deserializer. Loss
    is any of: (a) ``V > S + R`` where V = input velocity messages that rosbags decodes, S =
    ``/platform/tilt`` messages in the output, R = the velocity rejections the summary prints
    (``rejected_*`` gate counters except fix and acceleration, ``rejected_nonfinite`` counted
    whole, so R is an upper bound); (b) fewer copies of an input topic in the output than input
    messages on its declared channels, or than the input's own summary (Statistics) counts for it;
    (c) input messages on undeclared channel ids, or messages before their topic's Channel record
    that the output does not hold (a reader may take them or drop them and say so); (d) fewer
    output states than the replay summary claims, or an output without a footer. The input's
    summary counts of (b) are used only when its data section shows damage (framing that breaks
    before DataEnd, chunks that do not decompress, messages on undeclared channels, records out of
    place or not parsing as their opcode says): a summary that merely disagrees with an intact data
    section is wrong metadata, and damage that loses nothing is no loss. (b)-(c) are excused when
    stdout/stderr mention the loss (``skipped``, ``dropped``, ``ignored``, ``undeclared``,
    ``lost``...); (a) also when the printed counters cover it. (A run that stays ``ok`` while its
    input was damaged is not a failure: the damage may be harmless, e.g. an empty schema text.)
``looks_complete_after_failure``
    ``replay`` exited nonzero but its output folder has ``metadata.yaml`` and an MCAP that
    ends with a footer and the magic: it reads as a complete bag.
``repair_loop``
    the error named ``bag repair``; ``bag repair`` (run on a copy, on the path the message
    names) exited 0 saying nothing to repair, and the command failed again.

Whenever an error names ``bag repair``, the command is run a second time on the repaired copy
(``<command>@repaired``), classified the same way.  ``--interrupts N`` adds N replays of a long
clean bag stopped by SIGINT / SIGTERM at seeded delays (``replay@interrupt``: ``interrupted``
when the output does not read as complete, else ``looks_complete_after_failure``).

Writes ``OUT/results.json`` (every run) and ``OUT/summary.md`` (counts, failure kinds
grouped by where the traceback was raised), and prints the table.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ThreadPoolExecutor
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, 'test'))
import bag_fuzz  # noqa: E402,I100  (test/ is not a package)

CLASSES = ('ok', 'error', 'traceback', 'hang', 'messy', 'silent_loss',
           'looks_complete_after_failure', 'repair_loop', 'interrupted')
COMMANDS = ('info', 'replay', 'report', 'repair')
PREFIX = 'gyro-platform: error:'
MENTIONS = ('skipped', 'dropped', 'ignored', 'undeclared', 'unknown channel', 'lost',
            'not copied', 'damaged', 'discarded')
VELOCITY_REJECTIONS = ('rejected_speed', 'rejected_backwards', 'rejected_duplicate',
                       'rejected_nonfinite', 'rejected_kinematics', 'rejected_stamp',
                       'rejected_orientation')


def child_env() -> dict:
    """Environment of every child: DDS kept on loopback in domain 57, headless plots."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID='57',
               MPLBACKEND='Agg', PYTHONUNBUFFERED='1')
    return env


def gyro_platform_exe() -> str:
    """Return the ``gyro-platform`` script beside this interpreter (the venv's), else PATH's."""
    exe = os.path.join(os.path.dirname(sys.executable), 'gyro-platform')
    return exe if os.path.exists(exe) else shutil.which('gyro-platform') or 'gyro-platform'


def run(argv: list, timeout: float, cwd: str) -> dict:
    """Run ``argv`` in its own process group; return exit code, output, time, timed_out."""
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, cwd=cwd, env=child_env(),
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        timed_out = False
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        timed_out = True
    return {'exit_code': proc.returncode, 'stdout': out.decode('utf-8', 'replace'),
            'stderr': err.decode('utf-8', 'replace'), 'seconds': time.monotonic() - t0,
            'timed_out': timed_out}


def basic_class(r: dict) -> str:
    """Classify a run as ok, error, traceback, hang or messy from exit code and stderr."""
    if r['timed_out']:
        return 'hang'
    if 'Traceback' in r['stderr']:
        return 'traceback'
    if r['exit_code'] == 0:
        return 'ok'
    lines = [ln for ln in r['stderr'].splitlines() if ln.strip()]
    if len(lines) == 1 and lines[0].startswith(PREFIX):
        return 'error'
    return 'messy'


_FRAME = re.compile(r'File "([^"]+)", line (\d+), in (\S+)')


def traceback_site(stderr: str) -> dict:
    """Return the last frame in gyro_platform, the innermost frame and the exception line."""
    frames = _FRAME.findall(stderr)
    lines = stderr.splitlines()
    last = max((i for i, ln in enumerate(lines) if _FRAME.search(ln)), default=-1)
    # the exception: the first unindented line after the last frame (its message may go on)
    exc = next((ln for ln in lines[last + 1:] if ln.strip() and not ln[0].isspace()
                and ln.strip('^~ ')), lines[-1] if lines else '')

    def short(f):
        path, line, func = f
        for marker in ('site-packages/', '/work/'):
            if marker in path:
                path = path.split(marker, 1)[1]
        return f'{path}:{line} {func}'
    ours = [f for f in frames if 'gyro_platform' in f[0]]
    return {'where': short(ours[-1]) if ours else (short(frames[-1]) if frames else '?'),
            'innermost': short(frames[-1]) if frames else '?', 'exception': exc}


def looks_complete(bag_dir: str) -> bool:
    """Tell whether ``bag_dir`` has metadata.yaml and an MCAP ending in footer + magic."""
    if not os.path.isfile(os.path.join(bag_dir, 'metadata.yaml')):
        return False
    for file in bag_fuzz.mcap_files(bag_dir):
        if _finished(file):
            return True
    return False


def _finished(file: str) -> bool:
    try:
        with open(file, 'rb') as f:
            f.seek(0, 2)
            size = f.tell()
            if size < 8 + 29 + 8:
                return False
            f.seek(size - 8 - 29)
            tail = f.read()
    except OSError:
        return False
    return tail[-8:] == bag_fuzz.MAGIC and tail[0] == bag_fuzz.OP_FOOTER


def parse_gate(stdout: str) -> dict:
    """Gate counters of the replay summary line ``gate: k=v, ...``."""
    for line in stdout.splitlines():
        line = line.strip()
        if line.startswith('gate:'):
            return {k: int(v) for k, v in re.findall(r'(\w+)=(\d+)', line)}
    return {}


def _states_claimed(stdout: str) -> int | None:
    m = re.search(r'-> (\d+) platform states', stdout)
    return int(m.group(1)) if m else None


def silent_loss(input_path: str, output: str, r: dict) -> list[str]:
    """Reasons why an exit-0 replay lost data silently (empty: none); see the module doc."""
    # paths are left out: the case names contain the damage's name
    said = re.sub(r'\S*/\S*', ' ', r['stdout'] + '\n' + r['stderr']).lower()
    mentioned = any(w in said for w in MENTIONS)
    reasons = []
    inp = bag_fuzz.independent_counts(input_path, {bag_fuzz.VELOCITY: bag_fuzz.TWIST_T})
    claims = bag_fuzz.summary_counts(input_path)
    if not os.path.isdir(output) or not any(_finished(f) for f in bag_fuzz.mcap_files(output)):
        return ['no_output: exit 0 but the output has no finished MCAP']
    out = bag_fuzz.independent_counts(output)
    states = out.per_topic.get(bag_fuzz.TILT, 0)
    gate = parse_gate(r['stdout'])
    rejected = sum(gate.get(k, 0) for k in VELOCITY_REJECTIONS)
    velocity = inp.decodable.get(bag_fuzz.VELOCITY, 0)
    if velocity > states + rejected:
        reasons.append(f'states: {velocity} decodable velocity messages -> {states} states + '
                       f'{rejected} counted rejections')
    claimed = _states_claimed(r['stdout'])
    if claimed is not None and claimed > states:
        reasons.append(f'claimed: summary claims {claimed} states, output holds {states}')
    if not mentioned:
        for topic, n in sorted(inp.per_topic.items()):
            if topic in bag_fuzz.PLATFORM_TOPICS:
                continue
            copied = out.per_topic.get(topic, 0)
            if copied < n:
                reasons.append(f'copies: {topic}: {n} input messages, {copied} copied')
        if inp.undeclared:
            reasons.append(f'undeclared: {inp.undeclared} input messages on undeclared '
                           'channels dropped')
        late = sum(max(0, inp.per_topic.get(topic, 0) + n - out.per_topic.get(topic, 0))
                   for topic, n in inp.late.items() if topic not in bag_fuzz.PLATFORM_TOPICS)
        if late:
            reasons.append(f'late: {late} input messages before their Channel record dropped')
        # the input's own summary counts are evidence only when its data section is damaged
        damage = [what for what, seen in (
            ('its framing breaks before DataEnd', not inp.complete),
            (f'{inp.skipped_chunks} chunks do not decompress', inp.skipped_chunks),
            (f'{inp.undeclared} messages on undeclared channels', inp.undeclared),
            (f'{sum(inp.late.values())} messages before their Channel', inp.late),
            (f'{inp.strays} records out of place or unparsable', inp.strays)) if seen]
        for topic, n in sorted(claims.items() if damage else ()):
            copied = out.per_topic.get(topic, 0)
            if topic not in bag_fuzz.PLATFORM_TOPICS and copied < n:
                reasons.append(f"summary: {topic}: the input's summary counts {n} messages, "
                               f"{copied} copied (data section: {'; '.join(damage)})")
    return reasons


class Fuzzer:
    """Runs the commands over a corpus and keeps every result."""

    def __init__(self, out: str, timeout: float, runner=None):
        self.out = out
        self.timeout = timeout
        self.exe = gyro_platform_exe()
        self.results: list[dict] = []
        # runner(args, timeout, cwd) -> run dict (see run); default: a subprocess of the venv's
        # gyro-platform.  test/test_fuzz.py runs the commands in its own process instead.
        self.run = runner or (lambda args, timeout, cwd: run([self.exe] + args, timeout, cwd))

    def record(self, case: tuple, command: str, argv: list, r: dict, cls: str,
               detail=None) -> dict:
        """Add one classified run to the results."""
        name, path, desc = case
        entry = {'name': name, 'description': desc, 'command': command,
                 'argv': [os.path.relpath(a, self.out) if a.startswith(self.out) else a
                          for a in argv],
                 'exit_code': r['exit_code'], 'stderr': r['stderr'].splitlines()[-6:],
                 'stdout': r['stdout'].splitlines()[:6], 'class': cls,
                 'seconds': round(r['seconds'], 3)}
        if r['exit_code'] is not None and r['exit_code'] < 0 and not r['timed_out']:
            detail = dict(detail or {}, signal=signal.Signals(-r['exit_code']).name)
        if detail:
            entry['detail'] = detail
        if 'Traceback' in r['stderr']:
            entry.update(traceback_site(r['stderr']))
        self.results.append(entry)
        return entry

    def case(self, case: tuple) -> None:
        """Run every command on one damaged bag (and the second pass after a repair)."""
        name, path, desc = case
        work = os.path.join(self.out, 'runs', name)
        shutil.rmtree(work, ignore_errors=True)
        os.makedirs(work)
        argvs = {
            'info': ['info', path],
            'replay': ['replay', path, '-o', os.path.join(work, 'replay_out')],
            'report': ['report', path, '-o', os.path.join(work, 'report_out')],
        }
        firsts = {}
        for command, argv in argvs.items():
            r = self.run(argv, self.timeout, work)
            cls, detail = basic_class(r), None
            if command == 'replay':
                cls, detail = self._replay_class(path, os.path.join(work, 'replay_out'), r,
                                                 cls)
            firsts[command] = (r, self.record(case, command, argv, r, cls, detail))
        copy = os.path.join(work, 'repair_copy')
        target = _copy_bag(path, copy)
        r = self.run(['bag', 'repair', target], self.timeout, work)
        self.record(case, 'repair', ['bag', 'repair', target], r, basic_class(r))
        # second pass: wherever the message sent the user to ``bag repair``
        repaired = None
        for command, (r, entry) in firsts.items():
            if r['exit_code'] == 0 or 'bag repair' not in r['stderr']:
                continue
            if repaired is None:
                repaired = self._repair_as_told(path, r['stderr'], work)
            rep_r, rep_copy, rep_input = repaired
            argv = list(argvs[command])
            argv[1] = rep_input
            if command != 'info':
                argv[3] = argv[3] + '_after_repair'
            r2 = self.run(argv, self.timeout, work)
            cls2, detail2 = basic_class(r2), None
            if command == 'replay':
                cls2, detail2 = self._replay_class(rep_input, argv[3], r2, cls2)
            note = {'repair_exit': rep_r['exit_code'],
                    'repair_said': rep_r['stdout'].splitlines()[:3]
                    + rep_r['stderr'].splitlines()[-2:]}
            if isinstance(detail2, dict):
                note.update(detail2)
            elif detail2:
                note['loss'] = detail2
            self.record(case, f'{command}@repaired', argv, r2, cls2, note)
            nothing = (rep_r['exit_code'] == 0 and 'nothing to repair' in rep_r['stdout']
                       and 'recovered' not in rep_r['stdout'])
            if nothing and r2['exit_code'] != 0:
                entry['class'] = 'repair_loop'
                entry['detail'] = dict(note, again=r2['stderr'].splitlines()[-1:])
        shutil.rmtree(os.path.join(work, 'report_out'), ignore_errors=True)
        shutil.rmtree(os.path.join(work, 'report_out_after_repair'), ignore_errors=True)

    def _replay_class(self, path: str, output: str, r: dict, cls: str):
        if cls == 'hang':
            return cls, None
        if r['exit_code'] != 0:
            if os.path.isdir(output) and looks_complete(output):
                return 'looks_complete_after_failure', {'first_class': cls}
            return cls, None
        if cls == 'ok':
            reasons = silent_loss(path, output, r)
            if reasons:
                return 'silent_loss', reasons
        return cls, None

    def _repair_as_told(self, path: str, stderr: str, work: str):
        """Repair a fresh copy at the path the message names; return (run, copy, input)."""
        copy = os.path.join(work, 'repaired')
        shutil.rmtree(copy, ignore_errors=True)
        copy_input = _copy_bag(path, copy)
        m = re.search(r'bag repair (\S+)', stderr)
        told = m.group(1) if m else path
        base = os.path.abspath(path if os.path.isdir(path) else os.path.dirname(path))
        told_abs = os.path.abspath(told)
        if told_abs == base or told_abs.startswith(base + os.sep):
            rel = os.path.relpath(told_abs, base)
            copy_base = copy if os.path.isdir(copy) else os.path.dirname(copy)
            target = os.path.normpath(os.path.join(copy_base, rel))
        else:
            target = copy_input
        r = self.run(['bag', 'repair', target], self.timeout, work)
        return r, copy, copy_input


def _copy_bag(path: str, copy: str) -> str:
    """Copy a bag folder (or the folder of a .mcap) to ``copy``; return the input to use."""
    shutil.rmtree(copy, ignore_errors=True)
    if os.path.isdir(path):
        shutil.copytree(path, copy)
        return copy
    shutil.copytree(os.path.dirname(path), copy)
    return os.path.join(copy, os.path.basename(path))


# =========================================================================== interrupts
def interrupts(fuzzer: Fuzzer, n: int, seed: int) -> None:
    """Replays of a long clean bag stopped by SIGINT/SIGTERM: must not look complete."""
    if n <= 0:
        return
    long_bag = os.path.join(fuzzer.out, 'corpus', '_bases', 'long')
    if not os.path.isdir(long_bag):
        tmp = os.path.join(fuzzer.out, 'corpus', '_bases', '.tmp_long')
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        bag_fuzz.write_ours(os.path.join(tmp, 'long'), seconds=600.0)
        os.rename(os.path.join(tmp, 'long'), long_bag)
        os.rmdir(tmp)
    work = os.path.join(fuzzer.out, 'runs', '_interrupt')
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    rng = np.random.default_rng([seed, 7])
    # how long a full replay takes, to place the signals inside it
    full_run = run([fuzzer.exe, 'replay', long_bag, '-o', os.path.join(work, 'full'), '-q'],
                   fuzzer.timeout * 5, work)
    full = full_run['seconds']
    full_counts = bag_fuzz.independent_counts(os.path.join(work, 'full'))
    for k in range(n):
        sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
        delay = float(rng.uniform(0.3, 0.95)) * full
        out = os.path.join(work, f'out_{k}')
        argv = [fuzzer.exe, 'replay', long_bag, '-o', out, '-q']
        t0 = time.monotonic()
        # a shell's background job ignores SIGINT, and so would the child: restore it
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                stdin=subprocess.DEVNULL, cwd=work, env=child_env(),
                                start_new_session=True, preexec_fn=_default_sigint)
        try:
            proc.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            proc.send_signal(sig)
        try:
            o, e = proc.communicate(timeout=fuzzer.timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            o, e = proc.communicate()
            timed_out = True
        r = {'exit_code': proc.returncode, 'stdout': o.decode('utf-8', 'replace'),
             'stderr': e.decode('utf-8', 'replace'), 'seconds': time.monotonic() - t0,
             'timed_out': timed_out}
        if timed_out:
            cls = 'hang'
        elif r['exit_code'] == 0:
            cls = 'ok'            # finished before the signal
        elif looks_complete(out):
            got = bag_fuzz.independent_counts(out).per_topic
            # the signal came after the last byte: complete, and it is
            cls = ('ok' if got == full_counts.per_topic
                   else 'looks_complete_after_failure')
        else:
            cls = 'interrupted'
        desc = (f'{signal.Signals(sig).name} after {delay:.2f} s of a {full:.2f} s '
                'replay of a 600 s clean bag')
        fuzzer.record((f'interrupt_{k}', long_bag, desc), 'replay@interrupt', argv, r, cls,
                      {'signal': signal.Signals(sig).name, 'delay_s': round(delay, 3),
                       'first_class': 'interrupted'})


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


# =========================================================================== report
def table(results: list[dict]) -> str:
    """Return the counts per command x class as a markdown table."""
    commands = []
    for r in results:
        if r['command'] not in commands:
            commands.append(r['command'])
    order = {c: i for i, c in enumerate(('info', 'replay', 'report', 'repair'))}
    commands.sort(key=lambda c: (order.get(c.split('@')[0], 9), c))
    used = [c for c in CLASSES if any(r['class'] == c for r in results)]
    lines = ['| command | ' + ' | '.join(used) + ' | total |',
             '|---|' + '---:|' * (len(used) + 1)]
    for command in commands:
        rows = [r for r in results if r['command'] == command]
        counts = [sum(r['class'] == c for r in rows) for c in used]
        lines.append(f'| {command} | ' + ' | '.join(str(n) for n in counts)
                     + f' | {len(rows)} |')
    return '\n'.join(lines)


def failure_kinds(results: list[dict]) -> str:
    """Failures grouped: tracebacks by raising location, other classes by symptom."""
    groups: dict[tuple, list] = {}
    for r in results:
        cls = r['class']
        if cls in ('ok', 'error', 'interrupted'):
            continue
        if cls == 'traceback':
            exc = r.get('exception', '').split(':', 1)[0]
            key = (cls, r.get('where', '?'), exc)
        elif cls == 'messy' and isinstance(r.get('detail'), dict) and 'signal' in r['detail']:
            key = (cls, f"killed by {r['detail']['signal']}", '')
        elif cls == 'messy':
            first = r['stderr'][0] if r['stderr'] else '(no stderr)'
            key = (cls, re.sub(r'\d+', 'N', re.sub(r'\S*/\S*', '<path>', first))[:70], '')
        elif cls == 'looks_complete_after_failure':
            key = (cls, f"{r['command']} after {r['detail'].get('first_class', '?')}", '')
        elif cls == 'silent_loss':
            tags = sorted({x.split(':', 1)[0] for x in r.get('detail') or []})
            key = (cls, '+'.join(tags), '')
        elif cls == 'repair_loop':
            again = (r['detail'].get('again') or [''])[0]
            key = (cls, re.sub(r'\d+', 'N', re.sub(r'\S*/\S*', '<path>', again))[:90], '')
        else:
            key = (cls, '', '')
        groups.setdefault(key, []).append(r)
    out = []
    for key, rows in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        cls, where, exc = key
        commands = sorted({r['command'] for r in rows})
        damages = sorted({r['description'].split(']')[0].strip('[').split(' on ')[0]
                          for r in rows})
        ex = rows[0]
        out.append(f'### {cls}: {where} {exc}'.rstrip())
        out.append(f"{len(rows)} runs; commands: {', '.join(commands)}; damage kinds "
                   f"({len(damages)}): {', '.join(damages[:12])}"
                   + (' ...' if len(damages) > 12 else ''))
        out.append(f"- example: `{ex['name']}`: {ex['description']}")
        out.append(f"- command: `{' '.join(ex['argv'])}` -> exit {ex['exit_code']}")
        if cls == 'traceback':
            out.append(f"- raised at `{ex.get('innermost')}`: `{ex.get('exception')}`")
        elif ex.get('detail'):
            out.append(f"- detail: `{json.dumps(ex['detail'])[:300]}`")
        else:
            out.append(f"- stderr: `{(ex['stderr'] or [''])[-1][:300]}`")
        out.append('')
    return '\n'.join(out)


def main(argv=None) -> int:
    """Build the corpus, run the commands, classify, write results.json and summary.md."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--count', type=int, default=300, help='damaged bags (default 300)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--out', required=True, help='output folder (corpus, runs, results)')
    p.add_argument('--fast', action='store_true', help='the ~47 cases of fast_corpus')
    p.add_argument('--timeout', type=float, default=60.0, help='seconds per run (default 60)')
    p.add_argument('--jobs', type=int, default=1, help='cases run in parallel (default 1)')
    p.add_argument('--interrupts', type=int, default=0,
                   help='replays of a long clean bag stopped by a signal (default 0)')
    p.add_argument('--only', default='', help='run only cases whose name contains this')
    args = p.parse_args(argv)
    out = os.path.abspath(args.out)
    corpus_dir = os.path.join(out, 'corpus')
    for sub in ('runs',):
        shutil.rmtree(os.path.join(out, sub), ignore_errors=True)
    if os.path.isdir(corpus_dir):
        for entry in os.listdir(corpus_dir):
            if entry != '_bases':
                shutil.rmtree(os.path.join(corpus_dir, entry))
    os.makedirs(corpus_dir, exist_ok=True)
    t0 = time.monotonic()
    cases = list(bag_fuzz.fast_corpus(args.seed, corpus_dir) if args.fast
                 else bag_fuzz.corpus(args.seed, args.count, corpus_dir))
    cases = [c for c in cases if args.only in c[0]]
    print(f'{len(cases)} damaged bags in {corpus_dir} ({time.monotonic() - t0:.1f} s)',
          flush=True)
    fuzzer = Fuzzer(out, args.timeout)
    done = 0

    def one(case):
        fuzzer.case(case)
        return case

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for _ in pool.map(one, cases):
            done += 1
            if done % 25 == 0:
                print(f'  {done}/{len(cases)} cases, {time.monotonic() - t0:.0f} s', flush=True)
    interrupts(fuzzer, args.interrupts, args.seed)
    order = {c[0]: i for i, c in enumerate(cases)}
    fuzzer.results.sort(key=lambda r: (order.get(r['name'], 1 << 30), r['name'],
                                       r['command']))
    with open(os.path.join(out, 'results.json'), 'w', encoding='utf-8') as f:
        json.dump({'seed': args.seed, 'count': len(cases), 'fast': args.fast,
                   'runs': fuzzer.results}, f, indent=1)
    counts = table(fuzzer.results)
    with open(os.path.join(out, 'summary.md'), 'w', encoding='utf-8') as f:
        f.write(f'# fuzz_cli: seed {args.seed}, {len(cases)} bags\n\n{counts}\n\n'
                f'## Failure kinds\n\n{failure_kinds(fuzzer.results)}\n')
    print(counts)
    print(f'\n{len(fuzzer.results)} runs in {time.monotonic() - t0:.0f} s; '
          f"{os.path.join(out, 'results.json')}, {os.path.join(out, 'summary.md')}")
    bad = sum(r['class'] not in ('ok', 'error', 'interrupted') for r in fuzzer.results)
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
