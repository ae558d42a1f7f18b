"""Affine forms of the Jacobian entries on a grid of sub-boxes of the (e, u) box, and rigorous linear maps of them.

The plant's own ``jac_e``/``jac_u`` code runs once on :class:`mimopi._affine.Affine` inputs (one batch
entry per sub-box); every linear combination of the entries (a parameter, a residual) is then a
matrix product with a rigorous bound of its rounding, without running the plant's code again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._affine import affine_boxes, affine_parts
from .._interval import IntervalError
from .._region import grid_points
from ._grid import split_points

_EPS = 2.0**-52
_TINY = 2.0**-1074


def dot_rounding(k):
    """A factor bounding the relative rounding of a length-k dot product of floats (Higham's gamma_k, generous)."""
    return (k + 4) * _EPS


@dataclass(frozen=True, eq=False)
class Forms:
    """Affine forms of K quantities on B sub-boxes: ``center + coefs @ eps + indep * eps*``.

    ``center`` (B, K), ``coefs`` (B, K, S) over S noise symbols shared between the quantities of one
    sub-box, ``indep`` (B, K) >= 0: on sub-box b, every value of quantity k lies in
    ``center[b, k] +- (sum_s |coefs[b, k, s]| + indep[b, k])``, for the same ``eps`` across k.
    """

    center: np.ndarray
    coefs: np.ndarray
    indep: np.ndarray

    def map(self, M):
        """The forms of ``M @ x`` (M of shape (K2, K)), the rounding of the products in ``indep``."""
        M = np.asarray(M, dtype=float)
        g, absM = dot_rounding(M.shape[1]), np.abs(M)
        center = self.center @ M.T
        coefs = np.einsum("bks,jk->bjs", self.coefs, M)
        coef_err = np.einsum("bks,jk->bj", np.abs(self.coefs), absM)
        indep = self.indep @ absM.T + g * (np.abs(self.center) @ absM.T + coef_err)
        return Forms(center, coefs, _round_up(indep, 3))

    def minus(self, other):
        """The forms of ``self - other`` (the same symbols)."""
        center = self.center - other.center
        coefs = self.coefs - other.coefs
        err = _EPS * (np.abs(center) + np.abs(coefs).sum(axis=-1))
        return Forms(center, coefs, _round_up(self.indep + other.indep + err, 3))

    def shifted(self, v):
        """The forms of ``x - v`` for a constant vector ``v`` (K,)."""
        center = self.center - v
        return Forms(center, self.coefs, _round_up(self.indep + _EPS * np.abs(center), 2))

    def radius(self):
        """Bounds of ``|x - center|`` (B, K)."""
        S = self.coefs.shape[-1]
        return _round_up((np.abs(self.coefs).sum(axis=-1) + self.indep) * (1 + dot_rounding(S)), 1)

    def bounds(self):
        """``(lo, hi)`` (B, K): every value of quantity k on sub-box b lies in ``[lo[b, k], hi[b, k]]``."""
        rad = self.radius()
        return np.nextafter(self.center - rad, -np.inf), np.nextafter(self.center + rad, np.inf)


def _round_up(x, k):
    return x * (1 + k * _EPS) + k * _TINY


@dataclass(frozen=True, eq=False)
class EntryForms:
    """The Jacobian entries (row-major ``J_e`` then ``J_u``) as :class:`Forms` on a grid of sub-boxes.

    ``boxes`` (B, d, 2) are the sub-boxes in the coordinates of :attr:`JacobianBounds.cell_boxes`;
    ``per_axis`` the sub-boxes per axis.
    """

    boxes: np.ndarray
    forms: Forms
    per_axis: tuple

    @property
    def n_boxes(self):
        return int(self.boxes.shape[0])


def sub_boxes_in_cells(boxes, cell_boxes):
    """Per cell, the sub-boxes ``boxes`` (B, d, 2) that overlap it: ``(n_cells, B)`` bool.

    Along an axis of positive width the overlap must have positive length: the sub-boxes tile the box,
    so every point of a cell (its faces too) lies in a sub-box that overlaps the cell's interior, and a
    sub-box that only touches a face is not needed (cells aligned with the sub-box grid then tile exactly).
    """
    lo, hi = boxes[None, :, :, 0], boxes[None, :, :, 1]
    clo, chi = cell_boxes[:, None, :, 0], cell_boxes[:, None, :, 1]
    flat = chi <= clo
    return np.all(np.where(flat, (lo <= chi) & (clo <= hi), (lo < chi) & (clo < hi)), axis=-1)


def sub_boxes(box_lo, box_hi, budget):
    """A uniform grid of sub-boxes of ``[box_lo, box_hi]``: the same count per varying axis, at most ``budget``."""
    d = box_lo.size
    varying = box_hi > box_lo
    k = max(1, int(np.floor(budget ** (1.0 / max(1, int(varying.sum()))) + 1e-9)))
    per_axis = tuple(k if varying[j] else 1 for j in range(d))
    lows, highs = [], []
    for j in range(d):
        pts = np.linspace(box_lo[j], box_hi[j], per_axis[j] + 1)
        pts[0], pts[-1] = box_lo[j], box_hi[j]  # adjacent sub-boxes share their faces exactly
        lows.append(pts[:-1])
        highs.append(pts[1:])
    return grid_points(lows), grid_points(highs), per_axis


def entry_forms(plant, region, box_lo, box_hi, budget):
    """The :class:`EntryForms` of the plant's Jacobian code on ``budget`` sub-boxes of the (e, u) box.

    Raises
    ------
    IntervalError
        The Jacobians are not computed by code that runs on affine forms (complex-step or finite
        differences, a branch on a value, an unsupported function); the message says why.
    """
    for key in ("e", "u"):
        if plant.jacobian_methods[key] not in ("analytic", "symbolic"):
            raise IntervalError(
                f"J_{key} is computed by {plant.jacobian_methods[key]} differentiation, not by code that runs on "
                "affine forms"
            )
    L, H, per_axis = sub_boxes(np.asarray(box_lo, float), np.asarray(box_hi, float), budget)
    e, u = split_points(plant, region, affine_boxes(L, H))
    n, m = plant.n, plant.m
    parts = []
    for name, fn, shape in (("jac_e", plant._jac_e_user, (n, n)), ("jac_u", plant._jac_u_user, (n, m))):
        parts.extend(run_on_affine(fn, name, e, u, shape))
    return EntryForms(boxes=np.stack([L, H], axis=-1), forms=_dense(parts, L.shape[0]), per_axis=per_axis)


def run_on_affine(fn, name, e, u, shape):
    """The values of the plant code ``fn(e, u)`` at one point of affine forms, flat (a list of ``prod(shape)``).

    Raises
    ------
    IntervalError
        ``fn`` fails on affine forms (a branch on a value, an unsupported function) or returns another shape.
    """
    try:
        with np.errstate(all="ignore"):
            out = np.asarray(fn(e, u))
    except IntervalError:
        raise
    except Exception as exc:  # any failure means: this code does not run on affine forms
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise IntervalError(f"{name} does not run on affine forms ({type(exc).__name__}: {msg})") from None
    if out.size != int(np.prod(shape)) or out.shape not in ((1,) + tuple(shape), tuple(shape)):
        raise IntervalError(f"{name} returned shape {out.shape} on affine forms, expected {(1,) + tuple(shape)}")
    return out.reshape(-1).tolist()


def _dense(entries, B):
    """:class:`Forms` of the affine forms ``entries``, one column per shared symbol and one of its own per entry.

    The symbols an entry shares with no other entry, and its independent error, are one unknown of
    that entry: ``x_k = c_k + shared + rho_k eta_k`` with ``eta_k`` in [-1, 1] (a column of its own), so
    a later combination that uses ``x_k`` twice (a parameter and the residual) still cancels it.
    """
    parts = [affine_parts(x, B) for x in entries]
    uses = {}
    for _, terms, _ in parts:
        for s in terms:
            uses[s] = uses.get(s, 0) + 1
    shared = sorted(s for s, k in uses.items() if k > 1)
    col = {s: i for i, s in enumerate(shared)}
    K = len(parts)
    center = np.empty((B, K))
    coefs = np.zeros((B, K, len(shared) + K))
    for k, (c, terms, r) in enumerate(parts):
        center[:, k] = c
        own = r
        for s, v in terms.items():
            if s in col:
                coefs[:, k, col[s]] = v
            else:
                own = own + np.abs(v)
        coefs[:, k, len(shared) + k] = _round_up(own, 1 + len(terms))
    if not (np.isfinite(center).all() and np.isfinite(coefs).all()):
        raise IntervalError("the Jacobian code produced non-finite affine forms")
    return Forms(center, coefs, np.zeros((B, K)))


__all__ = ["Forms", "EntryForms", "dot_rounding", "entry_forms", "run_on_affine", "sub_boxes", "sub_boxes_in_cells"]
