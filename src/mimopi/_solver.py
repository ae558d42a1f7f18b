"""The one way mimopi solves a semidefinite program: classified, never trusted blindly.

Every SDP (the paper's EVP, the lmi level's storage, the synthesis) goes through
:func:`solve_sdp` (a cvxpy problem) or :func:`solve_clarabel` (a problem assembled
directly for CLARABEL's API), which return the solver's status instead of raising on
solver trouble. Only an ``"optimal"`` status is accepted; whatever a solver returns is
re-verified in numpy by the caller before it is called a certificate.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

from .exceptions import InputError, InputTypeError, SolverError

#: Solver used when none is named (interior point, open source, shipped with cvxpy).
DEFAULT_SOLVER = "CLARABEL"

#: Solver statuses accepted as a solution; anything else (``optimal_inaccurate``
#: included) is reported as a failed solve.
ACCEPTED_STATUSES = ("optimal",)


@dataclass(frozen=True)
class SolveOutcome:
    """What a solve returned: ``status`` (cvxpy's, or ``"solver_error: ..."``), the solver, time, iterations."""

    status: str
    solver: str
    seconds: float
    iterations: int | None = None

    @property
    def accepted(self):
        """True for an accepted status (the variables then hold the solution)."""
        return self.status in ACCEPTED_STATUSES


def solve_sdp(problem, solver=None, solver_params=None):
    """Solve a cvxpy ``problem`` and classify the outcome.

    Parameters
    ----------
    problem : cvxpy.Problem
    solver : str, optional
        An installed cvxpy solver (default :data:`DEFAULT_SOLVER`).
    solver_params : dict, optional
        Passed straight to ``problem.solve``.

    Returns
    -------
    SolveOutcome
        A solver failure is a status (``"solver_error: ..."``), not an exception.

    Raises
    ------
    InputError
        When the solver rejects ``solver_params`` (the caller's mistake).
    """
    import cvxpy as cp

    solver = solver or DEFAULT_SOLVER
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # An inaccurate solve is reported through its status, not a warning.
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **(solver_params or {}))
        status = str(problem.status)
    except cp.error.SolverError as exc:
        status = f"solver_error: {str(exc).splitlines()[0]}"
    except (TypeError, ValueError) as exc:
        text = str(exc).splitlines()[0]
        if "NaN or Inf" in text or not solver_params:
            # Not the caller's options (there may be none): the problem's own numbers overflowed.
            raise SolverError(
                f"the SDP cannot be formed in floating point ({text}): the gains or Jacobians are too large"
            ) from None
        raise InputError(f"solver_params: {solver} rejected them ({text})") from None
    seconds = time.perf_counter() - t0
    iterations = None
    try:
        stats = problem.solver_stats
        if stats is not None and stats.num_iters is not None:
            iterations = int(stats.num_iters)
    except Exception:  # pragma: no cover - solver-dependent
        pass
    return SolveOutcome(status=status, solver=solver, seconds=seconds, iterations=iterations)


#: CLARABEL's statuses in cvxpy's words (cvxpy's own map, so both routes classify a solve the same way).
CLARABEL_STATUSES = {
    "Solved": "optimal",
    "PrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostSolved": "optimal_inaccurate",
    "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit",
    "MaxTime": "user_limit",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
}


def _clarabel_settings(solver_params):
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in (solver_params or {}).items():
        if key == "verbose":
            value = bool(value)
        try:
            setattr(settings, key, value)
        except (AttributeError, TypeError) as exc:
            raise InputError(f"solver_params: CLARABEL rejected {key!r} ({str(exc).splitlines()[0]})") from None
    return settings


def solve_clarabel(c, A, b, cones, solver_params=None):
    """Solve ``min c^T x`` s.t. ``A x + s = b``, ``s`` in ``cones`` with CLARABEL's own API and classify it.

    The problem assembled directly (:class:`mimopi._sdp.DirectClarabel`), classified as :func:`solve_sdp`
    classifies cvxpy's solve of the same problem: the same status words, only ``"optimal"`` accepted.

    Returns
    -------
    (SolveOutcome, ndarray or None)
        The outcome and the solver's ``x`` (None when the solver returned none).

    Raises
    ------
    SolverError
        When the data are not finite (the problem cannot be formed in floating point).
    InputError
        When CLARABEL rejects ``solver_params``.
    """
    import clarabel
    import numpy as np
    from scipy import sparse

    settings = _clarabel_settings(solver_params)
    if not (np.isfinite(A.data).all() and np.isfinite(b).all() and np.isfinite(c).all()):
        raise SolverError(
            "the SDP cannot be formed in floating point (NaN or Inf): the gains or Jacobians are too large"
        )
    t0 = time.perf_counter()
    n = A.shape[1]
    try:
        sol = clarabel.DefaultSolver(sparse.csc_matrix((n, n)), c, A, b, cones, settings).solve()
        status = CLARABEL_STATUSES.get(str(sol.status), "solver_error")
        if status == "solver_error":
            status = f"solver_error: CLARABEL returned {sol.status}"
        x = np.asarray(sol.x, dtype=float) if sol.x is not None else None
        iterations = int(sol.iterations)
    except BaseException as exc:  # the Rust side panics on malformed data (a pyo3 PanicException)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        status, x, iterations = (
            f"solver_error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
            None,
            None,
        )
    seconds = time.perf_counter() - t0
    return SolveOutcome(status=status, solver="CLARABEL", seconds=seconds, iterations=iterations), x


def check_solver(solver, name="solver"):
    """An installed cvxpy solver's name (upper case), or a one-line error listing the installed ones."""
    import cvxpy as cp

    if not isinstance(solver, str):
        raise InputTypeError(f"{name}: expected a cvxpy solver name, got {type(solver).__name__}")
    installed = cp.installed_solvers()
    if solver.upper() not in installed:
        raise InputError(f"{name}: {solver!r} is not installed; available: {', '.join(installed)}")
    return solver.upper()


__all__ = [
    "DEFAULT_SOLVER",
    "ACCEPTED_STATUSES",
    "CLARABEL_STATUSES",
    "SolveOutcome",
    "solve_sdp",
    "solve_clarabel",
    "check_solver",
]
