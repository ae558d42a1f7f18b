"""γ-dissipativity certificates (the paper's Theorem 1 and tighter levels).

A :class:`Certificate` states: for every trajectory that stays in the region
with no actuator limit active (and under the level's listed assumptions),

    int_0^T ||s||^2 dt <= gamma^2 int_0^T ||dw/dt||^2 dt + s(0)^T P s(0),

with ``s = [de/dt; C e]``. ``gamma`` is ``None`` whenever the level's
condition fails; ``reason`` says why.

Levels are strategy objects (:class:`PaperLevel`, :class:`LyapunovLevel`,
:class:`LMILevel`); ``certify(..., level="paper")`` picks one by name.

The sound levels (convention "theorem") bound every varying Jacobian entry
over the region and the input box ``region.u_box`` (:mod:`mimopi.bounds`),
test their condition on the vertices of the resulting polytope of ``A_K``,
check the final ``(P, gamma)`` directly on that polytope in floating point
(:func:`mimopi.sdp.verify_storage`), and report the region of validity
(:mod:`mimopi.validity`): the initial states and disturbance energies for
which the trajectory provably stays in the region.
"""

from __future__ import annotations

import json
import time
import weakref
from dataclasses import dataclass, field, replace

import numpy as np

from ._validation import as_bool, as_positive_int, check_choice
from .bounds import (
    BOUND_METHODS,
    DEFAULT_INTERVAL_BUDGET,
    DEFAULT_MAX_VERTICES,
    DEFAULT_U_SAMPLES,
    JacobianBounds,
    Polytope,
    _compose,
    check_bound_options,
    jacobian_bounds,
)
from .closedloop import closed_loop_at_origin, compose, disturbance_matrix, velocity_form
from .gains import PIGains, as_gains
from .indices import CONVENTIONS, transient_method
from .linalg import (
    lambda_max_sym,
    lyapunov_paper_code,
    solve_lyapunov,
    spectral_abscissa,
    spectral_norm,
    transient_constant,
)
from .lmi import ACCEPTED_STATUSES, DEFAULT_SOLVER
from .region import Box
from .sdp import min_gain_storage, perturbation_bound, verified_gamma
from .validity import ValidityRegion, validity_region


