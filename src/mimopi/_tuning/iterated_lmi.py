"""Local refinement of the lmi level's bound in (P, K) jointly, by iterated LMI restriction (``method="iterated-lmi"``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .._certify import certify
from .._gains import PIGains, as_gains
from .._levels import make_level
from .._validation import as_positive_float, as_positive_int
from .._weights import storage_scaling, weighted_channels
from ..exceptions import InputError, InputTypeError
from ._method import Conclusion, MethodOutcome, TuningMethod
from ._rates import rate_limit_check
from ._space import spectral_norms
from ._structures import make_structure
from ._vertices import cell_vertices, vertex_gamma
from .lmi_synthesis import LMI_MARGIN

#: Relative slack on the verified bound of a step (the exact vertex value is singular at the optimum).
STEP_SLACK = 1e-9


@dataclass(frozen=True, eq=False, kw_only=True)
class RefinementOutcome(MethodOutcome):
    """The refined gains, the start they came from and the record of the steps."""

    refinement: dict

    def conclude(self, problem, certificates, notes):
        """Rate limits on the validity region of the lmi level's storage; the refinement record."""
        cert = certificates.get("lmi")
        if cert is not None and cert.feasible:
            rc = rate_limit_check(
                problem.plant, self.gains, problem.region, cert.P, problem.limits, weights=problem.weights
            )
            rc["storage"] = "lmi"
        else:
            rc = {"available": False, "reason": "the lmi level does not certify K"}
        ref = dict(self.refinement)
        ref["gamma_level"] = cert.gamma if cert is not None and cert.feasible else None
        if ref["gamma"] is None:
            message = f"no refinement: {ref['stopped']}"
        else:
            message = f"lmi bound {ref['start_gamma']:.6g} -> {ref['gamma']:.6g} in {ref['steps']} step(s)"
        if self.message:
            message = f"{self.message}; {message}"
        return Conclusion(
            rate_check=rc, synthesis=None, message=message, notes=self.notes + tuple(notes), refinement=ref
        )


