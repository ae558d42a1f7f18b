"""Screening: a batch of candidate runs integrated together, without actuator limits, and judged."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._score import running_ratio


@dataclass(frozen=True, eq=False)
class Screened:
    """The screening outcome of one run: its ratio, or why it is excluded.

    ``s0`` is the run's actual initial velocity-form state (the target when the run is excluded) and
    ``energy`` its ``int ||dw/dt||^2``.
    """

    valid: bool
    ratio: float | None
    ratio_time: float | None
    s0: np.ndarray
    energy: float
    reason: str

    @classmethod
    def excluded(cls, s0, energy, reason):
        return cls(False, None, None, s0, energy, reason)


def screen(prob, batch):
    """Simulate the batch together (one DOP853 over the stacked states); a :class:`Screened` per run.

    A run whose initial state could not be set up (``batch.unreachable``) is excluded with its reason.
    """
    if any(batch.unreachable):
        out = [Screened.excluded(batch.s0_target[i], float("nan"), r) for i, r in enumerate(batch.unreachable)]
        good = [i for i, r in enumerate(batch.unreachable) if not r]
        if good:
            for i, res in zip(good, screen(prob, batch.pick(good))):
                out[i] = res
        return out
    sol, failed = _integrate(prob, batch)
    if sol.status != 0 or sol.y.shape[1] != prob.t.size:
        reason = f"the screening integration failed: {sol.message}"
        return [Screened.excluded(batch.s0_target[i], float("nan"), reason) for i in range(batch.N)]
    return _judge(prob, batch, sol.y.reshape(batch.N, prob.n + prob.m + 2, -1).transpose(0, 2, 1), failed)


def _integrate(prob, batch):
    """The stacked runs ``[e, u_int, int ||s||^2, int ||dw/dt||^2]``; a run stops (is frozen) once it leaves
    the freeze boxes, diverges or the plant cannot be evaluated there (``failed``)."""
    from scipy.integrate import solve_ivp

    n, m, N = prob.n, prob.m, batch.N
    nx = n + m + 2
    sp = prob.sim_plant
    KP, KI, C, Gam = prob.KP, prob.KI, prob.C, prob.Gamma
    atoms = batch.atoms
    e_lo, e_hi = prob.e_freeze
    u_fr = prob.u_freeze
    X0 = np.concatenate([batch.e0, batch.u_int0, np.zeros((N, 2))], axis=1)
    failed = np.zeros(N, dtype=bool)

    def rhs(t, y):
        Y = y.reshape(N, nx)
        e, ui = Y[:, :n], Y[:, n : n + m]
        u = e @ KP.T + ui
        w, wd = atoms.evaluate([t])
        w, wd = w[:, 0], wd[:, 0]
        active = np.isfinite(Y).all(axis=1) & np.all((e >= e_lo) & (e <= e_hi), axis=1) & ~failed
        if u_fr is not None:
            active &= np.all((u >= u_fr[0]) & (u <= u_fr[1]), axis=1)
        out = np.zeros((N, nx))
        idx = np.nonzero(active)[0]
        if idx.size:
            idx, ed = _plant_rates(sp, e, u, idx, failed)
            ed = ed + w[idx] @ Gam.T
            ce = e[idx] @ C.T
            out[idx, :n] = ed
            out[idx, n : n + m] = ce @ KI.T
            out[idx, n + m] = np.sum(ed * ed, axis=1) + np.sum(ce * ce, axis=1)
            out[idx, n + m + 1] = np.sum(wd[idx] * wd[idx], axis=1)
        return out.ravel()

    size = N * nx
    rtol = prob.screen_rtol / math.sqrt(size)
    # absolute tolerances at each run's own scale (the ratio is scale-free; runs span decades of level)
    amp = np.sqrt(np.maximum(batch.level, 1e-12) * prob.rho)[:, None]
    atol = np.concatenate(
        [
            np.broadcast_to(1e-3 * prob.screen_rtol * amp, (N, n + m)),
            np.broadcast_to(1e-3 * prob.screen_rtol * amp**2, (N, 2)),
        ],
        axis=1,
    ).ravel() / math.sqrt(size)
    return solve_ivp(rhs, (0.0, prob.T), X0.ravel(), method="DOP853", t_eval=prob.t, rtol=rtol, atol=atol), failed


def _plant_rates(sp, e, u, idx, failed):
    """(idx, f(e, u)) on the active runs idx; a run where the plant cannot be evaluated is marked failed and
    dropped (the others go on)."""
    try:
        return idx, sp.f(e[idx], u[idx])
    except ValueError:
        ed = np.zeros((idx.size, e.shape[1]))
        bad = np.zeros(idx.size, dtype=bool)
        for j, i in enumerate(idx):
            try:
                ed[j] = sp.f(e[i : i + 1], u[i : i + 1])[0]
            except ValueError:
                failed[i] = bad[j] = True
        return idx[~bad], ed[~bad]


def _judge(prob, batch, Y, failed):
    """Screened runs of the integrated states Y (N, M, nx): excluded when they diverge, leave the region or
    the input box, or would activate an actuator limit; else their running ratio."""
    n, m, N, t = prob.n, prob.m, batch.N, prob.t
    e, ui = Y[..., :n], Y[..., n : n + m]
    u = e @ prob.KP.T + ui
    lhs, wsq = Y[..., n + m], Y[..., n + m + 1]
    reason = _exclusions(prob, e, u, np.isfinite(Y).all(axis=(1, 2)) & ~failed)
    ok = np.array([not r for r in reason])
    s = np.zeros(e.shape[:2] + (prob.q,))
    if ok.any():
        idx = np.nonzero(ok)[0]
        w = np.concatenate([w for _, (w, _) in batch.atoms.take(idx).chunks(t)])
        ee, uu = e[idx].reshape(-1, n), u[idx].reshape(-1, m)
        ed = (prob.sim_plant.f(ee, uu) + w.reshape(-1, prob.l) @ prob.Gamma.T).reshape(idx.size, t.size, n)
        s[idx] = np.concatenate([ed, e[idx] @ prob.C.T], axis=2)
    lim = prob.limits
    if lim is not None and lim.has_rate and ok.any():
        ud = s @ prob.Kst.T
        rate = np.all((ud > lim.du_min) & (ud < lim.du_max), axis=2)
        for i in np.nonzero(ok)[0]:
            if not rate[i].all():
                reason[i] = f"an actuator rate limit would be active at {_first_time(t, ~rate[i])}"
                ok[i] = False
    energy = wsq[:, -1]
    results = []
    for i in range(N):
        if not ok[i]:
            results.append(Screened.excluded(batch.s0_target[i], float(energy[i]), reason[i]))
            continue
        s0 = s[i, 0]
        ratio, k = running_ratio(t, lhs[i], prob.gamma**2 * wsq[i] + float(s0 @ prob.P @ s0))
        results.append(Screened(True, ratio, None if k is None else float(t[k]), s0, float(energy[i]), ""))
    return results


def _first_time(t, bad):
    """The first time of the mask ``bad`` (M,) as text."""
    return f"t = {t[int(np.nonzero(bad)[0][0])]:.4g} s"


def _exclusions(prob, e, u, finite):
    """Why each run is excluded before its rates are known ("" when it is not)."""
    t, N = prob.t, e.shape[0]
    reason = [""] * N
    inside = np.all((e >= prob.region.lo) & (e <= prob.region.hi), axis=2)  # (N, M)
    for i in range(N):
        if not finite[i]:
            reason[i] = "the run diverged or the plant could not be evaluated"
        elif not inside[i].all():
            k = int(np.nonzero(~inside[i])[0][0])
            reason[i] = (
                f"the run leaves the region at {_first_time(t, ~inside[i])} (e = {np.round(e[i, k], 4).tolist()})"
            )
    if prob.u_box is not None:
        ub = np.all((u >= prob.u_box[0]) & (u <= prob.u_box[1]), axis=2)
        for i in range(N):
            if not reason[i] and not ub[i].all():
                reason[i] = f"u leaves the certificate's input box at {_first_time(t, ~ub[i])}"
    lim = prob.limits
    if lim is not None and lim.has_magnitude:
        mag = np.all((u > lim.u_min) & (u < lim.u_max), axis=2)
        for i in range(N):
            if not reason[i] and not mag[i].all():
                reason[i] = f"an actuator magnitude limit would be active at {_first_time(t, ~mag[i])}"
    return reason