def _finite_or_none(x):
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass(frozen=True, eq=False)
class Certificate:
    """The outcome of :func:`certify`.

    Attributes
    ----------
    feasible : bool
        True when the level's sufficient condition holds on the region.
    gamma : float or None
        The certified L2-gain bound; None unless ``feasible``.
    L : float
        ``L_K(Omega)`` (level paper); ``-mu(Omega)`` for level lyapunov. The
        certificate exists only if ``L < 0``.
    S : float
        ``S_K(Omega) = sup ||A_K(e) - A_K(0)|| M_K^2`` (level paper).
    M : float
        Transient constant ``M_K`` of ``A_K(0)``; ``M_method`` says how.
    R : float
        ``R_K = 1 / lambda_max(P~_K)`` (NaN if A_K(0) is not Hurwitz).
    P : ndarray or None
        Storage matrix of ``V(s) = 1/2 s^T P s``; None unless ``feasible``.
    eps : float or None
        The ``epsilon_K`` of Theorem 1 (2 at the optimum).
    level, convention : str
    reason : str
        Why the certificate holds or fails, in one line.
    alpha0, alpha_sup : float
        Spectral abscissa of A_K(0) and its sup over the region samples.
    P_tilde : ndarray or None
        Solution of ``A_K(0)^T P + P A_K(0) + I = 0``.
    closed_form_gamma : float or None
        The value of the level's closed-form gamma expression even where the
        condition fails (to compare with published numbers). It is **not** a
        bound unless ``feasible``; ``gamma`` is the certified value.
    K : PIGains
    region : Box
    plant : str
    u_ref : tuple
        Input at which J_u was taken.
    n_points : int
        Number of region samples the sup was taken over.
    assumptions : tuple of str
        What the guarantee relies on beyond the computation.
    details : dict
        Level-specific extras (for the sound levels: the entry bounds, the
        polytope, the storage check, timings).
    validity : ValidityRegion or None
        Sound levels, when feasible: initial states and disturbance energies
        for which the trajectory provably stays in the region.
    vertices : ndarray (nv, q, q) or None
        Vertices of the polytope of ``A_K`` the sound levels checked.
    solver : dict or None
        Level lmi: solver name, status, solve time, verification.
    """

    feasible: bool
    gamma: float | None
    L: float
    S: float
    M: float
    R: float
    P: np.ndarray | None
    eps: float | None
    level: str
    convention: str
    reason: str
    alpha0: float = float("nan")
    alpha_sup: float = float("nan")
    M_method: str = ""
    P_tilde: np.ndarray | None = None
    closed_form_gamma: float | None = None
    K: PIGains | None = None
    region: Box | None = None
    plant: str = ""
    u_ref: tuple = ()
    n_points: int = 0
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)
    validity: ValidityRegion | None = None
    vertices: np.ndarray | None = None
    solver: dict | None = None

    def __post_init__(self):
        # The one rule every level obeys: no gamma, no storage without feasibility.
        if not self.feasible and (self.gamma is not None or self.P is not None):
            raise ValueError("certificate: gamma and P must be None when not feasible")
        if self.feasible and (self.gamma is None or not np.isfinite(self.gamma) or self.gamma <= 0):
            raise ValueError("certificate: a feasible certificate needs a finite positive gamma")

    @property
    def certified(self):
        return self.feasible

    def to_dict(self):
        """JSON-ready dict (NaN and inf become null)."""

        def arr(a):
            return None if a is None else _jsonable(np.asarray(a, dtype=float))

        return {
            "feasible": bool(self.feasible),
            "gamma": _finite_or_none(self.gamma),
            "L": _finite_or_none(self.L),
            "S": _finite_or_none(self.S),
            "M": _finite_or_none(self.M),
            "R": _finite_or_none(self.R),
            "P": arr(self.P),
            "eps": _finite_or_none(self.eps),
            "level": self.level,
            "convention": self.convention,
            "reason": self.reason,
            "alpha0": _finite_or_none(self.alpha0),
            "alpha_sup": _finite_or_none(self.alpha_sup),
            "M_method": self.M_method,
            "P_tilde": arr(self.P_tilde),
            "closed_form_gamma": _finite_or_none(self.closed_form_gamma),
            "K": None if self.K is None else self.K.to_dict(),
            "region": None if self.region is None else self.region.to_dict(),
            "plant": self.plant,
            "u_ref": list(self.u_ref),
            "n_points": int(self.n_points),
            "assumptions": list(self.assumptions),
            "details": _jsonable(self.details),
            "validity": None if self.validity is None else self.validity.to_dict(),
            "vertices": arr(self.vertices),
            "solver": _jsonable(self.solver),
        }

    def to_json(self, path=None):
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        if path is None:
            return text
        from ._io import atomic_write_text

        atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_dict(cls, d):
        """Rebuild a certificate from :meth:`to_dict` output."""
        if not isinstance(d, dict):
            raise TypeError(f"certificate: expected a mapping, got {type(d).__name__}")
        required = ("feasible", "gamma", "L", "S", "M", "R", "P", "eps", "level", "convention", "reason")
        missing = [k for k in required if k not in d]
        if missing:
            raise ValueError(f"certificate: missing key(s) {', '.join(missing)}")

        def num(key, none=float("nan")):
            x = d.get(key)
            if x is None:
                return none
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise ValueError(f"certificate: {key}: expected a number or null, got {x!r}"[:200])
            return float(x)

        def mat(key, ndim):
            x = d.get(key)
            if x is None:
                return None
            try:
                a = np.array(x, dtype=float)  # null entries (NaN, inf in to_dict) read back as NaN
            except (TypeError, ValueError):
                raise ValueError(f"certificate: {key}: expected a numeric array") from None
            if a.ndim != ndim or a.shape[-1] != a.shape[-2]:
                raise ValueError(f"certificate: {key}: expected {'a square matrix' if ndim == 2 else 'square matrices'}, "
                                 f"got shape {a.shape}")
            return a

        def text(key, default=None):
            x = d.get(key, default)
            if not isinstance(x, str):
                raise ValueError(f"certificate: {key}: expected a string, got {type(x).__name__}")
            return x

        def seq(key):
            x = d.get(key, ())
            if x is None:
                return ()
            if not isinstance(x, (list, tuple)):
                raise ValueError(f"certificate: {key}: expected a list, got {type(x).__name__}")
            return tuple(x)

        def mapping(key, default):
            x = d.get(key, default)
            if x is not None and not isinstance(x, dict):
                raise ValueError(f"certificate: {key}: expected a mapping, got {type(x).__name__}")
            return x

        if not isinstance(d["feasible"], bool):
            raise ValueError(f"certificate: feasible: expected true or false, got {d['feasible']!r}")
        n_points = d.get("n_points", 0)
        if isinstance(n_points, bool) or not isinstance(n_points, int):
            raise ValueError(f"certificate: n_points: expected an integer, got {n_points!r}")
        return cls(
            feasible=d["feasible"],
            gamma=num("gamma", None),
            L=num("L"),
            S=num("S"),
            M=num("M"),
            R=num("R"),
            P=mat("P", 2),
            eps=num("eps", None),
            level=text("level"),
            convention=text("convention"),
            reason=text("reason"),
            alpha0=num("alpha0"),
            alpha_sup=num("alpha_sup"),
            M_method=text("M_method", ""),
            P_tilde=mat("P_tilde", 2),
            closed_form_gamma=num("closed_form_gamma", None),
            K=None if d.get("K") is None else PIGains.from_dict(d["K"], name="certificate: K"),
            region=None if d.get("region") is None else Box.from_dict(d["region"], name="certificate: region"),
            plant=text("plant", ""),
            u_ref=tuple(float(x) for x in seq("u_ref")),
            n_points=n_points,
            assumptions=seq("assumptions"),
            details=mapping("details", {}) or {},
            validity=_validity_from(d),
            vertices=mat("vertices", 3),
            solver=mapping("solver", None),
        )

    @classmethod
    def from_json(cls, path):
        from ._io import read_json

        return cls.from_dict(read_json(path, "certificate"))

    def summary(self):
        """A readable multi-line summary (what the CLI prints)."""
        rows = [
            ("plant", self.plant),
            ("level", f"{self.level} (convention {self.convention})"),
            ("region", "" if self.region is None else _fmt_region(self.region)),
            ("certified", "yes" if self.feasible else "NO"),
            ("gamma", f"{self.gamma:.6g}" if self.feasible else "not certified"),
            ("L_K(Omega)", _fmt(self.L)),
            ("S_K(Omega)", _fmt(self.S)),
            ("M_K", f"{_fmt(self.M)} ({self.M_method})" if self.M_method else _fmt(self.M)),
            ("alpha(A_K(0))", _fmt(self.alpha0)),
            ("sup alpha", _fmt(self.alpha_sup)),
            ("R_K", _fmt(self.R)),
            ("samples", str(self.n_points)),
            ("reason", self.reason),
        ]
        poly = self.details.get("polytope") if isinstance(self.details, dict) else None
        if self.vertices is not None:
            text = str(len(self.vertices))
            if poly and poly.get("n_cells", 1) > 1:
                text += f" ({poly['n_cells']} cells)"
            capped = [a["entry"] for a in (poly or {}).get("absorbed", []) if a.get("why") != "negligible"]
            if capped:
                text += f"; bounded in norm, not as vertices: {', '.join(capped)}"
            rows.insert(-1, ("vertices", text))
        bounds = self.details.get("bounds") if isinstance(self.details, dict) else None
        if bounds:
            rows.insert(3, ("covers", bounds.get("covers", "")))
            methods = ", ".join(f"{e['entry']} {e['method']}" for e in bounds.get("entries", []))
            rows.insert(-1, ("entry bounds", methods or "no entry varies"))
        if self.solver:
            rows.insert(-1, ("solver", f"{self.solver.get('solver')} status {self.solver.get('status')}, "
                                       f"{self.solver.get('solve_time', float('nan')):.3g} s"))
        if self.level == "lmi":
            rows = [r for r in rows if r[0] not in ("L_K(Omega)", "S_K(Omega)", "M_K")]
        elif self.level == "lyapunov":
            rows = [(("-mu(Omega)", v) if k == "L_K(Omega)" else (k, v)) for k, v in rows if k not in ("S_K(Omega)", "M_K")]
        width = max(len(k) for k, _ in rows)
        lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
        if self.validity is not None:
            lines.append("validity region:")
            lines.extend(f"  {x}" for x in self.validity.summary_lines())
        if self.assumptions:
            lines.append("assumes:")
            lines.extend(f"  - {a}" for a in self.assumptions)
        return "\n".join(lines)

    def __str__(self):
        return self.summary()


