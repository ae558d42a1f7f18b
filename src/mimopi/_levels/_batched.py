"""What the levels' batched kernels share: the origin of a chunk of gains, the eigen-type split, the sound kernel.

Every kernel equals its level's ``certify`` per gain bit for bit: the same
floating-point operations on the same matrices, stacked (docs/performance.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._bounds import PolytopeGroup
from .._closedloop import compose, origin_jacobians
from .._linalg import get_kernels, solve_lyapunov, spectral_abscissa, spectral_norm, transient_constant
from .._sdp import verified_gamma_many
from ._kernel import BatchColumns, BatchKernel


def by_eigen_type(fn, A, *args, real=None):
    """``fn(A, *args)`` applied separately to the matrices whose eigenvalues are all real and to the others.

    ``numpy.linalg.eig`` returns real eigenvectors for a stack only when every
    matrix of the stack has real eigenvalues; real and complex eigenvectors then
    go through different LAPACK routines (dgesdd / zgesdd, ...), which differ in
    the last bits. Splitting the stack gives each matrix the route it takes
    alone, so a batch equals one ``certify`` per gain bit for bit. ``real``: the
    mask of matrices with real eigenvalues, when the caller has it.
    """
    if real is None:
        real = np.all(np.linalg.eigvals(A).imag == 0, axis=-1)
    if real.all() or not real.any():
        return fn(A, *args)
    parts = [(mask, fn(A[mask], *args)) for mask in (real, ~real)]
    single = not isinstance(parts[0][1], tuple)
    outs = []
    for k in range(1 if single else len(parts[0][1])):
        first = parts[0][1] if single else parts[0][1][k]
        merged = np.empty(
            A.shape[:1] + np.shape(first)[1:],
            dtype=np.result_type(*(np.asarray(p if single else p[k]).dtype for _, p in parts)),
        )
        for mask, p in parts:
            merged[mask] = p if single else p[k]
        outs.append(merged)
    return outs[0] if single else tuple(outs)


def transient_constants(A0, method, real=None):
    """``M_K`` (float array) and the method used for each matrix of a stack, as :func:`transient_constant` gives them one by one."""
    M, methods = by_eigen_type(transient_constant, A0, method, real=real)
    return np.asarray(M, dtype=float), methods


@dataclass(frozen=True, eq=False)
class Origin:
    """``A_K(0)`` of a chunk of gains and what every level derives from it.

    ``P_tilde`` solves ``A_K(0)^T P + P A_K(0) + I = 0`` (the identity where
    ``A_K(0)`` is not Hurwitz), ``lmax`` is its largest eigenvalue, ``R`` and
    ``I`` are :func:`mimopi.robust_rate` and :func:`mimopi.attractor_index` (NaN
    where not Hurwitz) and ``real`` marks the ``A_K(0)`` with real eigenvalues.
    """

    A0: np.ndarray
    alpha0: np.ndarray
    hurwitz: np.ndarray
    P_tilde: np.ndarray
    lmax: np.ndarray
    real: np.ndarray
    R: np.ndarray
    I: np.ndarray  # noqa: E741 - the paper's symbol I_K


@dataclass(frozen=True, eq=False)
class OriginJacobians:
    """``J_e``, ``J_u`` at ``e = 0``, ``u = u_ref`` and ``C``: the K-independent part of ``A_K(0)`` (picklable)."""

    Je: np.ndarray
    Ju: np.ndarray
    C: np.ndarray

    @classmethod
    def of(cls, plant):
        Je, Ju = origin_jacobians(plant)
        return cls(Je, Ju, np.array(plant.integral_outputs, dtype=float))

    def matrices(self, K):
        """``A_K(0)`` for gains ``K`` (NK, m, q): (NK, q, q)."""
        return compose(self.Je, self.Ju, self.C, K)[:, 0]

    def at(self, K):
        """The :class:`Origin` of gains ``K`` (NK, m, q)."""
        A0 = self.matrices(K)
        q = A0.shape[-1]
        lam0 = np.linalg.eigvals(A0)
        real = np.all(lam0.imag == 0, axis=-1)
        # spectral_abscissa's LAPACK route is this very eigvals call; the compiled kernel, when chosen, computes its own.
        alpha0 = lam0.real.max(axis=-1) if get_kernels() == "numpy" else spectral_abscissa(A0, dedup=False)
        hurwitz = alpha0 < 0
        P_tilde = np.where(hurwitz[:, None, None], by_eigen_type(solve_lyapunov, A0, real=real), np.eye(q))
        lam = np.linalg.eigvalsh(P_tilde)
        lmin, lmax = lam[:, 0], lam[:, -1]
        smin = np.linalg.svd(A0, compute_uv=False)[:, -1]
        with np.errstate(divide="ignore", invalid="ignore"):
            R = 1.0 / lmax
            I = (lmax / lmin) / (R * smin)  # noqa: E741
        nan = np.full(alpha0.shape, np.nan)
        return Origin(
            A0=A0,
            alpha0=alpha0,
            hurwitz=hurwitz,
            P_tilde=P_tilde,
            lmax=lmax,
            real=real,
            R=np.where(hurwitz, R, nan),
            I=np.where(hurwitz, I, nan),
        )


@dataclass(frozen=True, eq=False)
class GroupCondition:
    """A sound level's condition for a group of gains: ``L`` (and ``S``), the closed-form gamma and storage.

    ``holds``: the condition before the storage check (``L < 0`` or ``mu > 0``);
    ``P`` (k, q, q) is the storage whose closed-form gamma is ``closed``.
    """

    L: np.ndarray
    S: np.ndarray
    closed: np.ndarray
    P: np.ndarray
    holds: np.ndarray


@dataclass(frozen=True, eq=False)
class SoundKernel(BatchKernel):
    """The batched part every sound level shares: ``sup alpha``, the polytopes, the storage check.

    Per chunk: the :class:`Origin`, ``sup alpha`` over the distinct samples
    ``(Je, Ju)`` of the bounding grid and the origin, the polytope of each gain
    (``polytope`` is the prepared :class:`~mimopi.BoxPolytope` or another
    :class:`PolytopeMethod`'s; None: the samples and the origin are the
    vertices, the paper's sampled sup), the level's condition per group of gains
    (:meth:`condition`) and the storage ``(P, gamma)`` checked on the polytope
    (:func:`mimopi._sdp.verified_gamma_many`, equal to ``verified_gamma`` per gain).
    ``failed``: the bounds failed their check, nothing is certified.
    """

    origin: OriginJacobians
    G: np.ndarray
    Je: np.ndarray
    Ju: np.ndarray
    C: np.ndarray
    polytope: object
    failed: bool
    n_points: int
    n_distinct: int
    n_vertices: int

    def transient(self, o):
        """``(M, ok)``: the transient constants of the chunk (NaN if the level uses none) and where the condition is defined."""
        return np.full(o.alpha0.shape, np.nan), o.hurwitz

    def condition(self, o, M, group, alpha_sup, PG_norm):  # pragma: no cover - interface
        """The level's :class:`GroupCondition` for the gains ``group.index``."""
        raise NotImplementedError

    def __call__(self, K):
        K = np.asarray(K, dtype=float)
        o = self.origin.at(K)
        NK = K.shape[0]
        # sup alpha on the samples of the bounding grid and the origin (certify's A_grid).
        A = compose(self.Je, self.Ju, self.C, K)
        alpha_sup = np.maximum(spectral_abscissa(A, dedup=False).max(axis=1), o.alpha0)
        if self.polytope is None:
            groups = [PolytopeGroup(np.arange(NK), np.concatenate([A, o.A0[:, None]], axis=1), np.zeros(NK))]
        else:
            del A  # the vertex phase below does not need the samples (chunk memory: see chunk_size_for)
            groups = self.polytope.groups(K)
        PG_norm = spectral_norm(o.P_tilde @ self.G, dedup=False)
        M, ok = self.transient(o)
        nan = np.full(NK, np.nan)
        L, S, closed, feasible = nan.copy(), nan.copy(), nan.copy(), np.zeros(NK, dtype=bool)
        gamma = np.full(NK, np.inf)
        for g in groups:
            idx = g.index
            cond = self.condition(o, M, g, alpha_sup[idx], PG_norm[idx])
            L[idx], S[idx], closed[idx] = cond.L, cond.S, cond.closed
            feasible[idx] = cond.holds & ok[idx] & (not self.failed)
            # The storage (P, gamma) checked directly on the polytope (certify's verified_gamma), batched.
            pos = np.nonzero(feasible[idx])[0]
            if pos.size:
                sel = idx[pos]
                g_ok = verified_gamma_many(
                    cond.P[pos],
                    closed[sel],
                    g.vertices[pos],
                    self.G,
                    g.residual[pos],
                    residual_matrix=None if g.residual_matrix is None else g.residual_matrix[pos],
                )
                passed = np.isfinite(g_ok)
                gamma[sel[passed]] = g_ok[passed]
                feasible[sel[~passed]] = False
        return BatchColumns(
            feasible=feasible,
            gamma=np.where(feasible, gamma, np.inf),
            L=np.where(ok, L, nan),
            S=np.where(ok, S, nan),
            M=M,
            R=o.R,
            I=o.I,
            alpha0=o.alpha0,
            alpha_sup=alpha_sup,
            closed_form_gamma=np.where(ok & np.isfinite(closed) & (closed > 0), closed, np.nan),
            n_points=self.n_points,
            n_distinct=self.n_distinct,
        )
