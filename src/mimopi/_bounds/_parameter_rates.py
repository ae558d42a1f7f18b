"""Sound bounds of the parameters' slopes ``|d theta_k / d x_j|`` over a box, for bounding their rates.

The parameters ``theta(e, u)`` of a parameterisation (:mod:`mimopi._bounds._parameterisation`) move
along a trajectory at the rate ``d theta/dt = d theta/de de/dt + d theta/du du/dt``. The slopes are
enclosed by forward-mode differentiation on intervals (:mod:`mimopi._interval_dual`) on a grid of
sub-boxes: of the declared or symbolic ``theta`` code itself, or, for parameters that are linear
functionals of the Jacobian (``theta = F (J - J_0)``), of the plant's own ``jac_e``/``jac_u`` code
(the second derivatives of ``f``), mapped through ``|F|`` with outward rounding.
"""

from __future__ import annotations

import numpy as np

from .._interval import IntervalError
from .._interval_dual import dual_bounds, dual_inputs
from ..exceptions import InputError
from ._forms import dot_rounding, sub_boxes
from ._grid import split_points

#: Default number of sub-boxes of the interval differentiation (object arithmetic: kept small).
DEFAULT_RATE_BUDGET = 256

_EPS = 2.0**-52


def parameter_slopes(plant, bounds, basis, budget=DEFAULT_RATE_BUDGET):
    """``S`` (r, d) with ``|d theta_k / d x_j| <= S[k, j]`` on the whole box of ``bounds``.

    ``x`` are the coordinates of :attr:`JacobianBounds.cell_boxes`: ``e`` (n), then ``u`` (m) with an
    input box (without one, ``u = u_ref`` is frozen and only ``e`` moves the parameters).

    Parameters
    ----------
    plant : Plant
    bounds : JacobianBounds
    basis : ParameterBasis
    budget : int
        Sub-boxes of the interval differentiation.

    Returns
    -------
    ndarray (r, d)

    Raises
    ------
    InputError
        The code that defines ``theta`` (the declared ``theta``, or ``jac_e``/``jac_u`` for parameters
        found from the span) does not run on interval duals.
    """
    boxes = bounds.cell_boxes
    lo, hi = boxes[:, :, 0].min(axis=0), boxes[:, :, 1].max(axis=0)
    L, H, _ = sub_boxes(lo, hi, budget)
    d = lo.size
    X = dual_inputs(L, H)
    e, u = split_points(plant, bounds.region, X)
    try:
        if basis.functional is None:
            g_lo, g_hi = _slopes_of(basis.theta, "parameters.theta", e, u, (basis.r,), d)
            return _magnitude(g_lo, g_hi)
        n, m = plant.n, plant.m
        parts = []
        for name, fn, shape in (("jac_e", plant._jac_e_user, (n, n)), ("jac_u", plant._jac_u_user, (n, m))):
            if fn is None:
                raise IntervalError(f"the plant has no {name} code to differentiate")
            parts.append(_slopes_of(fn, name, e, u, shape, d))
    except IntervalError as exc:
        raise InputError(
            f"polytope: the rates of the parameters of plant '{plant.name}' cannot be bounded: {exc}"
        ) from None
    g_lo = np.concatenate([p[0] for p in parts], axis=1)  # (B, E, d)
    g_hi = np.concatenate([p[1] for p in parts], axis=1)
    mid, rad = 0.5 * g_lo + 0.5 * g_hi, np.nextafter(0.5 * g_hi - 0.5 * g_lo, np.inf)
    rad = np.maximum(rad, np.maximum(g_hi - mid, mid - g_lo))
    F = np.abs(basis.functional)  # (r, E)
    bound = np.abs(np.einsum("ke,bej->bkj", basis.functional, mid)) + np.einsum("ke,bej->bkj", F, rad)
    bound = bound + dot_rounding(F.shape[1]) * np.einsum("ke,bej->bkj", F, np.abs(mid) + rad)
    return np.nextafter(bound.max(axis=0) * (1 + 4 * _EPS), np.inf)


def _slopes_of(fn, name, e, u, shape, d):
    """Interval enclosures ``(lo, hi)`` (B, prod(shape), d) of the partial derivatives of ``fn``'s outputs."""
    B = e.shape[0]
    try:
        with np.errstate(all="ignore"):
            out = np.asarray(fn(e, u), dtype=object)
        if out.size != B * int(np.prod(shape)):
            raise IntervalError(f"returned shape {out.shape}, expected {(B,) + tuple(shape)}")
        _, _, g_lo, g_hi = dual_bounds(out.reshape(B, -1), d)
    except IntervalError as exc:
        raise IntervalError(f"{name} does not run on interval duals ({exc})") from None
    except Exception as exc:  # any failure means: this code does not run on interval duals
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise IntervalError(f"{name} does not run on interval duals ({type(exc).__name__}: {msg})") from None
    if not (np.isfinite(g_lo).all() and np.isfinite(g_hi).all()):
        raise IntervalError(f"{name}: the derivative enclosure is not finite on the box")
    return g_lo, g_hi


def _magnitude(g_lo, g_hi):
    """``max |g|`` over the sub-boxes: (r, d) from enclosures (B, r, d)."""
    return np.maximum(np.abs(g_lo), np.abs(g_hi)).max(axis=0)


__all__ = ["DEFAULT_RATE_BUDGET", "parameter_slopes"]