def _fmt(x):
    if x is None:
        return "-"
    x = float(x)
    return "-" if not np.isfinite(x) else f"{x:.6g}"


def _fmt_region(box):
    return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(box.lo, box.hi)) + (f" ({box.name})" if box.name else "")


def _validity_from(d):
    v = d.get("validity")
    if not v or d.get("P") is None or d.get("gamma") is None:
        return None
    if not isinstance(v, dict):
        raise ValueError(f"certificate: validity: expected a mapping, got {type(v).__name__}")
    try:
        return ValidityRegion.from_dict(v, np.asarray(d["P"], dtype=float), float(d["gamma"]))
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"certificate: validity: malformed ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None


def _jsonable(obj):
    from ._io import to_jsonable

    return to_jsonable(obj)


# --------------------------------------------------------------------- levels
class CertificateLevel:
    """Base class of certificate levels (strategy objects).

    Subclasses implement :meth:`certify` and set ``name``.
    """

    name = "base"

    def certify(self, plant, K, region):  # pragma: no cover - interface
        raise NotImplementedError

    def __repr__(self):
        return f"{type(self).__name__}()"


def _grid_and_origin(plant, gains, region):
    """The paper-code route's data: the region samples, A_K at them (J_u at u_ref) and A_K(0)."""
    pts = region.grid()
    D1, D2 = velocity_form(plant, pts)
    return pts, compose(D1, D2, gains.K), closed_loop_at_origin(plant, gains.K)


def _ju_varies_with_u(plant, region):
    """Whether J_u changes when u moves away from u_ref, on a few points of the region.

    A cheap probe, not a proof: it decides whether the frozen-J_u assumption deserves a
    warning, never whether a certificate is issued. It does not depend on K, so it is
    cached with the plant's bounds (certifying many gains on one region probes once).
    """
    lim = plant.limits
    key = (region.lo.tobytes(), region.hi.tobytes(), plant.u_ref.tobytes(),
           None if lim is None else (lim.u_min.tobytes(), lim.u_max.tobytes()))
    return _per_plant_cached(plant, "ju_probe", key, lambda: _probe_ju(plant, region))


def _probe_ju(plant, region):
    lim = plant.limits
    if lim is not None and np.all(np.isfinite(lim.u_min)) and np.all(np.isfinite(lim.u_max)):
        span = 0.5 * (np.asarray(lim.u_max, dtype=float) - np.asarray(lim.u_min, dtype=float))
    else:
        span = np.maximum(1.0, np.abs(plant.u_ref))
    e = np.array([np.zeros(plant.n), region.lo, region.hi, 0.5 * (region.lo + region.hi)])
    rng = np.random.default_rng(0)
    du = span * rng.uniform(-0.5, 0.5, size=(e.shape[0], plant.m))
    try:
        with np.errstate(all="ignore"):
            j0 = plant.jac_u(e, np.tile(plant.u_ref, (e.shape[0], 1)))
            j1 = plant.jac_u(e, plant.u_ref + du)
    except ValueError:
        return True  # J_u does not even exist off u_ref: certainly not constant in u
    scale = max(1.0, float(np.max(np.abs(j0))))
    return bool(np.max(np.abs(j1 - j0)) > 1e-9 * scale)


def _base_assumptions(plant, region, n_points):
    return (
        f"the sup over the region is taken on {n_points} sampled points, not bounded over the continuous box",
        f"J_u is frozen at u_ref = {np.round(plant.u_ref, 6).tolist()} while u moves"
        + ("; J_u of this plant varies with u, so this is a statement about the frozen-J_u model, not the plant"
           if _ju_varies_with_u(plant, region) else ""),
        "the trajectory stays in the region",
        "no actuator magnitude or rate limit is active",
    )


def _not_hurwitz(plant, gains, region, level, convention, alpha0, n_points, M=np.nan, M_method=""):
    return Certificate(
        feasible=False,
        gamma=None,
        L=np.nan,
        S=np.nan,
        M=float(M),
        R=np.nan,
        P=None,
        eps=None,
        level=level,
        convention=convention,
        reason=_not_hurwitz_reason(alpha0),
        alpha0=alpha0,
        M_method=M_method,
        K=gains,
        region=region,
        plant=plant.name,
        u_ref=tuple(plant.u_ref.tolist()),
        n_points=n_points,
        assumptions=_base_assumptions(plant, region, n_points),
    )


