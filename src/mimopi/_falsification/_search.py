"""The search: batches of candidates screened and recorded; the runs verified at the end."""

from __future__ import annotations

import numpy as np

from ._candidates import Batch, prepare
from ._results import FalsificationRun
from ._screen import Screened, screen

_MANY_ATOMS = 8  # batches with more atoms (the linear worst case) are screened apart


class Search:
    """The screened runs so far, within a budget that keeps ``n_verify`` simulations for verification."""

    def __init__(self, prob, budget, n_verify, bar):
        self.prob = prob
        self.budget = budget
        self.n_verify = n_verify
        self.runs = []  # FalsificationRun (screened)
        self.bar = bar
        self.best = -np.inf

    @property
    def left(self):
        return self.budget - self.n_verify - len(self.runs)

    def evaluate(self, *candidates):
        """Prepare and screen :class:`FalsificationCandidates` together; record the runs and return their ratios (None if
        excluded) in the order given."""
        prob = self.prob
        sets = [c for c in candidates if c.N]
        # scaling to the levels integrates every disturbance's energy on a fine grid: the sets share the workers
        ready = prob.workers.map_largest_first(prepare, sets, [c.N * c.atoms.K for c in sets])
        offsets = np.cumsum([0] + [c.N for c in sets])
        prepared = [b.numbered(int(o)) for b, o in zip(ready, offsets)]
        # many atoms cost every run of a batch: such batches are screened apart so the others do not pay for them;
        # the two are screened together, sharing the workers
        groups = [[b for b in prepared if b.atoms.K > _MANY_ATOMS], [b for b in prepared if b.atoms.K <= _MANY_ATOMS]]
        batches = [Batch.merge(g) for g in groups if g]
        by_input = []
        for batch, screened in zip(batches, screen(prob, batches)):
            by_input += self._record(batch, screened)
        return [r for _, r in sorted(by_input, key=lambda x: x[0])]

    def _record(self, batch, screened):
        out = []
        for i, scr in enumerate(screened):
            run = batch_run(self.prob, batch, i, len(self.runs), scr)
            self.runs.append(run)
            if run.valid and run.ratio > self.best:
                self.best = run.ratio
            out.append((batch.order[i], run.ratio))
        self.bar.update(batch.N)
        if np.isfinite(self.best):
            self.bar.set_postfix_str(f"worst ratio {self.best:.4g}")
        return out

    def family_runs(self, family):
        """The valid screened runs of the family named ``family``."""
        return [r for r in self.runs if r.family == family and r.valid]

    def family_worst(self, family):
        return max([r.ratio for r in self.family_runs(family)] or [-1.0])


def batch_run(prob, batch, i, index, screened=None):
    """Run i of a prepared batch as a FalsificationRun, with its screening result (None: not screened)."""
    params = dict(batch.info[i])
    params["x"] = batch.xs[i].tolist()
    params["level"] = float(batch.level[i])
    if screened is None:
        screened = Screened.excluded(batch.s0_target[i], float("nan"), "not screened")
    params.update(screened.parts or {})
    s0 = np.asarray(screened.s0, dtype=float)
    return FalsificationRun(
        index=index,
        family=batch.families[i],
        phase=batch.phases[i],
        valid=screened.valid,
        ratio=screened.ratio,
        ratio_time=screened.ratio_time,
        reason=screened.reason,
        disturbance=batch.atoms.chirp_sum(i),
        e0=batch.e0[i].copy(),
        u0=batch.u0[i].copy(),
        u_int0=batch.u_int0[i].copy(),
        s0=s0,
        s0_target=batch.s0_target[i].copy(),
        level0=float(s0 @ prob.P @ s0) / prob.rho,
        energy=screened.energy,
        params=params,
    )


def verification_picks(valid, k):
    """The best run, then the best of each other family (best first), then the next best overall."""
    picks, seen = [], set()
    for r in valid:
        if r.family not in seen:
            picks.append(r)
            seen.add(r.family)
    picks = picks[:k]
    for r in valid:
        if len(picks) >= k:
            break
        if r not in picks:
            picks.append(r)
    return sorted(picks, key=lambda r: -r.ratio)
