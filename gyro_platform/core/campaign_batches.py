"""
Campaign pieces that need no scheduler: members, batches, and tilt envelopes that merge.

A campaign is an ensemble too large for one call: the members (per-member initial errors and
parameter overrides, :class:`Members`) over one base motion (:class:`BaseMotion`), split into
batches of consecutive member indices.  :func:`run_batch` runs one batch with the compiled
:func:`~gyro_platform.core.ensemble.simulate_ensemble`, passing the members' global indices,
and reduces it where it ran: per member the summary of an
:class:`~gyro_platform.core.ensemble.EnsembleResult` (:data:`SUMMARY_FIELDS`), per batch the
tilt envelope over time (:class:`Envelope`).  A member's numbers depend only on its index and
the campaign's inputs: the vectorised member loop does the same arithmetic in every lane, so
how members are split into batches changes no bit of any member's summary (tested).

The Dask driver that spreads batches over workers is :mod:`gyro_platform.campaign_runner`; nothing
here imports it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import hashlib
import math

from gyro_platform.core.ensemble import simulate_ensemble
from gyro_platform.core.kernel.batch import MEMBER_CHUNK
from gyro_platform.core.simulator import sample_arrays
import numpy as np

# Per-member outputs of a batch: (name, trailing shape); all float64, in the units of
# EnsembleResult (rad, s, quaternions w, x, y, z).
SUMMARY_FIELDS = (('max_tilt', ()), ('max_tilt_time', ()), ('final_tilt', ()),
                  ('final_error_angles', (3,)), ('final_error', (4,)),
                  ('final_orientation', (4,)), ('max_norm_error', ()))
# Tilt histogram bins (Envelope): log-spaced, BINS_PER_DECADE a decade, from TILT_FLOOR up to
# past pi, plus one bin [0, TILT_FLOOR).  A percentile read from them is within a factor
# 10**(+-1 / (2 * BINS_PER_DECADE)) of the exact order statistic: PERCENTILE_ERROR relative.
TILT_FLOOR = 1e-10  # rad (2e-5 arcsec)
BINS_PER_DECADE = 100
TILT_BINS = 1 + math.ceil(math.log10(math.pi / TILT_FLOOR) * BINS_PER_DECADE)
PERCENTILE_ERROR = 10.0 ** (1.0 / (2 * BINS_PER_DECADE)) - 1.0  # 1.16 %
# Largest per-sample tilt array a batch holds at once (members x samples x 8 B); a batch
# larger than that runs as several ensembles of whole member chunks.
TILT_BUDGET_BYTES = 512 << 20


@dataclass
class BaseMotion:
    """
    The sampled base motion every member of a campaign shares.

    ``t`` (N,) s, ``velocity`` (N, 3) m/s ENU, ``acceleration`` (N, 3) m/s² or None (then
    estimated, as in :func:`gyro_platform.simulate`), ``position`` (N, 2) fixes in degrees
    (rows of NaN: no fix) or None; ``source``: what it came from (a scenario and its options,
    or a bag and its topics), recorded in the campaign's metadata.
    """

    t: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray | None = None
    position: np.ndarray | None = None
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t, self.velocity, self.acceleration, self.position = sample_arrays(
            self.t, self.velocity, self.acceleration, self.position)
        if self.t.shape[0] < 2:
            raise ValueError('a campaign needs at least two samples of base motion')

    def fingerprint(self) -> str:
        """Return the SHA-256 (hex) of the sample arrays: equal motions, equal fingerprints."""
        digest = hashlib.sha256()
        for name in ('t', 'velocity', 'acceleration', 'position'):
            arr = getattr(self, name)
            digest.update(name.encode())
            if arr is not None:
                digest.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
        return digest.hexdigest()


@dataclass
class Members:
    """
    The members of a campaign, member i on row i.

    ``initial_error``, ``initial_error_rate``: (M, 3) rad, rad/s, or None (the parameters'
    value for all); ``overrides``: numeric core parameter name -> (M,) values, any of them
    (e.g. ``equatorial_inertia`` for a sweep, or a ``noise_seed`` column): they go to
    :func:`simulate_ensemble` as its ``overrides`` unchanged.
    """

    initial_error: np.ndarray | None = None
    initial_error_rate: np.ndarray | None = None
    overrides: dict = field(default_factory=dict)

    def __post_init__(self):
        sizes = {}
        for name in ('initial_error', 'initial_error_rate'):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=np.float64)
                if arr.ndim != 2 or arr.shape[1] != 3:
                    raise ValueError(f'{name} must be (M, 3), got {arr.shape}')
                setattr(self, name, arr)
                sizes[name] = arr.shape[0]
        columns = {}
        for name, value in self.overrides.items():
            arr = np.array(value).reshape(-1)
            if arr.dtype.kind not in 'biuf':
                raise ValueError(f'override {name!r}: per-member values must be numbers, got '
                                 f'{arr.dtype}')
            columns[str(name)] = arr
            sizes[name] = arr.shape[0]
        self.overrides = columns
        if not sizes:
            raise ValueError('a campaign needs per-member values: initial_error, '
                             'initial_error_rate or overrides')
        if len(set(sizes.values())) > 1:
            raise ValueError(f'per-member arrays differ in length: {sizes}')
        self.count = next(iter(sizes.values()))
        if self.count < 1:
            raise ValueError('a campaign needs at least one member')

    def __len__(self) -> int:
        return self.count

    def rows(self, start: int, stop: int) -> Members:
        """Return members start .. stop-1 (their global indices are start .. stop-1)."""
        return Members(
            None if self.initial_error is None else self.initial_error[start:stop],
            None if self.initial_error_rate is None else self.initial_error_rate[start:stop],
            {name: col[start:stop] for name, col in self.overrides.items()})

    def ensemble_arguments(self) -> dict:
        """Keyword arguments of :func:`simulate_ensemble` for these members."""
        return {'initial_error': self.initial_error,
                'initial_error_rate': self.initial_error_rate,
                'overrides': dict(self.overrides) or None}

    def columns(self) -> dict[str, np.ndarray]:
        """Return every per-member array by name (``initial_error`` (M, 3), ...), for files."""
        out = {name: getattr(self, name) for name in ('initial_error', 'initial_error_rate')
               if getattr(self, name) is not None}
        out.update({f'override.{name}': col for name, col in self.overrides.items()})
        return out

    @classmethod
    def from_columns(cls, columns: dict) -> Members:
        """Inverse of :meth:`columns`."""
        return cls(columns.get('initial_error'), columns.get('initial_error_rate'),
                   {name.split('.', 1)[1]: col for name, col in columns.items()
                    if name.startswith('override.')})

    def fingerprint(self) -> str:
        """Return the SHA-256 (hex) of every per-member array, with names and dtypes."""
        digest = hashlib.sha256()
        for name, col in sorted(self.columns().items()):
            digest.update(f'{name}:{col.dtype.str}:{col.shape}'.encode())
            digest.update(np.ascontiguousarray(col).tobytes())
        return digest.hexdigest()


def batch_bounds(count: int, batch_size: int) -> list[tuple[int, int]]:
    """Return the (start, stop) member ranges of the batches of ``count`` members."""
    if batch_size < 1:
        raise ValueError(f'batch_size must be a positive integer, got {batch_size!r}')
    return [(a, min(a + batch_size, count)) for a in range(0, count, batch_size)]


def envelope_grid(samples: int, points: int) -> np.ndarray:
    """
    Return the sample indices of the envelope's decimated time grid.

    At most ``points`` indices, evenly spread from the first sample to the last, both
    included; they depend only on the sample count, so every batch uses the same grid.
    """
    if points < 2:
        raise ValueError(f'an envelope needs at least 2 time points, got {points!r}')
    return np.unique(np.round(np.linspace(0, samples - 1, min(points, samples))).astype(
        np.int64))


def tilt_bins(tilt: np.ndarray) -> np.ndarray:
    """Return the histogram bin of each tilt (rad): 0 below TILT_FLOOR, then log-spaced."""
    tilt = np.asarray(tilt, dtype=np.float64)
    with np.errstate(divide='ignore'):
        k = np.floor(np.log10(np.maximum(tilt, TILT_FLOOR * 0.5) / TILT_FLOOR)
                     * BINS_PER_DECADE).astype(np.int64) + 1
    return np.clip(k, 0, TILT_BINS - 1)


@dataclass
class Envelope:
    """
    The tilt of many members over a decimated time grid, in a form that merges.

    Per grid point j (sample ``sample_index[j]``, time ``t[j]`` s): ``count`` members,
    ``mean`` and ``m2`` (sum of squared deviations from the mean, rad²) of their tilt,
    ``minimum``, ``maximum`` (rad), and ``histogram`` (P, TILT_BINS) counts of the tilt in
    fixed bins (:func:`tilt_bins`).

    Merging (:meth:`merge`) is exact for count, minimum, maximum and the histogram (integer
    sums, comparisons): any split of the members into batches gives the same bits.  The mean
    and the standard deviation are merged with Chan's pairwise formulas in float64: equal to
    those of all members at once to rounding, a relative error below (members) x 2^-53
    (1.1e-11 for 100,000 members).  Percentiles come from the histogram
    (:meth:`percentile`): within :data:`PERCENTILE_ERROR` (1.16 %, half a bin, relative) of
    numpy's ``method='inverted_cdf'`` order statistic of all members' tilts, and within
    TILT_FLOOR (1e-10 rad) absolute where that statistic is below TILT_FLOOR.
    """

    sample_index: np.ndarray
    t: np.ndarray
    count: np.ndarray
    mean: np.ndarray
    m2: np.ndarray
    minimum: np.ndarray
    maximum: np.ndarray
    histogram: np.ndarray

    @classmethod
    def of_tilt(cls, tilt: np.ndarray, t: np.ndarray, sample_index: np.ndarray) -> Envelope:
        """Return the envelope of ``tilt`` (M, N) rad over the grid ``sample_index``."""
        x = np.asarray(tilt, dtype=np.float64)[:, sample_index]
        m = x.shape[0]
        mean = x.mean(axis=0)
        bins = tilt_bins(x)
        hist = np.zeros((x.shape[1], TILT_BINS), dtype=np.int64)
        np.add.at(hist, (np.broadcast_to(np.arange(x.shape[1]), x.shape), bins), 1)
        return cls(np.asarray(sample_index, dtype=np.int64), np.asarray(t)[sample_index],
                   np.full(x.shape[1], m, dtype=np.int64), mean,
                   ((x - mean) ** 2).sum(axis=0), x.min(axis=0), x.max(axis=0), hist)

    def merge(self, other: Envelope) -> Envelope:
        """Return the envelope of both sets of members (the grids must be equal)."""
        if not np.array_equal(self.sample_index, other.sample_index):
            raise ValueError('envelopes over different time grids do not merge')
        na, nb = self.count, other.count
        n = na + nb
        delta = other.mean - self.mean
        return Envelope(self.sample_index, self.t, n, self.mean + delta * (nb / n),
                        self.m2 + other.m2 + delta * delta * (na * nb / n),
                        np.minimum(self.minimum, other.minimum),
                        np.maximum(self.maximum, other.maximum),
                        self.histogram + other.histogram)

    @property
    def std(self) -> np.ndarray:
        """Return the population standard deviation of the tilt at each grid point, rad."""
        return np.sqrt(self.m2 / self.count)

    def percentile(self, q: float) -> np.ndarray:
        """
        Return the tilt at each grid point below which q % (0..100) of the members lie, rad.

        The order statistic of rank ceil(q/100 * count) (at least 1), read as the geometric
        centre of its bin and clipped to [minimum, maximum]; see the class for its error.
        """
        if not 0.0 <= q <= 100.0:
            raise ValueError(f'a percentile is in [0, 100], got {q!r}')
        rank = np.maximum(np.ceil(q / 100.0 * self.count), 1).astype(np.int64)
        cumulative = np.cumsum(self.histogram, axis=1)
        b = (cumulative < rank[:, None]).sum(axis=1)
        centre = TILT_FLOOR * 10.0 ** ((b - 0.5) / BINS_PER_DECADE)
        value = np.where(b == 0, self.minimum, centre)
        return np.clip(value, self.minimum, self.maximum)

    def arrays(self) -> dict[str, np.ndarray]:
        """Return the fields by name, for ``np.savez``."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}

    @classmethod
    def from_arrays(cls, arrays) -> Envelope:
        """Inverse of :meth:`arrays` (also takes an open ``.npz`` file)."""
        return cls(**{name: np.asarray(arrays[name]) for name in cls.__dataclass_fields__})


