"""Screening: a batch of candidate runs integrated together, without actuator limits, and judged."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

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


#: Fewest runs a screening chunk sent to a worker holds (smaller batches cost the integrator's steps twice).
MIN_CHUNK = 64


@dataclass(frozen=True, eq=False)
class _Chunk:
    """What a worker needs to screen some runs: arrays (the problem is already there)."""

    e0: np.ndarray
    u_int0: np.ndarray
    atoms: object  # ChirpSumBatch


def screen(prob, batch):
    """Simulate the batch with :func:`mimopi.simulate_many` (no actuator limits; a run stops once it leaves the
    freeze box), in chunks on the search's workers; a :class:`Screened` per run.

    A run whose initial state could not be set up (``batch.unreachable``) is excluded with its reason.
    """
    if any(batch.unreachable):
        out = [Screened.excluded(batch.s0_target[i], float("nan"), r) for i, r in enumerate(batch.unreachable)]
        good = [i for i, r in enumerate(batch.unreachable) if not r]
        if good:
            for i, res in zip(good, screen(prob, batch.pick(good))):
                out[i] = res
        return out
    size = max(MIN_CHUNK, -(-batch.N // prob.workers.n))
    chunks = [
        _Chunk(batch.e0[a : a + size], batch.u_int0[a : a + size], batch.atoms.take(slice(a, a + size)))
        for a in range(0, batch.N, size)
    ]
    judged = [j for part in prob.workers.map(_screen_chunk, chunks) for j in part]
    cols = {k: np.concatenate([j[k] for j in judged]) for k in judged[0]}
    reasons = [r for j in judged for r in j["reason"]]
    out = []
    for i in range(batch.N):
        if reasons[i]:
            out.append(Screened.excluded(batch.s0_target[i], float(cols["energy"][i]), reasons[i]))
        else:
            rt = cols["ratio_time"][i]
            out.append(
                Screened(
                    True,
                    float(cols["ratio"][i]),
                    None if np.isnan(rt) else float(rt),
                    cols["s0"][i],
                    float(cols["energy"][i]),
                    "",
                )
            )
    return out


def _screen_chunk(prob, chunk):
    """Worker entry point: the verdicts of a chunk of runs (judged chunk by chunk of the simulation's memory)."""
    from .._simulation import simulate_many

    return simulate_many(
        prob.sim_plant,
        prob.gains,
        chunk.e0,
        prob.T,
        disturbances=chunk.atoms,
        limits=None,
        method=prob.screen_integrator,
        u_int0=chunk.u_int0,
        dt=prob.T / prob.n_out,
        stop_outside=prob.freeze_box,
        reduce=partial(_judge, prob),
    )


def _judge(prob, runs):
    """The screening verdicts of a :class:`TrajectoryBatch` (a chunk, judged where it was simulated): excluded when
    a run diverges, leaves the region or the input box, or would activate an actuator limit; else its running
    ratio. Arrays (and reasons) per run."""
    t, N = prob.t, len(runs)
    sig = runs.signals("e_dot", "u_cmd")
    e, u = runs.e, sig["u_cmd"]
    s = np.concatenate([sig["e_dot"], e @ prob.C.T], axis=2)
    ints = runs.integrals
    lhs, wsq = ints["s_sq"], ints["omega_dot_sq"]
    last = np.array([runs.n_rows(i) - 1 for i in range(N)])
    energy = wsq[np.arange(N), last]
    reason = _exclusions(prob, runs, e, u)
    lim = prob.limits
    if lim is not None and lim.has_rate:
        ud = s @ prob.Kst.T
        rate = np.all((ud > lim.du_min) & (ud < lim.du_max), axis=2)
        for i in range(N):
            if not reason[i] and not rate[i].all():
                reason[i] = f"an actuator rate limit would be active at {_first_time(t, ~rate[i])}"
    ratio, ratio_time = np.full(N, np.nan), np.full(N, np.nan)
    for i in range(N):
        if not reason[i]:
            s0 = s[i, 0]
            r, k = running_ratio(t, lhs[i], prob.gamma**2 * wsq[i] + float(s0 @ prob.P @ s0))
            ratio[i], ratio_time[i] = r, np.nan if k is None else t[k]
    return {"ratio": ratio, "ratio_time": ratio_time, "s0": s[:, 0], "energy": energy, "reason": reason}


def _first_time(t, bad):
    """The first time of the mask ``bad`` (M,) as text."""
    return f"t = {t[int(np.nonzero(bad)[0][0])]:.4g} s"


def _exclusions(prob, runs, e, u):
    """Why each run is excluded before its rates are known ("" when it is not)."""
    t, N = prob.t, e.shape[0]
    reason = [""] * N
    reached = np.isfinite(e).all(axis=2)  # output times before a run stopped
    inside = np.all((e >= prob.region.lo) & (e <= prob.region.hi), axis=2) | ~reached  # (N, M)
    for i in range(N):
        st = runs.status[i]
        if st.startswith(("failed", "diverged")):
            reason[i] = "the run diverged or the plant could not be evaluated"
        elif not inside[i].all():
            k = int(np.nonzero(~inside[i])[0][0])
            reason[i] = (
                f"the run leaves the region at {_first_time(t, ~inside[i])} (e = {np.round(e[i, k], 4).tolist()})"
            )
    if prob.u_box is not None:
        ub = np.all((u >= prob.u_box[0]) & (u <= prob.u_box[1]), axis=2) | ~reached
        for i in range(N):
            if not reason[i] and not ub[i].all():
                reason[i] = f"u leaves the certificate's input box at {_first_time(t, ~ub[i])}"
    lim = prob.limits
    if lim is not None and lim.has_magnitude:
        mag = np.all((u > lim.u_min) & (u < lim.u_max), axis=2) | ~reached
        for i in range(N):
            if not reason[i] and not mag[i].all():
                reason[i] = f"an actuator magnitude limit would be active at {_first_time(t, ~mag[i])}"
    for i in range(N):  # stopped between two output times, outside the region, the input box or the limits
        if not reason[i] and runs.status[i] != "completed":
            reason[i] = f"the run leaves the region or the input box before t = {runs.t_stop[i]:.4g} s"
    return reason
