"""The best quadratic storage over a polytope: the ``lmi`` level's SDP (cvxpy).

For vertex matrices ``A_i`` and disturbance matrix ``G``:

    minimise gamma^2  over  P = P^T,
    s.t. [[A_i^T P + P A_i + I, P G], [G^T P, -gamma^2 I]] <= 0  for every i

(Boyd, El Ghaoui, Feron, Balakrishnan 1994, sections 5-6). The inequality is
affine in ``A`` for fixed ``P``, so it holds on the convex hull of the vertices.
Matrices within a spectral-norm ball of radius ``r = residual`` around the
hull (entries bounded in norm instead of as vertices, and rounding) are
covered by Weyl's bound ``dA^T P + P dA <= 2 r ||P|| I``: with ``P <= kappa I``
the top-left block gets ``+ 2 r kappa I`` (linear in kappa). The S-procedure
would be tighter but adds a q x q block per vertex (ten times slower).

The solver's answer is never trusted: :func:`verify_storage` re-checks the
inequalities in numpy with a margin that covers the rounding of forming and
factoring the matrices, and a failed check enlarges gamma (or shrinks the
residual-free margin by scaling P) until it passes, or reports failure.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._validation import check_choice
from .lmi import ACCEPTED_STATUSES, DEFAULT_SOLVER

_EPS = np.finfo(float).eps

#: A residual below this fraction of ||A|| is handled in the verification
#: margin (Weyl) instead of an S-procedure block in the SDP.
SMALL_RESIDUAL = 1e-9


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


@dataclass(frozen=True, eq=False)
class LMIResult:
    """Outcome of :func:`min_gain_storage`.

    Attributes
    ----------
    gamma : float or None
        Verified L2-gain bound (``None`` unless the solve was accepted and verified).
    P : ndarray or None
        Verified storage matrix, ``V(s) = 1/2 s^T P s``.
    status : str
        cvxpy status (``"optimal"`` is the only accepted one) or ``"solver_error: ..."``.
    solver : str
    solver_gamma : float or None
        The solver's gamma before verification.
    verified : bool
    check : StorageCheck or None
    inflation : float
        Relative enlargement of gamma needed to pass the check (0 if none).
    solve_time : float
        Seconds in the solver.
    details : dict
    """

    gamma: float | None
    P: np.ndarray | None
    status: str
    solver: str
    solver_gamma: float | None
    verified: bool
    check: StorageCheck | None
    inflation: float
    solve_time: float
    details: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.gamma is not None

    def to_dict(self):
        return {
            "gamma": self.gamma,
            "status": self.status,
            "solver": self.solver,
            "solver_gamma": self.solver_gamma,
            "verified": bool(self.verified),
            "worst_eig": None if self.check is None else float(self.check.worst_eig),
            "tolerance": None if self.check is None else float(self.check.tolerance),
            "inflation": float(self.inflation),
            "solve_time": float(self.solve_time),
            **self.details,
        }


# ------------------------------------------------------------------ checking
def _lmi_blocks(P, gamma, vertices, G):
    """Stack of the LMI matrices in the congruent form [[A^T P + P A + I, P G / g], [G^T P / g, -I]].

    The congruence ``diag(I, I / gamma)`` of ``[[., P G], [G^T P, -gamma^2 I]]``
    has the same sign and keeps the blocks on one scale (gamma may be tiny).
    """
    nv, q, _ = vertices.shape
    l = G.shape[1]
    PGg = (P @ G) / gamma
    M = np.zeros((nv, q + l, q + l))
    M[:, :q, :q] = np.swapaxes(vertices, 1, 2) @ P + P @ vertices + np.eye(q)
    M[:, :q, q:] = PGg
    M[:, q:, :q] = PGg.T
    M[:, q:, q:] = -np.eye(l)
    return 0.5 * (M + np.swapaxes(M, 1, 2))


def verify_storage(P, gamma, vertices, G, residual=0.0):
    """Check ``(P, gamma)`` on every vertex, rigorously up to a rounding margin.

    Parameters
    ----------
    P : array (q, q)
    gamma : float
    vertices : array (nv, q, q)
    G : array (q, l)
    residual : float
        Spectral-norm radius of the matrices around the hull that must be
        covered too: Weyl's bound ``2 residual ||P|| I`` is added to the
        top-left block.

    Returns
    -------
    StorageCheck
    """
    P = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
    V = np.asarray(vertices, dtype=float)
    G = np.asarray(G, dtype=float)
    gamma = float(gamma)
    q = P.shape[0]
    l = G.shape[1]
    p_eigs = np.linalg.eigvalsh(P)
    normP = float(np.abs(p_eigs).max())
    normA = float(np.linalg.norm(V, 2, axis=(1, 2)).max())
    if not (gamma > 0 and np.isfinite(gamma)):
        return StorageCheck(ok=False, worst_eig=np.inf, tolerance=0.0, p_min_eig=float(p_eigs[0]), detail="gamma <= 0")
    M = _lmi_blocks(P, gamma, V, G)
    M[:, :q, :q] += 2.0 * residual * normP * np.eye(q)
    scale = 2 * normA * normP + 1 + float(np.linalg.norm(P @ G, 2)) / gamma + 1 + 2.0 * residual * normP
    # Forming A^T P + P A costs q products per entry; eigvalsh is backward stable.
    tolerance = 8.0 * (2 * q + l) * _EPS * scale
    worst = float(np.linalg.eigvalsh(M)[:, -1].max())
    p_tol = 8.0 * q * _EPS * normP
    ok = bool(worst <= -tolerance and p_eigs[0] > p_tol)
    return StorageCheck(ok=ok, worst_eig=worst, tolerance=tolerance, p_min_eig=float(p_eigs[0]))


def _gamma_for(P, vertices, G, residual):
    """Smallest gamma that passes :func:`verify_storage` for this P (None if none does)."""
    q = P.shape[0]
    normP = float(np.abs(np.linalg.eigvalsh(P)).max())
    t_need = 0.0
    for A in vertices:
        Q = A.T @ P + P @ A + (1.0 + 2.0 * residual * normP) * np.eye(q)
        Q = 0.5 * (Q + Q.T)
        w, U = np.linalg.eigh(Q)
        if w[-1] >= 0:
            return None
        # Schur complement: t >= lambda_max(G^T P (-Q)^-1 P G).
        X = (U.T @ P @ G) / np.sqrt(-w)[:, None]
        t_need = max(t_need, float(np.linalg.eigvalsh(X.T @ X)[-1]) if X.size else 0.0)
    gamma = np.sqrt(t_need) if t_need > 0 else 1e-300
    for bump in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2):
        g = float(np.nextafter(gamma * (1 + bump), np.inf))
        chk = verify_storage(P, g, vertices, G, residual)
        if chk.ok:
            return g, chk
    return None


def certify_storage(P, vertices, G, residual=0.0, reference=None,
                    inflate=(0.0, 1e-9, 1e-7, 1e-5, 1e-3), mix=(1e-10, 1e-8, 1e-6, 1e-4, 1e-2)):
    """The smallest verified gamma for ``P`` repaired slightly, if needed.

    A solver's P sits on the boundary of ``A^T P + P A + I <= 0`` (and may
    violate it by the solver's tolerance), where the gamma that makes it
    pass explodes. Two repairs are tried: scaling ``(1 + eta) P`` (margin
    ``eta`` in the top-left block) and, given a strictly feasible
    ``reference`` storage, the convex combination ``(1 - lam) P + lam
    reference`` (margin ``lam`` times the reference's, at a cost in gamma of
    order ``lam``). Returns ``(gamma, P_used, check, repair)`` or ``None``.
    """
    P = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
    trials = [((1.0 + eta) * P, f"P scaled by 1 + {eta:g}") for eta in inflate]
    if reference is not None:
        R = 0.5 * (np.asarray(reference, dtype=float) + np.asarray(reference, dtype=float).T)
        trials += [((1.0 - lam) * P + lam * R, f"P mixed with {lam:g} of the reference") for lam in mix]
    best = None
    for Pe, how in trials:
        out = _gamma_for(Pe, vertices, G, residual)
        if out is None:
            continue
        g, chk = out
        if best is None or g < best[0]:
            best = (g, Pe, chk, how)
    return best


#: Relative enlargements of a closed-form gamma tried by :func:`verified_gamma`, in order.
GAMMA_BUMPS = (0.0, 1e-13, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-6)


def verified_gamma(P, gamma, vertices, G, residual=0.0, bumps=GAMMA_BUMPS):
    """The smallest ``gamma (1 + b)`` over ``bumps`` that :func:`verify_storage` accepts for ``P``.

    A level's closed-form gamma lies exactly on the boundary of the inequality
    (it is the least gamma for its P), so rounding needs a tiny enlargement.
    Returns ``(gamma, check)``; ``gamma`` is None when no bump passes.
    """
    chk = None
    for b in bumps:
        g = float(np.nextafter(gamma * (1.0 + b), np.inf))
        chk = verify_storage(P, g, vertices, G, residual)
        if chk.ok:
            return g, chk
    return None, chk


def verified_gamma_many(P, gamma, vertices, G, residual, bumps=GAMMA_BUMPS):
    """:func:`verified_gamma` for a stack of storages, bit for bit.

    Each candidate ``i`` gets exactly what ``verified_gamma(P[i], gamma[i],
    vertices[i], G, residual[i], bumps)`` returns: the same floating-point
    operations, batched over candidates and vertices (the per-candidate
    ``verify_storage`` is the reference; a test keeps them equal). The
    gamma-independent parts (``P``'s eigenvalues, ``||A||``, ``A^T P + P A``)
    are formed once; each rung of the ladder re-checks only the candidates
    that failed the rungs before.

    Parameters
    ----------
    P : array (N, q, q)
    gamma : array (N,)
    vertices : array (N, nv, q, q)
    G : array (q, l)
    residual : array (N,)

    Returns
    -------
    gamma : ndarray (N,)
        The verified gamma; NaN where no bump passes.
    """
    P = np.asarray(P, dtype=float)
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    V = np.asarray(vertices, dtype=float)
    G = np.asarray(G, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    residual = np.asarray(residual, dtype=float)
    N, nv, q, _ = V.shape
    l = G.shape[1]
    out = np.full(N, np.nan)
    if N == 0:
        return out
    p_eigs = np.linalg.eigvalsh(P)
    normP = np.abs(p_eigs).max(axis=-1)
    # np.linalg.norm(V, 2, axis=(1, 2)).max() per candidate: the largest singular value of each vertex.
    normA = np.linalg.svd(V, compute_uv=False).max(axis=-1, initial=0).max(axis=-1)
    Pb = P[:, None]
    top = np.swapaxes(V, -1, -2) @ Pb + Pb @ V + np.eye(q)
    PG = P @ G
    normPG = np.linalg.svd(PG, compute_uv=False).max(axis=-1, initial=0)
    diag = (2.0 * residual * normP)[:, None, None, None] * np.eye(q)
    p_ok = p_eigs[:, 0] > 8.0 * q * _EPS * normP
    active = p_ok.copy()
    for b in bumps:
        if not active.any():
            break
        g = np.nextafter(gamma * (1.0 + b), np.inf)
        idx = np.nonzero(active & (g > 0) & np.isfinite(g))[0]
        if idx.size == 0:
            continue
        gi = g[idx]
        PGg = PG[idx] / gi[:, None, None]
        M = np.zeros((idx.size, nv, q + l, q + l))
        M[..., :q, :q] = top[idx]
        M[..., :q, q:] = PGg[:, None]
        M[..., q:, :q] = np.swapaxes(PGg, -1, -2)[:, None]
        M[..., q:, q:] = -np.eye(l)
        M = 0.5 * (M + np.swapaxes(M, -1, -2))
        M[..., :q, :q] += diag[idx]
        scale = 2 * normA[idx] * normP[idx] + 1 + normPG[idx] / gi + 1 + 2.0 * residual[idx] * normP[idx]
        tolerance = 8.0 * (2 * q + l) * _EPS * scale
        worst = np.linalg.eigvalsh(M)[..., -1].max(axis=-1)
        ok = worst <= -tolerance
        out[idx[ok]] = gi[ok]
        active[idx[ok]] = False
    return out


# ------------------------------------------------------------------ solving
#: Formulations tried in turn until one is solved to "optimal" and verified.
SCALINGS = ("raw", "normalised", "balanced")


def _scaled_problem(V, G, residual, scaling, P_guess):
    """The vertex data in the coordinates of one formulation, and the map back.

    Every formulation is a congruence or similarity of the original LMI, so a
    feasible point maps to a feasible point; ``W`` is the weight that replaces
    the identity of ``+ I`` in the top-left block.
    """
    nv, q, _ = V.shape
    if scaling == "raw":
        return V, G, np.eye(q), residual, lambda P, t: (P, t), {}
    if scaling == "normalised":
        # A = tau A^, G = g G^, P = sigma P^, t = (sigma g^2 / tau) t^ (a congruence of the LMI).
        tau = max(float(np.linalg.norm(V, 2, axis=(1, 2)).max()), 1e-300)
        g = max(float(np.linalg.norm(G, 2)), 1e-300)
        if P_guess is not None and np.all(np.isfinite(P_guess)):
            sigma = max(float(np.linalg.eigvalsh(0.5 * (P_guess + P_guess.T))[-1]), 1e-300)
        else:
            sigma = 1.0 / tau
        W = np.eye(q) / (sigma * tau)
        return V / tau, G / g, W, residual / tau, (lambda P, t: (sigma * P, t * sigma * g**2 / tau)), {
            "tau": tau, "sigma": sigma, "g": g}
    # "balanced": the state similarity s = D s^ that balances the vertices' magnitudes
    # (D^-1 A D, D^-1 G, weight D^2, P = D^-1 P^ D^-1); the residual grows by cond(D).
    from scipy.linalg import matrix_balance

    _, T = matrix_balance(np.abs(V).max(axis=0) + 1e-300, permute=False, separate=True)
    d = np.asarray(T[0], dtype=float)
    Dinv = 1.0 / d
    Vb = Dinv[None, :, None] * V * d[None, None, :]
    Gb = Dinv[:, None] * G
    W = np.diag(d * d)
    return Vb, Gb, W, residual * float(d.max() / d.min()), (lambda P, t: (Dinv[:, None] * P * Dinv[None, :], t)), {
        "D": d.tolist()}


def _solve_once(cp, Vs, Gs, W, r_s, solver, solver_params):
    nv, q, _ = Vs.shape
    l = Gs.shape[1]
    P = cp.Variable((q, q), symmetric=True)
    t = cp.Variable(nonneg=True)
    cons = [P >> 0]
    use_norm_bound = r_s > SMALL_RESIDUAL * max(float(np.linalg.norm(Vs, 2, axis=(1, 2)).max()), 1e-300)
    if use_norm_bound:
        # Weyl: dA^T P + P dA <= 2 r ||P|| I <= 2 r kappa I with P <= kappa I (the check uses the same bound).
        kappa = cp.Variable(nonneg=True)
        cons.append(P << kappa * np.eye(q))
    for A in Vs:
        top = A.T @ P + P @ A + W
        if use_norm_bound:
            top = top + 2.0 * r_s * kappa * np.eye(q)
        blk = cp.bmat([[top, P @ Gs], [Gs.T @ P, -t * np.eye(l)]])
        cons.append(0.5 * (blk + blk.T) << 0)
    prob = cp.Problem(cp.Minimize(t), cons)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # An inaccurate solve is reported through its status, not a warning.
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=solver, **solver_params)
        status = str(prob.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {str(exc).splitlines()[0]}"
    except (TypeError, ValueError) as exc:
        raise ValueError(f"solver_params: {solver} rejected them ({str(exc).splitlines()[0]})") from None
    elapsed = time.perf_counter() - t0
    iters = None
    try:
        if prob.solver_stats is not None and prob.solver_stats.num_iters is not None:
            iters = int(prob.solver_stats.num_iters)
    except Exception:  # pragma: no cover - solver-dependent
        pass
    ok = status in ACCEPTED_STATUSES and P.value is not None and t.value is not None
    return status, (np.asarray(P.value) if ok else None), (float(t.value) if ok else None), elapsed, iters, use_norm_bound


def min_gain_storage(vertices, G, residual=0.0, *, solver=None, P_guess=None, candidates=(), scalings=SCALINGS,
                     **solver_params):
    """Minimise gamma over quadratic storages valid at every vertex (see module docstring).

    The problem is posed in the formulations ``scalings`` in turn (as given;
    normalised by ``||A||``, ``||G||`` and the scale of ``P_guess``; state-
    balanced) until one is solved with status ``"optimal"`` *and* its answer
    passes :func:`verify_storage` in the original coordinates.

    Parameters
    ----------
    vertices : array (nv, q, q)
    G : array (q, l)
    residual : float
        Norm radius around the hull to cover (Weyl bound).
    solver : str, optional
        cvxpy solver (default CLARABEL); ``solver_params`` are passed straight to
        ``problem.solve``.
    P_guess : array (q, q), optional
        Sets the scale of the normalised formulation (e.g. 2 P~ of A_K(0)).
    candidates : sequence of array (q, q)
        Other storages (e.g. the lyapunov level's) verified alongside the
        solver's; the smallest verified gamma is returned, but only if a solve
        itself was accepted. The first also serves as the strictly feasible
        reference of :func:`certify_storage`.
    scalings : sequence of {"raw", "normalised", "balanced"}

    Returns
    -------
    LMIResult
    """
    import cvxpy as cp

    V = np.asarray(vertices, dtype=float)
    G = np.asarray(G, dtype=float)
    nv = V.shape[0]
    solver = solver or DEFAULT_SOLVER
    for sc in scalings:
        check_choice(sc, "scalings", SCALINGS)
    attempts = []
    total = 0.0
    details = {"n_vertices": int(nv), "residual": float(residual)}
    for sc in scalings:
        Vs, Gs, W, r_s, back, info = _scaled_problem(V, G, residual, sc, P_guess)
        status, Ps, ts, elapsed, iters, norm_bound = _solve_once(cp, Vs, Gs, W, r_s, solver, solver_params)
        total += elapsed
        attempt = {"scaling": sc, "status": status, "seconds": elapsed, "iterations": iters, **info}
        attempts.append(attempt)
        if Ps is None:
            continue
        P, t = back(0.5 * (Ps + Ps.T), ts)
        solver_gamma = float(np.sqrt(max(t, 0.0)))
        reference = candidates[0] if len(candidates) else None
        found = certify_storage(P, V, G, residual, reference=reference)
        attempt["verified"] = found is not None
        if found is None:
            continue
        best = found + ("solver",)
        for k, Pc in enumerate(candidates):
            if Pc is None:
                continue
            c = certify_storage(Pc, V, G, residual)
            if c is not None and c[0] < best[0]:
                best = c + (f"candidate {k}",)
        gamma, P_used, chk, repair, source = best
        details.update(
            attempts=attempts, scaling=sc, norm_bound=bool(norm_bound), iterations=iters,
            verification=f"passed ({source}, {repair})", storage_from=source,
        )
        inflation = gamma / solver_gamma - 1.0 if solver_gamma else 0.0
        return LMIResult(gamma, P_used, status, solver, solver_gamma, True, chk, float(inflation), total, details)
    details["attempts"] = attempts
    statuses = [a["status"] for a in attempts]
    accepted = [a for a in attempts if a["status"] in ACCEPTED_STATUSES]
    status = accepted[-1]["status"] if accepted else statuses[-1]
    if accepted:
        details["verification"] = "failed: no gamma passes the floating-point check for the solver's P"
    return LMIResult(None, None, status, solver, None, False, None, 0.0, total, details)


__all__ = ["SCALINGS", "LMIResult", "StorageCheck", "min_gain_storage", "verify_storage", "certify_storage", "verified_gamma",
           "verified_gamma_many", "GAMMA_BUMPS"]