class _SoundLevel(CertificateLevel):
    """Shared machinery of the sound levels: bounds, polytope, storage check, validity.

    Parameters
    ----------
    bounds : {"auto", "interval", "sampled", "grid"} or JacobianBounds
        How the varying Jacobian entries are bounded (:func:`mimopi.bounds.jacobian_bounds`);
        ``"grid"`` is the paper's sampled sup (NOT a guarantee). A precomputed
        :class:`~mimopi.bounds.JacobianBounds` for the same region is reused as is.
    max_vertices : int
        Cap on the polytope's vertices; entries beyond it are bounded in norm.
    include_rates : bool
        Shrink the validity region so the plant's rate limits cannot be active.
    partition, u_samples, safety, interval_budget
        Passed to :func:`~mimopi.bounds.jacobian_bounds` (``partition`` splits the
        (e, u) box into cells with their own ranges: a tighter polytope).
    """

    convention = "theorem"

    def __init__(self, bounds="auto", max_vertices=DEFAULT_MAX_VERTICES, include_rates=True, partition=1,
                 u_samples=DEFAULT_U_SAMPLES, safety=2.0, interval_budget=DEFAULT_INTERVAL_BUDGET):
        if not isinstance(bounds, JacobianBounds):
            check_choice(bounds, "bounds", BOUND_METHODS)
        self.bounds = bounds
        self.max_vertices = as_positive_int(max_vertices, "max_vertices")
        self.include_rates = as_bool(include_rates, "include_rates")
        # Validated here (one-line errors before any work); passed on as given (the bounds cache keys on them).
        check_bound_options(partition, u_samples, safety, interval_budget)
        self.bound_options = {"partition": partition, "u_samples": u_samples, "safety": safety,
                              "interval_budget": interval_budget}

    def __repr__(self):
        b = self.bounds if isinstance(self.bounds, str) else "JacobianBounds(...)"
        return f"{type(self).__name__}(bounds={b!r}, max_vertices={self.max_vertices})"

    @property
    def bound_method(self):
        return self.bounds if isinstance(self.bounds, str) else self.bounds.method

    def _bounds(self, plant, region):
        if isinstance(self.bounds, JacobianBounds):
            jb = self.bounds
            same = (
                np.array_equal(jb.region.lo, region.lo) and np.array_equal(jb.region.hi, region.hi)
                and (jb.u_box is None) == (region.u_box is None)
                and (jb.u_box is None or all(np.array_equal(a, b) for a, b in zip(jb.u_box, region.u_box)))
                and np.array_equal(jb.u_ref, plant.u_ref)
                # the polytope is composed with the bounds' own C (as in the cache key)
                and np.array_equal(jb.integral_outputs, plant.integral_outputs)
            )
            if not same:
                raise ValueError("bounds: the JacobianBounds were computed for another region, input box, u_ref "
                                 "or integral_outputs")
            return jb
        return _cached_bounds(plant, region, self.bounds, self.bound_options)

    def _prepare(self, plant, gains, region):
        t0 = time.perf_counter()
        jb = self._bounds(plant, region)
        n, m = plant.n, plant.m
        X, vals = jb.samples["X"], jb.samples["values"]
        N = X.shape[0]
        Je = vals[:, : n * n].reshape(N, n, n)
        Ju = vals[:, n * n:].reshape(N, n, m)
        A_grid = _compose(Je, Ju, plant.integral_outputs, gains.K)
        A0 = closed_loop_at_origin(plant, gains.K)
        # The origin (e = 0, u = u_ref) is always a sample: sup alpha >= alpha(A_K(0)).
        A_grid = np.concatenate([A_grid, A0[None]], axis=0)
        if self.bound_method == "grid":
            poly = Polytope(vertices=A_grid, residual=0.0, vertex_entries=("grid samples",), absorbed=(),
                            center=A_grid.mean(axis=0))
        else:
            poly = jb.polytope(gains.K, self.max_vertices)
        ctx = {
            "jb": jb, "poly": poly, "A_grid": A_grid, "A0": A0, "G": disturbance_matrix(plant),
            "alpha0": float(spectral_abscissa(A0)), "n_points": int(A_grid.shape[0]), "t0": t0,
            "alpha_grid": spectral_abscissa(A_grid), "region": region,
        }
        return ctx

    def _assumptions(self, plant, ctx, validity):
        jb = ctx["jb"]
        out = []
        lim = plant.limits
        inside = (
            jb.u_box is not None and lim is not None
            and bool(np.all(jb.u_box[0] >= lim.u_min)) and bool(np.all(jb.u_box[1] <= lim.u_max))
        )
        if jb.u_box is None:
            note = (f"J_u is frozen at u_ref = {np.round(plant.u_ref, 6).tolist()} while u moves "
                    "(no input box: region.u_box is None)")
            if _ju_varies_with_u(plant, ctx["region"]):
                note += ("; J_u of this plant varies with u, so this certifies the frozen-J_u model "
                         "f(e, u_ref) + J_u(u_ref)(u - u_ref), not the plant itself: give an input box (u_box) "
                         "to cover the plant")
            out.append(note)
        else:
            ub = " x ".join(f"[{a:.6g}, {b:.6g}]" for a, b in zip(*jb.u_box))
            out.append(
                f"u(t) stays in the input box {ub} over which J_u is covered (not implied by the certificate: u is the "
                "integral of K s)"
                + ("; the box lies inside the magnitude limits, so no magnitude limit is active" if inside else "")
            )
        out.extend(jb.assumptions)
        if validity is None:
            out.append("the trajectory stays in the region")
        else:
            out.append(
                "the trajectory stays in the region: guaranteed while s(0)^T P s(0) + gamma^2 int||dw/dt||^2 < "
                f"rho = {validity.rho:.6g} (validity region)"
            )
            if validity.uncovered_axes:
                out.append(f"the error axes {', '.join(validity.uncovered_axes)} (not determined by s) stay in the region")
        if not inside:
            out.append("no actuator magnitude limit is active")
        if validity is None or not validity.rates_covered:
            out.append("no actuator rate limit is active")
        return tuple(out)

    def _result(self, plant, gains, region, ctx, *, feasible, reason, P=None, gamma=None, validity=None, **fields):
        details = dict(fields.pop("details", {}))
        details["bounds"] = ctx["jb"].to_dict()
        poly = ctx["poly"]
        details["polytope"] = poly.to_dict() if self.bound_method != "grid" else {"n_vertices": poly.n_vertices, "grid": True}
        details["seconds"] = time.perf_counter() - ctx["t0"]
        if validity is not None:
            details["validity"] = validity.to_dict()
        base = dict(
            L=np.nan, S=np.nan, M=np.nan, R=np.nan, level=self.name, convention="theorem",
            alpha0=ctx["alpha0"], alpha_sup=float(ctx["alpha_grid"].max()), M_method="",
            K=gains, region=region, plant=plant.name, u_ref=tuple(plant.u_ref.tolist()), n_points=ctx["n_points"],
            vertices=poly.vertices if self.bound_method != "grid" else None,
        )
        base.update(fields)
        eps = base.pop("eps", None)
        return Certificate(
            feasible=feasible, gamma=gamma if feasible else None, P=P if feasible else None,
            eps=eps if feasible else None, reason=reason,
            assumptions=self._assumptions(plant, ctx, validity), validity=validity, details=details, **base,
        )

    def _checked_result(self, plant, gains, region, ctx, P, gamma, *, what, reason, **fields):
        """The certificate of a closed-form storage: ``(P, gamma)`` verified on the polytope, with its validity region.

        ``what`` names P in the failure reason; ``reason`` is the success reason; ``fields``
        (with ``details`` and ``P_tilde``) go to :meth:`_result` either way.
        """
        poly = ctx["poly"]
        g, chk = verified_gamma(P, gamma, poly.vertices, ctx["G"], poly.residual, residual_matrix=poly.residual_matrix)
        check = {"ok": bool(chk.ok), "worst_eig": chk.worst_eig, "tolerance": chk.tolerance, "p_min_eig": chk.p_min_eig}
        fields["details"]["storage_check"] = check
        if g is None:
            return self._result(plant, gains, region, ctx, feasible=False,
                                reason=_check_failed_reason(what, check, fields["P_tilde"]), **fields)
        check["gamma_bump"] = g / gamma - 1.0
        validity = validity_region(plant, gains, region, P, g, include_rates=self.include_rates)
        return self._result(plant, gains, region, ctx, feasible=True, P=P, gamma=g, validity=validity, eps=2.0,
                            reason=reason, **fields)


