"""
The one switch between compiled and plain-Python kernels.

Every kernel function is decorated with :data:`jit` (or :data:`jit_inline`, :data:`jit_parallel`);
:func:`row_into` and :func:`column_into` fill a fixed-size tuple from an array's row or column
(the configuration vectors, by value) and :func:`tuple_setitem` replaces one item, in either
mode.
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

import glob
import hashlib
import os
import warnings

try:
    import numba
except ImportError as _exc:  # the plain-Python fallback
    numba = None
    _WHY = str(_exc)

HAVE_NUMBA = numba is not None
_PACKAGE = os.path.dirname(os.path.abspath(__file__))
_FINGERPRINT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '__pycache__',
                            'kernel_sources.sha256')


def sources_fingerprint(package: str = _PACKAGE) -> str:
    """
    Return the SHA-256 of the package's compiled sources.

    The ``.py`` files with ``@jit``, and every module of a ``kernel`` folder: the slot tables
    there (core/kernel/layout.py, error_registry.py) become ints numba freezes into the
    machine code of other files.
    """
    digest = hashlib.sha256()
    for path in sorted(glob.glob(os.path.join(package, '**', '*.py'), recursive=True)):
        with open(path, 'rb') as f:
            text = f.read()
        if b'@jit' in text or 'kernel' in os.path.relpath(path, package).split(os.sep)[:-1]:
            digest.update(os.path.relpath(path, package).encode())
            digest.update(text)
    return digest.hexdigest()


def purge_stale_cache(package: str = _PACKAGE, fingerprint_path: str = _FINGERPRINT) -> bool:
    """
    Drop numba's cached machine code if any source of the package changed since it was made.

    numba keys a cache entry on its own file's stamp only: a kernel that inlines a changed
    function of another file loads its old machine code (seen after an upgrade: NaN from
    simulate()).  One fingerprint of all sources catches that.  Return whether it purged.
    """
    fingerprint = sources_fingerprint(package)
    try:
        with open(fingerprint_path) as f:
            if f.read().strip() == fingerprint:
                return False
    except OSError:
        pass
    try:
        for pattern in ('*.nbi', '*.nbc'):
            for path in glob.glob(os.path.join(package, '**', '__pycache__', pattern),
                                  recursive=True):
                os.unlink(path)
        os.makedirs(os.path.dirname(fingerprint_path), exist_ok=True)
        tmp = f'{fingerprint_path}.{os.getpid()}'
        with open(tmp, 'w') as f:
            f.write(fingerprint + '\n')
        os.replace(tmp, fingerprint_path)
    except OSError:  # a read-only install: numba caches elsewhere, by its own rules
        return False
    return True


if HAVE_NUMBA:
    purge_stale_cache()
    _OPTIONS = {'cache': True, 'error_model': 'numpy', 'fastmath': {'contract'}}
    jit = numba.njit(**_OPTIONS)
    # Helpers that take arrays are inlined at the numba IR level: a call boundary costs the
    # reference counting of every array argument (atomic operations, ~100 ns a step here).
    jit_inline = numba.njit(inline='always', **_OPTIONS)
    jit_parallel = numba.njit(parallel=True, **_OPTIONS)
    prange = numba.prange
    from numba.cpython.unsafe.tuple import tuple_setitem
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    def _gather(by_row: bool):
        """Type and build ``base[:start]`` + an array's items: straight-line IR, no loop."""
        def typer(typingctx, base, start, array, index):
            if not (isinstance(base, types.UniTuple) and isinstance(start, types.IntegerLiteral)
                    and isinstance(array, types.Array) and array.ndim in (1, 2)):
                return None

            def codegen(context, builder, sig, args):
                base_v, _, array_v, index_v = args
                arrty = sig.args[2]
                ary = context.make_array(arrty)(context, builder, array_v)
                shape = cgutils.unpack_tuple(builder, ary.shape)
                strides = cgutils.unpack_tuple(builder, ary.strides)
                at = context.cast(builder, index_v, sig.args[3], types.intp)
                out = base_v
                for j in range(start.literal_value, base.count):
                    jj = context.get_constant(types.intp, j)
                    inds = [jj] if arrty.ndim == 1 else [at, jj] if by_row else [jj, at]
                    ptr = cgutils.get_item_pointer2(context, builder, data=ary.data, shape=shape,
                                                    strides=strides, layout=arrty.layout,
                                                    inds=inds)
                    out = builder.insert_value(out, context.cast(
                        builder, builder.load(ptr), arrty.dtype, base.dtype), j)
                return out
            return base(base, start, array, index), codegen
        return typer

    row_into = intrinsic(_gather(True))
    column_into = intrinsic(_gather(False))
else:
    def jit(function):
        """Return ``function`` unchanged (no numba)."""
        return function

    jit_inline = jit_parallel = jit
    prange = range

    def tuple_setitem(values: tuple, index: int, value) -> tuple:
        """Return ``values`` with item ``index`` replaced (numba's tuple_setitem)."""
        return values[:index] + (value,) + values[index + 1:]

    def row_into(base: tuple, start: int, array, index: int) -> tuple:
        """Return base[:start] + array[index, start:len(base)] (1-D array: array[start:])."""
        items = array[start:len(base)] if array.ndim == 1 else array[index, start:len(base)]
        return base[:start] + tuple(items)

    def column_into(base: tuple, start: int, array, index: int) -> tuple:
        """Return base[:start] + array[start:len(base), index] (1-D array: array[start:])."""
        items = array[start:len(base)] if array.ndim == 1 else array[start:len(base), index]
        return base[:start] + tuple(items)
    warnings.warn(f'numba is not importable ({_WHY}); gyro_platform runs its kernels as plain '
                  'Python, about 200 times slower', RuntimeWarning, stacklevel=2)
