"""Range method ``"sampled"``: grid values plus a margin (monotone or curvature), checked at the cell midpoints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._region import grid_points
from ..._validation import as_positive_float
from ...exceptions import InputError
from ._base import BoundMethod, EntryRanges

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class SampledBounds(BoundMethod):
    """Ranges from the bounding grid, for Jacobians that do not run on intervals.

    Per entry and cell: ``"monotone"`` where the sign of each partial derivative
    is verified on the grid with a curvature margin (the extremes are at
    corners), else ``"curvature"``: the grid min/max plus the multilinear
    interpolation error ``sum_j C_j h_j^2 / 8``, ``C_j`` being ``safety`` times
    the largest sampled second derivative along axis j. The one assumption
    (second derivatives at most ``safety`` times their largest sample) is checked
    at every cell midpoint of the grid; an entry that fails is reported in
    :attr:`JacobianBounds.failed` and no certificate uses it. The margins are
    estimated from the samples, so these ranges are **not a guarantee** (a
    narrow feature between two samples is missed): certificates built on them
    say "sampled, not a guarantee" at the top.

    A bound the user states makes them one: ``curvature=C`` (every Jacobian
    entry's second derivative along every axis of the (e, u) box is at most
    ``C`` in absolute value) gives the margin ``sum_j C h_j^2 / 8`` of
    multilinear interpolation, ``lipschitz=L`` (every entry is L-Lipschitz along
    every axis) the margin ``sum_j L h_j / 2``; the bound is recorded as an
    assumption and still checked at the cell midpoints.

    Parameters
    ----------
    curvature : float, optional
        A stated bound on the entries' second derivatives along each axis.
    lipschitz : float, optional
        A stated bound on the entries' slopes along each axis (give at most one of the two).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method=mp.SampledBounds())
    >>> [e.method for e in jb.entries], jb.failed, jb.sound
    (['monotone'], (), False)
    >>> stated = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"], method=mp.SampledBounds(curvature=0.5))
    >>> sorted({e.method for e in stated.entries}), stated.sound
    (['stated'], True)
    """

    curvature: float | None = None
    lipschitz: float | None = None

    name = "sampled"

    def __post_init__(self):
        for key in ("curvature", "lipschitz"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, as_positive_float(getattr(self, key), key))
        if self.curvature is not None and self.lipschitz is not None:
            raise InputError("curvature: give a stated curvature or a Lipschitz bound, not both")

    @property
    def sound(self):
        """True when the margins come from a bound the user stated, not from the samples."""
        return self.curvature is not None or self.lipschitz is not None

    def bound(self, grid, options, need):
        if self.sound:
            return self._stated(grid, need)
        return self._estimated(grid, options, need)

    def _stated(self, grid, need):
        """Per cell: the min/max of the grid values in the cell, widened by the stated bound's margin."""
        axes, V = grid.axes, grid.V
        E = V.shape[-1]
        h = np.array([(a[-1] - a[0]) / (len(a) - 1) if len(a) > 1 else 0.0 for a in axes])
        if self.curvature is not None:
            margin, text = float(np.sum(self.curvature * h**2 / 8)), f"|second derivative| <= {self.curvature:g}"
        else:
            margin, text = float(np.sum(self.lipschitz * h / 2)), f"Lipschitz constant <= {self.lipschitz:g}"
        found = EntryRanges.nothing(grid.n_cells, E)
        lo, hi = found.cell_lo.copy(), found.cell_hi.copy()
        mid_axes = [0.5 * (a[1:] + a[:-1]) if len(a) > 1 else a for a in axes]
        mids = grid.entries_at(grid_points(mid_axes)).reshape(tuple(len(a) for a in mid_axes) + (E,))
        failed = set()
        for c, ci in enumerate(grid.cells):
            blk = V[grid.cell_slices(ci)].reshape(-1, E)
            top = np.abs(blk).max(axis=0)
            lo[c] = blk.min(axis=0) - margin - 64 * _EPS * top
            hi[c] = blk.max(axis=0) + margin + 64 * _EPS * top
            mk = mids[grid.cell_slices(ci, offset=0)].reshape(-1, E)
            if mk.size:
                bad = need & ((mk.min(axis=0) < lo[c]) | (mk.max(axis=0) > hi[c]))
                failed.update(grid.labels[k] for k in np.nonzero(bad)[0])
        assumptions = (
            f"stated by the user: every Jacobian entry has {text} along each axis of the box "
            f"(margin {margin:.3g} on {grid.X.shape[0]} grid points)",
        )
        detail = (f"grid min/max plus the stated margin {margin:.3g}",) * E
        return EntryRanges(
            need.copy(),
            lo,
            hi,
            (frozenset({"stated"}),) * E,
            detail,
            failed=tuple(sorted(failed)),
            assumptions=assumptions,
        )

    def _estimated(self, grid, options, need):
        shape, axes, X = grid.shape, grid.axes, grid.X
        d = len(axes)
        labels = grid.labels
        V_all = grid.V
        E = V_all.shape[-1]
        samp_lo, samp_hi = grid.values.min(axis=0), grid.values.max(axis=0)
        h = np.array([(a[-1] - a[0]) / (len(a) - 1) if len(a) > 1 else 0.0 for a in axes])
        widths = np.array([a[-1] - a[0] for a in axes])
        # Finite-difference neighbours of every grid point along every axis.
        V_fd = []
        for j in range(d):
            if shape[j] == 1:
                V_fd.append(None)
                continue
            s = 1e-3 * widths[j]
            Xm, Xp = X.copy(), X.copy()
            Xm[:, j] -= s
            Xp[:, j] += s
            V_fd.append((grid.entries_at(Xm).reshape(shape + (E,)), grid.entries_at(Xp).reshape(shape + (E,)), s))
        # Cell midpoints of the grid: the check of the sampled assumption.
        mid_axes = [0.5 * (a[1:] + a[:-1]) if len(a) > 1 else a for a in axes]
        mid_shape = tuple(len(a) for a in mid_axes)
        mids = grid.entries_at(grid_points(mid_axes)).reshape(mid_shape + (E,))
        n_mid = int(np.prod(mid_shape))
        found = EntryRanges.nothing(grid.n_cells, E)
        cell_lo, cell_hi = found.cell_lo.copy(), found.cell_hi.copy()
        how, detail = [set() for _ in range(E)], [""] * E
        failed = set()
        for k in np.nonzero(need)[0]:
            Vk = V_all[..., k]
            constant = samp_lo[k] == samp_hi[k] and all(
                v is None or (np.all(v[0][..., k] == Vk) and np.all(v[1][..., k] == Vk)) for v in V_fd
            )
            if constant:
                cell_lo[:, k] = cell_hi[:, k] = samp_lo[k]
                how[k].add("constant")
                detail[k] = "equal at every grid and finite-difference sample"
                # A constant sample is checked like any other bound: the midpoints must agree.
                if np.any(mids[..., k] != samp_lo[k]):
                    failed.add(labels[k])
                continue
            parts = []
            for c, ci in enumerate(grid.cells):
                sl = grid.cell_slices(ci)
                fd = [None if v is None else (v[0][sl + (k,)], v[1][sl + (k,)], v[2]) for v in V_fd]
                Vc = Vk[sl]
                lo_c, hi_c, meth, det = _sampled_bounds(Vc, Vc.shape, h, fd, options.safety, grid.names)
                cell_lo[c, k], cell_hi[c, k] = lo_c, hi_c
                how[k].add(meth)
                if grid.n_cells == 1:
                    parts.append(det)
                mk = mids[grid.cell_slices(ci, offset=0) + (k,)]
                if mk.size and (mk.min() < lo_c or mk.max() > hi_c):
                    failed.add(labels[k])
            detail[k] = parts[0] if parts else f"per cell ({grid.n_cells} cells)"
        varies = need & (cell_hi.max(axis=0) > cell_lo.min(axis=0))
        assumptions = ()
        if varies.any():
            assumptions = (
                f"sampled bounds of {', '.join(labels[k] for k in np.nonzero(varies)[0])}: their second derivatives "
                f"along each axis are at most {options.safety:g}x the largest sampled value ({grid.X.shape[0]} grid "
                f"points, checked at {n_mid} cell midpoints)",
            )
        return EntryRanges(
            need.copy(),
            cell_lo,
            cell_hi,
            tuple(frozenset(x) for x in how),
            tuple(detail),
            failed=tuple(sorted(failed)),
            assumptions=assumptions,
        )