# JacobianBounds depend only on the plant, the region (with its input box and samples), u_ref and
# the bound options, not on K, and so does the J_u probe: certifying many gains on one region reuses
# them. Keyed weakly on the plant object, so a plant that is garbage-collected takes its entries with it.
_PLANT_CACHE = weakref.WeakKeyDictionary()
_PLANT_CACHE_SIZE = 16


def _bounds_key(plant, region, method, options):
    ub = None if region.u_box is None else (region.u_box[0].tobytes(), region.u_box[1].tobytes())
    return (region.lo.tobytes(), region.hi.tobytes(), tuple(region.samples), ub, plant.u_ref.tobytes(),
            plant.integral_outputs.tobytes(), method, repr(sorted(options.items())))


def _cached_bounds(plant, region, method, options):
    return _per_plant_cached(plant, "bounds", _bounds_key(plant, region, method, options),
                             lambda: jacobian_bounds(plant, region, method=method, **options))


def _per_plant_cached(plant, kind, key, compute):
    """``compute()``, remembered for ``plant`` under ``(kind, key)``; at most ``_PLANT_CACHE_SIZE`` keys per kind, oldest out."""
    try:
        per_plant = _PLANT_CACHE.setdefault(plant, {})
    except TypeError:  # not weak-referenceable: no cache
        return compute()
    entries = per_plant.setdefault(kind, {})
    if key not in entries:
        if len(entries) >= _PLANT_CACHE_SIZE:
            entries.pop(next(iter(entries)))
        entries[key] = compute()
    return entries[key]


def _m_note(M, M_method, A0):
    """Say so when M_K is the exact sup because A_K(0) is nearly defective (kappa(V) unusable)."""
    if M_method != "exact":
        return ""
    from .linalg import eigenvector_condition

    kappa = float(eigenvector_condition(A0, "unit"))
    return (f"; M_K = {M:.4g} is the exact sup_t ||exp((A_K(0) - alpha I) t)||: A_K(0) is nearly defective "
            f"(eigenvector condition kappa(V) = {kappa:.3g})")


def _check_failed_reason(what, check, P_tilde):
    """Why a storage failed :func:`mimopi.sdp.verify_storage`: the numbers, and whether P~ was on shaky ground."""
    cond = float(np.linalg.cond(P_tilde)) if np.isfinite(P_tilde).all() else float("inf")
    text = (f"the storage {what} fails the direct check on the polytope: the dissipation LMI's largest eigenvalue "
            f"{check['worst_eig']:.3g} is not below -{check['tolerance']:.3g} (its rounding tolerance)")
    if check.get("p_min_eig") is not None and not check["p_min_eig"] > 0:
        text += "; P is not positive definite"
    if cond > 1e8:
        text += (f"; P~ is ill-conditioned (condition number {cond:.3g}): the Lyapunov solution is too inaccurate "
                 "to certify in floating point (level lmi may still succeed)")
    return text


def _perturbation(P, poly):
    """Bound of ``dA^T P + P dA`` over the polytope's perturbations (:func:`mimopi.sdp.perturbation_bound`)."""
    E = None if poly.residual_matrix is None else poly.residual_matrix[None]
    return float(perturbation_bound(P[None], np.array([poly.residual]), E)[0])


def _grid_failed_reason(jb):
    return (
        f"the sampled bound of {', '.join(jb.failed)} failed its midpoint check (the curvature assumption is false there): "
        "refine the region samples or use interval bounds"
    )


