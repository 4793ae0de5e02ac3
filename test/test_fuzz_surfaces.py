"""
The hostile-input corpus of issue 17, beside the bag corpus: every case of the issue, once.

The cases are data in ``tools/fuzz_surfaces.py`` (params files through ``budget``, ``sweep``,
``replay`` and ``gyro_platform_node``; the sizes of ``sweep`` and ``budget``; the recorder's
parameters and topics; the node's ``record:=true`` bag path; damaged campaign directories
and a locked one; tables through ``gyro-platform import``).  Each runs as a subprocess of the
venv's executable, in a folder of its own, with a timeout and an address-space limit, and is
classified there: it must be a one-line error with exit 2 (or, where the issue allows it, an
exit 0 whose result is checked: a campaign resumed over damaged batch files equals the
undamaged campaign byte for byte, a table row that cannot be read is named in a warning),
never a traceback, a hang, a memory blow-up, an unclear message, a silent acceptance or an
output that looks complete after a failure.  ``tools/fuzz_surfaces.py --count N`` runs
random variants of the same.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), 'tools'))
import fuzz_surfaces  # noqa: E402,I100  (tools/ is not a package)

NAMES = [case.name for case in fuzz_surfaces.fast_cases_without_reference()]


@pytest.fixture(scope='module')
def results(tmp_path_factory, ros_domain_id):
    out = str(tmp_path_factory.mktemp('fuzz_surfaces'))
    runner = fuzz_surfaces.Runner(out, env={'ROS_DOMAIN_ID': str(ros_domain_id)})
    cases = fuzz_surfaces.fast_cases(out)
    with ThreadPoolExecutor(max_workers=2) as pool:   # two cores; the ROS ones mostly wait
        list(pool.map(runner.case, cases))
    return {r['name']: r for r in runner.results}


def test_the_corpus_holds_every_case_of_the_issue():
    surfaces = {}
    for name in NAMES:
        surfaces.setdefault(name.split('.')[0], []).append(name)
    assert {s: len(n) for s, n in surfaces.items()} == {
        'params': 9 * 4, 'sizes': 8, 'recorder': 6, 'node_record': 5, 'campaign': 5,
        'table': 5}
    assert len(set(NAMES)) == len(NAMES)


@pytest.mark.parametrize('name', NAMES)
def test_hostile_input(results, name):
    r = results[name]
    assert r['class'] in fuzz_surfaces.GOOD, (
        f"{name} ({r['description']}): {r['class']}: {r['detail']}; exit {r['exit_code']} "
        f"after {r['seconds']} s; stderr: {r['stderr'][-2:]}")
    if r['expect'] == 'refused':
        assert r['class'] in ('error', 'logged'), r
