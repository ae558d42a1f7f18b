"""Sound ranges of the Jacobian entries over a region and an input box: :func:`jacobian_bounds`.

The methods are in :mod:`mimopi._bounds._ranges`, the polytopes built from the
ranges in :mod:`mimopi._bounds._polytope`; docs/levels.md explains why the
ranges make the levels' conditions sound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .._plant import check_plant
from .._region import Box
from .._validation import as_positive_int
from ..exceptions import InputTypeError
from ._grid import bounding_grid, entry_labels
from ._options import (
    DEFAULT_INTERVAL_BUDGET,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MAX_VERTICES,
    DEFAULT_U_SAMPLES,
    check_bound_options,
)
from ._polytope import BoxPolytope
from ._ranges import BOUND_METHODS, SAMPLED_WAYS, as_bound_method


@dataclass(frozen=True, eq=False)
class EntryBound:
    """The range of one varying Jacobian entry over the box.

    Attributes
    ----------
    matrix : {"J_e", "J_u"}
    index : (int, int)
        Row and column (0-based).
    lo, hi : float
        The bound: every value over the box lies in ``[lo, hi]``.
    method : str
        "interval" or "stated" (guaranteed), or "monotone", "curvature", "monotone+curvature",
        "grid" (resting on samples).
    sampled_lo, sampled_hi : float
        Min and max over the bounding grid (for comparison).
    detail : str
        How the bound was obtained (axes, margins).
    """

    matrix: str
    index: tuple
    lo: float
    hi: float
    method: str
    sampled_lo: float
    sampled_hi: float
    detail: str = ""

    @property
    def label(self):
        return f"{self.matrix}[{self.index[0]},{self.index[1]}]"

    @property
    def center(self):
        return 0.5 * (self.lo + self.hi)

    @property
    def radius(self):
        c = self.center
        return float(np.nextafter(max(self.hi - c, c - self.lo), np.inf))

    def to_dict(self):
        return {
            "entry": self.label,
            "lo": float(self.lo),
            "hi": float(self.hi),
            "method": self.method,
            "sampled_lo": float(self.sampled_lo),
            "sampled_hi": float(self.sampled_hi),
            "detail": self.detail,
        }


@dataclass(frozen=True, eq=False)
class JacobianBounds:
    """Element-wise ranges of ``J_e`` and ``J_u`` over a region (and input box): what :func:`jacobian_bounds` returns.

    The box of ``(e, u)`` may be partitioned into cells, each with its own
    ranges: every ``(e, u)`` lies in some cell, so the union of the cells'
    polytopes covers every ``A_K(e, u)`` -- much tighter than one box when
    entries are correlated (the UAV's ``sec^2 phi``, ``n_z sin phi`` and
    ``cos phi`` move together).

    Attributes
    ----------
    J_e_lo, J_e_hi : ndarray (n, n)
    J_u_lo, J_u_hi : ndarray (n, m)
        Element-wise bounds over the whole box; constant entries have ``lo == hi``.
    entries : tuple of EntryBound
        The entries that vary (``lo < hi``), with their whole-box range.
    cell_lo, cell_hi : ndarray (n_cells, n*n + n*m)
        Per-cell bounds of every entry (row-major J_e then J_u).
    cell_boxes : ndarray (n_cells, d, 2)
        Each cell's box in the coordinates ``(e, u)`` (``u`` only with an input box).
    method : str
        The requested method's name ("auto", "interval", "sampled", "grid").
    sound : bool
        True when every entry's range is a guarantee (interval arithmetic, or a
        bound the user stated); False when some range rests on samples
        (:attr:`sampled_entries`) or the method is not sound.
    between_samples : bool
        False only for ``method="grid"``: the ranges are the samples' min/max, and
        the levels take their conditions over the samples themselves.
    sampled_entries : tuple of str
        The entries whose range rests on samples, not on a guarantee.
    region : Box
    u_box : tuple (u_lo, u_hi) or None
        Inputs covered; None means J_u at ``u_ref`` only.
    u_ref : ndarray (m,)
    integral_outputs : ndarray (p, n)
        The ``C`` the polytope is composed with (the plant's, at bounding time).
    n_samples : int
        Points of the bounding grid.
    failed : tuple of str
        Entries whose sampled bound failed its midpoint check (no certificate uses them).
    assumptions : tuple of str
        What the bounds rely on.
    details : dict
        The grid, the cells, the interval sub-boxes, the safety factor, timing.
    samples : dict
        ``"X"`` (N, d) and ``"values"`` (N, E): the bounding grid and every entry on it
        (what the levels take their sampled sup over; not serialised).

    See Also
    --------
    jacobian_bounds : computes them.
    BoxPolytope : the polytope built from them.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"])
    >>> jb.sound, jb.n_cells, [e.label for e in jb.entries]
    (True, 1, ['J_e[1,1]'])
    """

    J_e_lo: np.ndarray
    J_e_hi: np.ndarray
    J_u_lo: np.ndarray
    J_u_hi: np.ndarray
    entries: tuple
    cell_lo: np.ndarray
    cell_hi: np.ndarray
    cell_boxes: np.ndarray
    method: str
    sound: bool
    region: Box
    u_box: tuple | None
    u_ref: np.ndarray
    integral_outputs: np.ndarray
    n_samples: int
    failed: tuple = ()
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)
    between_samples: bool = True
    sampled_entries: tuple = ()
    # Grid samples kept for the levels' sampled diagnostics (not serialised).
    samples: dict = field(default_factory=dict, repr=False)

    @property
    def n(self):
        """Number of errors (``J_e`` is n x n)."""
        return self.J_e_lo.shape[0]

    @property
    def m(self):
        """Number of inputs (``J_u`` is n x m)."""
        return self.J_u_lo.shape[1]

    @property
    def n_cells(self):
        """Number of cells of the partition of the (e, u) box."""
        return int(self.cell_lo.shape[0])

    def not_guaranteed(self):
        """Why these ranges are not a guarantee, in one line ("" when they are).

        Returns
        -------
        str
        """
        if self.sound:
            return ""
        if not self.between_samples:
            return f"the ranges are the min/max of {self.n_samples} grid samples, not bounds between them"
        which = ", ".join(self.sampled_entries) or "the entries"
        return (
            f"the ranges of {which} rest on {self.n_samples} grid samples (a feature between samples is missed); "
            "give interval-ready code or state a bound (SampledBounds(curvature=...))"
        )

    def covers(self):
        """One line: which (e, u) the bounds cover.

        Returns
        -------
        str
            The region's box in e and the input box (or ``u = u_ref``).

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import REGIONS, uav_guidance
        >>> print(mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"]).covers())
        e in [-0.7, 0.7] x [-0.3, 0.3], u = u_ref = [0.0, 0.965926]
        """
        box = " x ".join(f"[{a:.6g}, {b:.6g}]" for a, b in zip(self.region.lo, self.region.hi))
        if self.u_box is None:
            return f"e in {box}, u = u_ref = {np.round(self.u_ref, 6).tolist()}"
        ub = " x ".join(f"[{a:.6g}, {b:.6g}]" for a, b in zip(*self.u_box))
        return f"e in {box}, u in {ub}"

    def contains(self, J_e, J_u):
        """Which Jacobian samples lie inside the whole-box bounds, entry by entry.

        Parameters
        ----------
        J_e : array_like (N, n, n)
            Samples of ``df/de``.
        J_u : array_like (N, n, m)
            Samples of ``df/du`` (the same N points).

        Returns
        -------
        ndarray of bool (N,)
            True where ``J_e_lo <= J_e <= J_e_hi`` and ``J_u_lo <= J_u <= J_u_hi`` hold for every entry.
        """
        J_e = np.asarray(J_e, dtype=float)
        J_u = np.asarray(J_u, dtype=float)

        def ok(J, lo, hi):
            return np.all((J >= lo) & (J <= hi), axis=(-2, -1))

        return ok(J_e, self.J_e_lo, self.J_e_hi) & ok(J_u, self.J_u_lo, self.J_u_hi)

    def cell_of(self, X):
        """The cell of the partition each point of the (e, u) box lies in.

        Parameters
        ----------
        X : array_like (N, d) or (d,)
            Points ``(e, u)`` (``u`` only with an input box), in the coordinates of :attr:`cell_boxes`.

        Returns
        -------
        ndarray of int (N,)
            Index of a cell containing each point (the first one where it lies on a shared face); -1 for a
            point outside every cell.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        inside = np.all(
            (X[:, None, :] >= self.cell_boxes[None, :, :, 0]) & (X[:, None, :] <= self.cell_boxes[None, :, :, 1]),
            axis=-1,
        )
        return np.where(inside.any(axis=1), inside.argmax(axis=1), -1)

    def polytope(self, K, max_vertices=DEFAULT_MAX_VERTICES, negligible=1e-12):
        """The :class:`BoxPolytope` of ``A_K`` for gains ``K`` (m, q), over every cell.

        Parameters
        ----------
        K : array (m, q)
        max_vertices : int
            Cap on the vertices; the least influential entries beyond it are bounded in norm.
        negligible : float
            Relative effect below which an entry is bounded in norm, not a vertex coordinate.

        Returns
        -------
        Polytope
        """
        return BoxPolytope(max_vertices, negligible).build(self, K)

    def to_dict(self):
        """JSON-ready summary of the bounds (the per-cell arrays and the grid samples left out).

        Returns
        -------
        dict
            ``method``, ``sound``, ``covers``, ``u_box``, ``u_ref``, ``entries`` (each varying entry's range
            and how it was bounded), ``n_cells``, ``n_samples``, ``failed``, ``assumptions``, ``details``.
        """
        return {
            "method": self.method,
            "sound": bool(self.sound),
            "sampled_entries": list(self.sampled_entries),
            "covers": self.covers(),
            "u_box": None if self.u_box is None else [self.u_box[0].tolist(), self.u_box[1].tolist()],
            "u_ref": self.u_ref.tolist(),
            "entries": [e.to_dict() for e in self.entries],
            "n_cells": self.n_cells,
            "n_samples": int(self.n_samples),
            "failed": list(self.failed),
            "assumptions": list(self.assumptions),
            "details": dict(self.details),
        }

    def summary(self):
        """A readable table of the varying entries: bound, how it was obtained, and the sampled range.

        Returns
        -------
        str
            One header line, one line per varying entry, and the entries whose midpoint check failed.
        """
        cells = f", {self.n_cells} cells" if self.n_cells > 1 else ""
        lines = [f"Jacobian entry bounds over {self.covers()} ({self.n_samples} samples{cells}):"]
        if not self.sound:
            lines.insert(0, f"sampled, not a guarantee: {self.not_guaranteed()}")
        for e in self.entries:
            lines.append(
                f"  {e.label:10s} [{e.lo:.8g}, {e.hi:.8g}]  {e.method:18s} sampled [{e.sampled_lo:.8g}, {e.sampled_hi:.8g}]"
            )
        if not self.entries:
            lines.append("  (no entry varies)")
        if self.failed:
            lines.append(f"  FAILED midpoint check: {', '.join(self.failed)}")
        return "\n".join(lines)


def jacobian_bounds(
    plant,
    region,
    method="auto",
    *,
    partition=1,
    u_samples=DEFAULT_U_SAMPLES,
    safety=2.0,
    interval_budget=DEFAULT_INTERVAL_BUDGET,
    max_samples=DEFAULT_MAX_SAMPLES,
):
    """Bound every entry of ``J_e`` and ``J_u`` that varies over the region.

    Parameters
    ----------
    plant : Plant
        The plant (its Jacobian code is what is bounded).
    region : Box
        ``region.u_box`` (if set) is the box of inputs covered; otherwise
        ``J_u`` is taken at ``plant.u_ref`` only. The e-axes of the bounding
        grid are ``region.axes()``.
    method : {"auto", "interval", "sampled", "grid"} or BoundMethod
        How the ranges are bounded: :class:`AutoBounds` (interval arithmetic
        where the plant's code allows it, else sampled), :class:`IntervalBounds`
        (an InputError when the code does not run on intervals),
        :class:`SampledBounds`, or :class:`GridBounds` (the sampled min/max, NOT
        a bound). A string is the alias of that class.
    partition : int or sequence of int
        Cells per axis of the ``(e, u)`` box. An int applies to the axes along
        which some entry varies (1: one cell, the plain box of ranges).
    u_samples : int
        Points per input axis of the bounding grid (with an input box).
    safety : float
        Factor on the sampled curvature (sampled methods), >= 1.
    interval_budget : int
        Number of sub-boxes of the interval evaluation.
    max_samples : int
        Size cap of the bounding grid: ``u_samples`` is lowered (to 3 at least)
        to stay under it, and larger e-grids are refused.

    Returns
    -------
    JacobianBounds

    See Also
    --------
    BoxPolytope : the polytope of closed-loop matrices the sound levels build from the ranges.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method="sampled")
    >>> e = jb.entries[0]
    >>> e.label, e.method, round(e.lo, 4), round(e.hi, 4)
    ('J_e[1,1]', 'monotone', -0.015, 0.209)
    """
    check_plant(plant)
    if not isinstance(region, Box):
        raise InputTypeError(f"region: expected a mimopi.Box, got {type(region).__name__}")
    region.check_fits(plant)
    method = as_bound_method(method)
    options = check_bound_options(partition, u_samples, safety, interval_budget)
    max_samples = as_positive_int(max_samples, "max_samples")
    t0 = time.perf_counter()
    grid = bounding_grid(plant, region, options, max_samples)
    n, m = plant.n, plant.m
    E = n * n + n * m
    ranges = method.bound(grid, options, np.ones(E, dtype=bool))
    labels = entry_labels(n, m)
    sampled = tuple(labels[k] for k in range(E) if not ranges.how[k] or ranges.how[k] & SAMPLED_WAYS)
    cell_lo, cell_hi = ranges.cell_lo, ranges.cell_hi
    samp_lo, samp_hi = grid.values.min(axis=0), grid.values.max(axis=0)
    lo, hi = cell_lo.min(axis=0), cell_hi.max(axis=0)
    entries = []
    for k in range(E):
        if hi[k] > lo[k]:
            mat, rest = labels[k].split("[")
            i, j = (int(x) for x in rest.rstrip("]").split(","))
            method_k = "/".join(sorted(ranges.how[k] - {"constant"})) or "constant"
            entries.append(
                EntryBound(
                    mat,
                    (i, j),
                    float(lo[k]),
                    float(hi[k]),
                    method_k,
                    float(samp_lo[k]),
                    float(samp_hi[k]),
                    ranges.detail[k],
                )
            )
    analytic = [f"jac_{key}" for key in ("e", "u") if plant.jacobian_methods[key] == "analytic"]
    assumptions = list(ranges.assumptions)
    if analytic:
        assumptions.append(
            f"the plant's {' and '.join(analytic)} {'is' if len(analytic) == 1 else 'are'} the derivative of f "
            "(checked against finite differences at 2 points only)"
        )
    details = {
        "grid_shape": list(grid.shape),
        "axes": grid.names,
        "partition": list(grid.counts),
        "u_samples": int(grid.u_samples) if region.u_box is not None else None,
        "interval_sub_boxes": 0,
        "interval_unavailable": {},
        **ranges.details,
        "safety": options.safety,
        "seconds": time.perf_counter() - t0,
    }
    return JacobianBounds(
        J_e_lo=lo[: n * n].reshape(n, n),
        J_e_hi=hi[: n * n].reshape(n, n),
        J_u_lo=lo[n * n :].reshape(n, m),
        J_u_hi=hi[n * n :].reshape(n, m),
        entries=tuple(entries),
        cell_lo=cell_lo,
        cell_hi=cell_hi,
        cell_boxes=grid.cell_boxes,
        method=method.name,
        sound=bool(method.sound and method.between_samples and not sampled),
        between_samples=bool(method.between_samples),
        sampled_entries=sampled,
        region=region,
        u_box=region.u_box,
        u_ref=plant.u_ref.copy(),
        integral_outputs=np.array(plant.integral_outputs),
        n_samples=grid.X.shape[0],
        failed=tuple(sorted(set(ranges.failed))),
        assumptions=tuple(assumptions),
        details=details,
        samples={"X": grid.X, "values": grid.values},
    )


__all__ = ["BOUND_METHODS", "EntryBound", "JacobianBounds", "jacobian_bounds"]
