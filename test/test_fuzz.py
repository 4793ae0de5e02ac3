"""
The fuzz suite: damaged bags through every command, each run classified.

``test/bag_fuzz.py`` builds the damaged bags (seeded, byte-identical for a seed):
truncations, byte flips, zeroed chunks, bad record and chunk lengths, changed opcodes, bad
chunk CRCs, sizes and compressions, damaged records inside chunks, bad schemas and channels,
undeclared channels, bad CDR payloads, absurd stamps, non-finite values, duplicated and
reordered messages and bad ``metadata.yaml`` files, on five clean bags written by this
package, ``mcap.Writer`` (lz4 and unchunked) and rosbags' ``Writer``.  ``tools/fuzz_cli.py``
runs ``info``, ``replay``, ``report`` and ``bag repair`` on each and classifies the run, with
an independent reader (its own record parser, rosbags' CDR deserializer) as the reference
for silent loss; wherever an error names ``bag repair``, it repairs a copy and runs the
command again.  Here the commands run in this process (``cli.main``) to stay fast; a watchdog
ends the process with a traceback of every thread if one run hangs.

Every run must be ``ok`` or a one-line ``error``: never a traceback, a hang, a messy exit, a
silent loss, a failed replay that leaves a complete-looking bag, or a "try: bag repair"
that bag repair does not mend.  ``tools/fuzz_cli.py --count 300`` runs the same over a
larger corpus in subprocesses.
"""
from __future__ import annotations

from contextlib import redirect_stderr, redirect_stdout
import faulthandler
import io
import os
import sys
import time
import traceback

import bag_fuzz
from gyro_platform import cli
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), 'tools'))
import fuzz_cli  # noqa: E402,I100,I202  (tools/ is not a package)

HANG_S = 120.0        # one command on a 10 s bag takes well under a second


def in_process(args: list, timeout: float, cwd: str) -> dict:
    """Run ``gyro-platform ARGS`` in this process; the run dict of ``fuzz_cli.run``."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    try:
        with redirect_stdout(out), redirect_stderr(err):
            try:
                code = cli.main(args)
            except SystemExit as end:
                code = end.code if isinstance(end.code, int) else 1
            except BaseException:   # noqa: B902 - a traceback is what the classifier looks for
                traceback.print_exc()
                code = 1
    finally:
        faulthandler.cancel_dump_traceback_later()
    return {'exit_code': code, 'stdout': out.getvalue(), 'stderr': err.getvalue(),
            'seconds': time.monotonic() - t0, 'timed_out': False}


@pytest.fixture(scope='module')
def corpus(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp('fuzz'))
    return folder, list(bag_fuzz.fast_corpus(1, os.path.join(folder, 'corpus')))


def test_the_corpus_is_seeded_and_covers_every_fast_kind(corpus):
    _, cases = corpus
    kinds = {desc.split(']')[0].strip('[').split(' on ')[0] for _, _, desc in cases}
    assert kinds == set(bag_fuzz.FAST_KINDS)
    assert len(cases) == len(bag_fuzz.FAST_KINDS)


def test_every_command_on_every_damaged_bag_is_ok_or_one_line(corpus):
    folder, cases = corpus
    fuzzer = fuzz_cli.Fuzzer(folder, HANG_S, runner=in_process)
    for case in cases:
        fuzzer.case(case)
    bad = [r for r in fuzzer.results if r['class'] not in ('ok', 'error')]
    report = '\n'.join(f"{r['name']} {r['command']}: {r['class']} {r.get('detail', '')} "
                       f"{r.get('where', '')} {r.get('exception', '')} {r['stderr'][-1:]}"
                       for r in bad)
    assert not bad, f'{len(bad)} bad runs:\n{report}'
    # the suite has teeth: damage is seen, errors are given and repairs are made
    classes = [r['class'] for r in fuzzer.results]
    assert classes.count('error') >= 20
    assert sum(r['command'].endswith('@repaired') for r in fuzzer.results) >= 5