class IteratedLMI(TuningMethod):
    """The lmi level's bound minimised over (P, K) jointly by iterated LMI restriction, from a start's gains.

    At every vertex ``A_i(K) = D1_i + D2_i K`` of a polytope of the closed loop
    (the corners of the level's entry ranges, :func:`cell_vertices`) the
    bounded-real inequality ``[[A_i^T P + P A_i + I, P G], [G^T P, -gamma^2 I]] <= 0``
    is bilinear in (P, K) through ``P D2_i K``. Around the current ``(P0, K0)``,
    with ``dP = P - P0`` and ``dK = K - K0``,
    ``P D2 K = P0 D2 K + P D2 K0 - P0 D2 K0 + dP D2 dK``, and the only
    non-convex part is bounded by Young's inequality,
    ``He(dP D2 dK) <= dP dP / tau + tau (D2 dK)^T (D2 dK)``. Replacing it by
    that bound (a Schur complement: an LMI in (P, K, gamma^2)) restricts the
    feasible set, so every step's answer satisfies the true inequality, and the
    current point is feasible for the restriction (``dP = dK = 0`` makes it
    exact), so no step is worse (Boyd, Hast and Astrom, "MIMO PID tuning via
    iterated LMI restriction", Int. J. Robust Nonlinear Control 26(8), 2016:
    a convex-concave procedure). Each step's gamma is re-verified in numpy at
    the vertices; the run stops when a step gains less than ``tol``
    (relative). The final gains are certified by the lmi level itself and
    kept only if that certificate is no worse than the start's.

    Parameters
    ----------
    start : TuningMethod, PIGains or array (m, n + p), optional
        Where to start: a method run first (at ``start_level``; default
        ``DESearch(gain_bound=gain_bound)``, the paper's search) or gains.
    start_level : str
        The level a start method certifies its candidates at ("paper": the
        paper's optimum; the LMI synthesis ignores it).
    gain_bound : float, optional
        ``||K||_2 <= gain_bound`` on every step (without it the bound keeps
        falling as the gains grow, on the UAV as on most models).
    max_steps : int
        Steps at most.
    tol : float
        Stop when a step lowers gamma by less than this fraction.
    solver : str, optional
        cvxpy solver (default CLARABEL).
    max_vertices : int
        Most polytope vertices accepted.

    See Also
    --------
    LMISynthesis, DESearch, tune

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> uav, omega1 = uav_guidance(), REGIONS["Omega1"]
    >>> r = mp.tune(uav, omega1, mp.IteratedLMI(start=K_STAR, gain_bound=5.0, max_steps=5))
    >>> r.level, r.gamma < mp.certify(uav, K_STAR, omega1, level="lmi").gamma
    ('lmi', True)
    """

    name = "iterated-lmi"
    optimised_level = "lmi"

    def __init__(
        self,
        start=None,
        start_level="paper",
        gain_bound=None,
        max_steps=30,
        tol=1e-4,
        solver=None,
        max_vertices=256,
    ):
        if start is not None and not isinstance(start, TuningMethod):
            if isinstance(start, type):
                raise InputTypeError(f"start: expected a TuningMethod object or gains, got the class {start.__name__}")
            if not isinstance(start, PIGains):
                start = np.asarray(start, dtype=float)
        self.start = start
        if not isinstance(start_level, str):
            raise InputTypeError(f"start_level: expected a level name, got {type(start_level).__name__}")
        self.start_level = start_level
        self.gain_bound = None if gain_bound is None else as_positive_float(gain_bound, "gain_bound")
        self.max_steps = as_positive_int(max_steps, "max_steps")
        self.tol = as_positive_float(tol, "tol")
        if solver is not None:
            from .._solver import check_solver

            solver = check_solver(solver)
        self.solver = solver
        self.max_vertices = as_positive_int(max_vertices, "max_vertices")

    def _start_method(self):
        from .de import DESearch

        return self.start if self.start is not None else DESearch(gain_bound=self.gain_bound)

    def run(self, problem):
        """Run the start (or take its gains), then refine them step by step.

        Parameters
        ----------
        problem : TuningProblem
            ``tune``'s arguments; objective "gamma"; the level options are the lmi level's.

        Returns
        -------
        RefinementOutcome
            The refined gains (or the start's, if no step helps) and the record of the steps.
        """
        if problem.objective.name != "gamma":
            raise InputError(f"objective: method 'iterated-lmi' minimises gamma; got {problem.objective.name!r}")
        plant = problem.plant
        structure = make_structure(problem.structure, plant)
        t = time.perf_counter()
        start = self._run_start(problem)
        timings = {"start": time.perf_counter() - t}
        K0 = start.gains
        if not structure.contains(K0.K, tol=1e-9):
            raise InputError(f"start: its gains do not have structure {structure.name!r}; start from gains that do")
        lmi = make_level("lmi", **problem.level_options)
        cert0 = _lmi_certificate(lmi, problem, K0)
        t = time.perf_counter()
        record = {"start_gamma": cert0.gamma, "start_K": K0.to_dict()}
        if not cert0.feasible:
            record.update(gamma=None, steps=0, stopped="the start is not certified at level lmi", history=[])
            return self._outcome(K0, structure, start, timings, record, problem)
        steps = _Steps(plant, problem.region, structure, lmi, self, problem)
        T = storage_scaling(problem.weights, plant)  # a weighted certificate's P is that of s~ = T s
        K, history, stopped, interrupted = steps.iterate(K0.K, T @ cert0.P @ T, cert0.gamma)
        timings["refine"] = time.perf_counter() - t
        gains = PIGains.from_stacked(K, plant.n)
        final = _lmi_certificate(lmi, problem, gains) if history else cert0
        if not (final.feasible and final.gamma <= cert0.gamma):
            stopped += (
                f"; the lmi level gives the refined gains {_g(final)} > the start's {cert0.gamma:.6g}: kept the start"
            )
            gains, final = K0, cert0
        record.update(gamma=final.gamma, steps=len(history), stopped=stopped, history=history)
        record["gain_norm"] = float(spectral_norms(gains.K))
        return self._outcome(gains, structure, start, timings, record, problem, interrupted)

    def _run_start(self, problem):
        """The start's outcome: run the start method at ``start_level``, or wrap the given gains."""
        method = self._start_method()
        if not isinstance(method, TuningMethod):
            gains = as_gains(method, problem.plant)
            return MethodOutcome(gains=gains, structure="given", timings={}, message="", notes=())
        sub = replace(problem, level=self.start_level, level_options={})
        outcome = method.run(sub)
        return replace(outcome, notes=tuple(f"start ({method.name}): {n}" for n in outcome.notes))

    def _outcome(self, gains, structure, start, timings, record, problem, interrupted=False):
        notes = list(start.notes)
        if record["stopped"].startswith("step budget"):
            notes.append(
                f"the refinement was still improving after {self.max_steps} steps: "
                + (
                    "the lmi bound keeps falling as the gains grow (no minimiser without a bound on the gains): give "
                    "gain_bound=..."
                    if self.gain_bound is None
                    else "raise max_steps"
                )
            )
        if self.gain_bound is not None and record.get("gain_norm", 0.0) >= self.gain_bound * (1 - 1e-6):
            notes.append(f"the gain bound ||K||_2 <= {self.gain_bound:g} is active")
        message = ""
        if start.interrupted or interrupted:
            message = start.message or "stopped early: the best gains so far"
        return RefinementOutcome(
            gains=gains,
            structure=structure.name,
            timings=timings,
            history=tuple(start.history) + tuple(record["history"]),
            n_evaluations=start.n_evaluations,
            interrupted=bool(start.interrupted or interrupted),
            theta=structure.from_K(gains.K),
            message=message,
            notes=tuple(notes),
            refinement={**record, "start_method": getattr(self._start_method(), "name", "gains")},
        )


