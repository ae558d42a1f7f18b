"""The input and state box a certificate implies for the plant: a Krawczyk closure of the plant equation.

The storage's level set bounds ``s = (de/dt, C e)``; with ``p = m`` the plant equation and ``C e = y``,

    f(e, u) - f(0, u_ref) = de/dt - Gamma w - f(0, u_ref),      C e = y,

are ``n + m`` equations for the ``n + m`` unknowns ``z = (e, u)``. By the mean-value theorem over a box
``Z`` that contains ``z_ref = (0, u_ref)``, ``J_bar (z - z_ref) = s - (Gamma w + f(0, u_ref), 0)`` with
``J_bar`` in the interval hull of ``[[J_e, J_u], [C, 0]]`` over ``Z``, so every solution in ``Z`` lies in
the Krawczyk box ``K(Z) = Y (s - c_w) + (I - Y J(Z)) (Z - z_ref)``, ``Y = mid(J(Z))^-1``. When ``K(Z)``
lies inside ``Z``, a continuous trajectory that starts in ``Z`` cannot leave it while ``s`` stays in the
level set: the loop's inputs and errors stay in ``K(Z)``. docs/levels.md states the theorem.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ._region import Box
from .exceptions import InputError, InputTypeError

_EPS = np.finfo(float).eps
_TINY = 1e-300
#: Krawczyk iterations per level (the box grows by epsilon-inflation until it closes, then contracts).
MAX_ITERATIONS = 40
#: Bisection steps on the level when the closure fails at the validity level.
BISECTIONS = 14
#: Interval sub-boxes of each Jacobian enclosure (the closure's boxes are small).
ENCLOSURE_BUDGET = 64


@dataclass(frozen=True, eq=False)
class InputClosure:
    """The closure of a certificate's level set through the plant equation (:func:`close_inputs`).

    Attributes
    ----------
    closed : bool
        A level ``rho > 0`` was found at which the box closes inside the input box, the magnitude
        limits and the region.
    rho : float
        The level it closes at (0 when not closed); at most the validity region's level.
    rho_validity : float
        The validity region's level (the rate limits included) it started from.
    input_box : tuple (lo, hi) or None
        The inputs the loop can reach: every ``u(t)`` lies in it.
    state_box : tuple (lo, hi) or None
        Every error component ``e(t)`` lies in it.
    start_box : tuple (e_lo, e_hi, u_lo, u_hi) or None
        The box ``Z`` of the proof: a run must start with ``(e(0), u(0))`` in it (at rest at the trim
        input does).
    iterations : int
        Krawczyk iterations at the final level (growing, then contracting).
    bisections : int
        Levels tried below the validity level.
    reason : str
        One line: why it closes or where it fails, with the numbers.
    details : dict
        The names of the unknowns ``(e, u)`` and the expansion point ``z_ref``.

    See Also
    --------
    close_inputs : computes it; :attr:`Certificate.closure` holds a plant-scope certificate's.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> region = REGIONS["Omega4"].with_u_box(([-0.2618, 0.8], [0.2618, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> cl = mp.certify(uav_guidance(), K_STAR, region, level="lmi").closure
    >>> cl.closed, cl.iterations >= 1, bool(cl.rho < cl.rho_validity)
    (True, True, True)
    >>> mp.InputClosure.from_dict(cl.to_dict()).input_box[0].round(4).tolist()
    [-0.1324, 0.8]
    """

    closed: bool
    rho: float
    rho_validity: float
    input_box: tuple | None
    state_box: tuple | None
    start_box: tuple | None
    iterations: int
    bisections: int
    reason: str
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.closed and (self.input_box is None or self.state_box is None or not self.rho > 0):
            raise InputError("closure: a closed box needs its input and state boxes and a level > 0")

    def to_dict(self):
        """JSON-ready dict (boxes as lists).

        Returns
        -------
        dict
        """

        def box(b):
            return None if b is None else [np.asarray(x, dtype=float).tolist() for x in b]

        return {
            "closed": bool(self.closed),
            "rho": float(self.rho),
            "rho_validity": float(self.rho_validity),
            "input_box": box(self.input_box),
            "state_box": box(self.state_box),
            "start_box": box(self.start_box),
            "iterations": int(self.iterations),
            "bisections": int(self.bisections),
            "reason": self.reason,
            "details": self.details,
        }

    @classmethod
    def from_dict(cls, d):
        """Rebuild from :meth:`to_dict`.

        Parameters
        ----------
        d : dict

        Returns
        -------
        InputClosure
        """

        def box(b):
            return None if b is None else tuple(np.asarray(x, dtype=float) for x in b)

        return cls(
            closed=bool(d["closed"]),
            rho=float(d["rho"]),
            rho_validity=float(d["rho_validity"]),
            input_box=box(d.get("input_box")),
            state_box=box(d.get("state_box")),
            start_box=box(d.get("start_box")),
            iterations=int(d.get("iterations", 0)),
            bisections=int(d.get("bisections", 0)),
            reason=str(d.get("reason", "")),
            details=dict(d.get("details") or {}),
        )


# ---------------------------------------------------------------- midpoint-radius interval arithmetic
# An interval vector/matrix is (mid, rad) with rad >= 0; every operation bounds its own rounding error
# (Rump, "Fast and parallel interval arithmetic", BIT 39, 1999), so the result contains the exact set.


def _gamma(k):
    return (k + 3) * _EPS / (1.0 - (k + 3) * _EPS)


def _mul(Am, Ar, Bm, Br):
    """The interval product of ``<Am, Ar>`` and ``<Bm, Br>`` (matrices or a matrix and a vector)."""
    Cm = Am @ Bm
    aA, aB = np.abs(Am), np.abs(Bm)
    k = Am.shape[-1]
    g = _gamma(k)
    Cr = aA @ Br + Ar @ (aB + Br) + g * (aA @ aB)
    return Cm, Cr * (1.0 + 2.0 * g) + _TINY


def _lo_hi(m, r):
    """Outward-rounded ``(m - r, m + r)``."""
    return np.nextafter(m - r, -np.inf), np.nextafter(m + r, np.inf)


def _mid_rad(lo, hi):
    """``<mid, rad>`` that contains ``[lo, hi]``."""
    m = 0.5 * (lo + hi)
    return m, np.nextafter(np.maximum(hi - m, m - lo), np.inf)


# ---------------------------------------------------------------- the closure


@dataclass(frozen=True, eq=False)
class _Problem:
    """What one closure holds fixed: the plant, the level set's shape and the boxes the solution must stay in."""

    plant: object
    Lchol: np.ndarray  # P = L L^T
    cond_P: float
    w_mid: np.ndarray  # Gamma w + f(0, u_ref): <c_mid, c_rad>, length n
    w_rad: np.ndarray
    z_ref: np.ndarray  # (0, u_ref)
    zmax_lo: np.ndarray  # the box z must stay in (the region, and the input box inside the magnitude limits)
    zmax_hi: np.ndarray
    covered: np.ndarray  # e-axes determined by s (bool, n)
    e_unit: np.ndarray  # (n, q): e_i = e_unit[i] s for covered axes
    method: object

    @property
    def n(self):
        return self.plant.n

    def projection(self, G, rho):
        """``max |G_k s|`` over ``s^T P s <= rho`` per row of G (rounding-safe)."""
        y = np.linalg.solve(self.Lchol, G.T)
        quad = np.sum(y * y, axis=0)
        margin = 1.0 + 16.0 * G.shape[1] * _EPS * self.cond_P
        return np.sqrt(rho * quad * margin) * (1.0 + 4 * _EPS) + _TINY

    def cells(self, lo, hi):
        """The box ``z_ref + [lo, hi]`` cut at z_ref along every axis it straddles (its orthants), each cell with
        ``<mid, rad>`` of ``[[J_e, J_u], [C, 0]]`` over it; None where a Jacobian cannot be bounded.

        z_ref is a corner of every cell, so the mean-value segment from z_ref to any point of a cell stays in it.
        """
        z = self.z_ref
        zlo, zhi = np.nextafter(z + lo, -np.inf), np.nextafter(z + hi, np.inf)
        split = (lo < 0) & (hi > 0)
        edges = [np.array([a, c, b]) if sp else np.array([a, b]) for a, b, c, sp in zip(zlo, zhi, z, split)]
        boxes = np.array(list(itertools.product(*[list(zip(ed[:-1], ed[1:])) for ed in edges])))  # (cells, d, 2)
        tops = self._interval_tops(edges, zlo, zhi)
        if tops is None:
            tops = [self._bounded_top(b[:, 0], b[:, 1]) for b in boxes]
            if any(t is None for t in tops):
                return None
        C = np.asarray(self.plant.integral_outputs, dtype=float)
        bottom = np.concatenate([C, np.zeros((C.shape[0], self.plant.m))], axis=1)
        out = []
        for box, (t_lo, t_hi) in zip(boxes, tops):
            Jm, Jr = _mid_rad(t_lo, t_hi)
            out.append(
                (
                    box[:, 0] - z,
                    box[:, 1] - z,
                    np.concatenate([Jm, bottom]),
                    np.concatenate([Jr, np.zeros_like(bottom)]),
                )
            )
        return out

    def _interval_tops(self, edges, zlo, zhi):
        """``(J_lo, J_hi)`` (n, n + m) per cell by interval arithmetic through the plant's code, or None."""
        from ._bounds._ranges.interval import _interval_cells

        plant, n, m = self.plant, self.plant.n, self.plant.m
        if self.method.name not in ("auto", "interval") or any(
            plant.jacobian_methods[k] not in ("analytic", "symbolic") for k in ("e", "u")
        ):
            return None
        region = Box(np.minimum(zlo[:n], -_TINY), np.maximum(zhi[:n], _TINY), samples=2, u_box=(zlo[n:], zhi[n:]))
        found = _interval_cells(plant, region, edges, ENCLOSURE_BUDGET)[0]
        if set(found) != {"e", "u"}:
            return None
        (e_lo, e_hi), (u_lo, u_hi) = found["e"], found["u"]
        return [
            (
                np.concatenate([e_lo[k].reshape(n, n), u_lo[k].reshape(n, m)], axis=1),
                np.concatenate([e_hi[k].reshape(n, n), u_hi[k].reshape(n, m)], axis=1),
            )
            for k in range(e_lo.shape[0])
        ]

    def _bounded_top(self, zlo, zhi):
        """``(J_lo, J_hi)`` over one box by the certificate's own range method (:func:`jacobian_bounds`)."""
        from ._bounds import jacobian_bounds

        n = self.plant.n
        zhi = np.maximum(zhi, np.nextafter(zlo, np.inf))  # a box of one point on an axis: still an interval
        region = Box(np.minimum(zlo[:n], -_TINY), np.maximum(zhi[:n], _TINY), samples=5, u_box=(zlo[n:], zhi[n:]))
        jb = jacobian_bounds(self.plant, region, method=self.method, u_samples=5, interval_budget=ENCLOSURE_BUDGET)
        if jb.failed:
            return None
        return np.concatenate([jb.J_e_lo, jb.J_u_lo], axis=1), np.concatenate([jb.J_e_hi, jb.J_u_hi], axis=1)

    def krawczyk(self, cell, rho):
        """Every solution in the cell ``[lo, hi]`` (around z_ref) at level rho lies in the returned box, or None."""
        lo, hi, Jm, Jr = cell
        d = Jm.shape[0]
        try:
            Y = np.linalg.inv(Jm)
        except np.linalg.LinAlgError:
            return None
        if not np.isfinite(Y).all():
            return None
        # Y (s - c): s over the ellipsoid (its exact projection), c = (Gamma w + f(0, u_ref), 0) an interval.
        s_rad = self.projection(Y, rho) if rho > 0 else np.zeros(d)
        cm = np.concatenate([self.w_mid, np.zeros(d - self.n)])
        cr = np.concatenate([self.w_rad, np.zeros(d - self.n)])
        ym, yr = _mul(Y, np.zeros_like(Y), -cm, cr)
        # (I - Y J) X
        YJm, YJr = _mul(Y, np.zeros_like(Y), Jm, Jr)
        Rm = np.eye(d) - YJm
        Rr = YJr * (1.0 + 2 * _EPS) + _EPS * np.abs(Rm)
        xm, xr = _mid_rad(lo, hi)
        km, kr = _mul(Rm, Rr, xm, xr)
        return _lo_hi(ym + km, yr + kr + s_rad + 2 * _EPS * np.abs(ym + km))


