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

from .._affine import Affine, affine_boxes, affine_parts
from .._jacobian_parameters import ParameterBasis
from ._forms import Forms, dot_rounding, entry_forms, run_on_affine, sub_boxes, sub_boxes_in_cells
from ._grid import entry_labels, split_points

#: Parameters at most, by default: 2^10 = 1024 vertices per cell. The lmi level solves its SDP on an active set
#: of them (a few dozen), so keeping more of the physics' directions as parameters costs little, while every
#: direction left out joins the norm-bounded residual, which enters every vertex (the two-link arm: 6 parameters
#: certify up to 0.325 of its default box, 10 certify the whole box).
DEFAULT_MAX_PARAMETERS = 10

#: lmi-pd's default: each parameter adds a symmetric matrix variable P_k and doubles the corner LMIs.
DEFAULT_PD_MAX_PARAMETERS = 6

#: Default number of sub-boxes of the affine evaluation.
DEFAULT_AFFINE_BUDGET = 4096

#: Singular values below this fraction of the largest are treated as zero (the numerical rank of the variations).
RANK_TOL = 1e-9

_EPS = 2.0**-52


#: How the found parameters are oriented in their span (see :func:`automatic_basis`).
COORDINATES = ("entries", "principal")

#: Entries whose sampled spread is below this fraction of the largest one are not scaled up to it in the
#: principal axes (they would promote rounding noise to a direction of its own).
SPREAD_FLOOR = 1e-3