class PaperLevel(_SoundLevel):
    """The paper's Theorem 1 with the closed form of eq. (EVPs).

    ``L_K(Omega) = sup alpha(A_K(e)) + S_K(Omega)``; if negative,
    ``gamma = 2 (1 - S/L) ||P~ G||`` with storage ``P = 2 (1 - S/L) P~``.

    With ``convention="theorem"`` (default) ``S_K`` is a sound bound: the
    maximum of ``||A - A_K(0)|| M_K^2`` over the vertices of the polytope that
    contains every ``A_K(e, u)`` (the norm is convex in A). ``sup alpha`` is
    taken on samples (it is not convex) -- which is enough: the proof needs
    only ``k = |a| / (|a| - S)`` with ``a = alpha(A_K(0))``, and the paper's
    ``1 - S/L`` is at least that whenever the origin is a sample. Finally the
    storage ``(P, gamma)`` is checked directly on the polytope.

    Parameters
    ----------
    convention : {"theorem", "paper-code"}
        ``"paper-code"`` follows SPEC section 3 exactly (last-entry kappa, max of
        pointwise L, ``|2(1 - S/L)| lambda_max(P_c)``, grid sup, J_u at u_ref).
    m_method : str, optional
        Override how M_K is computed.
    bounds, max_vertices, include_rates, u_samples, safety, interval_budget
        See :class:`_SoundLevel` (convention "theorem" only).
    """

    name = "paper"

    def __init__(self, convention="theorem", m_method=None, bounds=None, **options):
        self.convention = check_choice(convention, "convention", CONVENTIONS)
        self.m_method = transient_method(convention, m_method)
        if convention == "paper-code":
            if bounds not in (None, "grid") or options:
                raise ValueError("bounds: convention 'paper-code' reproduces the paper's grid sup; it takes no bound options")
            bounds = "grid"
        super().__init__(bounds="auto" if bounds is None else bounds, **options)

    def __repr__(self):
        return f"PaperLevel(convention={self.convention!r}, m_method={self.m_method!r}, bounds={self.bound_method!r})"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        if self.convention == "paper-code":
            return self._certify_paper_code(plant, gains, region)
        ctx = self._prepare(plant, gains, region)
        A, A0, G, poly = ctx["A_grid"], ctx["A0"], ctx["G"], ctx["poly"]
        alpha0 = ctx["alpha0"]
        M, M_method = transient_constant(A0, self.m_method)
        M, M_method = float(M), str(M_method)
        if not alpha0 < 0:
            return self._result(plant, gains, region, ctx, feasible=False, M=M, M_method=M_method,
                                reason=_not_hurwitz_reason(alpha0))
        P_tilde, R = _lyapunov_at_origin(A0)
        alpha = ctx["alpha_grid"]
        alpha_sup = float(alpha.max())
        fields = dict(M=M, R=R, M_method=M_method, P_tilde=P_tilde, alpha_sup=alpha_sup)
        if not np.isfinite(M):
            return self._result(plant, gains, region, ctx, feasible=False, L=np.nan, S=np.nan,
                                reason=_NO_FINITE_M, **fields)
        excess = spectral_norm(A - A0) * M**2
        S_grid = float(excess.max())
        if self.bound_method == "grid":
            S = S_grid
        elif not poly.vertex_entries and not poly.absorbed:
            # No Jacobian entry varies: every A_K(e, u) is A_K(0) itself (same floats, same formula), S = 0.
            S = float(spectral_norm(poly.vertices - A0).max()) * M**2
        else:
            S = float(np.nextafter((float(spectral_norm(poly.vertices - A0).max()) + poly.residual) * M**2, np.inf))
        L = alpha_sup + S
        factor = 1.0 - S / L if L != 0 else np.inf
        closed = 2.0 * factor * float(spectral_norm(P_tilde @ G))
        details = {
            "pointwise_L_max": float((alpha + excess).max()),
            "factor_1_minus_S_over_L": float(factor),
            "S_sampled": S_grid,
            "S_bound": S,
        }
        if abs(alpha0) > S:
            # The proof's own factor |a| / (|a| - S) (a = alpha(A_K(0))): also valid, never larger.
            details["gamma_alpha0_factor"] = 2.0 * abs(alpha0) / (abs(alpha0) - S) * float(spectral_norm(P_tilde @ G))
        fields.update(L=L, S=S, closed_form_gamma=closed if np.isfinite(closed) else None, details=details)
        if ctx["jb"].failed:
            return self._result(plant, gains, region, ctx, feasible=False, reason=_grid_failed_reason(ctx["jb"]), **fields)
        if not L < 0:
            return self._result(
                plant, gains, region, ctx, feasible=False,
                reason=(f"L_K(Omega) = {L:.4g} >= 0: Theorem 1's condition fails on the region "
                        f"(sup alpha = {alpha_sup:.4g}, S_K = {S:.4g}){_m_note(M, M_method, A0)}"),
                **fields,
            )
        return self._checked_result(
            plant, gains, region, ctx, 2.0 * factor * P_tilde, closed, what="P = 2 (1 - S/L) P~",
            reason=(f"L_K(Omega) = {L:.4g} < 0 (sup alpha = {alpha_sup:.4g}, S_K = {S:.4g}, {_bound_word(self)})"
                    f"{_m_note(M, M_method, A0)}"),
            **fields,
        )

    def _certify_paper_code(self, plant, gains, region):
        if region.u_box is not None:
            raise ValueError("region: convention 'paper-code' freezes J_u at u_ref as the paper does; drop the u_box")
        pts, A, A0 = _grid_and_origin(plant, gains, region)
        n_points = pts.shape[0]
        alpha0 = float(spectral_abscissa(A0))
        M, M_method = transient_constant(A0, self.m_method)
        M, M_method = float(M), str(M_method)
        if not alpha0 < 0:
            return _not_hurwitz(plant, gains, region, self.name, self.convention, alpha0, n_points, M, M_method)
        P_tilde, R = _lyapunov_at_origin(A0)
        alpha = spectral_abscissa(A)
        excess = spectral_norm(A - A0) * M**2 if np.isfinite(M) else np.full(alpha.shape, np.inf)
        alpha_sup = float(alpha.max())
        L = float((alpha + excess).max())
        S = float(excess.max())
        common = dict(
            L=L, S=S, M=M, R=R, level=self.name, convention=self.convention, alpha0=alpha0, alpha_sup=alpha_sup,
            M_method=M_method, P_tilde=P_tilde, K=gains, region=region, plant=plant.name,
            u_ref=tuple(plant.u_ref.tolist()), n_points=n_points, assumptions=_base_assumptions(plant, region, n_points),
        )
        if not np.isfinite(M):
            return Certificate(
                feasible=False, gamma=None, P=None, eps=None,
                reason=_NO_FINITE_M,
                **common,
            )
        factor = 1.0 - S / L if L != 0 else np.inf
        closed = abs(2.0 * factor) * float(lambda_max_sym(lyapunov_paper_code(A0)))
        details = {"pointwise_L_max": L, "factor_1_minus_S_over_L": float(factor)}
        if not L < 0:
            return Certificate(
                feasible=False, gamma=None, P=None, eps=None,
                reason=(
                    f"L_K(Omega) = {L:.4g} >= 0: Theorem 1's condition fails on the region "
                    f"(sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})"
                ),
                closed_form_gamma=closed if np.isfinite(closed) else None,
                details=details,
                **common,
            )
        P = 2.0 * factor * P_tilde
        return Certificate(
            feasible=True, gamma=float(closed), P=P, eps=2.0,
            reason=f"L_K(Omega) = {L:.4g} < 0 (sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})",
            closed_form_gamma=float(closed),
            details=details,
            **common,
        )


_NO_FINITE_M = "no finite transient constant M_K: the rightmost eigenvalue of A_K(0) is defective"


