"""Batched certificates: many gains on one region at once (the tuner's kernel).

:func:`certify_many` gives, for N candidate gains, the same numbers as N calls
of :func:`mimopi.certify`, bit for bit. Each level computes them with its own
:class:`~mimopi._levels.BatchKernel` (the K-independent part of its
certificate on the region, built once); this module splits the gains into
chunks sized by a memory budget and runs the kernel on them, in process, on a
process pool or on a Dask cluster. A kernel that is not ``portable`` (the
default loop over ``certify``) runs in process. docs/performance.md explains
how the kernels stay equal to ``certify``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ._certify import resolve_region
from ._executor import check_executor, map_chunks
from ._executor import executor_name as _executor_name
from ._executor import n_workers as _n_workers
from ._gains import PIGains
from ._levels import ARRAY_FIELDS, BatchColumns, make_level
from ._validation import as_positive_int
from ._weights import Weights, as_weights, loop_gain_stack, weighted_plant
from .exceptions import InputError, InputTypeError

#: Bytes the arrays of one chunk may occupy (the chunk size is derived from it).
DEFAULT_MEMORY_BUDGET = 256 * 2**20

#: Upper bound on candidates per chunk (keeps progress and executors granular).
MAX_CHUNK = 4096

#: Live arrays per candidate and distinct sample, in units of one (q, q) float
#: matrix: A, A - A0, LAPACK complex eigenvalue output and workspace, SVD, A^T P + P A.
_WORK_FACTOR = 12


@dataclass(frozen=True, eq=False, kw_only=True)
class CertificateBatch(BatchColumns):
    """Certificates of N candidate gains on one region (from :func:`certify_many`).

    The level's :class:`BatchColumns` (every array has one entry per candidate,
    in the order of the input, read-only) with the gains and what ran them.

    Attributes
    ----------
    K : ndarray (N, m, n + p)
        The stacked gains ``[K_P, K_I]``.
    feasible : ndarray of bool
        The level's condition holds (same as ``Certificate.feasible``).
    gamma : ndarray
        Certified L2-gain bound; ``inf`` where not certified.
    L, S, M, R, alpha0, alpha_sup : ndarray
        As in :class:`mimopi.Certificate` (NaN where the certificate has NaN/None).
    I : ndarray
        The attractor index ``I_K`` (:func:`mimopi.attractor_index`); NaN where
        ``A_K(0)`` is not Hurwitz.
    closed_form_gamma : ndarray
        The level's gamma expression even where the condition fails (NaN where
        undefined). **Not** a bound unless ``feasible``.
    level, convention : str
    plant : str
    region : Box
    n_points : int
        Region samples the sup is taken over (as in the certificate; with the
        origin under the theorem convention).
    n_distinct : int
        Distinct matrices among them (what the kernel really evaluates; the
        origin counts as one).
    route : {"batched", "loop"}
        The level's kernel, or the default loop over ``certify``.
    chunk_size : int
        Candidates per kernel call.
    executor : str
        Where the chunks ran.
    weights : Weights or None
        The weights every gamma is measured with (as ``Certificate.weights``); None: unweighted.
    notes : tuple of str

    See Also
    --------
    certify_many : makes it.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> b = mp.certify_many(uav_guidance(), [K_STAR, K_STAR.perturbed(-1.0)], REGIONS["Omega1"])
    >>> b.feasible.tolist(), b.best(), b.gains(b.best()) == K_STAR.perturbed(-1.0)
    ([True, True], 1, True)
    >>> len(b.select(b.gamma < 10))
    1
    """

    K: np.ndarray
    level: str
    convention: str
    plant: str = ""
    region: object = None
    route: str = "batched"
    chunk_size: int = 0
    executor: str = "in-process"
    weights: Weights | None = None
    notes: tuple = field(default_factory=tuple)

    #: The per-candidate arrays (what :meth:`select` and a search's record of its candidates keep).
    columns = ("K",) + ARRAY_FIELDS

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "K", np.array(self.K, dtype=float))
        for name in ("K",) + ARRAY_FIELDS:
            getattr(self, name).setflags(write=False)

    def __len__(self):
        return self.K.shape[0]

    @property
    def n_feasible(self):
        """Number of certified candidates."""
        return int(self.feasible.sum())

    def gains(self, i, n=None):
        """Candidate ``i`` as :class:`PIGains`.

        Parameters
        ----------
        i : int
            Index of the candidate (negative counts from the end).
        n : int, optional
            Columns of ``K_P``; default the region's dimension.

        Returns
        -------
        PIGains

        Raises
        ------
        InputError
            ``i`` is not a candidate index.
        """
        n = self.region.n if n is None else n
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not -len(self) <= i < len(self):
            raise InputError(f"i: expected a candidate index in 0..{len(self) - 1}, got {i!r}")
        return PIGains.from_stacked(self.K[int(i)], n)

    def best(self, objective="gamma"):
        """Index of the best certified candidate.

        Parameters
        ----------
        objective : {"gamma", "R", "I"}
            Smallest ``gamma``, largest robust rate ``R_K`` or smallest attractor index ``I_K`` among the
            certified candidates (the first of equals).

        Returns
        -------
        int or None
            None if no candidate is certified.

        Raises
        ------
        InputError
            An unknown ``objective``.
        """
        if not self.feasible.any():
            return None
        if objective == "gamma":
            score = np.where(self.feasible, self.gamma, np.inf)
        elif objective == "R":
            score = np.where(self.feasible, -self.R, np.inf)
        elif objective == "I":
            score = np.where(self.feasible, self.I, np.inf)
        else:
            raise InputError(f"objective: must be 'gamma', 'R' or 'I'; got {objective!r}")
        return int(np.argmin(score))

    def select(self, index):
        """The batch of some of the candidates, in the order ``index`` gives.

        Parameters
        ----------
        index : array_like of bool (N,) or of int
            A mask over the candidates or their indices.

        Returns
        -------
        CertificateBatch
            The same level, region and metadata.
        """
        idx = np.asarray(index)
        return replace(self, **{name: getattr(self, name)[idx] for name in self.columns})

    def to_dict(self):
        """The batch as a JSON-ready dict: one list per column (inf and NaN as None), then the metadata.

        Returns
        -------
        dict
        """
        from ._io import to_jsonable

        d = {name: to_jsonable(getattr(self, name)) for name in ("K",) + ARRAY_FIELDS}
        d.update(
            level=self.level,
            convention=self.convention,
            plant=self.plant,
            region=None if self.region is None else self.region.to_dict(),
            n_points=self.n_points,
            n_distinct=self.n_distinct,
            route=self.route,
            chunk_size=self.chunk_size,
            executor=self.executor,
            weights=None if self.weights is None else self.weights.to_dict(),
            notes=list(self.notes),
        )
        return d

    def summary(self):
        """One line: candidates, how many are certified, the best gamma and how the batch ran.

        Returns
        -------
        str

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> print(mp.certify_many(uav_guidance(), [K_STAR], REGIONS["Omega1"]).summary())
        1 candidates, 1 certified at level paper (theorem); best gamma 10.5556 (candidate 0); ...
        """
        i = self.best()
        best = "none certified" if i is None else f"{self.gamma[i]:.6g} (candidate {i})"
        weighted = "" if self.weights is None else " (weighted)"
        return (
            f"{len(self)} candidates, {self.n_feasible} certified at level {self.level} ({self.convention}); "
            f"best gamma{weighted} {best}; {self.n_points} samples ({self.n_distinct} distinct), route {self.route}"
        )

    def __repr__(self):
        return f"CertificateBatch({self.summary()})"


# ------------------------------------------------------------------ inputs
def as_gain_stack(gains, plant, name="gains"):
    """Stacked gains (N, m, n + p) from an array, a PIGains or a sequence of PIGains."""
    q = plant.n + plant.p
    if isinstance(gains, PIGains):
        gains = [gains]
    if isinstance(gains, (list, tuple)) and gains and all(isinstance(g, PIGains) for g in gains):
        return np.stack([g.check_fits(plant, f"{name}[{i}]").K for i, g in enumerate(gains)])
    if isinstance(gains, (str, bytes)):
        raise InputTypeError(f"{name}: expected an array (N, {plant.m}, {q}) or a list of PIGains, got a string")
    try:
        K = np.asarray(gains, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}: expected an array (N, {plant.m}, {q}) or a list of PIGains") from None
    if K.ndim == 2:
        K = K[None]
    if plant.outputs is not None and K.ndim == 3 and K.shape[1:] == (plant.m, plant.r + plant.p):
        K = np.concatenate([K[:, :, : plant.r] @ plant.outputs, K[:, :, plant.r :]], axis=2)  # [K_P C_y, K_I]
    if K.ndim != 3 or K.shape[1:] != (plant.m, q):
        raise InputError(f"{name}: expected shape (N, {plant.m}, {q}) of stacked [K_P, K_I], got {np.shape(gains)}")
    if K.shape[0] == 0:
        raise InputError(f"{name}: no candidates (N = 0)")
    if not np.isfinite(K).all():
        i = int(np.nonzero(~np.isfinite(K).reshape(K.shape[0], -1).all(axis=1))[0][0])
        raise InputError(f"{name}: candidate {i} contains NaN or inf")
    return K


def chunk_size_for(n_distinct, q, memory_budget=DEFAULT_MEMORY_BUDGET, n_vertices=0, l=0):
    """Candidates per chunk so that a chunk's arrays fit ``memory_budget`` bytes.

    A candidate holds either its ``n_distinct`` sample matrices (q, q) or, in the
    sound levels' second phase, its ``n_vertices`` vertex matrices with their
    storage-check blocks (q + l, q + l); the two phases do not overlap.
    """
    units = max(max(1, n_distinct) * q * q, n_vertices * (q + l) ** 2)
    per_candidate = units * 8 * _WORK_FACTOR
    return int(min(MAX_CHUNK, max(1, memory_budget // per_candidate)))


def _run_chunk(kernel, K):
    """Worker entry point (module level, so process pools and Dask can pickle it)."""
    return kernel(np.asarray(K, dtype=float))


def _map_chunks(kernel, chunks, executor, max_workers, bar):
    """Yield the kernel's columns for each chunk, in order."""
    for c, out in zip(chunks, map_chunks(_run_chunk, kernel, chunks, executor, max_workers)):
        bar.update(c.shape[0])
        yield out


