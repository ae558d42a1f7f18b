"""A parameter-dependent storage ``V(s) = 1/2 s^T P(theta) s``, ``P(theta) = P_0 + sum_k theta_k P_k`` (an SDP).

For ``A(theta) = A_0 + sum_k theta_k A_k`` on boxes of ``theta`` (one per cell) and rates
``|d theta_k/dt| <= nu_k``, the dissipation inequality
``[[A^T P + P A + dP/dt + I, P G], [G^T P, -gamma^2 I]] <= 0`` must hold for every ``theta`` in the
boxes and every admissible rate. Three sufficient conditions make it finitely many LMIs
(docs/levels.md derives them):

* the rate term: ``Q_k >= +-P_k`` gives ``dP/dt = sum_k (d theta_k/dt) P_k <= sum_k nu_k Q_k``;
* multi-convexity (Gahinet, Apkarian and Chilali 1996, IEEE TAC 41(3)): the matrix is quadratic in
  ``theta`` with the constant second derivative ``2 (A_k^T P_k + P_k A_k)`` along ``theta_k``, so
  with ``A_k^T P_k + P_k A_k >= 0`` it is convex along every coordinate and its largest eigenvalue
  on a box is attained at a corner; relaxed to ``A_k^T P_k + P_k A_k >= -tau_k I`` with the margin
  ``sum_k tau_k w_k^2 / 4`` in each cell's corner LMIs (``w`` the cell's widths), which covers the
  inside as well (the same bound the check uses) and costs less on a finer partition;
* positivity: ``P_lo = P(theta_c) - sum_k h_k Q_k >= 0`` (``theta_c`` and ``h`` the centre and half
  widths of the boxes' hull) bounds ``P(theta) >= P_lo`` on the hull.

The solver's answer is re-checked in numpy (:func:`check_pd_storage`) with every condition's
violation turned into a sound margin: a curvature ``A_k^T P_k + P_k A_k >= -c_k I`` adds at most
``c_k w_k^2 / 4`` to the corners' eigenvalue on a box of width ``w_k``, a ``Q_k`` short of ``+-P_k``
is enlarged, and the rounding of forming ``P`` at the corners is bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._solver import ACCEPTED_STATUSES, DEFAULT_SOLVER, solve_sdp
from ._check import _entrywise_bound
from ._storage import BADLY_SCALED, _vertex_balancing

_EPS = np.finfo(float).eps

#: CLARABEL settings of the last formulation tried (looser than its 1e-8 defaults; the answer is re-verified).
RELAXED_CLARABEL = {"tol_feas": 1e-7, "tol_gap_rel": 1e-7, "tol_gap_abs": 1e-7, "max_iter": 400}

#: Scalings ``(1 + eta)`` of the solver's storage tried by the repair (margin in the top-left block).
REPAIR_SCALINGS = (0.0, 1e-9, 1e-7, 1e-5, 1e-3)


@dataclass(frozen=True, eq=False)
class ParameterBoxes:
    """The affine family ``A(theta) = A_0 + sum_k theta_k A_k`` on per-cell boxes of ``theta``.

    ``corners`` (n_cells, nc, r) the boxes' corners, ``A`` (n_cells, nc, q, q) the closed-loop
    matrices there, ``directions`` (r, q, q) the ``A_k``, ``lo``/``hi`` (n_cells, r) the boxes,
    ``G`` (q, l), ``residual`` a spectral-norm bound of everything between ``A_K(e, u)`` and the
    family (Weyl's bound ``2 residual ||P||`` covers it), ``residual_matrix`` (q, q) an entry-wise
    bound of the same (optional; see :func:`~mimopi._sdp.perturbation_bound`).
    """

    corners: np.ndarray
    A: np.ndarray
    directions: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    G: np.ndarray
    residual: float
    residual_matrix: np.ndarray | None = None

    @property
    def r(self):
        return int(self.directions.shape[0])

    @property
    def q(self):
        return int(self.G.shape[0])

    @property
    def center(self):
        """Centre of the boxes' hull (r,)."""
        return 0.5 * (self.lo.min(axis=0) + self.hi.max(axis=0))

    @property
    def half(self):
        """Half widths of the boxes' hull, rounded up (r,)."""
        c = self.center
        return np.nextafter(np.maximum(self.hi.max(axis=0) - c, c - self.lo.min(axis=0)), np.inf)


@dataclass(frozen=True, eq=False)
class PDStorage:
    """A parameter-dependent storage and what its numpy check found.

    ``P0`` (q, q), ``Pk``, ``Qk`` (r, q, q) with ``Qk >= +-Pk`` (after the check's enlargement);
    ``gamma`` the verified gain (None if the check failed); ``P_lo``, ``P_hi`` with
    ``P_lo <= P(theta) <= P_hi`` on the boxes' hull; ``rates`` the ``nu_k`` it holds for.
    """

    P0: np.ndarray
    Pk: np.ndarray
    Qk: np.ndarray
    gamma: float | None
    P_lo: np.ndarray | None
    P_hi: np.ndarray | None
    rates: np.ndarray
    details: dict = field(default_factory=dict)

    @property
    def ok(self):
        return self.gamma is not None

    def P_at(self, theta):
        """``P(theta)`` for parameters ``theta`` (..., r)."""
        theta = np.asarray(theta, dtype=float)
        return self.P0 + np.tensordot(theta, self.Pk, axes=(-1, 0))


def _sym(X):
    X = np.asarray(X, dtype=float)
    return 0.5 * (X + np.swapaxes(X, -1, -2))


def _fro(X):
    return float(np.linalg.norm(X))


def _psd_shortfall(X):
    """``s >= 0`` with ``X + s I >= 0`` exactly (eigvalsh's backward error allowed for)."""
    lam = float(np.linalg.eigvalsh(_sym(X))[0])
    return max(0.0, -lam) + 8 * X.shape[-1] * _EPS * _fro(X)


#: Relative enlargements of the least gamma tried by the check (its Schur-complement value sits on the boundary).
CHECK_BUMPS = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2)


