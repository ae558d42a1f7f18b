"""Screening: a batch of candidate runs integrated together, without actuator limits, and judged."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from ._score import box_ratio, breach_text, running_ratio


@dataclass(frozen=True, eq=False)
class Screened:
    """The screening outcome of one run: its ratio, or why it is excluded.

    ``s0`` is the run's actual initial velocity-form state (the target when the run is excluded) and
    ``energy`` its ``int ||dw/dt||^2``; ``parts`` (plant scope) the dissipation ratio and the box ratio whose
    larger is ``ratio``.
    """

    valid: bool
    ratio: float | None
    ratio_time: float | None
    s0: np.ndarray
    energy: float
    reason: str
    parts: dict | None = None

    @classmethod
    def excluded(cls, s0, energy, reason):
        return cls(False, None, None, s0, energy, reason)


#: Fewest runs a screening chunk sent to a worker holds (a chunk pays the integrator's per-step cost whatever its
#: size: below this, splitting a batch costs more than a worker saves).
MIN_CHUNK = 64


@dataclass(frozen=True, eq=False)
class _Chunk:
    """What a worker needs to screen some runs: arrays (the problem is already there)."""

    e0: np.ndarray
    u_int0: np.ndarray
    atoms: object  # ChirpSumBatch

    @classmethod
    def of(cls, batch, a, z):
        return cls(batch.e0[a:z], batch.u_int0[a:z], batch.atoms.take(slice(a, z)))


def chunk_plan(sizes, workers, min_chunk=MIN_CHUNK):
    """How batches of ``sizes`` runs, screened together, are cut into chunks for ``workers`` workers.

    The runs of all batches, one after the other, are cut into ``workers`` equal spans; a batch is cut where a
    span ends (a chunk holds runs of one batch: they share its atom count), and a piece shorter than
    ``min_chunk`` joins its neighbour in the same batch. Independent batches so share the workers: two
    batches of 300 runs on 2 workers are one chunk each (each chunk pays the integrator's per-step cost once),
    not two chunks each, one batch after the other. With one worker every batch is one chunk.

    Returns
    -------
    list of (int, int, int)
        ``(batch, start, stop)`` per chunk, in batch and row order.
    """
    target = max(1, -(-sum(sizes) // max(1, workers)))
    plan, pos = [], 0
    for j, n in enumerate(sizes):
        cuts = [0] + [c - pos for c in range(target, pos + n, target) if c > pos] + [n]
        pieces = [[a, z] for a, z in zip(cuts[:-1], cuts[1:])]
        k = 0
        while len(pieces) > 1 and k < len(pieces):
            if pieces[k][1] - pieces[k][0] < min_chunk:
                nb = k + 1 if k + 1 < len(pieces) else k - 1  # joins the next piece (the last: the previous)
                pieces[nb] = [min(pieces[k][0], pieces[nb][0]), max(pieces[k][1], pieces[nb][1])]
                del pieces[k]
            else:
                k += 1
        plan += [(j, a, z) for a, z in pieces if z > a]
        pos += n
    return plan


def screen(prob, batches):
    """Simulate the runs of ``batches`` with :func:`mimopi.simulate_many` (no actuator limits; a run stops once it
    leaves the freeze box), in chunks on the search's workers (:func:`chunk_plan`, the largest chunks first);
    a list of :class:`Screened` per batch.

    A run excluded before it is simulated (``batch.excluded``: its initial state could not be set up, or the
    certificate does not speak about it) is reported with its reason.
    """
    good = [[i for i, r in enumerate(b.excluded) if not r] for b in batches]
    subs = [b if len(g) == b.N else b.pick(g) if g else None for b, g in zip(batches, good)]
    plan = chunk_plan([len(g) for g in good], prob.workers.n)
    chunks = [_Chunk.of(subs[b], a, z) for b, a, z in plan]
    parts = prob.workers.map_largest_first(_screen_chunk, chunks, [z - a for _, a, z in plan])
    out = []
    for b, (batch, sub, g) in enumerate(zip(batches, subs, good)):
        res = [Screened.excluded(batch.s0_target[i], float("nan"), r) for i, r in enumerate(batch.excluded)]
        judged = [j for k, (owner, _, _) in enumerate(plan) if owner == b for j in parts[k]]
        for i, screened in zip(g, _verdicts(sub, judged)):
            res[i] = screened
        out.append(res)
    return out


def _verdicts(batch, judged):
    """The :class:`Screened` of every run of ``batch``, from its chunks' verdicts (in row order); an excluded run
    keeps its target initial state."""
    if not judged:
        return []
    cols = {k: np.concatenate([j[k] for j in judged]) for k in ("ratio", "ratio_time", "s0", "energy")}
    reasons = [r for j in judged for r in j["reason"]]
    parts = [p for j in judged for p in j.get("parts", [None] * len(j["reason"]))]
    texts = [x for j in judged for x in j.get("text", [""] * len(j["reason"]))]
    out = []
    for i, reason in enumerate(reasons):
        if reason:
            out.append(Screened.excluded(batch.s0_target[i], float(cols["energy"][i]), reason))
        else:
            rt = cols["ratio_time"][i]
            out.append(
                Screened(
                    True,
                    float(cols["ratio"][i]),
                    None if np.isnan(rt) else float(rt),
                    cols["s0"][i],
                    float(cols["energy"][i]),
                    texts[i],
                    parts[i],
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
    if prob.w_box is not None:
        return _judge_plant_scope(prob, runs, e, u, s, lhs, wsq, energy)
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


def _judge_plant_scope(prob, runs, e, u, s, lhs, wsq, energy):
    """A plant-scope certificate speaks about every run that starts as it assumes (the others are excluded
    before they are simulated, :func:`screen`): the score is the worse of the dissipation ratio and the box
    ratio (how far toward its input and state box and the rate limits the run goes; above 1 breaks it).

    A run stopped at the freeze box has left the region, which holds the state box: its box ratio includes its
    state where it stopped."""
    t, N, n = prob.t, len(runs), prob.n
    reason = [
        "the run diverged or the plant could not be evaluated" if st.startswith(("failed", "diverged")) else ""
        for st in runs.status
    ]
    reached = np.isfinite(e).all(axis=2) & np.isfinite(u).all(axis=2)  # (N, M)
    ref = prob.box_ref
    e_f = np.where(reached[..., None], e, ref[:n])  # unreached rows sit at the expansion point: ratio 0
    u_f = np.where(reached[..., None], u, ref[n:])
    ud = np.nan_to_num(s @ prob.Kst.T, nan=0.0)
    boxed, kb, what = box_ratio(prob, t, e_f, u_f, ud)
    ratio, ratio_time = np.full(N, np.nan), np.full(N, np.nan)
    parts, text = [None] * N, [""] * N
    for i in range(N):
        if reason[i]:
            continue
        k = runs.n_rows(i)
        s0 = s[i, 0]
        r, kr = running_ratio(t[:k], lhs[i, :k], prob.gamma**2 * wsq[i, :k] + float(s0 @ prob.P @ s0))
        b, tb, w = float(boxed[i]), float(t[kb[i]]), what[i]
        if np.isfinite(runs.t_stop[i]):
            b_stop, w_stop = _box_ratio_at_stop(prob, runs.trajectory(i))
            if b_stop > b:
                b, tb, w = b_stop, float(runs.t_stop[i]), w_stop
        parts[i] = {"dissipation_ratio": r, "box_ratio": b, "box_ratio_of": w}
        ratio[i], ratio_time[i] = (b, tb) if b > r else (r, np.nan if kr is None else t[kr])
        text[i] = breach_text(np.array([tb]), b, 0, w)
    return {
        "ratio": ratio,
        "ratio_time": ratio_time,
        "s0": s[:, 0],
        "energy": energy,
        "reason": reason,
        "parts": parts,
        "text": text,
    }


def _box_ratio_at_stop(prob, tr):
    """The box ratio of a stopped run's last state (where it left the freeze box), and what reaches it."""
    e, u = tr.e[-1:][None], tr.u[-1:][None]
    b, _, w = box_ratio(prob, tr.t[-1:], e, u, np.zeros_like(u))
    return float(b[0]), w[0]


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