# --------------------------------------------------------------------- API
class BatchCertifier:
    """Certify many gains on one region, keeping what does not depend on K between calls.

    ``BatchCertifier(plant, region, level).certify(gains)`` is
    :func:`certify_many`: a tuner that evaluates thousands of small batches
    builds one certifier and pays the region set-up (the level's
    :class:`~mimopi._levels.BatchKernel`: Jacobian bounds, samples, their
    distinct set) once.

    Parameters
    ----------
    plant : Plant
        The controlled plant.
    region : Box, optional
        Default the plant's ``default_region``.
    level : str or CertificateLevel
        As in :func:`certify`.
    convention : {"theorem", "paper-code"}
    chunk_size : int, optional
        Candidates per kernel call (as in :func:`certify_many`).
    executor : None, "process", concurrent.futures.Executor or dask.distributed.Client
        Where the chunks run (as in :func:`certify_many`).
    max_workers : int, optional
        Size of the temporary pool for ``executor="process"``.
    memory_budget : int
        Bytes a chunk's arrays may occupy.
    weights : Weights, optional
        As in :func:`certify`: every candidate's gamma bounds the weighted gain (the kernel runs on the
        same loop in the weighted coordinates, the gains given are the physical ones).
    **options
        Passed to the level.

    Attributes
    ----------
    kernel : BatchKernel
        The level's kernel on the region.
    batched : bool
        The kernel is portable (vectorised over gains, arrays only); False for
        the default loop over ``certify``, which runs in process.
    level_name, convention : str

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> certifier = mp.BatchCertifier(uav_guidance(), REGIONS["Omega1"], level="lyapunov")
    >>> batch = certifier.certify([K_STAR, K_STAR.perturbed(-1.0)])
    >>> certifier.batched, batch.n_feasible
    (True, 2)
    """

    def __init__(
        self,
        plant,
        region=None,
        level="paper",
        convention="theorem",
        *,
        chunk_size=None,
        executor=None,
        max_workers=None,
        memory_budget=DEFAULT_MEMORY_BUDGET,
        weights=None,
        **options,
    ):
        from ._plant import Plant

        if not isinstance(plant, Plant):
            raise InputTypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
        self.plant = plant
        self.region = resolve_region(plant, region)
        self.level = make_level(level, convention, **options)
        self.chunk_size = None if chunk_size is None else as_positive_int(chunk_size, "chunk_size")
        self.memory_budget = as_positive_int(memory_budget, "memory_budget")
        self.max_workers = None if max_workers is None else as_positive_int(max_workers, "max_workers")
        self.executor = check_executor(executor)
        self.level_name = getattr(self.level, "name", type(self.level).__name__)
        self.convention = getattr(self.level, "convention", convention)
        self.weights = as_weights(weights, plant)
        # where the certificates are made: the loop in the weighted coordinates (certify does the same)
        self.loop, self.loop_region = (
            (plant, self.region) if self.weights is None else weighted_plant(self.weights, plant, self.region)
        )
        self.kernel = self.level.batch_kernel(self.loop, self.loop_region)
        self.batched = bool(self.kernel.portable)

    def __repr__(self):
        route = "batched" if self.batched else "loop"
        return (
            f"BatchCertifier(plant={self.plant.name!r}, region={self.region!r}, level={self.level_name!r}, "
            f"convention={self.convention!r}, route={route!r}, executor={_executor_name(self.executor)!r})"
        )

    def _chunk_size(self, N):
        if not self.batched:
            return 1  # in process, one certify per call: progress per candidate
        if self.chunk_size is not None:
            return self.chunk_size
        size = chunk_size_for(
            self.kernel.n_distinct, self.plant.q, self.memory_budget, n_vertices=self.kernel.n_vertices, l=self.plant.l
        )
        if self.executor is not None and self.executor != "in-process":
            # Enough chunks to keep every worker busy.
            size = min(size, max(1, math.ceil(N / _n_workers(self.executor, self.max_workers))))
        return size

    def certify(self, gains, progress=False):
        """A :class:`CertificateBatch` for ``gains`` (N, m, n + p), a PIGains or a list of PIGains.

        Parameters
        ----------
        gains : array (N, m, n + p), PIGains or sequence of PIGains
        progress : bool or None
            Progress bar on stderr (None: only when stderr is a terminal).

        Returns
        -------
        CertificateBatch
        """
        from ._progress import progress_bar

        K = as_gain_stack(gains, self.plant)
        N = K.shape[0]
        size = self._chunk_size(N)
        executor = self.executor if self.batched else None
        K_loop = loop_gain_stack(self.weights, K, self.plant.n)
        chunks = [K_loop[i : i + size] for i in range(0, N, size)]
        bar = progress_bar(N, f"certify_many ({self.level_name})", progress)
        try:
            cols = BatchColumns.concat(list(_map_chunks(self.kernel, chunks, executor, self.max_workers, bar)))
        finally:
            bar.close()
        if not self.batched:
            notes = (f"level {self.level_name!r}: one certify per candidate, in process (it has no batched kernel)",)
        elif cols.n_distinct < cols.n_points:
            notes = (
                f"{cols.n_points} region samples hold {cols.n_distinct} distinct Jacobians; the sup is taken over "
                "those",
            )
        else:
            notes = ()
        return CertificateBatch(
            K=K,
            level=self.level_name,
            convention=self.convention,
            plant=self.plant.name,
            region=self.region,
            n_points=cols.n_points,
            n_distinct=cols.n_distinct,
            route="batched" if self.batched else "loop",
            chunk_size=size,
            executor=_executor_name(executor),
            weights=self.weights,
            notes=notes,
            **{name: getattr(cols, name) for name in ARRAY_FIELDS},
        )

    __call__ = certify


