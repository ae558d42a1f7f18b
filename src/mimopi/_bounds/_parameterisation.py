"""Parameterisations ``J(e, u) = J_0 + sum_k theta_k(e, u) E_k + R(e, u)`` of the Jacobians, and their sound ranges.

Three sources of the parameters ``theta``: the plant declares them (:class:`mimopi.JacobianParameters`),
a sympy plant's Jacobian is affine in its distinct nonlinear sub-expressions, or they are found from the
span of the sampled Jacobian variations (an SVD, then r of the entries as coordinates). Their ranges
per cell, and the bound of the residual ``R``, come from affine arithmetic (:mod:`mimopi._affine`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .._affine import affine_boxes, affine_parts
from .._interval import IntervalError
from .._jacobian_parameters import ParameterBasis
from ._forms import EntryForms, Forms, entry_forms, sub_boxes
from ._grid import entry_labels, split_points

#: Parameters at most, by default: 2^6 = 64 vertices per cell.
DEFAULT_MAX_PARAMETERS = 6

#: Default number of sub-boxes of the affine evaluation.
DEFAULT_AFFINE_BUDGET = 4096

#: Singular values below this fraction of the largest are treated as zero (the numerical rank of the variations).
RANK_TOL = 1e-9


def automatic_basis(values, J0, n, m, max_parameters=DEFAULT_MAX_PARAMETERS):
    """The span of the sampled variations ``values - J0`` (N, E), with r of the entries as coordinates.

    The span is that of the leading right singular vectors ``V_r`` (r the numerical rank, at most
    ``max_parameters``). Within it, a column-pivoted QR of ``V_r^T`` picks r entries that are well
    independent (an interpolative decomposition): ``E = V_r V_r[p]^-1`` has the identity at those
    entries, so ``theta_k`` is entry ``p_k`` of the projection of ``J - J0`` on the span
    (``theta = V_r[p] V_r^T (J - J0)``) and ``R = (I - V_r V_r^T)(J - J0)``. When the entries vary
    independently this is the box of their ranges; when several share a physical quantity, r is
    the number of quantities.
    """
    D = values - J0[None]
    _, s, Vt = np.linalg.svd(D, full_matrices=False)
    smax = float(s[0]) if s.size else 0.0
    rank = int(np.sum(s > RANK_TOL * smax)) if smax > 0 else 0
    r = min(rank, int(max_parameters))
    labels = entry_labels(n, m)
    details = {
        "singular_values": (s[: min(s.size, 12)] / smax).tolist() if smax > 0 else [],
        "rank": rank,
        "r": r,
        "dropped_singular_value": float(s[r] / smax) if r < s.size and smax > 0 else 0.0,
    }
    if r == 0:
        E = np.zeros((0, D.shape[1]))
        return ParameterBasis(J0, E, E, None, (), "span", False, details)
    Vr = Vt[:r].T  # (E, r)
    _, _, piv = scipy.linalg.qr(Vr.T, pivoting=True, mode="economic")
    p = piv[:r]
    Vp_inv = np.linalg.inv(Vr[p])
    directions = (Vr @ Vp_inv).T  # (r, E), identity at the pivot entries
    functional = Vr[p] @ Vr.T  # (r, E)
    names = []
    for k in range(r):
        moved = [labels[i] for i in np.nonzero(np.abs(directions[k]) > 1e-9 * np.abs(directions[k]).max())[0]]
        others = [x for x in moved if x != labels[p[k]]]
        names.append(labels[p[k]] + (f" (with {', '.join(others)})" if others else ""))
    details["pivots"] = [labels[i] for i in p]
    return ParameterBasis(J0, directions, functional, None, tuple(names), "span", False, details)


@dataclass(frozen=True, eq=False)
class ParameterRanges:
    """Per cell, the box of the parameters and the entry-wise bound of the residual.

    ``theta_lo``, ``theta_hi`` (n_cells, r): every ``theta(e, u)`` with ``(e, u)`` in cell c lies in
    that box; ``residual`` (n_cells, E): ``|R(e, u)| <= residual[c]`` entry by entry there.
    """

    basis: ParameterBasis
    theta_lo: np.ndarray
    theta_hi: np.ndarray
    residual: np.ndarray
    n_boxes: int
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)


def parameter_ranges(plant, bounds, basis, budget=DEFAULT_AFFINE_BUDGET):
    """The :class:`ParameterRanges` of ``basis`` on the cells of ``bounds``, by affine arithmetic on sub-boxes.

    The sub-box grid depends on the box only (not on the partition): a cell's ranges are the hull of
    those of the sub-boxes that meet it, so the cells of a finer partition that refines a coarser one
    never have larger ranges than their parent cell, nor than the whole box.

    Raises
    ------
    IntervalError
        The code needed (the Jacobians for found parameters, ``theta`` for declared ones) does not run
        on affine forms.
    """
    boxes = bounds.cell_boxes
    lo, hi = boxes[:, :, 0].min(axis=0), boxes[:, :, 1].max(axis=0)
    if basis.functional is not None:
        forms = entry_forms(plant, bounds.region, lo, hi, budget)
        x = forms.forms.shifted(basis.J0)
        theta = x.map(basis.functional)
        R = x.minus(theta.map(basis.directions.T))
        sub, n_boxes = forms.in_cells(boxes), forms.n_boxes
        r_lo, r_hi = R.bounds()
        res_sub = np.maximum(np.abs(r_lo), np.abs(r_hi))
    else:
        theta, sub, n_boxes = _theta_forms(plant, bounds, basis, lo, hi, budget)
        res_sub = np.zeros((n_boxes, basis.J0.size))
    t_lo, t_hi = theta.bounds()
    n_cells = boxes.shape[0]
    out_lo = np.empty((n_cells, basis.r))
    out_hi = np.empty((n_cells, basis.r))
    residual = np.empty((n_cells, basis.J0.size))
    for c in range(n_cells):
        s = sub[c]
        out_lo[c], out_hi[c] = t_lo[s].min(axis=0), t_hi[s].max(axis=0)
        residual[c] = res_sub[s].max(axis=0)
    return ParameterRanges(basis, out_lo, out_hi, residual, n_boxes)


def _theta_forms(plant, bounds, basis, lo, hi, budget):
    """The forms of a declared or symbolic ``theta(e, u)`` on the sub-boxes, and which sub-boxes meet each cell."""
    L, H, per_axis = sub_boxes(lo, hi, budget)
    X = affine_boxes(L, H)
    e, u = split_points(plant, bounds.region, X)
    try:
        with np.errstate(all="ignore"):
            th = np.asarray(basis.theta(e, u))
    except IntervalError:
        raise
    except Exception as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise IntervalError(f"theta does not run on affine forms ({type(exc).__name__}: {msg})") from None
    th = th.reshape(-1)
    if th.size != basis.r:
        raise IntervalError(f"theta returned {th.size} values on one point, expected {basis.r}")
    B = L.shape[0]
    parts = [affine_parts(x, B) for x in th.tolist()]
    center = np.stack([p[0] for p in parts], axis=1)
    indep = np.stack([p[2] + sum((np.abs(v) for v in p[1].values()), np.zeros(B)) for p in parts], axis=1)
    forms = Forms(center, np.zeros((B, basis.r, 0)), indep * (1 + 64 * 2.0**-52))
    boxes = EntryForms(np.stack([L, H], axis=-1), forms, per_axis)
    return forms, boxes.in_cells(bounds.cell_boxes), B


__all__ = [
    "DEFAULT_MAX_PARAMETERS",
    "DEFAULT_AFFINE_BUDGET",
    "ParameterRanges",
    "automatic_basis",
    "parameter_ranges",
]
