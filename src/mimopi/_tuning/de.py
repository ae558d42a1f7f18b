"""Differential evolution over a gain structure, one batched certification per generation."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_float, as_positive_int
from ._search import SearchMethod
from ._space import DEFAULT_SPAN, scipy_rng_kw


class _Carried(Exception):
    """An error of the certification, carried through scipy (which turns a ValueError or TypeError into a RuntimeError)."""


class DESearch(SearchMethod):
    """The paper's search: differential evolution, then Nelder-Mead from its best (``method="search"``).

    scipy's ``differential_evolution`` (``updating="deferred"``, no polish) with
    the whole population of a generation certified by one
    :class:`~mimopi.BatchCertifier` call. The first population is a Latin
    hypercube of the box, half of it near the reference gains
    (:meth:`SearchSpace.sample`), and holds the reference gains themselves when
    they lie in the box.

    Parameters
    ----------
    maxiter : int
        Generations.
    popsize : int
        Population per structure parameter.
    tol : float
        Relative convergence tolerance (>= 0).
    bounds : array (d, 2) or (2,), optional
        Search box of the structure's parameters (linear); default the wide box of :class:`SearchMethod`.
    local : NelderMead, bool or None
        Refinement of the best candidate; True: ``NelderMead()``; False or None: none.
    gain_bound : float, optional
        Constraint ``||K||_2 <= gain_bound`` (candidates outside are scaled back onto it).
    span : float
        Reach of the default (wide, log-scaled) box in units of the reference scale (:class:`SearchMethod`).
    start : PIGains or array (m, n + p), optional
        Gains certified first (e.g. the paper level's optimum for a search at a tighter level): the result is
        never worse than they are at the search's level (:class:`SearchMethod`).

    See Also
    --------
    MultiStart, GridSearch, LMISynthesis, tune

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> method = mp.DESearch(maxiter=2, popsize=3, local=None)
    >>> r = mp.tune(uav_guidance(), REGIONS["Omega1"], method=method, structure="diagonal", seed=0, progress=False)
    >>> r.method, r.n_evaluations, r.certificate.feasible
    ('search', 46, True)
    """

    strategy = "de"

    def __init__(
        self, maxiter=60, popsize=15, tol=1e-4, bounds=None, local=True, gain_bound=None, span=DEFAULT_SPAN, start=None
    ):
        self.maxiter = as_positive_int(maxiter, "maxiter")
        self.popsize = as_positive_int(popsize, "popsize")
        self.tol = as_positive_float(tol, "tol", strict=False)
        super().__init__(bounds=bounds, local=local, gain_bound=gain_bound, span=span, start=start)

    def _progress_total(self):
        return self.maxiter + (self.local is not None)

    def _explore(self, tracker, space, x0, seed, bar):
        from scipy.optimize import differential_evolution

        it = [0]

        def func(x):  # vectorized: x is (d, S)
            try:
                return tracker(x.T, record=True)
            except (TypeError, ValueError) as exc:
                raise _Carried(exc) from exc

        def cb(*args, **kwargs):
            it[0] += 1
            bar.update(1)
            tracker.log("global", it[0])

        d = space.box.shape[0]
        init = space.sample(max(5, self.popsize * d), np.random.default_rng(seed))  # scipy's own minimum
        try:
            differential_evolution(
                func,
                space.box,
                maxiter=self.maxiter,
                popsize=self.popsize,
                tol=self.tol,
                polish=False,
                vectorized=True,
                updating="deferred",
                init=init,
                x0=x0,
                callback=cb,
                **scipy_rng_kw(differential_evolution, seed),
            )
        except _Carried as carried:
            raise carried.args[0] from None
        return tracker.best_start(), []


__all__ = ["DESearch"]