def certify_many(
    plant,
    gains,
    region=None,
    level="paper",
    convention="theorem",
    *,
    chunk_size=None,
    executor=None,
    max_workers=None,
    memory_budget=DEFAULT_MEMORY_BUDGET,
    progress=False,
    weights=None,
    **options,
):
    """Certify N candidate gains on one region at once.

    Parameters
    ----------
    plant : Plant
        The controlled plant.
    gains : array (N, m, n + p), PIGains, or sequence of PIGains
        Stacked ``[K_P, K_I]`` per candidate.
    region : Box, optional
        Default the plant's ``default_region``.
    level : str or CertificateLevel
        Each level computes the batch with its own kernel
        (:meth:`CertificateLevel.batch_kernel`): "paper" (both conventions) and
        "lyapunov" are vectorised over the candidates, on any region; the
        others ("lmi", levels without a kernel) loop over their ``certify`` in
        process (noted in the result).
    convention : {"theorem", "paper-code"}
        As in :func:`mimopi.certify`.
    chunk_size : int, optional
        Candidates per kernel call; default from ``memory_budget`` (and, with
        an executor, small enough that every worker gets a chunk).
    executor : None, "process", concurrent.futures.Executor or dask.distributed.Client
        Where the chunks run: in process (default); a temporary process pool
        of ``max_workers`` (for repeated calls pass your own
        ``ProcessPoolExecutor``, it is reused); or any object with ``submit``
        (a Dask client's matrices are scattered to the workers once).
    max_workers : int, optional
        Size of the temporary pool for ``executor="process"``.
    memory_budget : int
        Bytes a chunk's arrays may occupy.
    progress : bool or None
        Progress bar on stderr (None: only when stderr is a terminal).
    weights : Weights, optional
        The same weights for every candidate, as in :func:`mimopi.certify` (gamma bounds the gain from
        ``W_w dw/dt`` to ``diag(I, W_z) s``); the batch records them.
    **options
        Passed to the level (e.g. ``m_method``).

    Returns
    -------
    CertificateBatch
        Arrays equal to what :func:`mimopi.certify` gives per candidate (with the same ``weights``).

    See Also
    --------
    BatchCertifier : the same, keeping the region set-up between calls.

    Examples
    --------
    >>> import mimopi as mp
    >>> import numpy as np
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> K = K_STAR.K[None] * np.linspace(0.5, 1.5, 5)[:, None, None]
    >>> b = mp.certify_many(uav_guidance(), K, REGIONS["Omega1"])
    >>> b.route, b.n_points, b.n_distinct, np.round(b.gamma, 2).tolist()
    ('batched', 801, 21, [inf, inf, 10.56, 9.14, 9.3])
    """
    certifier = BatchCertifier(
        plant,
        region,
        level,
        convention,
        chunk_size=chunk_size,
        executor=executor,
        max_workers=max_workers,
        memory_budget=memory_budget,
        weights=weights,
        **options,
    )
    return certifier.certify(gains, progress=progress)


__all__ = [
    "certify_many",
    "BatchCertifier",
    "CertificateBatch",
    "as_gain_stack",
    "chunk_size_for",
    "DEFAULT_MEMORY_BUDGET",
]
