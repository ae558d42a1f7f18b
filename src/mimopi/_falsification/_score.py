"""The score of a run: the running ratio of the dissipation inequality's two sides, and for a plant-scope
certificate how far toward the faces of its boxes the run goes."""

from __future__ import annotations

import numpy as np


def running_ratio(t, lhs, rhs):
    """``max_{t > 0} lhs / rhs`` (inf where the bound is 0 but lhs is not) and its index (None: no bound > 0)."""
    later = t > t[0]
    pos = later & (rhs > 0)
    if np.any(later & (rhs <= 0) & (lhs > 0)):
        k = int(np.nonzero(later & (rhs <= 0) & (lhs > 0))[0][0])
        return float("inf"), k
    if not pos.any():
        return 0.0, None
    r = np.where(pos, lhs / np.where(pos, rhs, 1.0), -np.inf)
    k = int(np.argmax(r))
    return float(r[k]), k


def box_ratio(prob, t, e, u, ud):
    """Plant scope: per run, the largest fraction of the way from the expansion point to a face of the state or
    input box, or to a rate limit (above 1: the run leaves them), with its time index and what reaches it.

    ``e`` (N, M, n), ``u`` (N, M, m), ``ud`` (N, M, m) on the output times ``t``.
    """
    n = e.shape[-1]
    z_ref = prob.box_ref
    parts, names = [], []
    for x, (lo, hi), ref, nm in (
        (e, prob.state_box, z_ref[:n], prob.sim_plant.state_names),
        (u, prob.input_box, z_ref[n:], prob.sim_plant.input_names),
    ):
        up = (x - ref) / np.maximum(hi - ref, 1e-300)
        down = (ref - x) / np.maximum(ref - lo, 1e-300)
        parts.append(np.maximum(up, down))
        names += list(nm)
    lim = prob.limits
    if lim is not None and lim.has_rate:
        rate = np.minimum(-lim.du_min, lim.du_max)
        fin = np.isfinite(rate)
        parts.append(np.where(fin, np.abs(ud) / np.where(fin, rate, 1.0), 0.0))
        names += [f"d{nm}/dt" for nm in prob.sim_plant.input_names]
    R = np.concatenate(parts, axis=-1)  # (N, M, k)
    flat = R.reshape(R.shape[0], -1)
    j = np.argmax(flat, axis=1)
    k, c = np.unravel_index(j, R.shape[1:])
    return flat[np.arange(R.shape[0]), j], k, [names[i] for i in c]


def breach_text(t, ratio, k, what):
    """How a run breaks a plant-scope certificate's boxes ("" when its box ratio is at most 1)."""
    if not ratio > 1.0:
        return ""
    return f"breaks the plant-scope certificate: {what} reaches {ratio:.4g} of its box at t = {t[k]:.4g} s"
