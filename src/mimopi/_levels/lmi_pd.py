"""Level ``lmi-pd``: a parameter-dependent storage ``P(theta) = P_0 + sum_k theta_k P_k`` over the parameter boxes."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from .._bounds import DEFAULT_INTERVAL_BUDGET, DEFAULT_U_SAMPLES, ParameterPolytope
from .._bounds._parameter_polytope import _cached, _spectral_bound
from .._bounds._parameter_rates import DEFAULT_RATE_BUDGET, parameter_slopes
from .._bounds._parameterisation import DEFAULT_AFFINE_BUDGET, DEFAULT_PD_MAX_PARAMETERS
from .._bounds._polytope import _residual_matrix
from .._closedloop import compose
from .._gains import as_gains
from .._interval import IntervalError
from .._sdp._pd_storage import ParameterBoxes, min_pd_storage
from .._solver import check_solver
from .._validation import as_float_array, as_positive_float, as_positive_int
from .._validity import validity_region
from ..exceptions import InputError, InputTypeError
from ._common import _bound_word, _grid_failed_reason, _lyapunov_at_origin, _not_hurwitz_reason
from ._sound import _SoundLevel
from .lmi import LMILevel

_EPS = 2.0**-52

#: Corners of the parameter boxes at most (cells x 2^r): each is an LMI of the SDP.
MAX_PD_CORNERS = 1024


class LMIPDLevel(_SoundLevel):
    """A parameter-dependent storage ``V(s) = 1/2 s^T P(theta) s`` with ``P(theta) = P_0 + sum_k theta_k P_k``.

    ``theta`` are the parameters of :class:`~mimopi.ParameterPolytope` (``A_K = A_0 + sum_k theta_k
    A_k`` on every cell's box of ``theta``, plus a norm-bounded residual). Their rates
    ``d theta/dt = d theta/de de/dt + d theta/du du/dt`` are bounded on the validity region: the
    slopes ``|d theta_k/dx_j|`` by interval differentiation over the box (of the declared ``theta``,
    or of the plant's ``jac_e``/``jac_u`` for parameters found from the span), and ``de/dt``,
    ``du/dt = K s`` on the level set. The SDP (docs/levels.md) imposes the dissipation LMI at every
    corner of every cell's box with the rate term ``sum_k nu_k Q_k`` (``Q_k >= +-P_k``), the
    multi-convexity conditions ``A_k^T P_k + P_k A_k >= 0`` (Gahinet, Apkarian and Chilali 1996) and
    ``P(theta) >= P_lo > 0``; its answer is re-checked in numpy. The rate bound ``nu`` is fixed
    before the solve (by default the rates on the quadratic ``lmi`` storage's validity region, else
    on that of the storage for frozen parameters); the
    certificate's level is then capped where the rates could leave it, so the bound is guaranteed,
    not assumed. The validity region is stated with ``P_hi >= P(theta)`` for the initial states
    (:attr:`Certificate.P`) and ``P_lo <= P(theta)`` for what the level set contains. Since
    ``P_k = 0`` is feasible and the quadratic storage is checked alongside, ``gamma`` is never above
    the ``lmi`` level's on the same parameterised polytope.

    Parameters
    ----------
    rate_bound : "auto" or float or array_like (r,)
        ``nu_k >= 0``, the bound of ``|d theta_k/dt|`` the SDP is solved for; "auto" takes the rates on
        the quadratic storage's validity region, or where that level fails, on the validity region of
        the parameter-dependent storage for frozen parameters (rates 0).
    parameters, max_parameters, budget
        The parameterisation, as in :class:`~mimopi.ParameterPolytope`.
    rate_budget : int
        Sub-boxes of the interval differentiation of the parameters.
    rate_fraction : float
        With ``rate_bound="auto"``: the fraction of the quadratic storage's rates solved for (below 1 a
        smaller gamma on a smaller validity region, which is capped where the rates could exceed it).
    level_fraction : float in [0, 1)
        With ``rate_bound="auto"``, the SDP asks ``P_lo >= level_fraction P_start`` (``P_start`` the storage
        the rates come from), so the validity level is at least about that fraction of the starting
        storage's; 0 lets the storage's level sets grow freely (the gamma can only drop, the region shrink).
    solver, solver_params, bounds, include_rates, partition, u_samples, safety, interval_budget
        As in :class:`LMILevel`.

    See Also
    --------
    LMILevel : the best quadratic storage over the same polytope.

    Examples
    --------
    ``de/dt = -e - e^3 + u`` with the declared parameter ``theta = e^2`` (the Jacobian is ``-1 - 3 theta``):

    >>> import numpy as np
    >>> import mimopi as mp
    >>> params = mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-3.0]]], names=["e^2"])
    >>> plant = mp.Plant(lambda e, u: -e - e**3 + u, 1, 1, [[1.0]], jac_e=lambda e, u: (-1 - 3 * e**2)[:, :, None],
    ...                  jac_u=lambda e, u: np.ones((e.shape[0], 1, 1)), parameters=params)
    >>> c = mp.certify(plant, [[-1.0, -1.0]], mp.Box([-1.0], [1.0]), level="lmi-pd")
    >>> q = mp.certify(plant, [[-1.0, -1.0]], mp.Box([-1.0], [1.0]), level="lmi", polytope=mp.ParameterPolytope())
    >>> c.feasible, bool(c.gamma <= q.gamma)
    (True, True)
    """

    name = "lmi-pd"
    #: It solves level lmi first, then a larger SDP: tuning's table of every level leaves it out.
    compared = False

    def __init__(
        self,
        rate_bound="auto",
        parameters="auto",
        max_parameters=DEFAULT_PD_MAX_PARAMETERS,
        budget=DEFAULT_AFFINE_BUDGET,
        rate_budget=DEFAULT_RATE_BUDGET,
        rate_fraction=1.0,
        level_fraction=0.5,
        solver=None,
        solver_params=None,
        bounds="auto",
        include_rates=True,
        partition=1,
        u_samples=DEFAULT_U_SAMPLES,
        safety=2.0,
        interval_budget=DEFAULT_INTERVAL_BUDGET,
    ):
        # Every corner is an LMI of the SDP: no parameter is moved to the residual by a vertex cap.
        polytope = ParameterPolytope(parameters, max_parameters, budget, max_vertices=10**9)
        super().__init__(
            bounds=bounds,
            include_rates=include_rates,
            partition=partition,
            u_samples=u_samples,
            safety=safety,
            interval_budget=interval_budget,
            polytope=polytope,
        )
        if isinstance(rate_bound, str):
            if rate_bound != "auto":
                raise InputError(f"rate_bound: expected 'auto' or nonnegative numbers, got {rate_bound!r}")
        else:
            rate_bound = as_float_array(rate_bound, "rate_bound")
            if rate_bound.ndim > 1 or not np.all(np.isfinite(rate_bound)) or np.any(rate_bound < 0):
                raise InputError("rate_bound: expected 'auto', a nonnegative number or one per parameter")
        self.rate_bound = rate_bound
        self.rate_budget = as_positive_int(rate_budget, "rate_budget")
        self.rate_fraction = as_positive_float(rate_fraction, "rate_fraction")
        self.level_fraction = as_positive_float(level_fraction, "level_fraction", strict=False)
        if self.level_fraction >= 1.0:
            raise InputError(f"level_fraction: expected a number in [0, 1), got {level_fraction!r}")
        if not isinstance(rate_bound, str) and rate_fraction != 1.0:
            raise InputError("rate_fraction: it scales rate_bound='auto' only; give the rates instead")
        if solver is not None:
            solver = check_solver(solver)
        if solver_params is not None and not isinstance(solver_params, dict):
            raise InputTypeError(f"solver_params: expected a dict, got {type(solver_params).__name__}")
        self.solver = solver
        self.solver_params = dict(solver_params or {})

    def __repr__(self):
        return f"LMIPDLevel(rate_bound={self.rate_bound!r}, parameters={self.polytope.parameters!r})"

    def _quadratic(self):
        opts = self.bound_options
        return LMILevel(
            solver=self.solver,
            solver_params=self.solver_params,
            bounds=self.bounds,
            include_rates=self.include_rates,
            partition=opts.partition,
            u_samples=opts.u_samples,
            safety=opts.safety,
            interval_budget=opts.interval_budget,
            polytope=self.polytope,
        )

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        setup = self._prepare(plant, gains, region)
        jb = setup.bounds
        if not jb.between_samples:
            raise InputError("bounds: level 'lmi-pd' needs bounds between the samples (not 'grid')")
        if not setup.alpha0 < 0:
            return self._infeasible(plant, gains, region, setup, _not_hurwitz_reason(setup.alpha0))
        P_tilde, R = _lyapunov_at_origin(setup.A0)
        fields = dict(R=R, P_tilde=P_tilde)
        if jb.failed:
            return self._infeasible(plant, gains, region, setup, _grid_failed_reason(jb), **fields)
        family = self._family(plant, jb)
        boxes = _boxes(family, gains.K, setup.G, plant)
        if boxes.corners.shape[0] * boxes.corners.shape[1] > MAX_PD_CORNERS:
            return self._infeasible(
                plant,
                gains,
                region,
                setup,
                f"{boxes.corners.shape[0]} cells x {boxes.corners.shape[1]} corners exceed {MAX_PD_CORNERS} LMIs: "
                "use fewer parameters (max_parameters) or cells",
                **fields,
            )
        T = _rate_rows(plant, jb, gains.K)
        quad = self._quadratic().certify(plant, gains, region)
        details = {"quadratic": {"feasible": quad.feasible, "gamma": quad.gamma}}
        if isinstance(self.rate_bound, str):
            start = self._starting_storage(plant, gains, region, boxes, quad)
            if start is None:
                reason = (
                    "rate_bound='auto': neither the quadratic storage (level lmi) nor a parameter-dependent one for "
                    f"frozen parameters (rates 0) is verified, so no level set bounds the rates ({_own(quad.reason, setup)})"
                )
                return self._infeasible(plant, gains, region, setup, reason, details=details, **fields)
            P_start, rho_start, what = start
            floor = self.level_fraction * P_start
            nu = self.rate_fraction * np.sqrt(rho_start) * _rate_gains(family["slopes"], T, P_start)
            nu_from = f"the rates on the validity region of {what} (rho = {rho_start:.6g})"
            if self.rate_fraction != 1.0:
                nu_from = f"{self.rate_fraction:g} x " + nu_from
        else:
            nu = np.broadcast_to(self.rate_bound, (boxes.r,)).astype(float)
            nu_from = "given (rate_bound)"
            floor = None
        r = boxes.r
        candidates = (
            [] if not quad.feasible else [(quad.P, np.zeros((r,) + quad.P.shape), np.zeros((r,) + quad.P.shape))]
        )
        store, info = min_pd_storage(
            boxes, nu, solver=self.solver, candidates=candidates, floor=floor, **self.solver_params
        )
        details["pd_sdp"] = info
        if quad.feasible and (store is None or not store.gamma < quad.gamma):
            # P_k = 0: the quadratic storage is a parameter-dependent one whose rates do not matter.
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=True,
                P=quad.P,
                gamma=quad.gamma,
                validity=quad.validity,
                reason=(
                    f"the quadratic storage of level lmi (P_k = 0) is the best verified one: {_own(quad.reason, setup)}; "
                    f"the parameter-dependent SDP ({info['solver']}: {info['status']}) gives no smaller gamma"
                ),
                closed_form_gamma=quad.gamma,
                solver=info,
                details=details,
                **fields,
            )
        if store is None:
            why = info.get("check") or f"solver status '{info['status']}'"
            return self._infeasible(
                plant,
                gains,
                region,
                setup,
                f"no parameter-dependent storage verified ({why}): not certified",
                details=details,
                **fields,
            )
        validity, cap = _validity(plant, gains, region, store, family["slopes"], T, self.include_rates)
        if not validity.rho > 0:
            return self._infeasible(
                plant,
                gains,
                region,
                setup,
                "the rate bound holds on no level set (rho = 0): not certified",
                details=details,
                **fields,
            )
        details["pd_storage"] = _storage_record(store, boxes, family, nu, cap)
        rate_note = (
            f"the parameter rates satisfy |d theta_k/dt| <= nu = {np.array2string(nu, precision=4)} ({nu_from}); "
            "with slopes |d theta/d(e, u)| bounded by interval differentiation over the box, this holds on the "
            f"level set s^T P_lo s < {cap['rho_rates']:.6g}, and rho is capped there"
        )
        return self._result(
            plant,
            gains,
            region,
            setup,
            feasible=True,
            P=store.P_hi,
            gamma=store.gamma,
            validity=validity,
            vertices=None,
            reason=(
                f"parameter-dependent storage P(theta) = P_0 + sum of {r} theta_k P_k feasible at all "
                f"{info['n_lmis']} corners, multi-convex, verified in numpy ({info['solver']}: {info['status']}; "
                f"{_bound_word(jb)}; quadratic lmi gamma {_num(quad.gamma)})"
            ),
            closed_form_gamma=store.gamma,
            solver=info,
            details=details,
            rate_note=rate_note,
            **fields,
        )

    def _starting_storage(self, plant, gains, region, boxes, quad):
        """``(P, rho, what)`` whose level set ``s^T P s < rho`` fixes the rates of ``rate_bound="auto"``, or None.

        The quadratic storage where it certifies; else the parameter-dependent one for frozen parameters
        (rates 0), whose level set is bounded with ``P_lo`` (the rates it then has are solved for next).
        """
        if quad.feasible:
            return quad.P, float(quad.validity.rho), "the quadratic storage"
        frozen, _ = min_pd_storage(boxes, np.zeros(boxes.r), solver=self.solver, **self.solver_params)
        if frozen is None:
            return None
        v = validity_region(plant, gains, region, frozen.P_lo, frozen.gamma, include_rates=self.include_rates)
        if not (v.rho > 0 and np.isfinite(v.rho)):
            return None
        return frozen.P_lo, float(v.rho), "the storage for frozen parameters (P_lo)"

    def _infeasible(self, plant, gains, region, setup, reason, **fields):
        return self._result(plant, gains, region, setup, feasible=False, reason=reason, **fields)

    def _result(self, plant, gains, region, setup, *, rate_note=None, **fields):
        """:meth:`_SoundLevel._result`, with the rate bound's assumption (``rate_note``) appended when one is used."""
        cert = super()._result(plant, gains, region, setup, **fields)
        return cert if rate_note is None else dataclasses.replace(cert, assumptions=cert.assumptions + (rate_note,))

    def _family(self, plant, jb):
        """The parameter basis, its per-cell ranges and slopes, cached per plant and bounds."""

        def compute():
            try:
                ranges = self.polytope.ranges(jb, plant)
                basis = ranges.basis
            except IntervalError as exc:
                raise InputError(f"polytope: the parameters of plant '{plant.name}' cannot be bounded: {exc}") from None
            return {"basis": basis, "ranges": ranges, "slopes": parameter_slopes(plant, jb, basis, self.rate_budget)}

        return _cached(plant, jb, ("lmi-pd", self.polytope, self.rate_budget), compute)