def _top(P, A, N, extra):
    q = P.shape[0]
    return _sym(A.T @ P + P @ A + N) + (1.0 + extra) * np.eye(q)


def _least_t(P, A, N, G, extra):
    """``t = lambda_max(G^T P (-T)^-1 P G)`` for the top-left block ``T`` (None if ``T`` is not negative definite)."""
    ev, U = np.linalg.eigh(_top(P, A, N, extra))
    if ev[-1] >= 0:
        return None
    X = (U.T @ P @ G) / np.sqrt(-ev)[:, None]
    return float(np.linalg.eigvalsh(X.T @ X)[-1]) if X.size else 0.0


def _corner_ok(P, A, N, N_err, G, extra, t):
    """Whether ``[[A^T P + P A + N + (1 + extra) I, P G], [G^T P, -t I]] < 0``, rounding of forming it allowed for.

    The tolerance bounds, in the 2-norm, the entry-wise rounding of forming the matrix (its Frobenius
    norm, doubled) plus the backward error of ``eigvalsh``.
    """
    q, l = G.shape
    if not t > 0:
        return False
    T = _top(P, A, N, extra)
    PG = P @ G
    M = np.block([[T, PG], [PG.T, -t * np.eye(l)]])
    aP, aA = np.abs(P), np.abs(A)
    F = np.zeros_like(M)
    F[:q, :q] = (q + 4) * _EPS * (aA.T @ aP + aP @ aA + np.abs(N) + (1.0 + extra) * np.eye(q)) + N_err
    F[:q, q:] = (q + 2) * _EPS * (aP @ np.abs(G))
    F[q:, :q] = F[:q, q:].T
    F[q:, q:] = 2 * _EPS * t * np.eye(l)
    eig = np.linalg.eigvalsh(M)
    tol = 2.0 * _fro(F) + 8.0 * (q + l) * _EPS * float(np.abs(eig).max())
    return bool(eig[-1] <= -tol)


def _perturbation(absP, norms, boxes):
    """``w`` with ``dA^T P(theta) + P(theta) dA <= w I`` on a cell, from its corners' ``|P|`` (nc, q, q) and norms.

    ``|P(theta)|`` is entry by entry convex in ``theta``, so on the cell it is at most the corners' entry-wise
    largest ``P_bar``; ``||P(theta)||`` is convex, so at most the corners' largest. Weyl's ``2 r ||P||`` and the
    entry-wise ``lambda_max(P_bar E + E^T P_bar)`` (monotone in the entries of a nonnegative matrix) both bound
    the term; the smaller is taken.
    """
    weyl = 2.0 * boxes.residual * float(norms.max())
    if boxes.residual_matrix is None:
        return weyl
    P_bar = absP.max(axis=0)
    return min(weyl, float(_entrywise_bound(P_bar[None], boxes.residual_matrix[None])[0]))


