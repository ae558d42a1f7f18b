"""The floating-point check of a storage ``(P, gamma)`` on the vertices of a polytope (docs/levels.md).

Every certificate's storage goes through it: :func:`verify_storage` (one
gamma), :func:`verified_gamma` (the least gamma of a ladder that passes) and
:func:`verified_gamma_many` (the same for a stack of candidates, bit for bit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class StorageCheck:
    """A posteriori check of ``(P, gamma)`` against the vertex inequalities.

    ``ok`` means: for every vertex, the largest eigenvalue of the (augmented)
    LMI matrix, computed in floating point, is below ``-tolerance`` where the
    tolerance bounds the rounding error of forming it and of the eigenvalue
    routine -- so the exact inequality holds.
    """

    ok: bool
    worst_eig: float
    tolerance: float
    p_min_eig: float
    detail: str = ""


# ------------------------------------------------------------------ checking
def perturbation_bound(P, residual=0.0, residual_matrix=None):
    """Upper bound ``w`` with ``dA^T P + P dA <= w I`` for every admissible ``dA``, batched.

    ``dA`` is any matrix with ``||dA||_2 <= residual`` and, when
    ``residual_matrix`` ``E`` is given, also ``|dA| <= E`` entry by entry (the
    polytope's rounding and absorbed entries: :attr:`mimopi.Polytope.residual_matrix`).
    Two sound bounds, the smaller is taken: Weyl's ``2 residual ||P||`` and
    ``lambda_max(|P| E + E^T |P|)`` (``x^T (dA^T P + P dA) x <= 2 |x|^T |P| E |x|``, a
    nonnegative quadratic form maximised by a nonnegative vector). The second does not
    grow with ``||P||`` where ``E`` is small, so it stays tight for badly scaled
    matrices (states and gains of very different magnitudes).

    Parameters
    ----------
    P : array (N, q, q) symmetric
    residual : array (N,) or float
    residual_matrix : array (N, q, q) or None

    Returns
    -------
    ndarray (N,)
    """
    P = np.asarray(P, dtype=float)
    normP = np.abs(np.linalg.eigvalsh(P)).max(axis=-1)
    w = 2.0 * np.broadcast_to(np.asarray(residual, dtype=float), normP.shape) * normP
    if residual_matrix is not None:
        w = np.minimum(w, _entrywise_bound(P, np.broadcast_to(np.asarray(residual_matrix, dtype=float), P.shape)))
    return w


def _entrywise_bound(P, E):
    """``lambda_max(|P| E + E^T |P|)`` rounded up (P, E stacks (N, q, q), E >= 0)."""
    q = P.shape[-1]
    S = np.abs(P) @ E
    S = S + np.swapaxes(S, -1, -2)
    lam = np.linalg.eigvalsh(S)[..., -1]
    # Rounding: |P| E has relative error <= q eps entrywise (all terms >= 0), eigvalsh <= c eps ||S||.
    return (np.maximum(lam, 0.0) + 8 * q * _EPS * np.linalg.norm(S, axis=(-2, -1))) * (1 + 4 * q * _EPS)


def _balancing(P):
    """Powers of two ``d`` with ``d_i^2 P_ii ~ 1`` (a diagonal congruence ``D P D`` with unit-scale diagonal).

    Scaling by powers of two is exact in floating point (barring under- or
    overflow, checked by the caller), so the check in the balanced coordinates
    is the same inequality, with rounding errors relative to the balanced
    magnitudes instead of the largest state's.
    """
    diag = np.diagonal(P, axis1=-2, axis2=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where((diag > 0) & np.isfinite(diag), np.round(-0.5 * np.log2(diag)), 0.0)
    return np.ldexp(1.0, np.clip(k, -400, 400).astype(int))


def _exact_scaling(X, Y):
    """True where the power-of-two scaling ``Y`` of ``X`` lost nothing (no entry went subnormal or infinite)."""
    tiny = np.finfo(float).tiny
    bad = (~np.isfinite(Y)) | ((Y != 0) & (np.abs(Y) < tiny)) | ((X != 0) & (Y == 0))
    return ~bad.reshape(bad.shape[0], -1).any(axis=1)


class _Prepared:
    """The gamma-independent parts of the storage check for a stack of candidates (see :func:`_check_rung`).

    The inequality is checked in the coordinates ``s = D s^`` with ``D = diag(d)``
    from :func:`_balancing`: the congruence ``diag(D, I)`` turns
    ``[[A^T P + P A + I + dA-term, P G], [G^T P, -gamma^2 I]]`` into the same
    matrix for ``A^ = D^-1 A D``, ``P^ = D P D``, ``G^ = D^-1 G`` and weight ``D^2``
    instead of ``I``: negative definite if and only if the original is.
    """

    def __init__(self, P, V, G, residual, residual_matrix):
        # P (N, q, q) symmetric, V (N, nv, q, q), G (q, l), residual (N,), residual_matrix (N, q, q) or None.
        self.N, self.nv, self.q, _ = V.shape
        self.l = G.shape[1]
        q = self.q
        d = _balancing(P)
        Pb = d[:, :, None] * P * d[:, None, :]
        Vb = (1.0 / d)[:, None, :, None] * V * d[:, None, None, :]
        Gb = (1.0 / d)[:, :, None] * G[None]
        exact = _exact_scaling(P, Pb) & _exact_scaling(V, Vb) & _exact_scaling(np.broadcast_to(G, Gb.shape), Gb)
        if not exact.all():  # extreme magnitudes: check those candidates unscaled
            d[~exact] = 1.0
            Pb[~exact], Vb[~exact], Gb[~exact] = P[~exact], V[~exact], G
        self.d = d
        p_eigs = np.linalg.eigvalsh(Pb)
        normPb = np.abs(p_eigs).max(axis=-1)
        self.p_ok = p_eigs[:, 0] > 8.0 * q * _EPS * normPb
        weight = d * d  # the identity of "+ I", congruent
        # Perturbations dA around the hull: D (dA^T P + P dA) D <= W for any of three sound bounds,
        # w D^2 with w from perturbation_bound (Weyl's 2 r ||P||, or the entry-wise bound, in the
        # original coordinates), or lambda_max(|P^| E^ + E^^T |P^|) I with E^ = D^-1 E D. The margin
        # of the top-left block scales with the weight D^2, so the one smallest relative to it is used.
        w = perturbation_bound(P, residual, residual_matrix)
        W = w[:, None] * weight
        if residual_matrix is not None:
            Eb = (1.0 / d)[:, :, None] * np.asarray(residual_matrix, dtype=float) * d[:, None, :]
            w_ent = _entrywise_bound(Pb, Eb)
            use = w_ent / weight.min(axis=-1) < w
            W = np.where(use[:, None], w_ent[:, None] * np.ones(q), W)
        Pbb = Pb[:, None]
        aP, aV = np.abs(Pbb), np.abs(Vb)
        D2 = weight[:, None, :, None] * np.eye(q)
        self.top = np.swapaxes(Vb, -1, -2) @ Pbb + Pbb @ Vb + D2
        # Entry-wise bound of the rounding of forming top (q-term dot products, two sums):
        # |fl(X) - X| <= (q + 3) eps (|V|^T |P| + |P| |V| + D^2). It follows the magnitudes of the
        # entries, not ||V|| ||P|| (which a badly scaled state inflates).
        self.top_err = (q + 3) * _EPS * (np.swapaxes(aV, -1, -2) @ aP + aP @ aV + D2)
        self.PG = Pb @ Gb
        self.PG_err = (q + 2) * _EPS * (np.abs(Pb) @ np.abs(Gb))
        self.W = W
        # Jacobi scaling of the assembled matrix (a second exact congruence, powers of two): unit
        # diagonal, so the margin of each block is measured against that block's own magnitude.
        diag = -(np.diagonal(self.top, axis1=-2, axis2=-1) + W[:, None, :])  # (N, nv, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(diag > 0, np.round(-0.5 * np.log2(diag)), 0.0)
        j = np.ldexp(1.0, np.clip(k, -400, 400).astype(int))
        self.jacobi = np.concatenate([j, np.ones(j.shape[:-1] + (self.l,))], axis=-1)  # (N, nv, q + l)


def _rung(prep, idx, g):
    """The congruent LMI matrices' eigenvalues (k, nv, q + l) and their rounding bounds' Frobenius norms (k, nv).

    The matrix is the congruent form ``[[A^T P + P A + D^2 + W, P G / g], [G^T P / g, -I]]``
    (balanced coordinates, see :class:`_Prepared`; ``diag(I, I / gamma)`` keeps the
    blocks on one scale); ``ok`` means ``worst <= -tolerance``, where the tolerance
    bounds, in the 2-norm, the entry-wise rounding of forming the matrix (Frobenius
    norm of its bound, doubled for second-order terms) plus the backward error of
    ``eigvalsh``. The exact matrix is then negative definite.
    """
    q, l, nv = prep.q, prep.l, prep.nv
    k = idx.size
    gi = g[:, None, None]
    PGg = prep.PG[idx] / gi
    M = np.zeros((k, nv, q + l, q + l))
    M[..., :q, :q] = prep.top[idx]
    M[..., :q, q:] = PGg[:, None]
    M[..., q:, :q] = np.swapaxes(PGg, -1, -2)[:, None]
    M[..., q:, q:] = -np.eye(l)
    M = 0.5 * (M + np.swapaxes(M, -1, -2))
    Wd = prep.W[idx][:, None, :, None] * np.eye(q)
    M[..., :q, :q] += Wd
    F = np.zeros_like(M)
    F[..., :q, :q] = prep.top_err[idx] + _EPS * Wd
    Fo = prep.PG_err[idx] / gi + 2 * _EPS * np.abs(PGg)
    F[..., :q, q:] = Fo[:, None]
    F[..., q:, :q] = np.swapaxes(Fo, -1, -2)[:, None]
    F += 2 * _EPS * np.abs(M)
    J = prep.jacobi[idx]
    JJ = J[..., :, None] * J[..., None, :]
    M = M * JJ
    F = F * JJ
    return np.linalg.eigvalsh(M), np.linalg.norm(F, axis=(-2, -1))


def _check_rung(prep, idx, g):
    """Largest eigenvalue of the LMI matrices and its rounding tolerance, for candidates ``idx`` at gamma ``g``.

    ``ok`` means ``worst <= -tolerance`` (see :func:`_rung`); the exact matrices are then negative definite.
    """
    worst, tolerance = _vertex_rung(prep, idx, g)
    return worst.max(axis=-1), tolerance


def _vertex_rung(prep, idx, g):
    """Per vertex: the largest eigenvalue (k, nv) of :func:`_rung`'s matrices, and the tolerance (k,) of the check."""
    eig, fnorm = _rung(prep, idx, g)
    q, l = prep.q, prep.l
    tolerance = 2.0 * fnorm.max(axis=-1) + 8.0 * (q + l) * _EPS * np.abs(eig).max(axis=(-2, -1))
    return eig[..., -1], tolerance


def _as_stack(P, vertices, G):
    P = np.asarray(P, dtype=float)
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    return P, np.asarray(vertices, dtype=float), np.asarray(G, dtype=float)


def verify_storage(P, gamma, vertices, G, residual=0.0, residual_matrix=None):
    """Check ``(P, gamma)`` on every vertex, rigorously up to a rounding margin.

    The check runs in state coordinates balanced by a power-of-two diagonal
    congruence (exact in floating point), so it does not degrade when the
    states have very different scales.

    Parameters
    ----------
    P : array (q, q)
    gamma : float
    vertices : array (nv, q, q)
    G : array (q, l)
    residual : float
        Spectral-norm radius of the matrices around the hull that must be
        covered too (Weyl's bound ``2 residual ||P||``).
    residual_matrix : array (q, q), optional
        Entry-wise bound of the same perturbations (tighter for badly scaled
        matrices); see :func:`perturbation_bound`.

    Returns
    -------
    StorageCheck
        ``worst_eig`` and ``tolerance`` in the balanced coordinates.
    """
    return _storage_checker(P, vertices, G, residual, residual_matrix)(gamma)


def _storage_checker(P, vertices, G, residual, residual_matrix):
    """:func:`verify_storage` for one ``P`` as a function of gamma.

    The gamma-independent parts (:class:`_Prepared`) are formed on the first finite
    gamma and reused, so a ladder of gammas (:func:`verified_gamma`) prepares once.
    """
    P, V, G = _as_stack(P, vertices, G)
    finite = bool(np.isfinite(P).all())
    p_min = float(np.linalg.eigvalsh(P)[0]) if finite else float("nan")
    prep = None

    def check(gamma):
        nonlocal prep
        gamma = float(gamma)
        if not (gamma > 0 and np.isfinite(gamma)) or not finite:
            return StorageCheck(
                ok=False,
                worst_eig=np.inf,
                tolerance=0.0,
                p_min_eig=p_min,
                detail="gamma <= 0" if not gamma > 0 else "not finite",
            )
        if prep is None:
            prep = _prepared_one(P, V, G, residual, residual_matrix)
        worst, tol = _check_rung(prep, np.array([0]), np.array([gamma]))
        worst, tol = float(worst[0]), float(tol[0])
        return StorageCheck(ok=bool(worst <= -tol and prep.p_ok[0]), worst_eig=worst, tolerance=tol, p_min_eig=p_min)

    return check


def vertex_margins(P, gamma, vertices, G, residual=0.0, residual_matrix=None):
    """Vertex by vertex, the quantity :func:`verify_storage` bounds: where ``(P, gamma)`` fails its check.

    Parameters
    ----------
    P : array (q, q)
    gamma : float
    vertices : array (nv, q, q)
    G : array (q, l)
    residual, residual_matrix
        As in :func:`verify_storage`.

    Returns
    -------
    worst : ndarray (nv,)
        The largest eigenvalue of each vertex's (balanced, congruent) LMI matrix.
    tolerance : float
        The check's rounding tolerance: ``verify_storage(...).ok`` is ``(worst <= -tolerance).all()``
        together with ``P > 0``, so the vertices with ``worst > -tolerance`` are the ones that fail.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.stack([-np.eye(2), -2.0 * np.eye(2)])
    >>> worst, tol = vertex_margins(np.eye(2), 1.0, V, np.eye(2))
    >>> bool(worst[0] > -tol), bool(worst[1] <= -tol)  # gamma = 1 is the least for A = -I, enough for A = -2I
    (True, True)
    """
    worst, tol, _ = margins_and_check(P, gamma, vertices, G, residual, residual_matrix)
    return worst, tol


def margins_and_check(P, gamma, vertices, G, residual=0.0, residual_matrix=None):
    """:func:`vertex_margins` and the :class:`StorageCheck` :func:`verify_storage` would return, from one pass.

    For a finite ``P`` and ``gamma > 0``; the check is ``worst.max()``, the tolerance and ``P > 0``.
    """
    P, V, G = _as_stack(P, vertices, G)
    prep = _prepared_one(P, V, G, residual, residual_matrix)
    worst, tol = _vertex_rung(prep, np.array([0]), np.array([float(gamma)]))
    worst, tol = worst[0], float(tol[0])
    top = float(worst.max())
    p_min = float(np.linalg.eigvalsh(P)[0])
    check = StorageCheck(ok=bool(top <= -tol and prep.p_ok[0]), worst_eig=top, tolerance=tol, p_min_eig=p_min)
    return worst, tol, check


def _prepared_one(P, V, G, residual, residual_matrix):
    """:class:`_Prepared` for one storage ``P`` on the vertices ``V``."""
    E = None if residual_matrix is None else np.asarray(residual_matrix, dtype=float)[None]
    return _Prepared(P[None], V[None], G, np.array([float(residual)]), E)


#: Relative enlargements of a closed-form gamma tried by :func:`verified_gamma`, in order.
GAMMA_BUMPS = (0.0, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6)


def verified_gamma(P, gamma, vertices, G, residual=0.0, bumps=GAMMA_BUMPS, *, residual_matrix=None):
    """The smallest ``gamma (1 + b)`` over ``bumps`` that :func:`verify_storage` accepts for ``P``.

    A level's closed-form gamma lies exactly on the boundary of the inequality
    (it is the least gamma for its P), so rounding needs a tiny enlargement.
    Returns ``(gamma, check)``; ``gamma`` is None when no bump passes.
    """
    check = _storage_checker(P, vertices, G, residual, residual_matrix)
    chk = None
    for b in bumps:
        g = float(np.nextafter(gamma * (1.0 + b), np.inf))
        chk = check(g)
        if chk.ok:
            return g, chk
    return None, chk


def verified_gamma_many(P, gamma, vertices, G, residual, bumps=GAMMA_BUMPS, residual_matrix=None):
    """:func:`verified_gamma` for a stack of storages, bit for bit.

    Each candidate ``i`` gets exactly what ``verified_gamma(P[i], gamma[i],
    vertices[i], G, residual[i], bumps, residual_matrix=residual_matrix[i])``
    returns: both run the same batched kernel (:func:`_check_rung`), here over
    many candidates at once. The gamma-independent parts (``P``'s eigenvalues,
    the perturbation bound, ``A^T P + P A`` and its rounding bound) are formed
    once; each rung of the ladder re-checks only the candidates that failed the
    rungs before.

    Parameters
    ----------
    P : array (N, q, q)
    gamma : array (N,)
    vertices : array (N, nv, q, q)
    G : array (q, l)
    residual : array (N,)
    residual_matrix : array (N, q, q), optional

    Returns
    -------
    gamma : ndarray (N,)
        The verified gamma; NaN where no bump passes.
    """
    P, V, G = _as_stack(P, vertices, G)
    gamma = np.asarray(gamma, dtype=float)
    residual = np.asarray(residual, dtype=float)
    N = V.shape[0]
    out = np.full(N, np.nan)
    if N == 0:
        return out
    E = None if residual_matrix is None else np.asarray(residual_matrix, dtype=float)
    finite = np.isfinite(P).reshape(N, -1).all(axis=1)
    if not finite.all():
        P = np.where(finite[:, None, None], P, np.eye(P.shape[-1]))
    prep = _Prepared(P, V, G, np.broadcast_to(residual, (N,)), E)
    active = prep.p_ok & finite
    for b in bumps:
        if not active.any():
            break
        g = np.nextafter(gamma * (1.0 + b), np.inf)
        idx = np.nonzero(active & (g > 0) & np.isfinite(g))[0]
        if idx.size == 0:
            continue
        gi = g[idx]
        worst, tolerance = _check_rung(prep, idx, gi)
        ok = worst <= -tolerance
        out[idx[ok]] = gi[ok]
        active[idx[ok]] = False
    return out


__all__ = [
    "StorageCheck",
    "perturbation_bound",
    "verify_storage",
    "verified_gamma",
    "verified_gamma_many",
    "vertex_margins",
    "GAMMA_BUMPS",
]