def _own(reason, setup):
    """A reason without the polytope's norm note (``_result`` appends it once)."""
    note = setup.polytope.norm_note()
    return reason[: -len(note)] if note and reason.endswith(note) else reason


def _num(x):
    return "-" if x is None else f"{x:.6g}"


def _boxes(family, K, G, plant):
    """The :class:`ParameterBoxes` of one gain: corners, closed-loop matrices, directions and residual."""
    basis, ranges = family["basis"], family["ranges"]
    lo, hi = ranges.theta_lo, ranges.theta_hi
    n, m, r = plant.n, plant.m, basis.r
    corners = np.array([list(itertools.product(*zip(lo[c], hi[c]))) for c in range(lo.shape[0])])  # (nc, 2^r, r)
    flat = corners.reshape(-1, r)
    J = basis.J0[None] + flat @ basis.directions
    nn = n * n
    Je, Ju = J[:, :nn].reshape(-1, n, n), J[:, nn:].reshape(-1, n, m)
    C = np.array(plant.integral_outputs, dtype=float)
    A = compose(Je, Ju, C, K).reshape(corners.shape[:2] + (plant.q, plant.q))
    D = basis.directions
    directions = compose(D[:, :nn].reshape(-1, n, n), D[:, nn:].reshape(-1, n, m), np.zeros_like(C), K)
    # The residual: what the parameters leave out, plus the rounding of forming the corners.
    rho = ranges.residual.max(axis=0) if ranges.residual.size else np.zeros(basis.J0.size)
    rounding = (r + 4) * _EPS * (np.abs(basis.J0)[None] + np.abs(flat) @ np.abs(D))
    rho = np.nextafter(rho + rounding.max(axis=0), np.inf)
    E = _residual_matrix(K[None], np.ones(rho.size, dtype=bool), rho, Je, Ju, C.shape[0])
    residual = float(_spectral_bound(np.nextafter(E, np.inf))[0])
    return ParameterBoxes(
        corners, A, directions, lo, hi, np.asarray(G, dtype=float), residual, np.nextafter(E[0], np.inf)
    )