def check_pd_storage(P0, Pk, Qk, boxes, rates):
    """The verified gamma of ``P(theta) = P0 + sum_k theta_k Pk`` on ``boxes`` for rates ``|d theta/dt| <= rates``.

    Every condition is re-checked in floating point with its rounding bounded; a shortfall becomes a
    margin rather than a refusal where that is sound: ``Qk`` is enlarged by ``sigma_k I`` until it
    dominates ``+-Pk``, a negative curvature ``A_k^T P_k + P_k A_k >= -c_k I`` adds ``c_k w_k^2 / 4``
    per cell (the largest excess over the corners' chord of a function with second derivative
    ``>= -2 c_k`` on an interval of width ``w_k``), and the corners' dissipation LMI must then hold with
    these margins, the rate term, the residual (:func:`_perturbation`) and the rounding of forming ``P``
    at the corners.

    Parameters
    ----------
    P0 : array (q, q)
    Pk, Qk : array (r, q, q)
    boxes : ParameterBoxes
    rates : array (r,)
        ``nu_k >= 0``.

    Returns
    -------
    PDStorage
        ``gamma`` None when some corner fails or ``P_lo`` is not positive definite (``details`` says which).
    """
    P0, Pk, Qk = _sym(P0), _sym(Pk), _sym(Qk)
    rates = np.asarray(rates, dtype=float)
    q, r = boxes.q, boxes.r
    details = {}

    def failed(why):
        details["failure"] = why
        return PDStorage(P0, Pk, Qk, None, None, None, rates, details)

    if not all(np.isfinite(X).all() for X in (P0, Pk, Qk)):
        return failed("the storage is not finite")
    sigma = np.array([max(_psd_shortfall(Qk[k] - Pk[k]), _psd_shortfall(Qk[k] + Pk[k])) for k in range(r)])
    Qh = Qk + sigma[:, None, None] * np.eye(q)
    curv = np.empty(r)
    for k in range(r):
        Ak = boxes.directions[k]
        M = Ak.T @ Pk[k] + Pk[k] @ Ak
        form = (q + 3) * _EPS * _fro(np.abs(Ak).T @ np.abs(Pk[k]) + np.abs(Pk[k]) @ np.abs(Ak))
        curv[k] = _psd_shortfall(M) + form if np.any(Pk[k]) else 0.0
    rate_term = _sym(np.tensordot(rates, Qh, axes=(0, 0)))
    # Its rounding (r-term sums of products, then the symmetrisation): bounded entry by entry.
    rate_err = (r + 3) * _EPS * np.tensordot(rates, np.abs(Qh), axes=(0, 0))
    details.update(q_enlargement=sigma.tolist(), curvature_shortfall=curv.tolist(), rates=rates.tolist())
    g_norm = _fro(boxes.G)
    corners, margins = [], []
    for c in range(boxes.corners.shape[0]):
        theta = boxes.corners[c]
        width = boxes.hi[c] - boxes.lo[c]
        curvature = float(np.sum(curv * width * width)) / 4.0
        Pv = P0[None] + np.tensordot(theta, Pk, axes=(1, 0))
        # Rounding of forming P at the corners: |fl(P(theta)) - P(theta)| <= (r + 2) eps (|P0| + sum |theta_k| |P_k|).
        dP = (r + 2) * _EPS * (np.abs(P0)[None] + np.tensordot(np.abs(theta), np.abs(Pk), axes=(1, 0)))
        dp = np.linalg.norm(dP, axis=(1, 2))
        norms = np.abs(np.linalg.eigvalsh(Pv)).max(axis=1) * (1 + 8 * q * _EPS)
        margins.append(curvature)
        perturbation = _perturbation(np.abs(Pv) + dP, norms + dp, boxes)
        for v in range(theta.shape[0]):
            offdiag = dp[v] * g_norm
            extra = curvature + perturbation + 2.0 * _fro(boxes.A[c, v]) * dp[v] + offdiag
            corners.append((Pv[v], boxes.A[c, v], extra * (1 + 1e-12), offdiag, (c, v, theta[v])))
    need = 0.0
    for P, A, extra, offdiag, where in corners:
        t = _least_t(P, A, rate_term, boxes.G, extra)
        if t is None:
            c, v, th = where
            return failed(f"the dissipation LMI fails at corner {v} of cell {c} (theta = {np.round(th, 6).tolist()})")
        need = max(need, t + offdiag)
    for bump in CHECK_BUMPS:
        gamma = float(np.nextafter(np.sqrt(need) * (1 + bump), np.inf))
        if all(
            _corner_ok(P, A, rate_term, rate_err, boxes.G, extra, gamma**2 - offdiag)
            for P, A, extra, offdiag, _ in corners
        ):
            break
    else:
        return failed("the dissipation LMI fails at the corners' common gamma (rounding)")
    center, half = boxes.center, boxes.half
    Pc = P0 + np.tensordot(center, Pk, axes=(0, 0))
    spread = np.tensordot(half, Qh, axes=(0, 0))
    delta = (
        (2 * r + 3) * _EPS * _fro(np.abs(P0) + np.tensordot(np.abs(center), np.abs(Pk), axes=(0, 0)) + np.abs(spread))
    )
    P_lo = _sym(Pc - spread) - delta * np.eye(q)
    P_hi = _sym(Pc + spread) + delta * np.eye(q)
    lam_lo = float(np.linalg.eigvalsh(P_lo)[0])
    details.update(curvature_margin=margins, p_lo_min_eig=lam_lo)
    if not lam_lo > 8 * q * _EPS * _fro(P_lo):
        return failed(f"P_lo = P(theta_c) - sum_k h_k Q_k is not positive definite (smallest eigenvalue {lam_lo:.3g})")
    return PDStorage(P0, Pk, Qh, gamma, P_lo, P_hi, rates, details)