@dataclass(frozen=True, eq=False)
class _Attempt:
    """One level's search: the proven box X and K(X) when it closes, else the last K(X) and the failing component."""

    closed: bool
    X: tuple | None
    K: tuple | None
    iterations: int
    bad: int | None = None


def _inflate(prob, lo, hi, frac):
    """``[lo, hi]`` grown by ``frac`` of its width and a small absolute amount, always containing 0."""
    scale = np.maximum(np.abs(prob.z_ref), 1.0)
    pad = frac * (hi - lo) + 1e-10 * scale
    return np.minimum(lo - pad, -1e-12 * scale), np.maximum(hi + pad, 1e-12 * scale)


def _allowed(prob, rho):
    """The box ``X`` may grow to, around z_ref: the region's uncovered axes, the input box inside the magnitude
    limits, and on the covered axes a hair beyond the level set's extents (which bound them by themselves)."""
    lo, hi = prob.zmax_lo - prob.z_ref, prob.zmax_hi - prob.z_ref
    cov = np.flatnonzero(prob.covered)
    if cov.size:
        ext = _covered_extent(prob, rho) * (1.0 + 1e-8) + 1e-300
        lo, hi = lo.copy(), hi.copy()
        lo[cov], hi[cov] = -ext, ext
    return lo, hi


