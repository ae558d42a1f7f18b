"""Convex LMI synthesis of the gains in X = P^-1, Y = K X (``method="lmi"``; the maths is in docs/tuning.md)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._gains import PIGains
from .._limits import resolve_limits
from .._validation import as_float_array, as_positive_float, as_positive_int, check_choice
from .._weights import weighted_channels
from ..exceptions import InputError, InputTypeError, SolverError
from ._method import Conclusion, MethodOutcome, TuningMethod
from ._rates import _box_halfwidths, _e_rows, _rate_limits, rate_limit_check
from ._vertices import JacobianVertices, jacobian_vertices, sound_jacobian_vertices, vertex_gamma

#: The vertex LMIs are imposed "<= -LMI_MARGIN I", the rate limits with a relative
#: margin RATE_MARGIN, so that the solver's tolerance cannot make the returned K miss them.
LMI_MARGIN = 1e-7
RATE_MARGIN = 1e-6
#: Relative slack of the reported synthesis bound over the exact vertex minimum.
BOUND_SLACK = 1e-9
#: Relative margin of "ellipsoid inside the region" (smaller than RATE_MARGIN, so the
#: rate limits still hold on the largest level set inside the region).
BOX_MARGIN = 1e-7


@dataclass(frozen=True, eq=False)
class LMISolution:
    """The synthesis SDP's answer, re-verified: ``K = Y X^-1``, storage ``P = X^-1`` and its exact bound.

    ``gamma_bound`` is the exact smallest gamma of ``P`` at the vertices (times
    ``1 + BOUND_SLACK``), ``gamma_solver`` the solver's ``1/sqrt(zeta)`` of the
    returned stage and ``gamma_optimal`` that of the first stage (max zeta).
    """

    K: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    P: np.ndarray
    gamma_solver: float
    gamma_optimal: float
    gamma_bound: float
    gamma_per_vertex: np.ndarray
    status: str
    solver: str
    stage: str
    constraints: tuple
    vertices: JacobianVertices
    ellipsoid_e_halfwidths: list | None
    ellipsoid_max_rate: list
    rate_limit: list | None

    def __post_init__(self):
        q = self.X.shape[0]
        if self.X.shape != (q, q) or self.P.shape != (q, q) or self.Y.shape != self.K.shape or self.K.shape[1] != q:
            raise InputError(f"LMI solution: X, P (q, q) and K, Y (m, q) do not match: {self.X.shape}, {self.K.shape}")
        if not self.gamma_bound >= self.gamma_per_vertex.max():
            raise InputError("LMI solution: the bound is below its own vertex gammas")

    def to_dict(self):
        """The :attr:`TuneResult.synthesis` entries of the solution (everything but K)."""
        return {
            "X": self.X,
            "Y": self.Y,
            "P": self.P,
            "gamma_solver": self.gamma_solver,
            "gamma_optimal": self.gamma_optimal,
            "gamma_bound": self.gamma_bound,
            "gamma_per_vertex": self.gamma_per_vertex,
            "status": self.status,
            "solver": self.solver,
            "stage": self.stage,
            "constraints": list(self.constraints),
            "vertices": self.vertices.to_dict(),
            "vertices_sound": self.vertices.sound,
            "ellipsoid_e_halfwidths": self.ellipsoid_e_halfwidths,
            "ellipsoid_max_rate": self.ellipsoid_max_rate,
            "rate_limit": self.rate_limit,
        }


@dataclass(frozen=True, eq=False, kw_only=True)
class SynthesisOutcome(MethodOutcome):
    """The synthesised gains and the solution they came from."""

    solution: LMISolution

    def conclude(self, problem, certificates, notes):
        """Compare the synthesis bound with the lmi level; the rate limits on the validity region and on E."""
        sol, plant, region = self.solution, problem.plant, problem.region
        syn = sol.to_dict()
        notes = list(notes)
        # The lmi level (best quadratic storage for this fixed K) can only do better than the
        # synthesis' storage on the same polytope; the other levels use P~ and are looser.
        lmi_cert = certificates.get("lmi")
        if lmi_cert is None:  # the lmi level raised (noted by the re-certification) or was unregistered
            syn["bound_respected"] = None
            notes.append("no certificate at level 'lmi': the synthesis bound is re-verified at the vertices only")
        else:
            syn["bound_respected"] = bool(lmi_cert.feasible and lmi_cert.gamma <= sol.gamma_bound * (1 + 1e-6))
            if not syn["bound_respected"]:
                notes.append("the lmi level's gamma exceeds the synthesis bound (different polytope or solver trouble)")
        syn["gamma_at_levels"] = {name: (c.gamma if c.feasible else None) for name, c in certificates.items()}
        if not sol.vertices.sound:
            notes.append("the polytope's vertices come from entry ranges sampled on the region grid, not sound bounds")
        rc = rate_limit_check(plant, self.gains, region, sol.P, problem.limits)  # P: the storage of the physical s
        rc["storage"] = "synthesis"
        syn["rate_check_on_ellipsoid"] = rate_limit_check(
            plant, self.gains, region, sol.P, problem.limits, level_set=1.0
        )
        message = f"synthesis bound gamma <= {sol.gamma_bound:.6g} ({sol.stage})"
        return Conclusion(rate_check=rc, synthesis=syn, message=message, notes=tuple(notes))


class LMISynthesis(TuningMethod):
    """Convex synthesis of a full K with a certified gamma bound (``method="lmi"``).

    With ``X = P^-1`` and ``Y = K X``, the bounded-real LMI at every vertex of a
    polytope of the closed loop's velocity-form matrices, the rate limits on the
    invariant ellipsoid ``s^T X^-1 s <= 1``, the ellipsoid inside the region and
    the options' constraints; maximise ``zeta = 1/gamma^2``, then (``refine``)
    ``log det X`` at near-optimal zeta. The bound is re-verified without the
    solver at the vertices (docs/tuning.md has the derivation). With
    ``tune(..., weights=)`` the LMI is that of the weighted gain (output
    ``diag(I, W_z) s``, input ``G W_w^-1``); the other constraints stay on the
    physical ``K`` and ``s``.

    Parameters
    ----------
    gain_bound : float, optional
        ``||K||_2 <= gain_bound`` (needed when the plant has no rate limits).
    initial_states : array (k, n + p), optional
        Velocity-form states the invariant ellipsoid must contain.
    refine : {"logdet", None}
        Second stage maximising the ellipsoid at near-optimal gamma.
    refine_tol : float
        Relative loss of zeta the second stage may spend.
    x_min : float
        ``X >= x_min I``.
    vertices : callable, optional
        ``vertices(plant, region) -> JacobianVertices``; default
        :func:`sound_jacobian_vertices` (sound ranges, :func:`mimopi.jacobian_bounds`);
        :func:`jacobian_vertices` gives ranges sampled on the region grid instead.
    u_samples : int
        Grid points per input of the region's ``u_box`` (for the two vertex functions above).
    solver : str, optional
        cvxpy solver (default CLARABEL).
    solver_params : dict, optional
        Passed to the solver.

    See Also
    --------
    DESearch, tune

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> import numpy as np
    >>> method = mp.LMISynthesis(gain_bound=5.0)
    >>> r = mp.tune(uav_guidance(), REGIONS["Omega2"], method=method, limits=None)
    >>> r.synthesis["status"], bool(np.linalg.norm(r.K.K, 2) <= 5.0 * (1 + 1e-6))
    ('optimal', True)
    >>> r.synthesis["constraints"][-1]
    'gain bound ||K||_2 <= 5'
    """

    name = "lmi"
    optimised_level = "lmi"

    def __init__(
        self,
        gain_bound=None,
        initial_states=None,
        refine="logdet",
        refine_tol=1e-3,
        x_min=1e-8,
        vertices=None,
        u_samples=5,
        solver=None,
        solver_params=None,
    ):
        self.gain_bound = None if gain_bound is None else as_positive_float(gain_bound, "gain_bound")
        self.initial_states = None if initial_states is None else _check_states(initial_states)
        self.refine = check_choice(refine, "refine", ("logdet", None))
        self.refine_tol = as_positive_float(refine_tol, "refine_tol")
        self.x_min = as_positive_float(x_min, "x_min")
        if vertices is not None and not callable(vertices):
            raise InputTypeError(
                f"vertices: expected a callable (plant, region) -> JacobianVertices, got {type(vertices).__name__}"
            )
        self.vertices = vertices
        self.u_samples = as_positive_int(u_samples, "u_samples", minimum=2)
        if solver is not None:
            from .._solver import check_solver

            solver = check_solver(solver)
        self.solver = solver
        if solver_params is not None and not isinstance(solver_params, dict):
            raise InputTypeError(f"solver_params: expected a dict, got {type(solver_params).__name__}")
        self.solver_params = None if solver_params is None else dict(solver_params)

    def run(self, problem):
        """Synthesise a full K on the problem's region by the two-stage SDP of this class.

        Parameters
        ----------
        problem : TuningProblem
            ``tune``'s arguments; the synthesis needs structure "full", objective "gamma" and no level
            options, and the plant's rate limits (from ``problem.limits``) or a ``gain_bound``.

        Returns
        -------
        SynthesisOutcome
            ``K = Y X^-1`` and the solution (``X``, ``Y``, ``P = X^-1``, the solver's and the re-verified
            gamma bound, the constraints imposed).

        Raises
        ------
        InputError
            Another structure or objective, a level option, or neither rate limits nor a gain bound.
        """
        if problem.plant.outputs is not None:  # K_P = K_y C_y makes the synthesis bilinear (K = Y X^-1 is full)
            raise InputError(
                f"plant: '{problem.plant.name}' has outputs= (output feedback); method 'lmi' synthesises a "
                "full-state K = Y X^-1, and K_P = K_y C_y is not an LMI in (X, Y): use method='search'"
            )
        if not (isinstance(problem.structure, str) and problem.structure == "full"):
            raise InputError(
                "structure: method 'lmi' synthesises a full K = Y X^-1; use structure='full' (or method='search')"
            )
        if problem.objective.name != "gamma":
            raise InputError(f"objective: method 'lmi' minimises gamma; got {problem.objective.name!r}")
        if problem.level_options:
            name = next(iter(problem.level_options))
            raise InputError(
                f"{name}: not an option of LMISynthesis (method 'lmi'), which certifies no candidates "
                f"at a level; its options are {', '.join(self.option_names())}"
            )
        t = time.perf_counter()
        solution = self._solve(problem.plant, problem.region, problem.limits, problem.weights)
        return SynthesisOutcome(
            gains=PIGains.from_stacked(solution.K, problem.plant.n),
            structure="full",
            timings={"synthesis": time.perf_counter() - t},
            solution=solution,
        )

    def _polytope(self, plant, region):
        if self.vertices is None or self.vertices is sound_jacobian_vertices:
            return sound_jacobian_vertices(plant, region, u_samples=self.u_samples)
        if self.vertices is jacobian_vertices:
            return jacobian_vertices(plant, region, u_samples=self.u_samples)
        return self.vertices(plant, region)

    def _solve(self, plant, region, limits, weights=None):
        import cvxpy as cp

        r = _rate_limits(resolve_limits(plant, limits))
        has_rate = r is not None and np.isfinite(r).any()
        if not has_rate and self.gain_bound is None:
            raise InputError(
                "limits: the LMI synthesis needs rate limits or a gain_bound: without them gamma -> 0 as the gains grow"
            )
        V = self._polytope(plant, region)
        S, G = weighted_channels(weights, plant)  # the weighted gain: output W_s s, input W_w dw/dt
        q, m = plant.q, plant.m
        X = cp.Variable((q, q), symmetric=True)
        Y = cp.Variable((m, q))
        zeta = cp.Variable(nonneg=True)
        rows = _e_rows(plant)
        cons = [X >> self.x_min * np.eye(q)]
        parts = [_vertex_lmis(V, X, Y, zeta, G, S)]
        if has_rate:
            parts.append(_rate_lmis(X, Y, r))
        parts.append(_region_constraints(X, rows, _box_halfwidths(region)))
        if self.gain_bound is not None:
            parts.append(_gain_bound_lmis(X, Y, self.gain_bound))
        if self.initial_states is not None:
            parts.append(_initial_state_lmis(X, self.initial_states))
        cons += [c for part, _ in parts for c in part]
        solver, status, stage, Xv, Yv, zeta_v, zeta_opt = self._two_stages(cons, X, Y, zeta)
        Xv = 0.5 * (Xv + Xv.T)
        K = np.linalg.solve(Xv, Yv.T).T  # K = Y X^-1 (X symmetric)
        K[np.abs(K) < 1e-12 * max(1.0, float(np.abs(K).max()))] = 0.0  # solver round-off, not gains
        P = np.linalg.inv(Xv)
        gamma_v, per_vertex = vertex_gamma(V.D1, V.D2, K, P, G, S)
        # At the exact minimum the bounded-real matrix is singular; the reported bound sits
        # BOUND_SLACK above it so that the inequality holds strictly in floating point.
        gamma_v *= 1 + BOUND_SLACK
        return LMISolution(
            K=K,
            X=Xv,
            Y=Yv,
            P=P,
            gamma_solver=1.0 / np.sqrt(zeta_v),
            gamma_optimal=1.0 / np.sqrt(zeta_opt),
            gamma_bound=gamma_v,
            gamma_per_vertex=per_vertex,
            status=status,
            solver=solver,
            stage=stage,
            constraints=tuple(desc for _, desc in parts),
            vertices=V,
            ellipsoid_e_halfwidths=np.sqrt(np.diag(Xv)[rows]).tolist() if rows is not None else None,
            ellipsoid_max_rate=np.sqrt(np.einsum("jq,qr,jr->j", K, Xv, K)).tolist(),
            rate_limit=None if r is None else r.tolist(),
        )

    def _two_stages(self, cons, X, Y, zeta):
        """Maximise zeta; then (``refine``) log det X at zeta >= (1 - refine_tol) zeta*."""
        import cvxpy as cp

        from .._solver import ACCEPTED_STATUSES, DEFAULT_SOLVER, solve_sdp

        solver = self.solver or DEFAULT_SOLVER
        params = dict(self.solver_params or {})
        status = solve_sdp(cp.Problem(cp.Maximize(zeta), cons), solver, params).status
        if status not in ACCEPTED_STATUSES or zeta.value is None or not zeta.value > 0:
            raise SolverError(f"method 'lmi': the synthesis SDP was not solved ({status}); no gains to return")
        zeta_opt = float(zeta.value)
        stage = "max zeta"
        Xv, Yv, zeta_v = X.value.copy(), Y.value.copy(), zeta_opt
        if self.refine == "logdet":
            refined = cp.Problem(cp.Maximize(cp.log_det(X)), cons + [zeta >= (1 - self.refine_tol) * zeta_opt])
            status2 = solve_sdp(refined, solver, params).status
            if status2 in ACCEPTED_STATUSES and X.value is not None:
                Xv, Yv, zeta_v = X.value.copy(), Y.value.copy(), float(zeta.value)
                stage = f"max log det X at zeta >= (1 - {self.refine_tol:g}) zeta*"
            else:
                stage = f"max zeta (log det refinement not accepted: {status2})"
        return solver, status, stage, Xv, Yv, zeta_v, zeta_opt


def _check_states(initial_states):
    S0 = np.atleast_2d(as_float_array(initial_states, "initial_states"))
    if S0.ndim != 2:
        raise InputError(f"initial_states: expected (k, n + p) velocity-form states, got shape {S0.shape}")
    return S0


def _vertex_lmis(V, X, Y, zeta, G, S):
    """Bounded-real LMI at every vertex: ``[[D1 X + X D1^T + D2 Y + Y^T D2^T + zeta G G^T, X S^T], [S X, -I]] < 0``
    (``S`` the output map of the gain: the identity, or ``diag(I, W_z)`` with weights)."""
    import cvxpy as cp

    q = X.shape[0]
    I_q = np.eye(q)
    GG = G @ G.T
    cons = []
    for D1i, D2i in zip(V.D1, V.D2):
        top = D1i @ X + X @ D1i.T + D2i @ Y + Y.T @ D2i.T + zeta * GG
        blk = cp.bmat([[top, X @ S.T], [S @ X, -I_q]])
        # Strictly negative definite (margin LMI_MARGIN): the vertex re-verification
        # needs Q_i = -(A_i^T P + P A_i + S^T S) > 0, which "<= 0" alone does not give.
        cons.append(0.5 * (blk + blk.T) << -LMI_MARGIN * np.eye(2 * q))
    return cons, f"bounded-real LMI at {V.D1.shape[0]} vertices"


def _rate_lmis(X, Y, r):
    """``|K_j s| <= r_j`` on the ellipsoid: ``[[X, Y_j^T], [Y_j, r_j^2]] >= 0`` for every finite limit."""
    import cvxpy as cp

    cons = []
    for j in np.nonzero(np.isfinite(r))[0]:
        blk = cp.bmat([[X, Y[j : j + 1, :].T], [Y[j : j + 1, :], np.array([[(r[j] * (1 - RATE_MARGIN)) ** 2]])]])
        cons.append(0.5 * (blk + blk.T) >> 0)
    return cons, "rate limits |K_j s| <= r_j on the ellipsoid s^T X^-1 s <= 1"


def _region_constraints(X, rows, h):
    """The ellipsoid inside the box ``|e_i| <= h_i``: ``X_kk <= h_i^2`` (when the rows of e in s are known)."""
    if rows is None:
        return [], "(ellipsoid-in-region not imposed: C is not the identity)"
    return [
        X[k, k] <= (h[i] * (1 - BOX_MARGIN)) ** 2 for i, k in enumerate(rows)
    ], "ellipsoid inside the region (|e_i| <= h_i on it)"


def _gain_bound_lmis(X, Y, gain_bound):
    """``||K|| <= k_max`` from ``X >= t I`` and ``||Y|| <= k_max t``."""
    import cvxpy as cp

    m, q = Y.shape
    t = cp.Variable(nonneg=True)
    cons = [X >> t * np.eye(q), cp.bmat([[gain_bound * t * np.eye(m), Y], [Y.T, gain_bound * t * np.eye(q)]]) >> 0]
    return cons, f"gain bound ||K||_2 <= {gain_bound:g}"


def _initial_state_lmis(X, S0):
    """Each ``s0`` in the ellipsoid: ``[[1, s0^T], [s0, X]] >= 0``."""
    import cvxpy as cp

    q = X.shape[0]
    if S0.shape[1] != q:
        raise InputError(f"initial_states: expected velocity-form states of length {q}, got shape {S0.shape}")
    cons = [cp.bmat([[np.ones((1, 1)), s0[None, :]], [s0[:, None], X]]) >> 0 for s0 in S0]
    return cons, f"ellipsoid contains {S0.shape[0]} initial state(s)"


__all__ = ["LMISynthesis", "LMISolution", "SynthesisOutcome", "LMI_MARGIN", "RATE_MARGIN", "BOUND_SLACK", "BOX_MARGIN"]
