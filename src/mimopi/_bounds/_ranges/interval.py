"""Range method ``"interval"``: outward-rounded interval arithmetic through the plant's own Jacobian code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._interval import IntervalError, array_bounds, interval_array
from ..._interval_dual import dual_bounds, dual_inputs
from ..._region import grid_points
from ...exceptions import InputError
from .._grid import split_points
from ._base import BoundMethod, EntryRanges


@dataclass(frozen=True)
class IntervalBounds(BoundMethod):
    """Rigorous ranges: the plant's analytic or symbolic Jacobians evaluated on intervals.

    Each cell of the (e, u) box is split into sub-boxes (``interval_budget`` of
    them in all) and the plant's analytic or symbolic ``jac_e``/``jac_u`` run on
    interval arrays (:mod:`mimopi._interval`, outward-rounded); where the plant has
    no such code, ``f`` itself runs on intervals with forward-mode derivatives
    (:mod:`mimopi._interval_dual`), which encloses its Jacobians by the chain rule.
    The code must be plain numpy that creates its arrays with the input's dtype;
    a branch on values (``np.where``, ``np.maximum``, ``np.clip``, comparisons)
    is followed where it has one outcome on the whole sub-box, and makes the
    entry fall back otherwise.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method=mp.IntervalBounds())
    >>> [e.method for e in jb.entries]
    ['interval']
    """

    name = "interval"

    def bound(self, grid, options, need):
        """Ranges of the Jacobian entries ``need`` over every cell of ``grid``, all by interval arithmetic.

        Parameters
        ----------
        grid : BoundingGrid
            The bounding grid of the (e, u) box and its cells.
        options : BoundOptions
            The options of the bounding run; ``options.interval_budget`` sub-boxes in all.
        need : ndarray of bool (E,)
            The entries to bound, row-major ``J_e`` then ``J_u``.

        Returns
        -------
        EntryRanges
            Rigorous per-cell enclosures of the entries.

        Raises
        ------
        InputError
            The code of ``jac_e`` or ``jac_u`` (whichever ``need`` asks for) does not run on intervals.
        """
        found = self.enclose(grid, options)
        if not found.bounded[need].all():
            reasons = found.details["interval_unavailable"]
            raise InputError(
                f"method: interval bounds unavailable for plant '{grid.plant.name}': {'; '.join(reasons.values())}"
            )
        return found

    def enclose(self, grid, options):
        """The ranges of ``J_e`` and of ``J_u`` wherever their code runs on intervals, the others left unbounded.

        Each cell is split into sub-boxes (``options.interval_budget`` in all, the same number per varying
        axis) and the plant's ``jac_e``/``jac_u`` are evaluated on their interval arrays; a cell's range
        is the hull of its sub-boxes' enclosures. :class:`AutoBounds` uses it to bound what it can rigorously.

        Parameters
        ----------
        grid : BoundingGrid
            The bounding grid of the (e, u) box and its cells.
        options : BoundOptions
            The options of the bounding run.

        Returns
        -------
        EntryRanges
            ``bounded`` is True for all of ``J_e`` or all of ``J_u`` where their code ran on intervals;
            ``details["interval_unavailable"]`` says, per Jacobian, why it did not.
        """
        plant = grid.plant
        n, m = plant.n, plant.m
        out, reasons, source, n_sub = _interval_cells(plant, grid.region, grid.edges, options.interval_budget)
        found = EntryRanges.nothing(grid.n_cells, n * n + n * m)
        bounded, lo, hi = found.bounded.copy(), found.cell_lo.copy(), found.cell_hi.copy()
        for key, cols in (("e", slice(0, n * n)), ("u", slice(n * n, None))):
            if key in out:
                lo[:, cols], hi[:, cols] = out[key]
                bounded[cols] = True
        how = tuple(frozenset({"interval"}) if b else frozenset() for b in bounded)
        key_of = ["e"] * (n * n) + ["u"] * (n * m)
        detail = tuple(
            f"interval arithmetic on {n_sub} sub-boxes ({source[key_of[k]]})" if b else ""
            for k, b in enumerate(bounded)
        )
        by_source = {}
        for key in sorted(out):
            by_source.setdefault(source[key], []).append(f"J_{key}")
        assumptions = tuple(
            f"the ranges of {'/'.join(keys)} come from outward-rounded interval arithmetic on {src} "
            "(libm functions assumed accurate to 2 ulp)"
            for src, keys in by_source.items()
        )
        return EntryRanges(
            bounded,
            lo,
            hi,
            how,
            detail,
            assumptions=assumptions,
            details={"interval_sub_boxes": n_sub, "interval_unavailable": reasons},
        )


def _interval_cells(plant, region, cell_edges, budget):
    """Per-cell interval enclosures of the entries of J_e and J_u.

    ``cell_edges[j]`` are the cell boundaries along axis j. Returns
    ``({"e": (lo, hi), "u": (lo, hi)}, reasons, source, n_sub)`` with lo/hi of shape
    (n_cells, n*n) and (n_cells, n*m); a key is missing where the code does
    not run on intervals (``reasons`` says why); ``source`` says, per key, whether
    the plant's Jacobian code or ``f`` differentiated on intervals gave it.
    """
    d = len(cell_edges)
    n_cells_axis = [len(ed) - 1 for ed in cell_edges]
    n_cells = int(np.prod(n_cells_axis))
    varying = [j for j in range(d) if cell_edges[j][-1] > cell_edges[j][0]]
    per_cell = max(1, budget // n_cells)
    sub = max(1, int(np.floor(per_cell ** (1.0 / max(1, len(varying))))))
    lows, highs, cells = [], [], []
    for j in range(d):
        ed = cell_edges[j]
        lo_j, hi_j, c_j = [], [], []
        for i in range(len(ed) - 1):
            k = sub if j in varying else 1
            pts = np.linspace(ed[i], ed[i + 1], k + 1)
            # Adjacent sub-boxes and cells share their faces exactly (same floats): no gaps.
            pts[0], pts[-1] = ed[i], ed[i + 1]
            lo_j.extend(pts[:-1])
            hi_j.extend(pts[1:])
            c_j.extend([i] * k)
        lows.append(np.array(lo_j))
        highs.append(np.array(hi_j))
        cells.append(np.array(c_j))
    L = grid_points(lows)
    H = grid_points(highs)
    cell_id = np.ravel_multi_index(tuple(grid_points(cells).astype(int).T), n_cells_axis)
    n, m = plant.n, plant.m
    X = interval_array(L, H)
    # The sub-boxes in (e, u): u is the point u_ref without an input box (floats, so that J_u at u_ref
    # computed by the plant's own code stays exact).
    e_iv, u_iv = split_points(plant, region, X)
    if region.u_box is None:
        ref = np.broadcast_to(plant.u_ref, (L.shape[0], m))
        L, H = np.concatenate([L[:, :n], ref], axis=1), np.concatenate([H[:, :n], ref], axis=1)
    encl, reasons, source = {}, {}, {}
    for key, shape in (("e", (n, n)), ("u", (n, m))):
        if plant.jacobian_methods[key] in ("analytic", "symbolic"):
            encl[key], reasons[key] = _user_jacobian(plant, key, e_iv, u_iv, shape)
            source[key] = f"the plant's jac_{key}"
    if len(encl) < 2 or any(v is None for v in encl.values()):
        # What the plant's Jacobian code does not give comes from f itself, differentiated on intervals.
        from_f, why = _differentiated_f(plant, L, H)
        for key in ("e", "u"):
            if encl.get(key) is None:
                encl[key] = None if from_f is None else from_f[key]
                reasons[key] = "; ".join(r for r in (reasons.get(key), why) if r) if from_f is None else None
                source[key] = "f differentiated forward"
    out = {}
    for key, bounds in encl.items():
        if bounds is None:
            source.pop(key)
            continue
        lo, hi = bounds[0].reshape(L.shape[0], -1), bounds[1].reshape(L.shape[0], -1)
        clo = np.full((n_cells, lo.shape[1]), np.inf)
        chi = np.full((n_cells, lo.shape[1]), -np.inf)
        np.minimum.at(clo, cell_id, lo)
        np.maximum.at(chi, cell_id, hi)
        out[key] = (clo, chi)
    reasons = {k: v for k, v in reasons.items() if v is not None}
    return out, reasons, source, int(L.shape[0])


def _first_line(exc):
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return f"{type(exc).__name__}: {msg}"


def _user_jacobian(plant, key, e, u, shape):
    """The plant's own ``jac_<key>`` on the sub-boxes ``(e, u)``: ``((lo, hi), None)`` or ``(None, reason)``."""
    fn = plant._jac_e_user if key == "e" else plant._jac_u_user
    N = e.shape[0]
    try:
        with np.errstate(all="ignore"):
            J = np.asarray(fn(e, u))
        if J.shape != (N,) + shape:
            if N == 1 and J.shape == shape:
                J = J[None]
            else:
                raise IntervalError(f"returned shape {J.shape}")
        return array_bounds(J), None
    except Exception as exc:  # any failure means: this code does not run on intervals
        return None, f"jac_{key} does not run on intervals ({_first_line(exc)})"


def _differentiated_f(plant, L, H):
    """``J_e`` and ``J_u`` enclosed by forward-mode differentiation of ``f`` on intervals, or ``(None, reason)``."""
    n, m = plant.n, plant.m
    X = dual_inputs(L, H)
    try:
        with np.errstate(all="ignore"):
            F = np.asarray(plant._f(X[:, :n], X[:, n:]))
        if F.shape == (n,) and X.shape[0] == 1:
            F = F[None]
        if F.shape != (X.shape[0], n):
            raise IntervalError(f"returned shape {F.shape}")
        _, _, g_lo, g_hi = dual_bounds(F, n + m)
    except Exception as exc:  # any failure means: this code does not run on intervals
        return None, f"f does not run on intervals ({_first_line(exc)})"
    return {"e": (g_lo[..., :n], g_hi[..., :n]), "u": (g_lo[..., n:], g_hi[..., n:])}, None