def _covered_extent(prob, rho):
    cov = np.flatnonzero(prob.covered)
    return prob.projection(prob.e_unit[cov], rho) if rho > 0 else np.zeros(cov.size)


def _clip(X, allowed):
    return np.maximum(X[0], allowed[0]), np.minimum(X[1], allowed[1])


def _step(prob, X, rho, cut=True):
    """A box that holds every solution in X: the hull over X's orthants of K(cell) cut by the cell (with ``cut``)
    and by the covered axes' extents; None when a cell's Jacobian is singular or unbounded."""
    cells = prob.cells(*X)
    if cells is None:
        return None
    cov = np.flatnonzero(prob.covered)
    ext = _covered_extent(prob, rho)
    lo, hi = np.full(X[0].size, np.inf), np.full(X[0].size, -np.inf)
    for cell in cells:
        K = prob.krawczyk(cell, rho)
        if K is None:
            return None
        k_lo, k_hi = (np.maximum(K[0], cell[0]), np.minimum(K[1], cell[1])) if cut else K
        # every solution also obeys the level set's own bound on the covered axes
        k_lo[cov] = np.maximum(k_lo[cov], np.nextafter(-ext, -np.inf))
        k_hi[cov] = np.minimum(k_hi[cov], np.nextafter(ext, np.inf))
        if np.all(k_lo <= k_hi):  # else no solution in this cell
            lo, hi = np.minimum(lo, k_lo), np.maximum(hi, k_hi)
    return lo, hi


