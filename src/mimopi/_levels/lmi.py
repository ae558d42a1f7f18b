"""Level ``lmi``: the best quadratic storage over the polytope (an SDP)."""

from __future__ import annotations

import numpy as np

from .._bounds import DEFAULT_INTERVAL_BUDGET, DEFAULT_MAX_VERTICES, DEFAULT_U_SAMPLES
from .._gains import as_gains
from .._linalg import spectral_abscissa, spectral_norm
from .._sdp import min_gain_storage, verified_gamma
from .._sdp._storage import _check_assembly
from .._sdp._vertices import AutoVertices, as_vertex_selection
from .._solver import ACCEPTED_STATUSES, DEFAULT_SOLVER, check_solver
from .._validity import validity_region
from ..exceptions import InputError, InputTypeError
from ._common import (
    _bound_word,
    _decrease,
    _grid_failed_reason,
    _lyapunov_at_origin,
    _not_hurwitz_reason,
    _perturbation,
)
from ._sound import _SoundLevel


class LMILevel(_SoundLevel):
    """The best quadratic storage over the polytope that contains every ``A_K(e, u)`` (an SDP).

    Minimise ``gamma^2`` over ``P > 0`` with
    ``[[A_i^T P + P A_i + I, P G], [G^T P, -gamma^2 I]] <= 0`` at every vertex
    ``A_i`` (plus a term for the norm-bounded residual), assembled for the
    conic solver directly or through cvxpy (Boyd, El Ghaoui, Feron and Balakrishnan 1994). Only an ``"optimal"`` solve
    is accepted, and its ``(P, gamma)`` is re-verified in numpy; the lyapunov
    level's storage ``(2/mu) P~`` is checked alongside, so ``gamma_lmi <=
    gamma_lyapunov`` whenever that level certifies. The certificate keeps P,
    the vertices and the solver status (:attr:`Certificate.solver`).

    Parameters
    ----------
    solver : str, optional
        cvxpy solver name (default CLARABEL).
    solver_params : dict, optional
        Passed straight to ``problem.solve`` (e.g. ``{"max_iter": 50}``), or set
        on CLARABEL's settings by the direct assembly; extra keyword arguments
        not known to the level are added to it.
    assembly : {"direct", "cvxpy"}, optional
        How the SDP reaches the solver. ``"direct"`` (the default for CLARABEL):
        every vertex's LMI assembled in one stacked pass as CLARABEL's sparse
        conic data; ``"cvxpy"`` (the default, and the only choice, for any other
        solver): cvxpy expressions, one vertex at a time. The same SDP, solved,
        classified and verified alike; the direct one skips cvxpy's compilation.
    bounds, max_vertices, include_rates, partition, u_samples, safety, interval_budget, polytope
        The bounds and the polytope, as in :class:`LyapunovLevel`.
    vertices : VertexSelection, optional
        Which vertex LMIs the SDP is solved on: :class:`AllVertices` (one solve),
        :class:`ActiveSet` (a few, then the violated ones added until every vertex
        passes the numpy check) or the default :class:`AutoVertices` (all up to 64
        vertices, the active set beyond). A storage is a certificate only when it
        passes the check at every vertex, whichever is used;
        ``details["vertex_selection"]`` records the rounds and the vertices used.
    **extra_solver_params
        Added to ``solver_params``.

    See Also
    --------
    certify : ``certify(plant, K, region, level="lmi")``.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.LMILevel().certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
    >>> c.feasible, round(c.gamma, 3), c.solver["status"]
    (True, 2.333, 'optimal')
    """

    name = "lmi"

    def __init__(
        self,
        solver=None,
        solver_params=None,
        bounds="auto",
        max_vertices=DEFAULT_MAX_VERTICES,
        include_rates=True,
        partition=1,
        u_samples=DEFAULT_U_SAMPLES,
        safety=2.0,
        interval_budget=DEFAULT_INTERVAL_BUDGET,
        polytope=None,
        assembly=None,
        vertices=None,
        **extra_solver_params,
    ):
        super().__init__(
            bounds=bounds,
            max_vertices=max_vertices,
            include_rates=include_rates,
            partition=partition,
            u_samples=u_samples,
            safety=safety,
            interval_budget=interval_budget,
            polytope=polytope,
        )
        if solver is not None:
            solver = check_solver(solver)
        if solver_params is not None and not isinstance(solver_params, dict):
            raise InputTypeError(f"solver_params: expected a dict, got {type(solver_params).__name__}")
        self.solver = solver
        self.assembly = _check_assembly(assembly, solver or DEFAULT_SOLVER)
        self.solver_params = {**(solver_params or {}), **extra_solver_params}
        self.vertices = AutoVertices() if vertices is None else as_vertex_selection(vertices)

    def __repr__(self):
        return (
            f"LMILevel(solver={self.solver or DEFAULT_SOLVER!r}, assembly={self.assembly!r}, "
            f"bounds={self.bound_method!r}, max_vertices={self.max_vertices}, vertices={self.vertices!r})"
        )

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        setup = self._prepare(plant, gains, region)
        A0, G, poly, alpha0 = setup.A0, setup.G, setup.polytope, setup.alpha0
        if not alpha0 < 0:
            return self._result(plant, gains, region, setup, feasible=False, reason=_not_hurwitz_reason(alpha0))
        P_tilde, R = _lyapunov_at_origin(A0)
        fields = dict(R=R, P_tilde=P_tilde)
        if setup.bounds.failed:
            return self._result(
                plant, gains, region, setup, feasible=False, reason=_grid_failed_reason(setup.bounds), **fields
            )
        V = poly.vertices
        if poly.sampled and V.shape[0] > self.max_vertices:
            raise InputError(
                f"bounds: 'grid' uses every sample as a vertex ({V.shape[0]} > max_vertices={self.max_vertices}); "
                "use sound bounds or fewer samples"
            )
        alpha_v = spectral_abscissa(V)
        if not float(alpha_v.max()) < 0:
            i = int(np.argmax(alpha_v))
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=False,
                details={"vertex_alpha_max": float(alpha_v.max())},
                reason=(
                    f"vertex {i} of the polytope is not Hurwitz (spectral abscissa {alpha_v[i]:.4g}): no common "
                    "quadratic storage exists over it"
                ),
                **fields,
            )
        # The lyapunov level's storage (2/mu) P~ is a feasible point of the same LMI: it is checked
        # exactly as LyapunovLevel checks it, so gamma_lmi <= gamma_lyapunov whenever that level certifies,
        # and it still certifies when the solver fails (its answer is then not used at all).
        mu = float(_decrease(P_tilde, V)) - _perturbation(P_tilde, poly)
        candidates, lyap = [], None
        if mu > 0:
            P_y = (2.0 / mu) * P_tilde
            candidates = [P_y]
            g_y, _ = verified_gamma(
                P_y,
                2.0 * float(spectral_norm(P_tilde @ G)) / mu,
                V,
                G,
                poly.residual,
                residual_matrix=poly.residual_matrix,
            )
            if g_y is not None:
                lyap = (g_y, P_y)

        def solve(idx):
            return min_gain_storage(
                V[idx],
                G,
                poly.residual,
                solver=self.solver,
                P_guess=2.0 * P_tilde,
                candidates=candidates,
                residual_matrix=poly.residual_matrix,
                assembly=self.assembly,
                **self.solver_params,
            )

        res, selection = self.vertices.solve(
            solve, V, G, poly.residual, residual_matrix=poly.residual_matrix, start=2.0 * P_tilde
        )
        solver_info = res.to_dict()
        details = {"lmi": solver_info, "mu_lyapunov": mu, "vertex_selection": selection}
        if res.ok and (lyap is None or res.gamma <= lyap[0]):
            validity = validity_region(plant, gains, region, res.P, res.gamma, include_rates=self.include_rates)
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=True,
                P=res.P,
                gamma=res.gamma,
                validity=validity,
                reason=(
                    f"LMI feasible at all {poly.n_vertices} vertices ({res.solver}: {res.status}"
                    f"{_solved_on(selection)}, verified in numpy; {_bound_word(setup.bounds)})"
                ),
                closed_form_gamma=res.gamma,
                solver=solver_info,
                details=details,
                **fields,
            )
        if res.status not in ACCEPTED_STATUSES:
            failure = (
                f"solver {res.solver} returned status '{res.status}' (an inaccurate or failed solve is never used)"
            )
        elif not res.ok:
            failure = f"the solver's storage fails the floating-point check ({res.details.get('verification', '')})"
        else:
            failure = f"the solver's verified gamma {res.gamma:.6g} is larger"
        if lyap is None:
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=False,
                reason=f"{failure}: not certified",
                solver=solver_info,
                details=details,
                **fields,
            )
        g_y, P_y = lyap
        solver_info = {**solver_info, "storage_from": "lyapunov storage (2/mu) P~", "gamma": g_y}
        details["lmi"] = solver_info
        validity = validity_region(plant, gains, region, P_y, g_y, include_rates=self.include_rates)
        return self._result(
            plant,
            gains,
            region,
            setup,
            feasible=True,
            P=P_y,
            gamma=g_y,
            validity=validity,
            reason=(
                f"{failure}; certified with the lyapunov level's storage (2/mu) P~ (mu = {mu:.4g}), a feasible "
                f"point of the same LMI, verified in numpy at all {poly.n_vertices} vertices ({_bound_word(setup.bounds)})"
            ),
            closed_form_gamma=g_y,
            solver=solver_info,
            details=details,
            **fields,
        )


def _solved_on(selection):
    """``", solved on k of the vertices in r rounds"`` when the SDP did not take them all."""
    if selection["used"] == selection["total"]:
        return ""
    rounds = selection["rounds"]
    return f", solved on {selection['used']} of them in {rounds} round{'s' if rounds > 1 else ''}"