@dataclass
class BatchResult:
    """
    What one batch sends back: members ``start`` .. ``stop``-1.

    ``summary``: :data:`SUMMARY_FIELDS` name -> per-member array; ``envelope``: the batch's
    :class:`Envelope` or None; ``tilt``: (members, N) rad, only when asked for.
    """

    start: int
    stop: int
    summary: dict
    envelope: Envelope | None = None
    tilt: np.ndarray | None = None


def run_batch(params: dict | None, motion: BaseMotion, members: Members, start: int,
              grid: np.ndarray | None, keep_tilt: bool = False) -> BatchResult:
    """
    Run members ``start`` .. ``start + len(members) - 1`` of a campaign and reduce them.

    Parameters
    ----------
    params : dict
        Parameters shared by all members.
    motion : BaseMotion
        The campaign's base motion.
    members : Members
        This batch's rows of the campaign's members.
    start : int
        Global index of the batch's first member.
    grid : (P,) int array or None
        Sample indices of the envelope's time grid (:func:`envelope_grid`); None: no envelope
        (the ensemble then keeps no per-sample output at all).
    keep_tilt : bool
        Also return every member's tilt at every sample, (members, N) rad.

    Raises
    ------
    ParameterError, ValueError
        As :func:`simulate_ensemble`; messages name members by their global index.

    """
    count = len(members)
    n = motion.t.shape[0]
    keep = 'tilt' if (grid is not None or keep_tilt) else 'summary'
    # whole member chunks per ensemble, as many as the tilt budget allows
    per_call = count if keep == 'summary' else max(
        MEMBER_CHUNK, TILT_BUDGET_BYTES // (8 * n) // MEMBER_CHUNK * MEMBER_CHUNK)
    summary = {name: np.zeros((count,) + shape) for name, shape in SUMMARY_FIELDS}
    envelope = None
    tilt = np.zeros((count, n)) if keep_tilt else None
    for a in range(0, count, per_call):
        b = min(a + per_call, count)
        res = simulate_ensemble(params, motion.t, motion.velocity, motion.acceleration,
                                motion.position, keep=keep,
                                member_index=np.arange(start + a, start + b),
                                **members.rows(a, b).ensemble_arguments())
        for name, _ in SUMMARY_FIELDS:
            summary[name][a:b] = getattr(res, name)
        if grid is not None:
            part = Envelope.of_tilt(res.tilt, motion.t, grid)
            envelope = part if envelope is None else envelope.merge(part)
        if keep_tilt:
            tilt[a:b] = res.tilt
    return BatchResult(start, start + count, summary, envelope, tilt)


def check_members(params: dict | None, motion: BaseMotion, members: Members,
                  batch_size: int) -> None:
    """
    Raise for the first bad member before any batch runs.

    Every member goes through :func:`simulate_ensemble`'s own checks (its parameters, its
    system, its initial state on the first sample interval of the motion), a batch at a time
    with its global indices, so the error names the member as the campaign numbers it.
    """
    head = slice(0, 2)
    for a, b in batch_bounds(len(members), batch_size):
        simulate_ensemble(params, motion.t[head], motion.velocity[head],
                          None if motion.acceleration is None else motion.acceleration[head],
                          None if motion.position is None else motion.position[head],
                          keep='summary', member_index=np.arange(a, b),
                          **members.rows(a, b).ensemble_arguments())