def _sampled_bounds(V, grid_shape, h, V_fd, safety, names):
    """Bounds of one entry from its grid values (sampled methods).

    V : (k_1, ..., k_d) values on the grid. h : (d,) spacings (0 for single-point axes).
    V_fd : list per axis of (V(x - s e_j), V(x + s e_j), s) on the grid, or None.
    """
    d = V.ndim
    absmax = float(np.abs(V).max())
    round_tol = 64 * _EPS * max(absmax, 1e-300)
    C = np.zeros(d)
    g = [None] * d
    status = []
    for j in range(d):
        if grid_shape[j] == 1:
            status.append("single")
            continue
        c = 0.0
        if grid_shape[j] >= 3:
            c = float(np.abs(np.diff(V, 2, axis=j)).max()) / h[j] ** 2
        vm, vp, s = V_fd[j]
        c = max(c, float(np.abs(vp - 2 * V + vm).max()) / s**2)
        g[j] = (vp - vm) / (2 * s)
        C[j] = safety * c
        status.append(None)
    for j in range(d):
        if status[j] == "single":
            continue
        gj = g[j]
        if float(np.ptp(V, axis=j).max()) == 0.0 and not np.any(gj):
            status[j] = "independent"
            continue
        # Range of dV/dx_j over the box: grid values of the FD derivative plus its own
        # interpolation margin (third derivatives, estimated the same way).
        margin = 0.0
        for k in range(d):
            if grid_shape[k] == 1:
                continue
            if grid_shape[k] >= 3:
                ck = float(np.abs(np.diff(gj, 2, axis=k)).max()) / h[k] ** 2
            else:
                ck = np.inf if float(np.ptp(gj, axis=k).max()) > 0 else 0.0
            margin += safety * ck * h[k] ** 2 / 8
        s = V_fd[j][2]
        cj3 = 0.0
        if grid_shape[j] >= 3:
            cj3 = float(np.abs(np.diff(gj, 2, axis=j)).max()) / h[j] ** 2
        fd_err = safety * cj3 * s**2 / 6 + 8 * _EPS * max(absmax, 1e-300) / s
        if float(gj.min()) - margin - fd_err > 0:
            status[j] = "increasing"
        elif float(gj.max()) + margin + fd_err < 0:
            status[j] = "decreasing"
        else:
            status[j] = "unknown"
    hi_idx, lo_idx = [], []
    for j in range(d):
        st = status[j]
        hi_idx.append(-1 if st == "increasing" else 0 if st == "decreasing" else slice(None))
        lo_idx.append(0 if st == "increasing" else -1 if st == "decreasing" else slice(None))
    unknown = [j for j in range(d) if status[j] == "unknown"]
    margin = float(sum(C[j] * h[j] ** 2 / 8 for j in unknown))
    lo = float(np.min(V[tuple(lo_idx)])) - margin
    hi = float(np.max(V[tuple(hi_idx)])) + margin
    lo -= round_tol
    hi += round_tol
    mono = [j for j in range(d) if status[j] in ("increasing", "decreasing")]
    if not unknown and mono:
        method = "monotone"
    elif unknown and mono:
        method = "monotone+curvature"
    else:
        method = "curvature"
    parts = []
    for j in mono:
        parts.append(f"{status[j]} in {names[j]}")
    if unknown:
        parts.append(
            "curvature margin "
            + f"{margin:.3g}"
            + " from axes "
            + ", ".join(f"{names[j]} (C={C[j]:.3g})" for j in unknown)
        )
    return lo, hi, method, "; ".join(parts)
