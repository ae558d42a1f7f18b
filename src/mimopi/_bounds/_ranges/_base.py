"""The interface of the range-bounding methods, and what they return."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The ways of bounding an entry that rest on samples of the grid: estimates, not guarantees.
SAMPLED_WAYS = frozenset({"monotone", "curvature", "monotone+curvature", "constant", "grid"})


@dataclass(frozen=True, eq=False)
class EntryRanges:
    """Per-cell ranges of the Jacobian entries a method bounded.

    Attributes
    ----------
    bounded : ndarray of bool (E,)
        The entries bounded (row-major ``J_e`` then ``J_u``); the other columns
        of ``cell_lo``/``cell_hi`` and the other ``how``/``detail`` mean nothing.
    cell_lo, cell_hi : ndarray (n_cells, E)
        Every value of entry k over cell c lies in ``[cell_lo[c, k], cell_hi[c, k]]``.
    how : tuple of frozenset of str
        Per entry, the ways it was bounded: "interval" (interval arithmetic) and "stated" (a bound
        the user stated) are guarantees; "monotone", "curvature", "monotone+curvature", "constant"
        and "grid" rest on samples (:data:`SAMPLED_WAYS`).
    detail : tuple of str
        Per entry, how the bound was obtained (axes, margins).
    failed : tuple of str
        Entries whose sampled bound failed its check (no certificate uses them).
    assumptions : tuple of str
        What the ranges rely on.
    details : dict
        Entries of :attr:`JacobianBounds.details` this method reports.
    """

    bounded: np.ndarray
    cell_lo: np.ndarray
    cell_hi: np.ndarray
    how: tuple
    detail: tuple
    failed: tuple = ()
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)

    @classmethod
    def nothing(cls, n_cells, E):
        """No entry bounded."""
        return cls(
            np.zeros(E, dtype=bool), np.zeros((n_cells, E)), np.zeros((n_cells, E)), (frozenset(),) * E, ("",) * E
        )

    def then(self, other):
        """These ranges, and ``other``'s for the entries these do not bound."""
        take = ~self.bounded & other.bounded
        pick = [b if t else a for a, b, t in zip(self.how, other.how, take)]
        text = [b if t else a for a, b, t in zip(self.detail, other.detail, take)]
        return EntryRanges(
            bounded=self.bounded | other.bounded,
            cell_lo=np.where(take, other.cell_lo, self.cell_lo),
            cell_hi=np.where(take, other.cell_hi, self.cell_hi),
            how=tuple(pick),
            detail=tuple(text),
            failed=self.failed + other.failed,
            assumptions=self.assumptions + other.assumptions,
            details={**self.details, **other.details},
        )


class BoundMethod:
    """A way to bound the ranges of the Jacobian entries over the cells of a :class:`BoundingGrid`.

    Subclasses set ``name`` (recorded in :attr:`JacobianBounds.method`),
    ``sound`` (False: the ranges are estimated from samples, not guaranteed;
    an entry's ``how`` in :data:`SAMPLED_WAYS` also makes the bounds unsound) and
    ``between_samples`` (False: the ranges are the samples' min/max only, and the
    levels take their conditions over the samples themselves) and implement
    :meth:`bound`, which returns an :class:`EntryRanges`. Instances are compared
    by value (the levels cache bounds on them): make subclasses frozen
    dataclasses. The strings "auto", "interval", "sampled" and "grid" are
    aliases of :class:`AutoBounds`, :class:`IntervalBounds`,
    :class:`SampledBounds` and :class:`GridBounds`.

    Examples
    --------
    >>> import mimopi as mp
    >>> from dataclasses import dataclass, replace
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> @dataclass(frozen=True)
    ... class Widened(mp.BoundMethod):
    ...     name = "widened"
    ...     def bound(self, grid, options, need):
    ...         r = mp.AutoBounds().bound(grid, options, need)
    ...         return replace(r, cell_lo=r.cell_lo - 0.01, cell_hi=r.cell_hi + 0.01)
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method=Widened())
    >>> jb.method, len(jb.entries)
    ('widened', 8)
    """

    name = "base"
    sound = True
    between_samples = True

    def bound(self, grid, options, need):  # pragma: no cover - interface
        """Ranges of the Jacobian entries ``need`` over every cell of ``grid``.

        Parameters
        ----------
        grid : BoundingGrid
            Every entry of ``J_e = df/de`` and ``J_u = df/du`` sampled on the product grid of the (e, u) box,
            and the cells of its partition (:func:`~mimopi.jacobian_bounds` builds it).
        options : BoundOptions
            The validated options of :func:`~mimopi.jacobian_bounds` (``partition``, ``u_samples``, ``safety``,
            ``interval_budget``).
        need : ndarray of bool (E,)
            The entries to bound, row-major ``J_e`` then ``J_u`` (``E = n*n + n*m``).

        Returns
        -------
        EntryRanges
            For every cell ``c`` and entry ``k`` it bounds: every value of the entry on the cell lies in
            ``[cell_lo[c, k], cell_hi[c, k]]`` (for a method with ``sound = False``: every sampled value).
        """
        raise NotImplementedError
