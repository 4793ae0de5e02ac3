"""
`make bench`: every benchmark, one after the other, each printing its figures.

Figures are measured side by side in one run (ours against scipy, the numpy path, the plain
decoder, one process against Dask workers); nothing here is a pass/fail test.
`python bench/run_all.py core node flood replay campaign` runs a subset.
"""
import importlib
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
BENCHES = ('core', 'node', 'flood', 'replay', 'campaign')


def main(argv=None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(BENCHES)
    sys.path.insert(0, HERE)
    print(f'gyro_platform benchmarks on {os.cpu_count()} cores, '
          f'python {sys.version.split()[0]}', flush=True)
    failed = []
    for name in names:
        print(f'\n===== bench_{name} =====', flush=True)
        start = time.perf_counter()
        try:
            importlib.import_module(f'bench_{name}').main([])
        except Exception as exc:  # one broken bench must not hide the others' figures
            failed.append(name)
            print(f'bench_{name} failed: {type(exc).__name__}: {exc}', flush=True)
        print(f'(bench_{name}: {time.perf_counter() - start:.1f} s)', flush=True)
    if failed:
        print('\nfailed: ' + ', '.join(failed))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
