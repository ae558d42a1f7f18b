"""Semidefinite programs solved with cvxpy (CLARABEL by default, no licensed solver).

``paper_evp`` solves the paper's eq. (EVPs) exactly as printed; the tests use
it to confirm the closed form ``gamma = 2 (1 - S/L) ||P~ G||``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_SOLVER = "CLARABEL"

#: Solver statuses accepted as a certificate; anything else (``optimal_inaccurate``
#: included) is reported as a failed solve.
ACCEPTED_STATUSES = ("optimal",)


@dataclass(frozen=True)
class SDPResult:
    value: float | None
    status: str
    solver: str
    variables: dict


def _solve(problem, solver, solver_params):
    import cvxpy as cp

    solver = solver or DEFAULT_SOLVER
    try:
        problem.solve(solver=solver, **(solver_params or {}))
    except cp.error.SolverError as exc:
        return f"solver_error: {str(exc).splitlines()[0]}", solver
    return problem.status, solver


def paper_evp(P_tilde, G, factor, *, epsilon=None, solver=None, **solver_params):
    """Solve eq. (EVPs): ``min gamma`` s.t. ``[[0, 2c P~G], [2c G^T P~, 0]] <= gamma I``.

    Parameters
    ----------
    P_tilde : array (q, q)
        Solution of ``A_K(0)^T P + P A_K(0) + I = 0``.
    G : array (q, l)
    factor : float
        ``c = 1 - S_K(Omega)/L_K(Omega)``.
    epsilon : float, optional
        Solve instead the Theorem's form at fixed ``epsilon_K > 1``:
        ``min gamma^2`` s.t. ``[[(1 - eps) I, P G], [G^T P, -gamma^2 I]] <= 0``
        with ``P = eps c P~`` (equal to eq. (EVPs) at eps = 2).
    solver : str, optional
        cvxpy solver name (default CLARABEL); ``solver_params`` pass straight through.

    Returns
    -------
    SDPResult
    """
    import cvxpy as cp

    P_tilde = np.asarray(P_tilde, dtype=float)
    G = np.asarray(G, dtype=float)
    q, l = G.shape
    if epsilon is None:
        B = 2.0 * float(factor) * (P_tilde @ G)
        gamma = cp.Variable()
        Z = np.zeros
        lhs = cp.bmat([[Z((q, q)), B], [B.T, Z((l, l))]])
        prob = cp.Problem(cp.Minimize(gamma), [lhs << gamma * np.eye(q + l)])
        status, used = _solve(prob, solver, solver_params)
        value = float(gamma.value) if status in ACCEPTED_STATUSES else None
        return SDPResult(value, status, used, {"gamma": value})
    eps = float(epsilon)
    if not eps > 1:
        raise ValueError(f"epsilon: must be > 1, got {eps}")
    P = eps * float(factor) * P_tilde
    t = cp.Variable()  # gamma^2
    PG = P @ G
    lhs = cp.bmat([[(1 - eps) * np.eye(q), PG], [PG.T, -t * np.eye(l)]])
    prob = cp.Problem(cp.Minimize(t), [(lhs + lhs.T) / 2 << 0])
    status, used = _solve(prob, solver, solver_params)
    value = float(np.sqrt(t.value)) if status in ACCEPTED_STATUSES else None
    return SDPResult(value, status, used, {"gamma2": None if value is None else value**2})


def certificate_evp(certificate, plant, **kwargs):
    """Re-solve a paper-level certificate's eq. (EVPs) with cvxpy (``kwargs`` to :func:`paper_evp`)."""
    from .closedloop import disturbance_matrix

    if certificate.level != "paper" or certificate.convention != "theorem":
        raise ValueError("certificate: only a level 'paper', convention 'theorem' certificate has this EVP")
    if not certificate.feasible:
        raise ValueError("certificate: not feasible, the EVP has no meaning (L_K(Omega) >= 0)")
    factor = 1.0 - certificate.S / certificate.L
    return paper_evp(certificate.P_tilde, disturbance_matrix(plant), factor, **kwargs)


def check_solver(solver, name="solver"):
    """An installed cvxpy solver's name (upper case), or a one-line ValueError listing the installed ones."""
    import cvxpy as cp

    if not isinstance(solver, str):
        raise TypeError(f"{name}: expected a cvxpy solver name, got {type(solver).__name__}")
    installed = cp.installed_solvers()
    if solver.upper() not in installed:
        raise ValueError(f"{name}: {solver!r} is not installed; available: {', '.join(installed)}")
    return solver.upper()