def _level_bounds(level, plant, region):
    """The entry ranges a sound level bounds the region with (its own bounds and options)."""
    from .._bounds._jacobian import JacobianBounds, jacobian_bounds

    if isinstance(level.bounds, JacobianBounds):
        return level.bounds
    o = level.bound_options
    return jacobian_bounds(
        plant,
        region,
        method=level.bounds,
        partition=o.partition,
        u_samples=o.u_samples,
        safety=o.safety,
        interval_budget=o.interval_budget,
    )


def _lmi_certificate(lmi, problem, gains):
    """The lmi level's certificate of ``gains`` with the problem's weights (as ``certify`` gives it)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return certify(problem.plant, gains, problem.region, level=lmi, scope="model", weights=problem.weights)


def _g(cert):
    return f"{cert.gamma:.6g}" if cert.feasible else "not certified"


class _Steps:
    """The restricted SDP of :class:`IteratedLMI`, built once (cvxpy parameters for the linearisation point)."""

    def __init__(self, plant, region, structure, lmi, method, problem):
        self.V = cell_vertices(plant, _level_bounds(lmi, plant, region), method.max_vertices)
        self.S, self.G = weighted_channels(problem.weights, plant)  # the weighted gain's output and input maps
        self.structure, self.method, self.problem = structure, method, problem
        self.m, self.q = plant.m, plant.q
        self._build()

    def _build(self):
        import cvxpy as cp

        q, m, l = self.q, self.m, self.G.shape[1]  # noqa: E741
        s = self.structure
        self.P0 = cp.Parameter((q, q), symmetric=True)
        self.K0 = cp.Parameter((m, q))
        self.tau = cp.Parameter(pos=True)
        self.tau_inv = cp.Parameter(pos=True)
        self.P = cp.Variable((q, q), symmetric=True)
        self.theta = cp.Variable(s.n_params)
        self.t = cp.Variable()
        K = cp.reshape(s.offset + s.T @ self.theta, (m, q), order="C")
        self.K = K
        dP, dK = self.P - self.P0, K - self.K0
        PG = self.P @ self.G
        cons = [self.P >> 1e-9 * np.eye(q)]
        Z = np.zeros
        for D1, D2 in zip(self.V.D1, self.V.D2):
            lin = self.P0 @ D2 @ K + self.P @ D2 @ self.K0 - self.P0 @ D2 @ self.K0
            M = D1.T @ self.P + self.P @ D1 + lin + lin.T + self.S.T @ self.S
            E = D2 @ dK
            blk = cp.bmat(
                [
                    [M, PG, dP, E.T],
                    [PG.T, -self.t * np.eye(l), Z((l, q)), Z((l, q))],
                    [dP, Z((q, l)), -self.tau * np.eye(q), Z((q, q))],
                    [E, Z((q, l)), Z((q, q)), -self.tau_inv * np.eye(q)],
                ]
            )
            cons.append(0.5 * (blk + blk.T) << -LMI_MARGIN * np.eye(blk.shape[0]))
        if self.method.gain_bound is not None:
            cons.append(cp.sigma_max(K) <= self.method.gain_bound)
        self.sdp = cp.Problem(cp.Minimize(self.t), cons)
        self.D2_norm = max(float(np.linalg.norm(D2, 2)) for D2 in self.V.D2) or 1.0

    def _solve(self, P0, K0, tau):
        from .._solver import ACCEPTED_STATUSES, DEFAULT_SOLVER, solve_sdp

        self.P0.value, self.K0.value = 0.5 * (P0 + P0.T), K0
        self.tau.value, self.tau_inv.value = tau, 1.0 / tau
        status = solve_sdp(self.sdp, self.method.solver or DEFAULT_SOLVER, {}).status
        if status not in ACCEPTED_STATUSES or self.P.value is None or self.theta.value is None:
            return None, None, status
        return 0.5 * (self.P.value + self.P.value.T), self.structure.to_K(self.theta.value), status

    def iterate(self, K, P, gamma):
        """Steps from ``(K, P)`` with verified bound ``gamma``: (K, history, why it stopped, interrupted)."""
        history, t0 = [], self.problem.t0
        tau = float(np.linalg.norm(P, 2)) / (self.D2_norm * max(float(np.linalg.norm(K, 2)), 1.0))
        deadline = None if self.problem.max_seconds is None else t0 + self.problem.max_seconds
        try:
            for step in range(1, self.method.max_steps + 1):
                if deadline is not None and time.perf_counter() > deadline:
                    return K, history, "time budget max_seconds spent", True
                P_new, K_new, status = self._solve(P, K, tau)
                if P_new is None:
                    return K, history, f"the step's SDP was not solved ({status})", False
                g_new, _ = vertex_gamma(self.V.D1, self.V.D2, K_new, P_new, self.G, self.S)
                g_new *= 1 + STEP_SLACK
                if not g_new < gamma * (1 - self.method.tol):
                    return K, history, f"converged (a step gains less than tol = {self.method.tol:g})", False
                dK = float(np.linalg.norm(self.V.D2[0] @ (K_new - K), 2))
                dP = float(np.linalg.norm(P_new - P, 2))
                if dK > 0 and dP > 0:  # the Young bound is tightest at tau = |dP| / |D2 dK|
                    tau = float(np.clip(dP / dK, tau / 10, tau * 10))
                K, P, gamma = K_new, P_new, g_new
                rec = {
                    "stage": "refine",
                    "iteration": step,
                    "n_evaluations": 0,
                    "best_value": float(np.log(gamma)),
                    "best_objective": float(gamma),
                    "elapsed": time.perf_counter() - t0,
                }
                history.append(rec)
                if self.problem.callback is not None and self.problem.callback(rec):
                    return K, history, "stopped by the callback", True
        except KeyboardInterrupt:
            return K, history, "interrupted (Ctrl-C)", True
        return K, history, f"step budget max_steps = {self.method.max_steps} spent", False


__all__ = ["IteratedLMI", "RefinementOutcome"]