def _solve_pd(cp, boxes, rates, solver, solver_params, d, normalise, floor=None):
    """One cvxpy solve of the conditions of the module docstring; ``(status, P0, Pk, Qk, seconds)``.

    Posed in the state coordinates ``s = D s^`` (``D = diag(d)``, a similarity that balances the corners'
    magnitudes; ``d = 1`` for the raw problem), with ``normalise`` ``P`` scaled by the corners' norm: a congruence of every
    condition, so a feasible point maps to a feasible point exactly (``P = D^-1 P^ D^-1 / scale``); the
    residual's Weyl term ``2 r ||P|| I`` becomes ``2 r kappa D^2`` with ``P^ <= kappa D^2``.
    """
    q, r, l = boxes.q, boxes.r, boxes.G.shape[1]
    inv = 1.0 / d
    A_all = inv[:, None] * boxes.A * d[None, :]
    dirs = inv[:, None] * boxes.directions * d[None, :]
    G = inv[:, None] * boxes.G
    scale = max(float(np.linalg.norm(A_all, 2, axis=(-2, -1)).max()), 1e-300) if normalise else 1.0
    W = scale * np.diag(d * d)
    P0 = cp.Variable((q, q), symmetric=True)
    Pk = [cp.Variable((q, q), symmetric=True) for _ in range(r)]
    Qk = [cp.Variable((q, q), symmetric=True) for _ in range(r)]
    t = cp.Variable(nonneg=True)
    # Curvature slack: A_k^T P_k + P_k A_k >= -tau_k I costs tau_k w_k^2 / 4 in each cell's corner LMIs
    # (the check's margin); tau = 0 is the multi-convexity condition.
    tau = cp.Variable(r, nonneg=True)
    D2 = np.diag(d * d)
    cons = []
    for k in range(r):
        cons += [Qk[k] - Pk[k] >> 0, Qk[k] + Pk[k] >> 0, dirs[k].T @ Pk[k] + Pk[k] @ dirs[k] + tau[k] * D2 >> 0]
    rate_term = sum((float(rates[k]) * Qk[k] for k in range(r)), start=np.zeros((q, q)))
    kappa = cp.Variable(nonneg=True) if boxes.residual > 0 else None
    for c in range(boxes.corners.shape[0]):
        width = boxes.hi[c] - boxes.lo[c]
        curvature = (tau @ (width * width / 4.0)) * D2
        for v, theta in enumerate(boxes.corners[c]):
            Pv = P0 + sum((float(theta[k]) * Pk[k] for k in range(r)), start=np.zeros((q, q)))
            A = A_all[c, v]
            top = A.T @ Pv + Pv @ A + rate_term + W + curvature
            if kappa is not None:
                cons.append(Pv << kappa * np.diag(d * d))
                top = top + 2.0 * boxes.residual * kappa * np.diag(d * d)
            blk = cp.bmat([[top, Pv @ G], [G.T @ Pv, -t * np.eye(l)]])
            cons.append(0.5 * (blk + blk.T) << 0)
    center, half = boxes.center, boxes.half
    Pc = P0 + sum((float(center[k]) * Pk[k] for k in range(r)), start=np.zeros((q, q)))
    # P_lo >= floor (>= 0): the storage's level sets stay comparable to the floor's (its validity region).
    F = np.zeros((q, q)) if floor is None else scale * d[:, None] * _sym(floor) * d[None, :]
    cons.append(Pc - sum((float(half[k]) * Qk[k] for k in range(r)), start=np.zeros((q, q))) >> F)
    prob = cp.Problem(cp.Minimize(t), cons)
    out = solve_sdp(prob, solver, solver_params)
    if out.status not in ACCEPTED_STATUSES or P0.value is None:
        return out.status, None, None, None, out.seconds

    def back(X):
        return inv[:, None] * np.asarray(X) * inv[None, :] / scale

    return (
        out.status,
        back(P0.value),
        np.array([back(X.value) for X in Pk]),
        np.array([back(X.value) for X in Qk]),
        out.seconds,
    )