def _inside(K, X):
    return bool(np.all(K[0] <= K[1]) and np.all(K[0] > X[0]) and np.all(K[1] < X[1]))


def _closes_at(prob, rho):
    """Epsilon-inflation from the linearised estimate until K(X) lies inside X, then contraction while it shrinks.

    A component that must grow past the allowed box (the region, the input box inside the magnitude limits)
    ends the search: ``bad`` names it.
    """
    zero = np.zeros(prob.z_ref.size)
    K = _step(prob, (zero, zero), rho, cut=False)  # the linearised estimate at z_ref
    if K is None or not np.all(K[0] <= K[1]):
        return _Attempt(False, None, None, 0)
    allowed = _allowed(prob, rho)
    X = _clip(_inflate(prob, *K, 0.1), allowed)
    proven, it = None, 0
    while it < MAX_ITERATIONS:
        it += 1
        K = _step(prob, X, rho)
        if K is None:
            break
        if _inside(K, X):
            proven = (X, K)
            if np.max((K[1] - K[0]) / np.maximum(X[1] - X[0], _TINY)) > 0.99:
                break
            X = _inflate(prob, *K, 1e-6)  # contract: the smaller box may close too
            continue
        if proven is not None:
            break
        stuck = np.flatnonzero(((K[0] <= X[0]) & (X[0] <= allowed[0])) | ((K[1] >= X[1]) & (X[1] >= allowed[1])))
        if stuck.size:  # report where the Krawczyk image reaches, not its cut by X
            return _Attempt(False, X, _step(prob, X, rho, cut=False) or K, it, int(stuck[0]))
        X = _clip(_inflate(prob, *K, 0.1), allowed)
    if proven is None:
        return _Attempt(False, X, K, it)
    return _Attempt(True, proven[0], proven[1], it)