def _lyapunov_at_origin(A0):
    """``P~`` with ``A_K(0)^T P~ + P~ A_K(0) + I = 0`` and ``R_K = 1 / lambda_max(P~)``."""
    P_tilde = solve_lyapunov(A0)
    return P_tilde, float(1.0 / lambda_max_sym(P_tilde))


def _decrease(P_tilde, V):
    """``min -lambda_max(A^T P~ + P~ A)`` over the stack ``V``: the ``mu`` of the lyapunov level before residuals."""
    return float(-lambda_max_sym(np.swapaxes(V, -1, -2) @ P_tilde + P_tilde @ V).max())


def _not_hurwitz_reason(alpha0):
    return f"A_K(0) is not Hurwitz: spectral abscissa {alpha0:.6g} >= 0, no gain K stabilises the origin this way"


def _bound_word(level):
    return "sampled sup, not a bound" if level.bound_method == "grid" else "sound bound over the polytope"


class LyapunovLevel(_SoundLevel):
    """Test ``P~`` directly over the region (SPEC section 4).

    ``mu(Omega) = min -lambda_max(A^T P~ + P~ A)`` over the polytope that
    contains every ``A_K(e, u)``: ``lambda_max`` is convex in A, so the
    minimum is at a vertex (minus ``2 ||P~|| r`` for the norm-bounded
    residual r). If ``mu > 0``, ``P = (2 / mu) P~`` and
    ``gamma = 2 ||P~ G|| / mu``. No M_K is needed. ``L`` reports ``-mu``.
    Options: see :class:`_SoundLevel`.
    """

    name = "lyapunov"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        ctx = self._prepare(plant, gains, region)
        A, A0, G, poly, alpha0 = ctx["A_grid"], ctx["A0"], ctx["G"], ctx["poly"], ctx["alpha0"]
        if not alpha0 < 0:
            return self._result(plant, gains, region, ctx, feasible=False, reason=_not_hurwitz_reason(alpha0))
        P_tilde, R = _lyapunov_at_origin(A0)
        mu_grid = _decrease(P_tilde, A)
        mu = mu_grid if self.bound_method == "grid" else _decrease(P_tilde, poly.vertices) - _perturbation(P_tilde, poly)
        closed = 2.0 * float(spectral_norm(P_tilde @ G)) / mu if mu > 0 else None
        details = {"mu": mu, "mu_sampled": mu_grid}
        fields = dict(L=-mu, R=R, P_tilde=P_tilde, closed_form_gamma=closed, details=details)
        if ctx["jb"].failed:
            return self._result(plant, gains, region, ctx, feasible=False, reason=_grid_failed_reason(ctx["jb"]), **fields)
        if not mu > 0:
            return self._result(plant, gains, region, ctx, feasible=False,
                                reason=f"mu(Omega) = {mu:.4g} <= 0: P~ is not a common Lyapunov matrix on the region "
                                       f"({_bound_word(self)})", **fields)
        return self._checked_result(
            plant, gains, region, ctx, (2.0 / mu) * P_tilde, closed, what="(2/mu) P~",
            reason=f"mu(Omega) = {mu:.4g} > 0: P~ decreases along every A_K on the region ({_bound_word(self)})",
            **fields,
        )


