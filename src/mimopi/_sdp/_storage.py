"""The best quadratic storage over a polytope: the ``lmi`` level's SDP, never trusted blindly.

For vertex matrices ``A_i`` and disturbance matrix ``G``: minimise ``gamma^2``
over ``P = P^T`` with ``[[A_i^T P + P A_i + I, P G], [G^T P, -gamma^2 I]] <= 0``
at every vertex (Boyd, El Ghaoui, Feron and Balakrishnan 1994, sections 5-6);
the inequality is affine in ``A``, so it holds on the convex hull. Matrices
within a spectral-norm ball of radius ``r`` around the hull are covered by
Weyl's bound ``dA^T P + P dA <= 2 r ||P|| I``. The SDP is assembled for
CLARABEL's own API in one stacked pass over the vertices (``"direct"``) or
as cvxpy expressions (``"cvxpy"``, any solver). The solver's answer is
re-checked by :func:`mimopi._sdp.verify_storage` and repaired slightly if
needed (docs/levels.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .._solver import ACCEPTED_STATUSES, DEFAULT_SOLVER, solve_sdp
from .._validation import check_choice
from ..exceptions import InputError
from ._check import StorageCheck, perturbation_bound, verified_gamma
from ._conic import DirectClarabel

_EPS = np.finfo(float).eps

#: A residual below this fraction of ||A|| is handled in the verification
#: margin (Weyl) instead of an S-procedure block in the SDP.
SMALL_RESIDUAL = 1e-9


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


def _gamma_for(P, vertices, G, residual, residual_matrix=None):
    """Smallest gamma that passes :func:`verify_storage` for this P (None if none does)."""
    q = P.shape[0]
    E = None if residual_matrix is None else np.asarray(residual_matrix, dtype=float)[None]
    w = float(perturbation_bound(P[None], np.array([float(residual)]), E)[0])
    V = np.asarray(vertices, dtype=float)
    Q = np.swapaxes(V, 1, 2) @ P + P @ V + (1.0 + w) * np.eye(q)
    ev, U = np.linalg.eigh(0.5 * (Q + np.swapaxes(Q, 1, 2)))
    if np.any(ev[:, -1] >= 0):
        return None
    # Schur complement, all vertices at once: t >= lambda_max(G^T P (-Q)^-1 P G).
    X = (np.swapaxes(U, 1, 2) @ (P @ G)) / np.sqrt(-ev)[:, :, None]
    t_need = float(np.linalg.eigvalsh(np.swapaxes(X, 1, 2) @ X)[:, -1].max()) if X.size else 0.0
    gamma = np.sqrt(t_need) if t_need > 0 else 1e-300
    g, chk = verified_gamma(P, gamma, vertices, G, residual, _SCHUR_BUMPS, residual_matrix=residual_matrix)
    return None if g is None else (g, chk)


def certify_storage(
    P,
    vertices,
    G,
    residual=0.0,
    reference=None,
    inflate=(0.0, 1e-9, 1e-7, 1e-5, 1e-3),
    mix=(1e-10, 1e-8, 1e-6, 1e-4, 1e-3, 1e-2),
    residual_matrix=None,
):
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
    if not np.isfinite(P).all():
        return None
    trials = [((1.0 + eta) * P, f"P scaled by 1 + {eta:g}") for eta in inflate]
    if reference is not None:
        R = 0.5 * (np.asarray(reference, dtype=float) + np.asarray(reference, dtype=float).T)
        trials += [((1.0 - lam) * P + lam * R, f"P mixed with {lam:g} of the reference") for lam in mix]
    best = None
    for Pe, how in trials:
        out = _gamma_for(Pe, vertices, G, residual, residual_matrix)
        if out is None:
            continue
        g, chk = out
        if best is None or g < best[0]:
            best = (g, Pe, chk, how)
    return best


#: The ladder of :func:`_gamma_for` (its gamma is a Schur-complement bound computed from a solver's P).
_SCHUR_BUMPS = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2)


# ------------------------------------------------------------------ solving
#: Formulations tried in turn until one is solved to "optimal" and verified.
SCALINGS = ("raw", "normalised", "balanced", "balanced-normalised")


#: Spread ``max d / min d`` of the balancing similarity above which the vertex data count as badly scaled.
BADLY_SCALED = 64.0


def _vertex_balancing(V):
    """The diagonal ``d`` that balances the vertices' entry magnitudes (``D^-1 |A| D``, scipy's matrix_balance)."""
    from scipy.linalg import matrix_balance

    _, T = matrix_balance(np.abs(V).max(axis=0) + 1e-300, permute=False, separate=True)
    return np.asarray(T[0], dtype=float)


def _normalised(V, G, W, residual, P_guess):
    """A = tau A^, G = g G^, P = sigma P^, t = (sigma g^2 / tau) t^ (a congruence of the LMI); weight W / (sigma tau)."""
    tau = max(float(np.linalg.norm(V, 2, axis=(1, 2)).max()), 1e-300)
    g = max(float(np.linalg.norm(G, 2)), 1e-300)
    if P_guess is not None and np.all(np.isfinite(P_guess)):
        sigma = max(float(np.linalg.eigvalsh(0.5 * (P_guess + P_guess.T))[-1]), 1e-300)
    else:
        sigma = 1.0 / tau
    return (
        V / tau,
        G / g,
        W / (sigma * tau),
        residual / tau,
        (lambda P, t: (sigma * P, t * sigma * g**2 / tau)),
        {"tau": tau, "sigma": sigma, "g": g},
    )


def _scaled_problem(V, G, residual, scaling, P_guess, residual_matrix=None, d=None):
    """The vertex data in the coordinates of one formulation, and the map back.

    Every formulation is a congruence or similarity of the original LMI, so a
    feasible point maps to a feasible point; ``W`` is the weight that replaces
    the identity of ``+ I`` in the top-left block. ``d``: :func:`_vertex_balancing`
    of ``V`` if already known.
    """
    q = V.shape[1]
    if scaling == "raw":
        return V, G, np.eye(q), residual, lambda P, t: (P, t), {}
    if scaling == "normalised":
        return _normalised(V, G, np.eye(q), residual, P_guess)
    if scaling == "balanced-normalised":
        # Both: balance the states, then normalise the balanced data (badly scaled plants need the two).
        Vb, Gb, Wb, rb, back_b, info_b = _scaled_problem(V, G, residual, "balanced", None, residual_matrix, d)
        d = np.asarray(info_b["D"])
        guess = None if P_guess is None else d[:, None] * P_guess * d[None, :]
        Vn, Gn, Wn, rn, back_n, info_n = _normalised(Vb, Gb, Wb, rb, guess)
        return Vn, Gn, Wn, rn, (lambda P, t: back_b(*back_n(P, t))), {**info_b, **info_n}
    # "balanced": the state similarity s = D s^ that balances the vertices' magnitudes
    # (D^-1 A D, D^-1 G, weight D^2, P = D^-1 P^ D^-1); the residual grows by at most cond(D), and
    # an entry-wise bound E transforms exactly (|D^-1 dA D| <= D^-1 E D).
    d = _vertex_balancing(V) if d is None else d
    Dinv = 1.0 / d
    Vb = Dinv[None, :, None] * V * d[None, None, :]
    Gb = Dinv[:, None] * G
    W = np.diag(d * d)
    r_b = residual * float(d.max() / d.min())
    if residual_matrix is not None:
        E_b = Dinv[:, None] * np.asarray(residual_matrix, dtype=float) * d[None, :]
        r_b = min(r_b, float(np.nextafter(np.linalg.norm(E_b) * (1 + 4 * E_b.size * _EPS), np.inf)))
    return Vb, Gb, W, r_b, (lambda P, t: (Dinv[:, None] * P * Dinv[None, :], t)), {"D": d.tolist()}


def _uses_norm_bound(Vs, r_s):
    return r_s > SMALL_RESIDUAL * max(float(np.linalg.norm(Vs, 2, axis=(1, 2)).max()), 1e-300)


def _solve_once_cvxpy(Vs, Gs, W, r_s, solver, solver_params):
    """The storage SDP as cvxpy expressions, one vertex at a time (the reference route, and any solver)."""
    import cvxpy as cp

    q = Vs.shape[1]
    l = Gs.shape[1]
    P = cp.Variable((q, q), symmetric=True)
    t = cp.Variable(nonneg=True)
    cons = [P >> 0]
    use_norm_bound = _uses_norm_bound(Vs, r_s)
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
    out = solve_sdp(prob, solver, solver_params)
    ok = out.accepted and P.value is not None and t.value is not None
    return out, (np.asarray(P.value) if ok else None), (float(t.value) if ok else None), use_norm_bound


def storage_program(Vs, Gs, W, r_s):
    """The storage SDP in stacked form for CLARABEL: ``(problem, P, t)``, all vertices in one pass.

    The same problem as the cvxpy route: ``P >= 0``, ``t >= 0``, and at every
    vertex ``[[A_i^T P + P A_i + W (+ 2 r kappa I), P G], [G^T P, -t I]] <= 0``
    (with ``P <= kappa I``, ``kappa >= 0`` when the norm-bounded residual is used).
    """
    q = Vs.shape[1]
    l = Gs.shape[1]
    prob = DirectClarabel()
    P = prob.symmetric(q)
    t = prob.scalar(nonneg=True)
    prob.lmi(1, q).add_variable(0, P, -1.0)  # -P <= 0
    vertex = prob.lmi(Vs.shape[0], q + l)
    vertex.add_lyapunov(0, P, Vs)
    vertex.add_constant(0, 0, W)
    vertex.add_product(0, q, P, Gs)
    vertex.add_scaled_identity(q, l, t, -1.0)
    if _uses_norm_bound(Vs, r_s):
        kappa = prob.scalar(nonneg=True)
        bound = prob.lmi(1, q)  # P - kappa I <= 0
        bound.add_variable(0, P)
        bound.add_scaled_identity(0, q, kappa, -1.0)
        vertex.add_scaled_identity(0, q, kappa, 2.0 * r_s)
    return prob, P, t


def _solve_once_direct(Vs, Gs, W, r_s, solver_params):
    """The storage SDP assembled by :func:`storage_program` and solved through CLARABEL's API."""
    t0 = time.perf_counter()
    prob, P, t = storage_program(Vs, Gs, W, r_s)
    sol = prob.solve({t: 1.0}, solver_params)
    # Seconds as on the cvxpy route (whose solve includes the compilation): assembly and solve.
    out = replace(sol.outcome, seconds=time.perf_counter() - t0)
    if sol.x is None:
        return out, None, None, _uses_norm_bound(Vs, r_s)
    return out, P.value(sol.x), float(sol.x[t]), _uses_norm_bound(Vs, r_s)