def close_inputs(plant, K, region, P, validity, method="auto"):
    """The input and state box the level set of ``P`` implies through the plant equation.

    Parameters
    ----------
    plant : Plant
        The plant, with ``integral_outputs`` of ``p = m`` rows.
    K : PIGains or array (m, n + p)
        The gains (for the rate extents of the validity region).
    region : Box
        With ``u_box`` (the inputs ``J_u`` is bounded over) and ``w_box`` (the disturbance amplitudes).
    P : array (q, q)
        The storage matrix.
    validity : ValidityRegion
        The certificate's validity region (its level, capped at the rate limits, is where the search starts).
    method : str or BoundMethod
        How the Jacobian ranges over the candidate boxes are bounded (the certificate's own method).

    Returns
    -------
    InputClosure
        ``closed`` with the largest level found (bisection below the validity level when needed), or the
        reason it does not close.

    Raises
    ------
    InputError
        An argument of the wrong kind or size.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> uav = uav_guidance()
    >>> region = REGIONS["Omega4"].with_u_box(([-0.2618, 0.8], [0.2618, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> c = mp.certify(uav, K_STAR, region, level="lmi", scope="model")
    >>> cl = mp.close_inputs(uav, K_STAR, region, c.P, c.validity)
    >>> cl.closed, bool(cl.rho <= c.validity.rho)
    (True, True)
    """
    from ._bounds import as_bound_method
    from ._gains import as_gains
    from ._plant import check_plant
    from ._validation import as_float_array
    from ._validity import ValidityRegion

    check_plant(plant)
    gains = as_gains(K, plant)
    if not isinstance(region, Box):
        raise InputTypeError(f"region: expected a mimopi.Box, got {type(region).__name__}")
    region.check_fits(plant)
    P = as_float_array(P, "P", shape=(plant.q, plant.q))
    if not isinstance(validity, ValidityRegion):
        raise InputTypeError(f"validity: expected a ValidityRegion, got {type(validity).__name__}")
    method = as_bound_method(method)
    rho_v = float(min(validity.rho, validity.rho_rate))
    if region.w_box is None or region.u_box is None:
        missing = "w_box" if region.w_box is None else "u_box"
        return _not_closed(rho_v, f"the region has no {missing}")
    if plant.p != plant.m:
        return _not_closed(
            rho_v,
            f"the closure needs as many integrated outputs as inputs (p = {plant.p}, m = {plant.m}): with p < m "
            "the plant equation and C e leave m - p input directions to the integrator's initial state",
        )
    prob = _problem(plant, gains, region, P, method)
    names = tuple(plant.state_names) + tuple(plant.input_names)
    if np.any((prob.z_ref < prob.zmax_lo) | (prob.z_ref > prob.zmax_hi)):
        return _not_closed(
            rho_v, f"the expansion point (0, u = {prob.z_ref[plant.n :].tolist()}) is outside the input box"
        )
    first = _closes_at(prob, rho_v)
    if first.closed:
        return _closed(prob, first, rho_v, rho_v, 0, names, None)
    base = _closes_at(prob, 0.0)
    if not base.closed:
        return _not_closed(rho_v, _failure_text(prob, base, names, "even as rho -> 0 the w_box alone"), base.iterations)
    lo, hi, best = 0.0, rho_v, base
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        att = _closes_at(prob, mid)
        if att.closed:
            lo, best = mid, att
        else:
            hi = mid
    if lo == 0.0:
        return _not_closed(
            rho_v, _failure_text(prob, first, names, "at every level tried"), first.iterations, BISECTIONS
        )
    return _closed(prob, best, lo, rho_v, BISECTIONS, names, _failure_text(prob, first, names, "at the validity level"))


