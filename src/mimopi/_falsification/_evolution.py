"""Differential evolution on the most promising families, all of them at once: each generation of every family is
one batch (few large batches are what the vectorised integrator does fast)."""

from __future__ import annotations

import inspect
import threading
from dataclasses import dataclass

import numpy as np

#: At most this many generations per family: a large share gets a larger population instead.
MAX_GENERATIONS = 10


@dataclass(frozen=True, eq=False)
class Plan:
    """One family's differential evolution: its share of the budget, population and generations, start, seed."""

    family: object
    share: int
    population: int
    generations: int
    init: np.ndarray
    seed: int

    @property
    def uses(self):
        """The candidates it evaluates (the initial population and every generation)."""
        return self.population * (self.generations + 1)


def plan(search, family, share, rng):
    """The :class:`Plan` of DE on ``family`` within ``share`` candidates, or None when the share is too small
    for a population (the rng is then not used)."""
    d = family.dimension(search.prob)
    # a population of 2 d, or larger at large shares (at most MAX_GENERATIONS generations)
    S = int(np.clip(share // 3, 5, max(5, 2 * d, -(-share // (MAX_GENERATIONS + 1)))))
    gens = share // S - 1
    if gens < 1:
        return None
    seeds = sorted(search.family_runs(family.name), key=lambda r: -r.ratio)[: S // 2]
    init = rng.random((S, d))
    for i, r in enumerate(seeds):
        init[i] = np.asarray(r.params["x"], dtype=float)
    return Plan(family, share, S, int(gens), init, int(rng.integers(2**31 - 1)))


def run(search, plans):
    """Run the plans' differential evolutions (scipy's, vectorised) together: each family's DE runs in a thread
    whose objective hands its generation over, and the generations of every family are screened as one
    batch, in the plans' order (so the result does not depend on the threads' timing)."""
    if not plans:
        return
    rounds = _Rounds(len(plans))
    threads = [threading.Thread(target=_evolve, args=(search, p, i, rounds), daemon=True) for i, p in enumerate(plans)]
    for t in threads:
        t.start()
    try:
        while True:
            batch = rounds.next_batch()
            if batch is None:
                break
            cands = [plans[i].family.decode(search.prob, X, "optimise") for i, X in batch]
            rounds.answer(batch, search.evaluate(*cands))
    finally:  # releases the threads still waiting for an answer (after an error here or in another thread)
        rounds.abort()
        for t in threads:
            t.join()
    if rounds.errors:
        raise rounds.errors[0]


class _Aborted(Exception):
    pass


class _Rounds:
    """Where the DE threads hand over their generations and wait for the ratios."""

    def __init__(self, n):
        self.cv = threading.Condition()
        self.asked, self.answers, self.live = {}, {}, set(range(n))
        self.errors, self.aborted = [], False

    def ask(self, i, X):
        with self.cv:
            self.asked[i] = X
            self.cv.notify_all()
            self.cv.wait_for(lambda: i in self.answers or self.aborted)
            if self.aborted:
                raise _Aborted
            return self.answers.pop(i)

    def done(self, i, error=None):
        with self.cv:
            self.live.discard(i)
            if error is not None and not isinstance(error, _Aborted):
                self.errors.append(error)
            self.cv.notify_all()

    def next_batch(self):
        """[(plan index, X)] once every live DE has asked (in plan order), None when all are done."""
        with self.cv:
            self.cv.wait_for(lambda: all(i in self.asked for i in self.live))
            if not self.live or self.errors:
                return None
            return [(i, self.asked.pop(i)) for i in sorted(self.asked)]

    def answer(self, batch, ratios):
        with self.cv:
            pos = 0
            for i, X in batch:
                self.answers[i] = ratios[pos : pos + X.shape[0]]
                pos += X.shape[0]
            self.cv.notify_all()

    def abort(self):
        with self.cv:
            self.aborted = True
            self.cv.notify_all()


def _evolve(search, p, i, rounds):
    from scipy.optimize import differential_evolution as de

    left = [p.share]

    def objective(x):  # x: (d, S') -> (S',)
        X = np.atleast_2d(np.asarray(x).T)
        k = min(X.shape[0], left[0])
        vals = np.zeros(X.shape[0])
        if k > 0:
            ratios = rounds.ask(i, X[:k])
            left[0] -= k
            vals[:k] = [0.0 if r is None else -min(r, 1e6) for r in ratios]
        return vals

    kwargs = dict(
        maxiter=p.generations,
        init=p.init,
        polish=False,
        updating="deferred",
        vectorized=True,
        tol=0.0,
        mutation=(0.5, 1.0),
        recombination=0.7,
    )
    if "rng" in inspect.signature(de).parameters:
        kwargs["rng"] = p.seed
    else:  # pragma: no cover - scipy < 1.15
        kwargs["seed"] = p.seed
    error = None
    try:
        de(objective, [(0.0, 1.0)] * p.init.shape[1], **kwargs)
    except BaseException as exc:  # handed to the main thread
        error = exc
    finally:
        rounds.done(i, error)