def min_pd_storage(boxes, rates, *, solver=None, candidates=(), floor=None, **solver_params):
    """Minimise gamma over parameter-dependent storages for ``boxes`` and ``rates`` (module docstring).

    The problem is posed raw, then normalised, then (when the corners are badly scaled, balancing spread
    above ``BADLY_SCALED``) in state coordinates that balance them (:func:`_solve_pd`), and with CLARABEL's
    defaults last raw to the looser :data:`RELAXED_CLARABEL`, until one's answer verifies; only an
    ``"optimal"`` solve is used, and its answer (scaled by ``1 + eta`` for ``eta`` in
    :data:`REPAIR_SCALINGS`, the smallest verified gamma kept) must pass
    :func:`check_pd_storage`. ``candidates`` (``(P0, Pk, Qk)`` triples, e.g. a quadratic storage with
    ``Pk = Qk = 0``) are checked alongside, also when the solve fails (the same check decides); the
    smallest verified gamma wins.

    Parameters
    ----------
    boxes : ParameterBoxes
    rates : array (r,)
    solver : str, optional
        cvxpy solver (default CLARABEL).
    floor : array (q, q), optional
        The SDP asks ``P_lo >= floor`` (default 0): with ``floor = c P_ref`` the level sets of ``P_lo``
        are at most ``1/c`` times those of ``P_ref``'s in ``s^T P s`` (a design choice, not part of the check).
    candidates : sequence of (P0, Pk, Qk)
    **solver_params
        Passed to ``problem.solve``.

    Returns
    -------
    (PDStorage or None, dict)
        The best verified storage and the solve's record (status, seconds, which storage won).
    """
    import cvxpy as cp

    solver = solver or DEFAULT_SOLVER
    q = boxes.q
    d_bal = _vertex_balancing(boxes.A.reshape(-1, q, q))
    formulations = [("raw", np.ones(q), False, solver_params), ("normalised", np.ones(q), True, solver_params)]
    if float(d_bal.max() / d_bal.min()) > BADLY_SCALED:
        formulations.append(("balanced", d_bal, True, solver_params))
    if solver == "CLARABEL" and not solver_params:
        # Larger problems (many parameters, a wide residual) stall short of CLARABEL's default 1e-8 gap and
        # feasibility tolerances; a solve to 1e-7 is tried last. Its answer is re-verified like any other.
        formulations.append(("raw, tolerances 1e-7", np.ones(q), False, RELAXED_CLARABEL))
    info = {"solver": solver, "n_lmis": int(boxes.corners.shape[0] * boxes.corners.shape[1]), "attempts": []}
    best, source = None, None
    for name, d, normalise, params in formulations:
        if best is not None:
            break  # the first formulation whose answer verifies is kept
        status, P0, Pk, Qk, seconds = _solve_pd(cp, boxes, rates, solver, params, d, normalise, floor)
        info["attempts"].append({"scaling": name, "status": status, "seconds": seconds})
        for eta in REPAIR_SCALINGS if P0 is not None else ():
            found = check_pd_storage((1 + eta) * P0, (1 + eta) * Pk, (1 + eta) * Qk, boxes, rates)
            if found.ok and (best is None or found.gamma < best.gamma):
                best, source = found, f"solver ({name}, scaled by 1 + {eta:g})"
            elif not found.ok and best is None:
                info["check"] = found.details.get("failure", "")
    accepted = [a["status"] for a in info["attempts"] if a["status"] in ACCEPTED_STATUSES]
    info["status"] = accepted[0] if accepted else info["attempts"][-1]["status"]
    info["seconds"] = info["solve_time"] = float(sum(a["seconds"] for a in info["attempts"]))
    for i, (C0, Ck, Dk) in enumerate(candidates):
        found = check_pd_storage(C0, Ck, Dk, boxes, rates)
        if found.ok and (best is None or found.gamma < best.gamma):
            best, source = found, f"candidate {i}"
    info["storage_from"] = source
    return best, info


__all__ = ["ParameterBoxes", "PDStorage", "REPAIR_SCALINGS", "check_pd_storage", "min_pd_storage"]
