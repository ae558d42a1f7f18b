"""Multi-start: a Latin-hypercube sample, then Nelder-Mead from each of its best candidates."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_int
from ..exceptions import InputError
from ._search import SearchMethod
from ._space import DEFAULT_SPAN


class MultiStart(SearchMethod):
    """A Latin-hypercube sample of ``popsize`` points per parameter, then local refinement of the best ``n_starts``.

    The sample (half of it near the reference gains, :meth:`SearchSpace.sample`,
    and the reference gains themselves when in the box) is certified in one
    :class:`~mimopi.BatchCertifier` call.

    Parameters
    ----------
    n_starts : int
        Candidates of the sample refined locally, best first.
    popsize : int
        Sample points per structure parameter.
    bounds : array (d, 2) or (2,), optional
        Search box of the structure's parameters (linear); default the wide box of :class:`SearchMethod`.
    local : NelderMead or True
        The refinement (True: ``NelderMead()``); a multi-start needs one.
    gain_bound : float, optional
        Constraint ``||K||_2 <= gain_bound`` (candidates outside are scaled back onto it).
    span : float
        Reach of the default (wide, log-scaled) box in units of the reference scale (:class:`SearchMethod`).
    start : PIGains or array (m, n + p), optional
        Gains certified first (e.g. the paper level's optimum for a search at a tighter level): the result is
        never worse than they are at the search's level (:class:`SearchMethod`).

    See Also
    --------
    DESearch, GridSearch, tune

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> method = mp.MultiStart(n_starts=1, popsize=2, local=mp.NelderMead(maxfev=10))
    >>> r = mp.tune(uav_guidance(), REGIONS["Omega1"], method=method, structure="diagonal", seed=0, progress=False)
    >>> r.n_evaluations > 9, r.history[0]["stage"]
    (True, 'global')
    """

    strategy = "multistart"

    def __init__(self, n_starts=4, popsize=15, bounds=None, local=True, gain_bound=None, span=DEFAULT_SPAN, start=None):
        self.n_starts = as_positive_int(n_starts, "n_starts")
        self.popsize = as_positive_int(popsize, "popsize")
        super().__init__(bounds=bounds, local=local, gain_bound=gain_bound, span=span, start=start)
        if self.local is None:
            raise InputError("local: a multi-start refines each start locally; give a NelderMead (or True)")

    def _progress_total(self):
        return self.n_starts

    def _explore(self, tracker, space, x0, seed, bar):
        pts = space.sample(self.popsize * space.box.shape[0], seed)
        if x0 is not None:
            pts = np.vstack([x0[None], pts])
        values = tracker(pts, record=True)
        tracker.log("global", 1)
        return pts[np.argsort(values, kind="stable")[: self.n_starts]], []


__all__ = ["MultiStart"]
