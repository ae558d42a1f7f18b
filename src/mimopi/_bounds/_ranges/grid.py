"""Range method ``"grid"``: the paper's sampled supremum (min/max over the grid, NOT a bound)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._base import BoundMethod, EntryRanges


@dataclass(frozen=True)
class GridBounds(BoundMethod):
    """The min and max of each entry over the bounding grid: what the paper samples, not a guarantee.

    The sound levels then take their conditions over the samples themselves
    (the paper's sampled supremum) and say so in the certificate.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method=mp.GridBounds()).sound
    False
    """

    name = "grid"
    sound = False
    between_samples = False

    def bound(self, grid, options, need):
        V = grid.V
        E = V.shape[-1]
        found = EntryRanges.nothing(grid.n_cells, E)
        lo, hi = found.cell_lo.copy(), found.cell_hi.copy()
        for c, ci in enumerate(grid.cells):
            blk = V[grid.cell_slices(ci)].reshape(-1, E)
            lo[c], hi[c] = blk.min(axis=0), blk.max(axis=0)
        text = (
            f"the Jacobian entry ranges are their min/max over {grid.X.shape[0]} grid points, NOT bounded between them"
        )
        return EntryRanges(np.ones(E, dtype=bool), lo, hi, (frozenset({"grid"}),) * E, ("",) * E, assumptions=(text,))
