"""
The one switch between compiled and plain-Python kernels.

Every kernel function is decorated with :data:`jit` (or :data:`jit_inline`, :data:`jit_parallel`).
With numba importable they are compiled on first use and cached next to their source
(``cache=True``), so later processes load machine code.  Without numba the decorators return
the functions unchanged: the same scalar code runs as plain Python (about 200 times slower),
and one warning says so.

``error_model='numpy'``: no zero-division branch on every ``/`` (a 2x difference in the hot
loop).  ``fastmath={'contract'}`` only: a*b + c may become one fused multiply-add; the flags
that assume no NaN/Inf or reassociate sums are left out, because NaN marks "no fix" and
failures.
"""
from __future__ import annotations

import warnings

try:
    import numba
except ImportError as _exc:  # the plain-Python fallback
    numba = None
    _WHY = str(_exc)

HAVE_NUMBA = numba is not None

if HAVE_NUMBA:
    _OPTIONS = {'cache': True, 'error_model': 'numpy', 'fastmath': {'contract'}}
    jit = numba.njit(**_OPTIONS)
    # Helpers that take arrays are inlined at the numba IR level: a call boundary costs the
    # reference counting of every array argument (atomic operations, ~100 ns a step here).
    jit_inline = numba.njit(inline='always', **_OPTIONS)
    jit_parallel = numba.njit(parallel=True, **_OPTIONS)
    prange = numba.prange
else:
    def jit(function):
        """Return ``function`` unchanged (no numba)."""
        return function

    jit_inline = jit_parallel = jit
    prange = range
    warnings.warn(f'numba is not importable ({_WHY}); gyro_platform runs its kernels as plain '
                  'Python, about 200 times slower', RuntimeWarning, stacklevel=2)
