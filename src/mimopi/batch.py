"""Batched certificates: many gains on one region at once (the tuner's kernel).

:func:`certify_many` gives, for N candidate gains, the same numbers as N calls
of :func:`mimopi.certify` (same conventions, same kernels), without a Python
loop per candidate or per region sample:

- what does not depend on K is computed once: ``D1, D2`` over the region
  samples (:func:`mimopi.closedloop.velocity_form`), reduced to the distinct
  matrices (the UAV's Jacobians depend on ``e_gamma`` only, so a 40 x 20 grid
  holds 20 distinct ``(D1, D2)``; the sup over duplicates is the same number);
- ``A = D1 + D2 K`` for a chunk of K (:func:`mimopi.closedloop.compose`, shape
  (NK, Nd, q, q)) and the batched eigenvalue, SVD and Lyapunov kernels of
  :mod:`mimopi.linalg`;
- the chunk size follows a memory budget, so memory is bounded for any N;
- chunks can be spread over a process pool or a Dask cluster. Workers receive
  only arrays (the K-independent matrices and a chunk of K), never the plant,
  so plants built from closures work with every executor.

Levels "paper" (both conventions) and "lyapunov" are batched on regions without
an input box (``u_box``). Any other level (e.g. one added with
:func:`mimopi.certify.register_level`), or a region with a ``u_box``, falls back
to a loop over :func:`mimopi.certify`, in process, and says so in ``notes``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ._validation import as_positive_int
from .certify import LyapunovLevel, PaperLevel, certify, make_level, resolve_region
from .closedloop import compose, disturbance_matrix, distinct_velocity_form, velocity_form
from .gains import PIGains
from .linalg import lambda_max_sym, lyapunov_paper_code, solve_lyapunov, spectral_abscissa, spectral_norm, transient_constant

#: Bytes the arrays of one chunk may occupy (the chunk size is derived from it).
DEFAULT_MEMORY_BUDGET = 256 * 2**20

#: Upper bound on candidates per chunk (keeps progress and executors granular).
MAX_CHUNK = 4096

#: Live arrays per candidate and distinct sample, in units of one (q, q) float
#: matrix: A, A - A0, LAPACK complex eigenvalue output and workspace, SVD, A^T P + P A.
_WORK_FACTOR = 12

#: The fields of a batch result, one entry per candidate.
ARRAY_FIELDS = ("feasible", "gamma", "L", "S", "M", "R", "I", "alpha0", "alpha_sup", "closed_form_gamma")


@dataclass(frozen=True, eq=False)
class CertificateBatch:
    """Certificates of N candidate gains on one region (from :func:`certify_many`).

    Every array has one entry per candidate, in the order of the input.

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
        Region samples the sup is taken over (as in the certificate).
    n_distinct : int
        Distinct ``(D1, D2)`` among them (what the kernel really evaluates).
    route : {"batched", "loop"}
    chunk_size : int
    executor : str
    notes : tuple of str
    """

    K: np.ndarray
    feasible: np.ndarray
    gamma: np.ndarray
    L: np.ndarray
    S: np.ndarray
    M: np.ndarray
    R: np.ndarray
    I: np.ndarray  # noqa: E741 - the paper's symbol I_K
    alpha0: np.ndarray
    alpha_sup: np.ndarray
    closed_form_gamma: np.ndarray
    level: str
    convention: str
    plant: str = ""
    region: object = None
    n_points: int = 0
    n_distinct: int = 0
    route: str = "batched"
    chunk_size: int = 0
    executor: str = "in-process"
    notes: tuple = field(default_factory=tuple)

    def __post_init__(self):
        for name in ("K",) + ARRAY_FIELDS:
            arr = np.array(getattr(self, name), dtype=bool if name == "feasible" else float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        bad = ~self.feasible & np.isfinite(self.gamma)
        if bad.any():
            raise ValueError("certificate batch: gamma must be inf where not feasible")

    def __len__(self):
        return self.K.shape[0]

    @property
    def n_feasible(self):
        return int(self.feasible.sum())

    def gains(self, i, n=None):
        """Candidate ``i`` as :class:`PIGains` (``n``: columns of K_P; default the region's dimension)."""
        n = self.region.n if n is None else n
        return PIGains.from_stacked(self.K[int(i)], n)

    def best(self, objective="gamma"):
        """Index of the best certified candidate, or None if none is certified.

        ``objective``: "gamma" (smallest), "R" (largest R_K) or "I" (smallest I_K).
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
            raise ValueError(f"objective: must be 'gamma', 'R' or 'I'; got {objective!r}")
        return int(np.argmin(score))

    def select(self, index):
        """A batch with the candidates ``index`` (a boolean mask or integer indices)."""
        idx = np.asarray(index)
        kw = {name: getattr(self, name)[idx] for name in ("K",) + ARRAY_FIELDS}
        return CertificateBatch(
            level=self.level, convention=self.convention, plant=self.plant, region=self.region,
            n_points=self.n_points, n_distinct=self.n_distinct, route=self.route, chunk_size=self.chunk_size,
            executor=self.executor, notes=self.notes, **kw,
        )

    def to_dict(self):
        from ._io import to_jsonable

        d = {name: to_jsonable(getattr(self, name)) for name in ("K",) + ARRAY_FIELDS}
        d.update(
            level=self.level, convention=self.convention, plant=self.plant,
            region=None if self.region is None else self.region.to_dict(),
            n_points=self.n_points, n_distinct=self.n_distinct, route=self.route,
            chunk_size=self.chunk_size, executor=self.executor, notes=list(self.notes),
        )
        return d

    def summary(self):
        i = self.best()
        best = "none certified" if i is None else f"{self.gamma[i]:.6g} (candidate {i})"
        return (
            f"{len(self)} candidates, {self.n_feasible} certified at level {self.level} ({self.convention}); "
            f"best gamma {best}; {self.n_points} samples ({self.n_distinct} distinct), route {self.route}"
        )

    def __repr__(self):
        return f"CertificateBatch({self.summary()})"


# ----------------------------------------------------------------- kernels
@dataclass(frozen=True, eq=False)
class _Static:
    """What does not depend on K; picklable (arrays and strings only)."""

    kind: str
    D1: np.ndarray
    D2: np.ndarray
    D10: np.ndarray
    D20: np.ndarray
    G: np.ndarray
    convention: str
    m_method: str


def _by_eigen_type(fn, A, *args):
    """``fn(A, *args)`` applied separately to the matrices whose eigenvalues are all real and to the others.

    ``numpy.linalg.eig`` returns real eigenvectors for a stack only when every
    matrix of the stack has real eigenvalues; real and complex eigenvectors then
    go through different LAPACK routines (dgesdd / zgesdd, ...), which differ in
    the last bits. Splitting the stack gives each matrix the route it takes
    alone, so the batch equals :func:`mimopi.certify` bit for bit.
    """
    real = np.all(np.linalg.eigvals(A).imag == 0, axis=-1)
    if real.all() or not real.any():
        return fn(A, *args)
    parts = [(mask, fn(A[mask], *args)) for mask in (real, ~real)]
    single = not isinstance(parts[0][1], tuple)
    outs = []
    for k in range(1 if single else len(parts[0][1])):
        first = parts[0][1] if single else parts[0][1][k]
        merged = np.empty(A.shape[:1] + np.shape(first)[1:], dtype=np.result_type(*(
            np.asarray(p if single else p[k]).dtype for _, p in parts)))
        for mask, p in parts:
            merged[mask] = p if single else p[k]
        outs.append(merged)
    return outs[0] if single else tuple(outs)


def _origin(static, K):
    """A_K(0), its abscissa, P~, R_K and I_K for a chunk of K."""
    A0 = compose(static.D10, static.D20, K)[:, 0]
    q = A0.shape[-1]
    alpha0 = spectral_abscissa(A0, dedup=False)
    hurwitz = alpha0 < 0
    P_tilde = _by_eigen_type(solve_lyapunov, A0)
    P_safe = np.where(hurwitz[:, None, None], P_tilde, np.eye(q))
    lam = np.linalg.eigvalsh(P_safe)
    lmin, lmax = lam[:, 0], lam[:, -1]
    smin = np.linalg.svd(A0, compute_uv=False)[:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        R = 1.0 / lmax
        I = (lmax / lmin) / (R * smin)  # noqa: E741
    nan = np.full(alpha0.shape, np.nan)
    return A0, alpha0, hurwitz, P_safe, np.where(hurwitz, R, nan), np.where(hurwitz, I, nan)


# The kernels below pass dedup=False for stacks that vary with K: their matrices are
# (almost surely) all distinct, the region's duplicates were removed once in _static_for.


def _paper_kernel(static, K):
    A0, alpha0, hurwitz, P_tilde, R, I = _origin(static, K)  # noqa: E741
    M, _ = _by_eigen_type(transient_constant, A0, static.m_method)
    M = np.asarray(M, dtype=float)
    finite_M = np.isfinite(M)
    A = compose(static.D1, static.D2, K)
    alpha = spectral_abscissa(A, dedup=False)
    # M**2 as Python floats, like certify: libm pow(x, 2) and numpy's x * x can differ in the last bit.
    M2 = np.array([m**2 if math.isfinite(m) else 0.0 for m in M.tolist()])
    with np.errstate(invalid="ignore", over="ignore"):
        excess = spectral_norm(A - A0[:, None], dedup=False) * M2[:, None]
    excess[~finite_M] = np.inf
    alpha_sup = alpha.max(axis=1)
    S = excess.max(axis=1)
    if static.convention == "paper-code":
        L = (alpha + excess).max(axis=1)
    else:
        L = alpha_sup + S
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        factor = np.where(L != 0, 1.0 - S / L, np.inf)
        if static.convention == "paper-code":
            P_code = _by_eigen_type(lyapunov_paper_code, A0)
            P_code = np.where(hurwitz[:, None, None], P_code, np.eye(A0.shape[-1]))
            closed = np.abs(2.0 * factor) * lambda_max_sym(P_code, dedup=False)
        else:
            closed = 2.0 * factor * spectral_norm(P_tilde @ static.G, dedup=False)
    ok = hurwitz & finite_M
    closed = np.where(ok & np.isfinite(closed), closed, np.nan)
    feasible = ok & (L < 0)
    nan = np.full(alpha0.shape, np.nan)
    return {
        "feasible": feasible,
        "gamma": np.where(feasible, closed, np.inf),
        "L": np.where(hurwitz, L, nan),
        "S": np.where(hurwitz, S, nan),
        "M": M,
        "R": R,
        "I": I,
        "alpha0": alpha0,
        "alpha_sup": np.where(hurwitz, alpha_sup, nan),
        "closed_form_gamma": closed,
    }


def _lyapunov_kernel(static, K):
    A0, alpha0, hurwitz, P_tilde, R, I = _origin(static, K)  # noqa: E741
    A = compose(static.D1, static.D2, K)
    P = P_tilde[:, None]
    lyap = np.swapaxes(A, -1, -2) @ P + P @ A
    mu = -lambda_max_sym(lyap, dedup=False).max(axis=1)
    alpha_sup = spectral_abscissa(A, dedup=False).max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        closed = 2.0 * spectral_norm(P_tilde @ static.G, dedup=False) / mu
    feasible = hurwitz & (mu > 0)
    nan = np.full(alpha0.shape, np.nan)
    closed = np.where(feasible, closed, nan)
    return {
        "feasible": feasible,
        "gamma": np.where(feasible, closed, np.inf),
        "L": np.where(hurwitz, -mu, nan),
        "S": nan,
        "M": nan,
        "R": R,
        "I": I,
        "alpha0": alpha0,
        "alpha_sup": np.where(hurwitz, alpha_sup, nan),
        "closed_form_gamma": closed,
    }


_KERNELS = {"paper": _paper_kernel, "lyapunov": _lyapunov_kernel}


def _run_chunk(static, K):
    """Worker entry point (module level, so process pools and Dask can pickle it)."""
    return _KERNELS[static.kind](static, np.asarray(K, dtype=float))


def _static_for(plant, region, level):
    """K-independent matrices for a batched level; None when the level has no batched kernel."""
    if region.u_box is not None:
        # The kernels take J_u at u_ref; how a level covers an input box is the level's business.
        return None, 0
    if type(level) is PaperLevel:
        kind, convention, m_method = "paper", level.convention, level.m_method
    elif type(level) is LyapunovLevel:
        kind, convention, m_method = "lyapunov", "theorem", ""
    else:
        return None, 0
    pts = region.grid()
    if convention == "theorem":
        # As certify: the origin is always a sample under the theorem convention.
        pts = np.vstack([pts, np.zeros((1, plant.n))])
    D1, D2, _ = distinct_velocity_form(*velocity_form(plant, pts))
    D10, D20 = velocity_form(plant, np.zeros((1, plant.n)))
    static = _Static(
        kind=kind, D1=D1, D2=D2, D10=D10, D20=D20, G=disturbance_matrix(plant),
        convention=convention, m_method=m_method,
    )
    return static, pts.shape[0]


# ------------------------------------------------------------------ inputs
def as_gain_stack(gains, plant, name="gains"):
    """Stacked gains (N, m, n + p) from an array, a PIGains or a sequence of PIGains."""
    q = plant.n + plant.p
    if isinstance(gains, PIGains):
        gains = [gains]
    if isinstance(gains, (list, tuple)) and gains and all(isinstance(g, PIGains) for g in gains):
        for i, g in enumerate(gains):
            g.check_fits(plant, f"{name}[{i}]")
        return np.stack([g.K for g in gains])
    if isinstance(gains, (str, bytes)):
        raise TypeError(f"{name}: expected an array (N, {plant.m}, {q}) or a list of PIGains, got a string")
    try:
        K = np.asarray(gains, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected an array (N, {plant.m}, {q}) or a list of PIGains") from None
    if K.ndim == 2:
        K = K[None]
    if K.ndim != 3 or K.shape[1:] != (plant.m, q):
        raise ValueError(f"{name}: expected shape (N, {plant.m}, {q}) of stacked [K_P, K_I], got {np.shape(gains)}")
    if K.shape[0] == 0:
        raise ValueError(f"{name}: no candidates (N = 0)")
    if not np.isfinite(K).all():
        i = int(np.nonzero(~np.isfinite(K).reshape(K.shape[0], -1).all(axis=1))[0][0])
        raise ValueError(f"{name}: candidate {i} contains NaN or inf")
    return K


def chunk_size_for(n_distinct, q, memory_budget=DEFAULT_MEMORY_BUDGET):
    """Candidates per chunk so that a chunk's arrays fit ``memory_budget`` bytes."""
    per_candidate = max(1, n_distinct) * q * q * 8 * _WORK_FACTOR
    return int(min(MAX_CHUNK, max(1, memory_budget // per_candidate)))


def _n_workers(executor, max_workers):
    if executor == "process":
        return max_workers or os.cpu_count() or 1
    nthreads = getattr(executor, "nthreads", None)  # dask.distributed.Client
    if callable(nthreads):
        try:
            return max(1, sum(nthreads().values()))
        except Exception:  # a client that cannot answer yet: one chunk per call is still correct
            return 1
    return getattr(executor, "_max_workers", 1) or 1


def _executor_name(executor):
    if executor is None or executor == "in-process":
        return "in-process"
    if executor == "process":
        return "process"
    return type(executor).__name__


def _map_chunks(static, chunks, executor, max_workers, bar):
    """Yield the kernel's result for each chunk, in order."""
    if executor is None or executor == "in-process":
        for c in chunks:
            out = _run_chunk(static, c)
            bar.update(c.shape[0])
            yield out
        return
    own = None
    if executor == "process":
        from concurrent.futures import ProcessPoolExecutor

        own = executor = ProcessPoolExecutor(max_workers=max_workers)
    futures = []
    try:
        payload = static
        if hasattr(executor, "scatter") and hasattr(executor, "gather"):  # dask: ship the matrices once
            payload = executor.scatter(static, broadcast=True)
        futures = [executor.submit(_run_chunk, payload, c) for c in chunks]
        for c, f in zip(chunks, futures):
            out = f.result()
            bar.update(c.shape[0])
            yield out
    finally:
        for f in futures:
            f.cancel()
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)


def _loop(plant, K, region, level, bar):
    """Fallback for levels without a batched kernel: one certify per candidate."""
    rows = {name: [] for name in ARRAY_FIELDS if name != "I"}
    n_points = 0
    for k in K:
        c = certify(plant, PIGains.from_stacked(k, plant.n), region, level=level)
        n_points = c.n_points
        rows["feasible"].append(c.feasible)
        rows["gamma"].append(c.gamma if c.feasible else np.inf)
        for name in ("L", "S", "M", "R", "alpha0", "alpha_sup"):
            rows[name].append(np.nan if getattr(c, name) is None else float(getattr(c, name)))
        rows["closed_form_gamma"].append(np.nan if c.closed_form_gamma is None else float(c.closed_form_gamma))
        bar.update(1)
    return {k: np.asarray(v) for k, v in rows.items()}, n_points


# --------------------------------------------------------------------- API
class BatchCertifier:
    """Certify many gains on one region, keeping what does not depend on K between calls.

    ``BatchCertifier(plant, region, level).certify(gains)`` is
    :func:`certify_many`; a tuner that evaluates thousands of small batches
    builds one certifier and pays the region set-up (Jacobians over the samples,
    their distinct set) once. Parameters as in :func:`certify_many`.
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
        **options,
    ):
        from .plant import Plant

        if not isinstance(plant, Plant):
            raise TypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
        self.plant = plant
        self.region = resolve_region(plant, region)
        self.level = make_level(level, convention, **options)
        self.chunk_size = None if chunk_size is None else as_positive_int(chunk_size, "chunk_size")
        self.memory_budget = as_positive_int(memory_budget, "memory_budget")
        self.max_workers = None if max_workers is None else as_positive_int(max_workers, "max_workers")
        if isinstance(executor, str) and executor not in ("process", "in-process"):
            raise ValueError(f"executor: must be None, 'process' or an executor object; got {executor!r}")
        if executor is not None and not isinstance(executor, str) and not hasattr(executor, "submit"):
            raise TypeError(
                "executor: expected None, 'process', a concurrent.futures.Executor or a dask.distributed.Client, "
                f"got {type(executor).__name__}"
            )
        self.executor = executor
        self.level_name = getattr(self.level, "name", type(self.level).__name__)
        self.convention = getattr(self.level, "convention", convention)
        self._static, self.n_points = _static_for(plant, self.region, self.level)
        self.batched = self._static is not None
        if self.batched:
            self.n_distinct = self._static.D1.shape[0]
        else:
            self._origin_static, _ = _static_for(plant, self.region.with_u_box(None), PaperLevel())
            self.n_distinct = 0

    def __repr__(self):
        route = "batched" if self.batched else "loop"
        return (
            f"BatchCertifier(plant={self.plant.name!r}, region={self.region!r}, level={self.level_name!r}, "
            f"convention={self.convention!r}, route={route!r}, executor={_executor_name(self.executor)!r})"
        )

    def _chunk_size(self, N):
        if self.chunk_size is not None:
            return self.chunk_size
        size = chunk_size_for(self.n_distinct, self.plant.q, self.memory_budget)
        if self.executor is not None and self.executor != "in-process":
            # Enough chunks to keep every worker busy.
            size = min(size, max(1, math.ceil(N / _n_workers(self.executor, self.max_workers))))
        return size

    def certify(self, gains, progress=False):
        """A :class:`CertificateBatch` for ``gains`` (N, m, n + p) or a list of PIGains."""
        from ._progress import progress_bar

        K = as_gain_stack(gains, self.plant)
        N = K.shape[0]
        common = dict(K=K, level=self.level_name, convention=self.convention, plant=self.plant.name, region=self.region)
        bar = progress_bar(N, f"certify_many ({self.level_name})", progress)
        try:
            if not self.batched:
                cols, n_points = _loop(self.plant, K, self.region, self.level, bar)
                # I_K does not depend on the level: the batched origin kernel gives it.
                cols["I"] = _origin(self._origin_static, K)[-1]
                why = "the region has a u_box" if self.region.u_box is not None else "it has no batched kernel"
                note = f"level {self.level_name!r}: one certify per candidate, in process ({why})"
                return CertificateBatch(
                    n_points=n_points, n_distinct=n_points, route="loop", chunk_size=1, executor="in-process",
                    notes=(note,), **common, **cols,
                )
            size = self._chunk_size(N)
            chunks = [K[i:i + size] for i in range(0, N, size)]
            parts = list(_map_chunks(self._static, chunks, self.executor, self.max_workers, bar))
        finally:
            bar.close()
        cols = {name: np.concatenate([p[name] for p in parts]) for name in ARRAY_FIELDS}
        notes = ()
        if self.n_distinct < self.n_points:
            notes = (f"{self.n_points} region samples hold {self.n_distinct} distinct (D1, D2); the sup is taken over those",)
        return CertificateBatch(
            n_points=self.n_points, n_distinct=self.n_distinct, route="batched", chunk_size=size,
            executor=_executor_name(self.executor), notes=notes, **common, **cols,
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
    **options,
):
    """Certify N candidate gains on one region at once.

    Parameters
    ----------
    plant : Plant
    gains : array (N, m, n + p), PIGains, or sequence of PIGains
        Stacked ``[K_P, K_I]`` per candidate.
    region : Box, optional
        Default the plant's ``default_region``.
    level : str or CertificateLevel
        "paper" and "lyapunov" are batched; other levels loop over
        :func:`mimopi.certify` (noted in the result).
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
    **options
        Passed to the level (e.g. ``m_method``).

    Returns
    -------
    CertificateBatch
        Arrays equal to what :func:`mimopi.certify` gives per candidate.

    See Also
    --------
    BatchCertifier : the same, keeping the region set-up between calls.
    """
    certifier = BatchCertifier(
        plant, region, level, convention, chunk_size=chunk_size, executor=executor, max_workers=max_workers,
        memory_budget=memory_budget, **options,
    )
    return certifier.certify(gains, progress=progress)


__all__ = ["certify_many", "BatchCertifier", "CertificateBatch", "as_gain_stack", "chunk_size_for", "DEFAULT_MEMORY_BUDGET"]