#: How the storage SDP reaches the solver: assembled in stacked form for CLARABEL's API, or as cvxpy expressions.
ASSEMBLIES = ("direct", "cvxpy")


def _check_assembly(assembly, solver):
    """The assembly to use: ``"direct"`` by default for CLARABEL, ``"cvxpy"`` for any other solver."""
    if assembly is None:
        return "direct" if solver == DEFAULT_SOLVER else "cvxpy"
    check_choice(assembly, "assembly", ASSEMBLIES)
    if assembly == "direct" and solver != DEFAULT_SOLVER:
        raise InputError(f"assembly: 'direct' builds the SDP for CLARABEL only, not {solver}; use 'cvxpy'")
    return assembly


def _solve_once(Vs, Gs, W, r_s, solver, solver_params, assembly):
    if assembly == "direct":
        return _solve_once_direct(Vs, Gs, W, r_s, solver_params)
    return _solve_once_cvxpy(Vs, Gs, W, r_s, solver, solver_params)


def min_gain_storage(
    vertices,
    G,
    residual=0.0,
    *,
    solver=None,
    P_guess=None,
    candidates=(),
    scalings=SCALINGS,
    residual_matrix=None,
    assembly=None,
    **solver_params,
):
    """Minimise gamma over quadratic storages valid at every vertex (see module docstring).

    The problem is posed in the formulations ``scalings`` in turn (as given;
    normalised by ``||A||``, ``||G||`` and the scale of ``P_guess``; state-
    balanced; both) until one is solved with status ``"optimal"`` *and* its
    answer passes :func:`verify_storage` in the original coordinates. When the
    first to pass is not the raw problem, or the vertex data are badly scaled
    (balancing spread above :data:`BADLY_SCALED`), the remaining ones are
    solved too and the smallest verified gamma is kept.

    Parameters
    ----------
    vertices : array (nv, q, q)
    G : array (q, l)
    residual : float
        Norm radius around the hull to cover (Weyl bound).
    solver : str, optional
        cvxpy solver (default CLARABEL); ``solver_params`` are passed straight to
        ``problem.solve`` (or set on CLARABEL's settings by the direct assembly).
    P_guess : array (q, q), optional
        Sets the scale of the normalised formulation (e.g. 2 P~ of A_K(0)).
    candidates : sequence of array (q, q)
        Other storages (e.g. the lyapunov level's) verified alongside the
        solver's; the smallest verified gamma is returned, but only if a solve
        itself was accepted. The first also serves as the strictly feasible
        reference of :func:`certify_storage`.
    scalings : sequence of {"raw", "normalised", "balanced", "balanced-normalised"}
    residual_matrix : array (q, q), optional
        Entry-wise bound of the perturbations around the hull (used by the
        floating-point check, see :func:`perturbation_bound`).
    assembly : {"direct", "cvxpy"}, optional
        ``"direct"`` (the default for CLARABEL): all vertices assembled in one
        stacked pass for CLARABEL's own API (:func:`storage_program`);
        ``"cvxpy"`` (the default for any other solver): cvxpy expressions, one
        vertex at a time. The same problem either way, solved and verified alike.

    Returns
    -------
    LMIResult
    """
    V = np.asarray(vertices, dtype=float)
    G = np.asarray(G, dtype=float)
    nv = V.shape[0]
    solver = solver or DEFAULT_SOLVER
    assembly = _check_assembly(assembly, solver)
    for sc in scalings:
        check_choice(sc, "scalings", SCALINGS)
    attempts = []
    total = 0.0
    details = {"n_vertices": int(nv), "residual": float(residual), "assembly": assembly}
    won = None
    # Badly scaled data (states or rates many orders of magnitude apart): the raw problem's "optimal"
    # can be visibly suboptimal, so the rescaled formulations are solved as well.
    d = _vertex_balancing(V)
    badly_scaled = float(d.max() / d.min()) > BADLY_SCALED
    reference = candidates[0] if len(candidates) else None
    for sc in scalings:
        if won is not None and won["scaling"] == "raw" and not badly_scaled:
            break
        Vs, Gs, W, r_s, back, info = _scaled_problem(V, G, residual, sc, P_guess, residual_matrix, d)
        out, Ps, ts, norm_bound = _solve_once(Vs, Gs, W, r_s, solver, solver_params, assembly)
        status, elapsed, iters = out.status, out.seconds, out.iterations
        total += elapsed
        attempt = {"scaling": sc, "status": status, "seconds": elapsed, "iterations": iters, **info}
        attempts.append(attempt)
        if Ps is None:
            continue
        P, t = back(0.5 * (Ps + Ps.T), ts)
        solver_gamma = float(np.sqrt(max(t, 0.0)))
        found = certify_storage(P, V, G, residual, reference=reference, residual_matrix=residual_matrix)
        attempt["verified"] = found is not None
        if found is None:
            continue
        attempt["verified_gamma"] = found[0]
        # The raw problem solved well-scaled data: done (the check at the top of the loop). A rescaled
        # one solved where the raw one did not, or the data are badly scaled: an "optimal" answer may
        # still be far from the optimum, so the remaining formulations are tried and the smallest kept.
        if won is None or found[0] < won["found"][0]:
            won = {
                "scaling": sc,
                "found": found,
                "status": status,
                "solver_gamma": solver_gamma,
                "iters": iters,
                "norm_bound": norm_bound,
            }
    if won is not None:
        best = won["found"] + ("solver",)
        for k, Pc in enumerate(candidates):
            if Pc is None:
                continue
            c = certify_storage(Pc, V, G, residual, residual_matrix=residual_matrix)
            if c is not None and c[0] < best[0]:
                best = c + (f"candidate {k}",)
        gamma, P_used, chk, repair, source = best
        details.update(
            attempts=attempts,
            scaling=won["scaling"],
            norm_bound=bool(won["norm_bound"]),
            iterations=won["iters"],
            verification=f"passed ({source}, {repair})",
            storage_from=source,
        )
        solver_gamma = won["solver_gamma"]
        inflation = gamma / solver_gamma - 1.0 if solver_gamma else 0.0
        return LMIResult(
            gamma, P_used, won["status"], solver, solver_gamma, True, chk, float(inflation), total, details
        )
    details["attempts"] = attempts
    statuses = [a["status"] for a in attempts]
    accepted = [a for a in attempts if a["status"] in ACCEPTED_STATUSES]
    status = accepted[-1]["status"] if accepted else statuses[-1]
    if accepted:
        details["verification"] = "failed: no gamma passes the floating-point check for the solver's P"
    return LMIResult(None, None, status, solver, None, False, None, 0.0, total, details)


__all__ = ["SCALINGS", "ASSEMBLIES", "LMIResult", "min_gain_storage", "certify_storage", "storage_program"]
