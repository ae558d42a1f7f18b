"""The exhaustive grid over a (small) gain structure, then Nelder-Mead from its best point."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_int
from ..exceptions import InputError, InputTypeError
from ._search import SearchMethod
from ._space import DEFAULT_SPAN

#: Largest exhaustive grid (candidates) a GridSearch accepts.
MAX_GRID = 2_000_000
#: Candidates certified per call while walking the grid.
_BLOCK = 16384


def _check_grid_points(grid_points):
    """An int >= 2 or a sequence of them (one per parameter; the length is checked against the structure)."""
    if isinstance(grid_points, (int, np.integer)) and not isinstance(grid_points, bool):
        return as_positive_int(int(grid_points), "grid_points", minimum=2)
    if isinstance(grid_points, (str, bytes, bool)) or not hasattr(grid_points, "__iter__"):
        raise InputTypeError(f"grid_points: expected an int or one int per parameter, got {grid_points!r}")
    out = []
    for c in grid_points:
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
            raise InputTypeError(f"grid_points: expected integers (points per parameter), got {c!r}")
        out.append(as_positive_int(int(c), "grid_points", minimum=2))
    return tuple(out)


class GridSearch(SearchMethod):
    """Every point of a regular grid over the search box (``grid_points`` per parameter), then local refinement.

    The grid is regular in the box's coordinates: linear for a box you give
    (or the gain bound's), log-spaced away from the reference in the wide default box.

    Meant for small structures (at most :data:`MAX_GRID` candidates); only the
    certified candidates are kept in :attr:`TuneResult.evaluated`.

    Parameters
    ----------
    grid_points : int or sequence of int
        Points per parameter (>= 2 each; one count for all or one per parameter).
    bounds : array (d, 2) or (2,), optional
        Search box of the structure's parameters (linear); default the wide box of :class:`SearchMethod`.
    local : NelderMead, bool or None
        Refinement of the grid's best point; True: ``NelderMead()``; False or None: none.
    gain_bound : float, optional
        Constraint ``||K||_2 <= gain_bound`` (candidates outside are scaled back onto it).
    span : float
        Reach of the default (wide, log-scaled) box in units of the reference scale (:class:`SearchMethod`).
    start : PIGains or array (m, n + p), optional
        Gains certified first (e.g. the paper level's optimum for a search at a tighter level): the result is
        never worse than they are at the search's level (:class:`SearchMethod`).

    See Also
    --------
    DESearch, MultiStart, tune

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> method = mp.GridSearch(grid_points=2, local=None)
    >>> r = mp.tune(uav_guidance(), REGIONS["Omega1"], method=method, structure="diagonal", progress=False)
    >>> r.n_evaluations, r.notes[0]  # the grid, then the 10 points of the ray test in the default box
    (26, 'exhaustive grid of 16 candidates (2 x 2 x 2 x 2)')
    """

    strategy = "grid"

    def __init__(self, grid_points=5, bounds=None, local=True, gain_bound=None, span=DEFAULT_SPAN, start=None):
        self.grid_points = _check_grid_points(grid_points)
        super().__init__(bounds=bounds, local=local, gain_bound=gain_bound, span=span, start=start)

    def _progress_total(self):
        return None

    def _counts(self, d):
        """Points per parameter for ``d`` parameters, checked against :data:`MAX_GRID`."""
        counts = [self.grid_points] * d if isinstance(self.grid_points, int) else list(self.grid_points)
        if len(counts) != d:
            raise InputError(f"grid_points: expected {d} counts (one per parameter), got {len(counts)}")
        total = int(np.prod(counts, dtype=np.int64))
        if total > MAX_GRID:
            raise InputError(
                f"grid_points: {total} candidates exceed the exhaustive-grid limit {MAX_GRID}; use fewer points, "
                "a smaller structure or a DESearch (strategy='de')"
            )
        return counts, total

    def _explore(self, tracker, space, x0, seed, bar):
        d = space.box.shape[0]
        counts, total = self._counts(d)
        axes = [np.linspace(lo, hi, c) for (lo, hi), c in zip(space.box, counts)]
        # Walk the grid in blocks, without materialising all of it at once.
        for it, start in enumerate(range(0, total, _BLOCK)):
            idx = np.arange(start, min(start + _BLOCK, total))
            sub = np.stack(np.unravel_index(idx, counts), axis=1)
            theta = np.stack([axes[j][sub[:, j]] for j in range(d)], axis=1)
            tracker(theta, record="feasible")  # a grid can be large: keep the certified candidates only
            bar.update(1)
            tracker.log("global", it + 1)
        note = f"exhaustive grid of {total} candidates ({' x '.join(map(str, counts))})"
        return tracker.best_start(), [note]


__all__ = ["GridSearch", "MAX_GRID"]
