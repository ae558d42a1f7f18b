"""The search methods' local refinement: bounded Nelder-Mead from a starting point."""

from __future__ import annotations

import numpy as np

from .._validation import as_bool, as_positive_int
from ..exceptions import InputTypeError


class NelderMead:
    """Bounded Nelder-Mead refinement of a search's best candidates (scipy's ``minimize``).

    A run that ends better than it began is restarted from the best candidate
    with a fresh simplex, at most ``restarts`` times: a simplex collapses in a
    narrow valley (an optimum on a constraint, such as a gain bound) long
    before it reaches the bottom, and a fresh one moves on.

    Parameters
    ----------
    maxfev : int, optional
        Evaluation budget per run; default 200 per structure parameter.
    restarts : int
        Further runs from the best candidate while the last one improved it.

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.DESearch(maxiter=5, local=mp.NelderMead(maxfev=100)).local
    NelderMead(maxfev=100, restarts=2)
    """

    def __init__(self, maxfev=None, restarts=2):
        self.maxfev = None if maxfev is None else as_positive_int(maxfev, "maxfev")
        self.restarts = as_positive_int(restarts, "restarts", minimum=0)

    def refine(self, tracker, x0, bounds, stage="local"):
        """Minimise the tracker's penalized objective from ``x0`` inside ``bounds``.

        scipy's bounded Nelder-Mead (``xatol=1e-7``, ``fatol=1e-10``, the adaptive variant above 4
        parameters) with ``maxfev`` evaluations per run, restarted as the class says. Every evaluation goes
        through ``tracker``, which keeps the best candidate, so nothing is returned; a history record every
        10 iterations and one at the end.

        Parameters
        ----------
        tracker : Tracker
            ``tracker(theta)`` certifies the structure parameters ``theta`` (k, d) and returns their penalized
            objective; ``tracker.log(stage, iteration)`` records the history (a callback may stop the run there).
        x0 : ndarray (d,)
            The start (coordinates of the tracker's search space).
        bounds : ndarray (d, 2)
            The search box (in the same coordinates).
        stage : str
            The stage name of the history records.
        """
        from scipy.optimize import minimize

        it = [0]

        def fun(x):
            return float(tracker(x[None])[0])

        def cb(*args, **kwargs):
            it[0] += 1
            if it[0] % 10 == 0:
                tracker.log(stage, it[0])

        d = bounds.shape[0]
        x0 = np.clip(x0, bounds[:, 0], bounds[:, 1])  # a start outside the box (given gains) starts on its face
        maxfev = self.maxfev if self.maxfev is not None else 200 * d
        for run in range(self.restarts + 1):
            before = tracker.best_value
            minimize(
                fun,
                x0,
                method="Nelder-Mead",
                bounds=[tuple(b) for b in bounds],
                callback=cb,
                options={"maxfev": maxfev, "xatol": 1e-7, "fatol": 1e-10, "adaptive": d > 4},
            )
            if run == self.restarts or not tracker.best_value < before - 1e-9 * max(1.0, abs(before)):
                break
            x0 = tracker.best_start()[0]
        tracker.log(stage, it[0])

    def __repr__(self):
        return f"NelderMead(maxfev={self.maxfev!r}, restarts={self.restarts!r})"


def as_local(local):
    """A search's ``local`` option: a :class:`NelderMead`, or True (the default one), or False/None (none)."""
    if local is None or isinstance(local, NelderMead):
        return local
    if isinstance(local, type):
        raise InputTypeError(f"local: expected a NelderMead object, True/False or None, got the class {local.__name__}")
    return NelderMead() if as_bool(local, "local") else None


__all__ = ["NelderMead", "as_local"]
