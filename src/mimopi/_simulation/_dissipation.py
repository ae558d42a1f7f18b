"""The certificate's dissipation inequality checked along a simulated run."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_positive_float
from .._verify_certificate import verify_certificate
from .._weights import weighted_run
from ..exceptions import InputError, InputTypeError
from ._trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class DissipationCheck:
    """Outcome of :func:`check_dissipation`.

    Attributes
    ----------
    applies : bool
        True when the certificate speaks about this run: it is feasible, the run
        stayed in its region and no actuator limit was active.
    holds : bool or None
        Whether the dissipation inequality held at every output time; None when
        the check does not apply (neither pass nor fail).
    margin : float or None
        ``min_t (rhs(t) - lhs(t))`` over the output times t > 0 (negative: violated).
    margin_time : float or None
        Where that minimum is attained.
    relative_margin : float or None
        ``min_t (rhs - lhs) / rhs`` over the times t > 0 where the bound ``rhs`` is positive.
    lhs, rhs : float or None
        ``int_0^T ||s||^2`` and ``gamma^2 int_0^T ||dw/dt||^2 + s(0)^T P s(0)`` at the end (for a weighted
        certificate ``||W_s s||``, ``||W_w dw/dt||`` and ``s~(0)``: ``details["weights"]`` records them).
    storage_margin : float or None
        The same minimum for the sharper form with the final storage,
        ``lhs(t) + s(t)^T P s(t) <= rhs(t)`` (informative; ``holds`` is about the
        inequality as the certificate states it).
    gamma : float or None
    storage0 : float or None
        ``s(0)^T P s(0)``.
    inside_region, limit_active : bool
    reason : str
    details : dict
        Running ``t``, ``lhs_t``, ``rhs_t``, ``storage_t`` arrays and diagnostics.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant
    >>> plant, K = linear_plant([[-1.0]], [[1.0]]), mp.PIGains([[-2.0]], [[-3.0]])
    >>> cert = mp.certify(plant, K, mp.Box([-1.0], [1.0]), level="lyapunov")
    >>> tr = mp.simulate(plant, K, [0.5], 3.0, limits=None, dt=0.05, rtol=1e-10, atol=1e-12,
    ...                  disturbance=mp.disturbances.Pulse(0.2, start=1.0, width=1.0))
    >>> chk = mp.check_dissipation(tr, cert)
    >>> print(chk.applies, chk.holds, round(chk.relative_margin, 4))
    True True 0.5083
    >>> print(mp.check_dissipation(mp.simulate(plant, K, [2.0], 1.0, limits=None), cert).reason)
    the run leaves the certificate's region at t = 0 s (e = [2.0])
    """

    applies: bool
    holds: bool | None
    margin: float | None
    margin_time: float | None
    relative_margin: float | None
    lhs: float | None
    rhs: float | None
    storage_margin: float | None
    gamma: float | None
    storage0: float | None
    inside_region: bool
    limit_active: bool
    reason: str
    details: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if (self.holds is None) == self.applies:
            raise InputError("check: holds is None exactly when the check does not apply")

    def to_dict(self):
        """The check as a JSON-ready dict (NaN and inf as None).

        Returns
        -------
        dict
            One key per attribute; the running arrays ``t``, ``lhs_t``, ``rhs_t`` and ``storage_t`` of
            ``details`` are left out.
        """
        from .._io import to_jsonable

        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "details"}
        d["details"] = {k: v for k, v in self.details.items() if k not in ("t", "lhs_t", "rhs_t", "storage_t")}
        return to_jsonable(d)

    def summary(self):
        """One line: whether the inequality holds, its two sides at the end and the worst margins.

        Returns
        -------
        str
            Or why the check does not apply.
        """
        if not self.applies:
            return f"dissipation check does not apply: {self.reason}"
        weighted = self.details.get("weights") is not None
        s, w = ("W_s s", "W_w dw/dt") if weighted else ("s", "dw/dt")
        return (
            f"dissipation inequality {'holds' if self.holds else 'FAILS'} (gamma = {self.gamma:.6g}): at t_end "
            f"int ||{s}||^2 = {self.lhs:.6g} vs gamma^2 int ||{w}||^2 + s0'Ps0 = {self.rhs:.6g}; "
            f"worst relative margin {_fmt_opt(self.relative_margin)}, worst margin {self.margin:.4g} "
            f"at t = {self.margin_time:.4g} s"
        )

    def plot(self, ax=None):
        """The running sides ``lhs(t)`` and ``rhs(t)`` of the inequality: :func:`mimopi.plots.plot_dissipation`.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw here; default a new figure.

        Returns
        -------
        matplotlib Axes
        """
        from .._plots.trajectory import plot_dissipation

        return plot_dissipation(self, ax=ax)


def _fmt_opt(x):
    return "-" if x is None else f"{x:.3g}"


def check_dissipation(trajectory, certificate, rtol=1e-9):
    """Check a certificate's dissipation inequality along a simulated run.

    Evaluates, at every output time T of the run,

        int_0^T ||s||^2 dt  <=  gamma^2 int_0^T ||dw/dt||^2 dt + s(0)^T P s(0),   s = [de/dt; C e],

    with the integrals from the simulation's quadrature states. For a weighted certificate
    (``certify(..., weights=)``) the inequality it states: ``||W_s s||`` against ``||W_w dw/dt||`` and the
    storage of ``s~ = [de/dt; W_z C e]``, from the run's Gram integrals ``int (C e)(C e)^T`` and
    ``int (dw/dt)(dw/dt)^T`` (``Trajectory.integrals``; the plant-scope level is the weighted one, while the run's
    physical w is tested against the region's physical ``w_box``). The certificate promises this only
    for runs that stay in its region (and input box) with no actuator limit active: outside those
    conditions, or when the certificate is not feasible or ``dw/dt`` has an impulse, the check does
    not apply (``applies=False``, ``holds=None``: neither a pass nor a fail; docs/simulation.md).
    A plant-scope certificate promises more for the runs it speaks about (``w(t)`` in its ``w_box``,
    ``s(0)^T P s(0) + gamma^2 int ||dw/dt||^2 < rho``, ``(e(0), u(0))`` in its closure's start box):
    a run of those that leaves its input or state box or activates a limit breaks it (``holds=False``).

    Parameters
    ----------
    trajectory : Trajectory
    certificate : Certificate
        For the run's gains and plant.
    rtol : float
        The inequality counts as held where ``lhs <= rhs (1 + rtol)``: room for the quadrature's
        rounding, not for modelling error (integrate the run with tight tolerances, e.g.
        ``rtol=1e-10``).

    Returns
    -------
    DissipationCheck

    Raises
    ------
    InputError
        The certificate is for other gains or another plant, or its P does not fit the run.

    See Also
    --------
    simulate, certify, falsify

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant
    >>> plant, K = linear_plant([[-1.0]], [[1.0]]), mp.PIGains([[-2.0]], [[-3.0]])
    >>> cert = mp.certify(plant, K, mp.Box([-1.0], [1.0]), level="lyapunov")
    >>> tr = mp.simulate(plant, K, [0.5], 3.0, limits=None, dt=0.05, rtol=1e-10, atol=1e-12,
    ...                  disturbance=mp.disturbances.Pulse(0.2, start=1.0, width=1.0))
    >>> chk = mp.check_dissipation(tr, cert)
    >>> print(chk.holds, round(chk.lhs, 4), round(chk.rhs, 4))
    True 0.5438 1.1443
    """
    from .._certificate import Certificate

    tr = trajectory
    if not isinstance(tr, Trajectory):
        raise InputTypeError(f"trajectory: expected a Trajectory from simulate, got {type(tr).__name__}")
    if not isinstance(certificate, Certificate):
        raise InputTypeError(f"certificate: expected a mimopi.Certificate, got {type(certificate).__name__}")
    rtol = as_positive_float(rtol, "rtol", strict=False)
    cert = certificate
    if cert.K is not None and tr.gains is not None and cert.K != tr.gains:
        raise InputError("certificate: it was computed for other gains than the trajectory's")
    plant_name = tr.metadata.get("plant")
    if cert.plant and plant_name and cert.plant != plant_name:
        raise InputError(f"certificate: it is for plant '{cert.plant}', the trajectory for '{plant_name}'")
    s = tr.s
    region = cert.region
    contained = region.contains(tr.e) if region is not None else None
    inside = bool(contained.all()) if region is not None else False
    limit_active = tr.limit_active
    u_ref = np.asarray(cert.u_ref if cert.u_ref else tr.metadata.get("u_ref", np.zeros(tr.m)), dtype=float)
    details = {
        "max_abs_e": np.abs(tr.e).max(axis=0).tolist(),
        "max_u_deviation_from_u_ref": float(np.abs(tr.u - u_ref).max()) if u_ref.size == tr.m else None,
        "n_samples": int(tr.t.size),
    }

    def no(reason):
        return DissipationCheck(
            applies=False,
            holds=None,
            margin=None,
            margin_time=None,
            relative_margin=None,
            lhs=None,
            rhs=None,
            storage_margin=None,
            gamma=cert.gamma,
            storage0=None,
            inside_region=inside,
            limit_active=limit_active,
            reason=reason,
            details=details,
        )

    if not cert.feasible or cert.gamma is None or cert.P is None:
        return no(f"the certificate is not feasible ({cert.reason}): it promises nothing")
    if cert._loaded and tr.plant is not None:
        verdict = verify_certificate(cert, tr.plant)
        if not verdict.ok:
            return no(f"the certificate {verdict.reason}: it promises nothing")
    P = np.asarray(cert.P, dtype=float)
    if P.shape != (s.shape[1], s.shape[1]):
        raise InputError(f"certificate: P has shape {P.shape}, the run's s = [de/dt; C e] has {s.shape[1]} entries")
    if region is None:
        return no("the certificate has no region")
    sides = weighted_run(cert.weights, s, tr.integrals)  # (s~, int ||W_s s||^2, int ||W_w dw/dt||^2)
    details["weights"] = None if cert.weights is None else cert.weights.to_dict()
    breach = _plant_scope_breach(tr, cert, P, sides)
    details["plant_scope"] = breach is not None
    if breach:
        details["plant_scope_breach"] = breach
        return _checked(tr, cert, P, sides, details, inside, limit_active, rtol, broken=breach)
    if not inside:
        k = int(np.nonzero(~contained)[0][0])
        return no(
            f"the run leaves the certificate's region{' ' + region.name if region.name else ''} "
            f"at t = {tr.t[k]:.4g} s (e = {np.round(tr.e[k], 4).tolist()})"
        )
    if region.u_box is not None:
        # J_u is covered only over the input box: outside it the certificate says nothing either.
        in_box = np.all((tr.u >= region.u_box[0]) & (tr.u <= region.u_box[1]), axis=1)
        if not in_box.all():
            k = int(np.nonzero(~in_box)[0][0])
            return no(
                f"u leaves the certificate's input box at t = {tr.t[k]:.4g} s (u = {np.round(tr.u[k], 4).tolist()})"
            )
    if limit_active:
        return no(
            "an actuator limit is active during the run (the velocity form, and so the certificate, assumes none is)"
        )
    if not np.all(np.isfinite(tr.integrals["omega_dot_sq"])):
        return no("the disturbance jumps: int ||dw/dt||^2 is infinite and the inequality says nothing")
    return _checked(tr, cert, P, sides, details, inside, limit_active, rtol)


def _checked(tr, cert, P, sides, details, inside, limit_active, rtol, broken=""):
    """The inequality along the run (``broken``: the plant-scope box or limit it breaks, a failure either way);
    ``sides``: the run's (weighted) ``s``, ``int ||s||^2`` and ``int ||dw/dt||^2``."""
    s, lhs, w_sq = sides
    gamma = float(cert.gamma)
    storage = np.einsum("ni,ij,nj->n", s, P, s)
    storage0 = float(storage[0])
    rhs = gamma**2 * w_sq + storage0
    gap = rhs - lhs
    ok = bool(np.all(lhs <= rhs * (1.0 + rtol))) and not broken
    # At t = 0 the inequality reads s(0)'Ps(0) >= 0: the margins are taken over t > 0.
    later = tr.t > tr.t[0]
    if not later.any():
        later = np.ones_like(later)
    idx = np.nonzero(later)[0]
    k = int(idx[np.argmin(gap[later])])
    # relative margin where the bound is positive (while both sides are still 0, e.g. before a
    # pulse starts, there is nothing to compare); a positive lhs against a zero bound is -inf
    pos = later & (rhs > 0)
    rel = float(np.min(gap[pos] / rhs[pos])) if pos.any() else None
    if np.any(later & (rhs <= 0) & (lhs > 0)):
        rel = -np.inf
    details.update({"t": tr.t, "lhs_t": lhs, "rhs_t": rhs, "storage_t": storage})
    return DissipationCheck(
        applies=True,
        holds=ok,
        margin=float(gap[k]),
        margin_time=float(tr.t[k]),
        relative_margin=rel,
        lhs=float(lhs[-1]),
        rhs=float(rhs[-1]),
        storage_margin=float(np.min((gap - storage)[later])),
        gamma=gamma,
        storage0=storage0,
        inside_region=inside,
        limit_active=limit_active,
        reason=(
            f"the plant-scope certificate is broken: {broken}"
            if broken
            else "the inequality holds at every output time"
            if ok
            else f"the inequality fails: int ||s||^2 exceeds the bound by {-gap[k]:.4g} at t = {tr.t[k]:.4g} s"
        ),
        details=details,
    )


def _plant_scope_breach(tr, cert, P, sides, tol=1e-7):
    """For a plant-scope certificate and a run it speaks about (w in its w_box, a start in its validity region and
    in the closure's start box): the first box or limit the run breaks, else ""; None for the runs it does not
    speak about (those are judged as for a model-scope certificate, whose inequality the plant-scope one contains)."""
    if cert.scope != "plant" or cert.closure is None or cert.validity is None:
        return None
    w_lo, w_hi = cert.region.w_box
    pad_w = tol * (1 + np.maximum(np.abs(w_lo), np.abs(w_hi)))
    if tr.omega.size and not np.all((tr.omega >= w_lo - pad_w) & (tr.omega <= w_hi + pad_w)):
        return None
    s0, w_sq = sides[0][0], sides[2]
    level = float(s0 @ P @ s0) + float(cert.gamma) ** 2 * float(w_sq[-1])
    if not (np.isfinite(level) and level < cert.validity.rho):
        return None
    e_lo, e_hi, u_lo, u_hi = cert.closure.start_box
    if not (np.all((tr.e[0] >= e_lo) & (tr.e[0] <= e_hi)) and np.all((tr.u[0] >= u_lo) & (tr.u[0] <= u_hi))):
        return None
    for name, x, (lo, hi) in (("e", tr.e, cert.state_box), ("u", tr.u, cert.input_box)):
        pad = tol * np.maximum(hi - lo, 1e-12)
        out = ~np.all((x >= lo - pad) & (x <= hi + pad), axis=1)
        if out.any():
            k = int(np.nonzero(out)[0][0])
            box = "state" if name == "e" else "input"
            return f"{name} leaves the certificate's {box} box at t = {tr.t[k]:.4g} s ({name} = {np.round(x[k], 4).tolist()})"
    if tr.limit_active:
        return "an actuator limit is active during the run"
    return ""