class LMILevel(_SoundLevel):
    """The best quadratic storage over the polytope (SPEC section 4, Boyd et al. 1994).

    Minimise ``gamma^2`` over ``P > 0`` with
    ``[[A_i^T P + P A_i + I, P G], [G^T P, -gamma^2 I]] <= 0`` at every vertex
    ``A_i`` (plus an S-procedure block for the norm-bounded residual), solved
    with cvxpy. Only an ``"optimal"`` solve is accepted, and its ``(P, gamma)``
    is re-verified in numpy; the certificate keeps P, the vertices and the
    solver status (:attr:`Certificate.solver`).

    Parameters
    ----------
    solver : str, optional
        cvxpy solver name (default CLARABEL).
    solver_params : dict, optional
        Passed straight to ``problem.solve`` (e.g. ``{"max_iter": 50}``); extra
        keyword arguments not known to the level are added to it.
    bounds, max_vertices, include_rates, partition, u_samples, safety, interval_budget
        See :class:`_SoundLevel`.
    """

    name = "lmi"

    def __init__(self, solver=None, solver_params=None, bounds="auto", max_vertices=DEFAULT_MAX_VERTICES,
                 include_rates=True, partition=1, u_samples=DEFAULT_U_SAMPLES, safety=2.0,
                 interval_budget=DEFAULT_INTERVAL_BUDGET, **extra_solver_params):
        super().__init__(bounds=bounds, max_vertices=max_vertices, include_rates=include_rates, partition=partition,
                         u_samples=u_samples, safety=safety, interval_budget=interval_budget)
        if solver is not None:
            from .lmi import check_solver

            solver = check_solver(solver)
        if solver_params is not None and not isinstance(solver_params, dict):
            raise TypeError(f"solver_params: expected a dict, got {type(solver_params).__name__}")
        self.solver = solver
        self.solver_params = {**(solver_params or {}), **extra_solver_params}

    def __repr__(self):
        return f"LMILevel(solver={self.solver or DEFAULT_SOLVER!r}, bounds={self.bound_method!r}, max_vertices={self.max_vertices})"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        ctx = self._prepare(plant, gains, region)
        A0, G, poly, alpha0 = ctx["A0"], ctx["G"], ctx["poly"], ctx["alpha0"]
        if not alpha0 < 0:
            return self._result(plant, gains, region, ctx, feasible=False, reason=_not_hurwitz_reason(alpha0))
        P_tilde, R = _lyapunov_at_origin(A0)
        fields = dict(R=R, P_tilde=P_tilde)
        if ctx["jb"].failed:
            return self._result(plant, gains, region, ctx, feasible=False, reason=_grid_failed_reason(ctx["jb"]), **fields)
        V = poly.vertices
        if self.bound_method == "grid" and V.shape[0] > self.max_vertices:
            raise ValueError(
                f"bounds: 'grid' uses every sample as a vertex ({V.shape[0]} > max_vertices={self.max_vertices}); "
                "use sound bounds or fewer samples"
            )
        alpha_v = spectral_abscissa(V)
        if not float(alpha_v.max()) < 0:
            i = int(np.argmax(alpha_v))
            return self._result(
                plant, gains, region, ctx, feasible=False, details={"vertex_alpha_max": float(alpha_v.max())},
                reason=(f"vertex {i} of the polytope is not Hurwitz (spectral abscissa {alpha_v[i]:.4g}): no common "
                        "quadratic storage exists over it"),
                **fields,
            )
        # The lyapunov level's storage (2/mu) P~ is a feasible point of the same LMI: it is checked
        # exactly as LyapunovLevel checks it, so gamma_lmi <= gamma_lyapunov whenever that level certifies,
        # and it still certifies when the solver fails (its answer is then not used at all).
        mu = _decrease(P_tilde, V) - _perturbation(P_tilde, poly)
        candidates, lyap = [], None
        if mu > 0:
            P_y = (2.0 / mu) * P_tilde
            candidates = [P_y]
            g_y, _ = verified_gamma(P_y, 2.0 * float(spectral_norm(P_tilde @ G)) / mu, V, G, poly.residual,
                                    residual_matrix=poly.residual_matrix)
            if g_y is not None:
                lyap = (g_y, P_y)
        res = min_gain_storage(V, G, poly.residual, solver=self.solver, P_guess=2.0 * P_tilde,
                               candidates=candidates, residual_matrix=poly.residual_matrix, **self.solver_params)
        solver_info = res.to_dict()
        details = {"lmi": solver_info, "mu_lyapunov": mu}
        if res.ok and (lyap is None or res.gamma <= lyap[0]):
            validity = validity_region(plant, gains, region, res.P, res.gamma, include_rates=self.include_rates)
            return self._result(
                plant, gains, region, ctx, feasible=True, P=res.P, gamma=res.gamma, validity=validity,
                reason=(f"LMI feasible at all {poly.n_vertices} vertices ({res.solver}: {res.status}, verified in "
                        f"numpy; {_bound_word(self)})"),
                closed_form_gamma=res.gamma, solver=solver_info, details=details, **fields,
            )
        if res.status not in ACCEPTED_STATUSES:
            failure = (f"solver {res.solver} returned status '{res.status}' (an inaccurate or failed solve is never "
                       "used)")
        elif not res.ok:
            failure = f"the solver's storage fails the floating-point check ({res.details.get('verification', '')})"
        else:
            failure = f"the solver's verified gamma {res.gamma:.6g} is larger"
        if lyap is None:
            return self._result(plant, gains, region, ctx, feasible=False, reason=f"{failure}: not certified",
                                solver=solver_info, details=details, **fields)
        g_y, P_y = lyap
        solver_info = {**solver_info, "storage_from": "lyapunov storage (2/mu) P~", "gamma": g_y}
        details["lmi"] = solver_info
        validity = validity_region(plant, gains, region, P_y, g_y, include_rates=self.include_rates)
        return self._result(
            plant, gains, region, ctx, feasible=True, P=P_y, gamma=g_y, validity=validity,
            reason=(f"{failure}; certified with the lyapunov level's storage (2/mu) P~ (mu = {mu:.4g}), a feasible "
                    f"point of the same LMI, verified in numpy at all {poly.n_vertices} vertices ({_bound_word(self)})"),
            closed_form_gamma=g_y, solver=solver_info, details=details, **fields,
        )


LEVELS = {"paper": PaperLevel, "lyapunov": LyapunovLevel, "lmi": LMILevel}


def register_level(name, cls):
    """Make a level class available to :func:`certify` by name."""
    LEVELS[name] = cls


def make_level(level="paper", convention="theorem", **options):
    """A level object from a name (or pass an existing level through)."""
    if isinstance(level, CertificateLevel):
        return level
    if not isinstance(level, str) or level not in LEVELS:
        raise ValueError(f"level: must be one of {', '.join(map(repr, LEVELS))}; got {level!r}")
    cls = LEVELS[level]
    if level != "paper" and convention != "theorem":
        raise ValueError(f"convention: level {level!r} has only the 'theorem' convention, got {convention!r}")
    try:
        return cls(convention=convention, **options) if level == "paper" else cls(**options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise TypeError(f"options: level {level!r} does not take {str(exc).split('argument')[-1].strip()}") from None
        raise


def resolve_region(plant, region, name="region"):
    if region is None:
        if plant.default_region is None:
            raise ValueError(f"{name}: plant '{plant.name}' has no default region; pass a Box")
        region = plant.default_region
    if not isinstance(region, Box):
        raise TypeError(f"{name}: expected a mimopi.Box, got {type(region).__name__}")
    return region.check_fits(plant, name)


def certify(plant, K=None, region=None, level="paper", convention="theorem", **options):
    """Certify that gains ``K`` make ``plant`` γ-dissipative on ``region``.

    Parameters
    ----------
    plant : Plant
    K : PIGains or array (m, n + p), optional
        Default: the plant's ``reference_gains``.
    region : Box, optional
        Default: the plant's ``default_region``.
    level : {"paper", "lyapunov", ...} or CertificateLevel
        Which sufficient condition to test (SPEC sections 2 and 4).
    convention : {"theorem", "paper-code"}
        For level "paper": the sound reading of the text, or the conventions
        that reproduce the published numbers.
    **options
        Passed to the level (e.g. ``m_method`` for "paper").

    Returns
    -------
    Certificate
        ``gamma`` is None unless the condition holds; ``reason`` says why.
    """
    from .plant import Plant

    if not isinstance(plant, Plant):
        raise TypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    if K is None:
        if plant.reference_gains is None:
            raise ValueError(f"K: plant '{plant.name}' has no reference gains; pass PIGains")
        K = plant.reference_gains
    gains = as_gains(K, plant)
    region = resolve_region(plant, region)
    lvl = make_level(level, convention, **options)
    return lvl.certify(plant, gains, region)


def with_gamma(certificate, gamma):
    """A copy of a feasible certificate with another gamma (for tests of the checks).

    The validity region's gamma (its energy budget) follows; its level rho does not depend on gamma.
    """
    validity = certificate.validity
    if validity is not None:
        validity = replace(validity, gamma=float(gamma))
    return replace(certificate, gamma=float(gamma), validity=validity)