def automatic_basis(values, J0, n, m, max_parameters=DEFAULT_MAX_PARAMETERS, coordinates="entries"):
    """The span of the sampled variations ``values - J0`` (N, E), with r coordinates chosen by ``coordinates``.

    The span is that of the leading right singular vectors ``V_r`` (r the numerical rank, at most
    ``max_parameters``). ``coordinates="entries"``: within it, a column-pivoted QR of ``V_r^T`` picks r
    entries that are well independent (an interpolative decomposition): ``E = V_r V_r[p]^-1`` has the
    identity at those entries, so ``theta_k`` is entry ``p_k`` of the projection of ``J - J0`` on the span
    (``theta = V_r[p] V_r^T (J - J0)``) and ``R = (I - V_r V_r^T)(J - J0)``. When the entries vary
    independently this is the box of their ranges; when several share a physical quantity, r is the
    number of quantities. ``coordinates="principal"``: the same span, along the principal axes of the
    variations with each entry scaled by its sampled spread (so that the entries' units do not matter):
    where the variations fill a curved set of lower dimension (the Jacobian a nonlinear function of fewer
    quantities), the box of these coordinates is thin along the axes of little spread, while every
    entry's own range is wide.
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
        "coordinates": coordinates,
    }
    if r == 0:
        E = np.zeros((0, D.shape[1]))
        return ParameterBasis(J0, E, E, None, (), "span", False, details)
    Vr = Vt[:r].T  # (E, r)
    if coordinates == "principal":
        directions, functional, names = _principal_axes(D, Vr, labels)
        return ParameterBasis(J0, directions, functional, None, names, "span", False, details)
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


def _principal_axes(D, Vr, labels):
    """``(directions, functional, labels)``: the principal axes within the span ``V_r`` of ``D``, entries scaled by spread.

    With ``c = V_r^T (J - J0)`` the span's coordinates and ``G = V_r^T diag(1/s^2) V_r = L L^T`` the
    metric of the scaled entries on it, the axes ``Q`` are the right singular vectors of ``D V_r L``:
    ``theta = Q^T L^T c``, ``J - J0 = V_r L^-T Q theta`` on the span (the span, and so the residual, is
    that of the entry coordinates; only the box's orientation differs).
    """
    spread = D.std(axis=0)
    scale = np.maximum(spread, SPREAD_FLOOR * spread.max())
    L = np.linalg.cholesky(Vr.T @ (Vr / scale[:, None] ** 2))
    _, _, Qt = np.linalg.svd((D @ Vr) @ L, full_matrices=False)
    functional = Qt @ L.T @ Vr.T  # (r, E)
    directions = (Vr @ np.linalg.solve(L.T, Qt.T)).T  # (r, E)
    names = []
    for k in range(Vr.shape[1]):
        w = directions[k] / scale  # the axis in scaled entries
        top = np.argsort(-np.abs(w))[:3]
        names.append(f"axis {k + 1} ({', '.join(labels[i] for i in top)}, ...)")
    return directions, functional, tuple(names)


@dataclass(frozen=True, eq=False)
class ParameterRanges:
    """Per cell, the box of the parameters and the entry-wise bound of the residual.

    ``theta_lo``, ``theta_hi`` (n_cells, r): every ``theta(e, u)`` with ``(e, u)`` in cell c lies in
    that box; ``residual`` (n_cells, E): ``|R(e, u)| <= residual[c]`` entry by entry there;
    ``hull_lo``, ``hull_hi`` (r,): the box over all sub-boxes, before the cells' boxes are intersected
    with the entries' own ranges -- the same for every partition of the box.
    """

    basis: ParameterBasis
    theta_lo: np.ndarray
    theta_hi: np.ndarray
    residual: np.ndarray
    n_boxes: int
    hull_lo: np.ndarray | None = None
    hull_hi: np.ndarray | None = None
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)


def parameter_ranges(plant, bounds, basis, budget=DEFAULT_AFFINE_BUDGET, forms=None):
    """The :class:`ParameterRanges` of ``basis`` on the cells of ``bounds``, by affine arithmetic on sub-boxes.

    The sub-box grid depends on the box only (not on the partition): a cell's ranges are the hull of
    those of the sub-boxes that meet it, so the cells of a finer partition that refines a coarser one
    never have larger ranges than their parent cell, nor than the whole box.

    Raises
    ------
    IntervalError
        The code needed (the Jacobians for found parameters, ``theta`` for declared ones) does not run
        on affine forms.

    ``forms``, the :func:`box_entry_forms` of ``bounds``, saves running the Jacobian code again when
    several bases of the same bounds are compared.
    """
    boxes = bounds.cell_boxes
    if basis.functional is not None:
        forms = box_entry_forms(plant, bounds, budget) if forms is None else forms
        x = forms.forms.shifted(basis.J0)
        theta = x.map(basis.functional)
        R = x.minus(theta.map(basis.directions.T))
        sub, n_boxes = sub_boxes_in_cells(forms.boxes, boxes), forms.n_boxes
        r_lo, r_hi = R.bounds()
        res_sub = np.maximum(np.abs(r_lo), np.abs(r_hi))
    else:
        lo, hi = boxes[:, :, 0].min(axis=0), boxes[:, :, 1].max(axis=0)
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
    if basis.functional is not None and bounds.sound:
        # Both enclose theta on the cell, so their intersection does: the affine route keeps the entries'
        # correlation, the entries' own ranges are tighter where the affine form of a steep function is wide.
        i_lo, i_hi = _functional_of_ranges(basis.functional, bounds.cell_lo - basis.J0, bounds.cell_hi - basis.J0)
        out_lo, out_hi = np.maximum(out_lo, i_lo), np.minimum(out_hi, i_hi)
    return ParameterRanges(basis, out_lo, out_hi, residual, n_boxes, t_lo.min(axis=0), t_hi.max(axis=0))


def box_entry_forms(plant, bounds, budget=DEFAULT_AFFINE_BUDGET):
    """The :class:`EntryForms` of the plant's Jacobian code on ``budget`` sub-boxes of the whole box of ``bounds``."""
    boxes = bounds.cell_boxes
    return entry_forms(plant, bounds.region, boxes[:, :, 0].min(axis=0), boxes[:, :, 1].max(axis=0), budget)


def _functional_of_ranges(F, lo, hi):
    """Outward-rounded ``[F x]`` for ``x`` in the boxes ``[lo[c], hi[c]]`` (n_cells, E): (n_cells, r) twice."""
    lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)  # the shift by J_0 was rounded
    mid, rad = 0.5 * lo + 0.5 * hi, 0.5 * hi - 0.5 * lo
    rad = np.nextafter(np.maximum(rad, np.maximum(hi - mid, mid - lo)), np.inf)
    center, spread = mid @ F.T, rad @ np.abs(F).T
    err = dot_rounding(F.shape[1]) * (np.abs(mid) @ np.abs(F).T + spread)
    pad = np.nextafter(spread + err, np.inf) * (1 + 4 * _EPS)
    return np.nextafter(center - pad, -np.inf), np.nextafter(center + pad, np.inf)


def _theta_forms(plant, bounds, basis, lo, hi, budget):
    """The forms of a declared or symbolic ``theta(e, u)`` on the sub-boxes, and which sub-boxes meet each cell."""
    L, H, _ = sub_boxes(lo, hi, budget)
    e, u = split_points(plant, bounds.region, affine_boxes(L, H))
    th = run_on_affine(basis.theta, "parameters.theta", e, u, (basis.r,))
    B = L.shape[0]
    # The parameters' correlations are not needed (no residual is formed from them): each is its own range.
    ranges = [x.range() if isinstance(x, Affine) else (affine_parts(x, B)[0],) * 2 for x in th]
    lo, hi = np.stack([r[0] for r in ranges], axis=1), np.stack([r[1] for r in ranges], axis=1)
    center = 0.5 * lo + 0.5 * hi
    radius = np.nextafter(np.maximum(hi - center, center - lo), np.inf)
    forms = Forms(center, np.zeros((B, basis.r, 0)), radius)
    return forms, sub_boxes_in_cells(np.stack([L, H], axis=-1), bounds.cell_boxes), B


__all__ = [
    "DEFAULT_MAX_PARAMETERS",
    "DEFAULT_PD_MAX_PARAMETERS",
    "DEFAULT_AFFINE_BUDGET",
    "COORDINATES",
    "ParameterRanges",
    "automatic_basis",
    "box_entry_forms",
    "parameter_ranges",
]