def _not_closed(rho_v, why, iterations=0, bisections=0):
    return InputClosure(False, 0.0, rho_v, None, None, None, iterations, bisections, why)


def _failure_text(prob, att, names, when):
    if att.K is None or att.bad is None:
        return f"{when}: the Krawczyk box does not close (no bounded Jacobian enclosure or no contraction)"
    i = att.bad
    lo, hi = prob.z_ref[i] + att.K[0][i], prob.z_ref[i] + att.K[1][i]
    return (
        f"{when}: {names[i]} reaches [{lo:.4g}, {hi:.4g}], outside [{prob.zmax_lo[i]:.4g}, {prob.zmax_hi[i]:.4g}] "
        f"({'the region' if i < prob.n else 'the input box inside the magnitude limits'})"
    )


def _closed(prob, att, rho, rho_v, bisections, names, shrunk_because):
    n = prob.n
    X, K = att.X, att.K
    z_lo, z_hi = np.nextafter(prob.z_ref + K[0], -np.inf), np.nextafter(prob.z_ref + K[1], np.inf)
    s_lo, s_hi = prob.z_ref + X[0], prob.z_ref + X[1]
    if shrunk_because is None:
        why = f"closes at the validity level rho = {rho:.6g} in {att.iterations} Krawczyk iterations"
    else:
        why = (
            f"closes at rho = {rho:.6g} ({rho / rho_v:.3g} of the validity level {rho_v:.6g}; {shrunk_because}) "
            f"in {att.iterations} Krawczyk iterations"
        )
    return InputClosure(
        True,
        float(rho),
        float(rho_v),
        (z_lo[n:], z_hi[n:]),
        (z_lo[:n], z_hi[:n]),
        (s_lo[:n], s_hi[:n], s_lo[n:], s_hi[n:]),
        att.iterations,
        bisections,
        why,
        details={"names": list(names), "z_ref": prob.z_ref.tolist()},
    )


def _problem(plant, gains, region, P, method):
    from ._validity import covered_axes

    n = plant.n
    u0 = np.asarray(plant.u_trim if plant.u_trim is not None else plant.u_ref, dtype=float)
    P = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
    ev = np.linalg.eigvalsh(P)
    covered, c = covered_axes(plant)
    e_unit = np.zeros((n, plant.q))
    e_unit[covered] = c
    r0m, r0r = _residual_at_reference(plant, u0)
    w_lo, w_hi = (np.asarray(x, dtype=float) for x in region.w_box)
    wm, wr = _mid_rad(w_lo, w_hi)
    G = np.asarray(plant.Gamma, dtype=float)
    gm, gr = _mul(G, np.zeros_like(G), wm, wr)
    lim = plant.limits
    u_lo, u_hi = (np.asarray(x, dtype=float) for x in region.u_box)
    if lim is not None:
        u_lo, u_hi = np.maximum(u_lo, lim.u_min), np.minimum(u_hi, lim.u_max)
    return _Problem(
        plant=plant,
        Lchol=np.linalg.cholesky(P),
        cond_P=float(ev.max() / ev.min()),
        w_mid=gm + r0m,
        w_rad=(gr + r0r) * (1.0 + 2 * _EPS) + _TINY,
        z_ref=np.concatenate([np.zeros(n), u0]),
        zmax_lo=np.concatenate([region.lo, u_lo]),
        zmax_hi=np.concatenate([region.hi, u_hi]),
        covered=covered,
        e_unit=e_unit,
        method=method,
    )


def _residual_at_reference(plant, u0):
    """``<mid, rad>`` of ``f(0, u0)`` (zero at the trim input up to rounding): by intervals where f runs on them."""
    from ._interval import array_bounds, interval_array

    n = plant.n
    e = np.zeros((1, n))
    try:
        with np.errstate(all="ignore"):
            val = plant._f(interval_array(e, e), interval_array(u0[None], u0[None]))
        lo, hi = array_bounds(np.asarray(val).reshape(1, n))
        return _mid_rad(lo[0], hi[0])
    except Exception:  # f does not run on intervals: its float value, with a rounding margin
        r = plant.f(e, u0[None])[0]
        return r, 64 * _EPS * (np.abs(r) + 1.0) * max(1.0, float(np.abs(u0).max()))