def _rate_rows(plant, jb, K):
    """``T`` (d, q) with ``dx/dt = T s`` for the box coordinates ``x``: ``de/dt = s[:n]``, ``du/dt = K s``."""
    n, q = plant.n, plant.q
    rows = [np.eye(q)[:n]]
    if jb.u_box is not None:
        rows.append(np.asarray(K, dtype=float))
    return np.vstack(rows)


def _rate_gains(slopes, T, P):
    """``beta`` (r,) with ``|d theta_k/dt| <= sqrt(rho) beta_k`` on the level set ``s^T P s < rho``."""
    L = np.linalg.cholesky(0.5 * (P + P.T))
    y = np.linalg.solve(L, T.T)
    ext = np.sqrt(np.sum(y * y, axis=0)) * (1 + 1e-12)  # max |t_j^T s| on the unit level set, rounded up
    return np.nextafter(slopes @ ext, np.inf)


def _validity(plant, gains, region, store, slopes, T, include_rates):
    """The validity region of a parameter-dependent storage, and the level where the rate bound holds.

    ``s^T P(theta) s < rho`` lies inside ``s^T P_lo s < rho`` (what the level set contains: the faces,
    the actuator rates, the parameter rates) and contains ``s^T P_hi s < rho`` (the initial states).
    """
    v = validity_region(plant, gains, region, store.P_lo, store.gamma, include_rates=include_rates)
    beta = _rate_gains(slopes, T, store.P_lo)
    moving = np.any(store.Pk != 0, axis=(1, 2)) & (beta > 0)
    with np.errstate(divide="ignore"):
        levels = np.where(moving, (store.rates / np.where(beta > 0, beta, 1.0)) ** 2, np.inf)
    rho_rates = float(np.nextafter(levels.min(), -np.inf)) * (1 - 1e-12) if levels.size else np.inf
    cap = {"rho_rates": rho_rates, "rho_before": float(v.rho)}
    if rho_rates < v.rho:
        k = int(np.argmin(levels))
        scale = np.sqrt(rho_rates / v.rho) if v.rho > 0 else 0.0
        v = dataclasses.replace(
            v,
            rho=rho_rates,
            binding=f"rate bound of theta_{k + 1} ({store.rates[k]:.4g})",
            e_extent=v.e_extent * scale,
            edot_extent=v.edot_extent * scale,
            rate_extent=v.rate_extent * scale,
            rates_covered=bool(rho_rates <= v.rho_rate),
        )
    return dataclasses.replace(v, P=store.P_hi), cap


def _storage_record(store, boxes, family, nu, cap):
    """``details["pd_storage"]``: the storage's matrices, the boxes, the rates and the check's margins."""
    return {
        "P0": store.P0.tolist(),
        "Pk": store.Pk.tolist(),
        "Qk": store.Qk.tolist(),
        "P_lo": store.P_lo.tolist(),
        "labels": list(family["basis"].labels),
        "source": family["basis"].source,
        "theta_lo": boxes.lo.tolist(),
        "theta_hi": boxes.hi.tolist(),
        "rate_bound": np.asarray(nu).tolist(),
        "slopes": family["slopes"].tolist(),
        "residual": boxes.residual,
        **cap,
        "check": store.details,
    }


__all__ = ["LMIPDLevel", "MAX_PD_CORNERS"]
