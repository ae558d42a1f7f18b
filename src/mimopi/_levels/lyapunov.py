"""Level ``lyapunov``: the origin's Lyapunov matrix P~ tested over the whole polytope, for one gain and batched."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._gains import as_gains
from .._linalg import spectral_norm
from .._sdp import perturbation_bound
from ._batched import GroupCondition, SoundKernel
from ._common import (
    _bound_word,
    _decrease,
    _grid_failed_reason,
    _lyapunov_at_origin,
    _not_hurwitz_reason,
    _perturbation,
)
from ._sound import _SoundLevel


class LyapunovLevel(_SoundLevel):
    """Test ``P~`` directly over the polytope that contains every ``A_K(e, u)``.

    ``mu(Omega) = min -lambda_max(A^T P~ + P~ A)`` over the polytope
    (``P~`` solves ``A_K(0)^T P~ + P~ A_K(0) + I = 0``): ``lambda_max`` is convex
    in A, so the minimum is at a vertex (minus a bound of the residual's
    ``dA^T P~ + P~ dA``). If ``mu > 0``, ``P = (2 / mu) P~`` and
    ``gamma = 2 ||P~ G|| / mu``, checked on the polytope. No ``M_K`` is needed.
    ``L`` reports ``-mu``.

    Parameters
    ----------
    bounds : {"auto", "interval", "sampled", "grid"}, BoundMethod or JacobianBounds
        How the varying Jacobian entries are bounded (:func:`mimopi.jacobian_bounds`);
        ``"grid"`` is the paper's sampled sup (NOT a guarantee): the samples are
        then the vertices. A precomputed :class:`~mimopi.JacobianBounds` for the
        same region is reused as is.
    max_vertices : int
        Cap on the vertices of the default polytope (:class:`~mimopi.AutoPolytope`): of its
        per-entry box, and when given, of its parameterised polytope too (by default that one
        keeps every cell's corners, up to 2^17); what lies beyond it is bounded in norm (the
        reason says so).
    include_rates : bool
        Shrink the validity region so the plant's rate limits cannot be active.
    partition : int or sequence of int
        Cells per axis of the (e, u) box (a union of polytopes, tighter).
    u_samples : int
        Points per input axis of the bounding grid.
    safety : float
        Factor on the sampled curvature of the sampled bounds.
    interval_budget : int
        Sub-boxes of the interval evaluation.
    polytope : PolytopeMethod, optional
        How the polytope is built from the bounds; default ``AutoPolytope(max_vertices)`` (the
        parameterised polytope where entries share parameters, else the box of entry ranges).

    See Also
    --------
    certify : ``certify(plant, K, region, level="lyapunov")``.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.LyapunovLevel().certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
    >>> c.feasible, round(c.gamma, 3), round(-c.L, 4)
    (True, 3.779, 0.715)
    """

    name = "lyapunov"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        setup = self._prepare(plant, gains, region)
        A0, poly, alpha0 = setup.A0, setup.polytope, setup.alpha0
        if not alpha0 < 0:
            return self._result(plant, gains, region, setup, feasible=False, reason=_not_hurwitz_reason(alpha0))
        P_tilde, R = _lyapunov_at_origin(A0)
        mu_grid = float(_decrease(P_tilde, setup.A_grid))
        mu = mu_grid if poly.sampled else float(_decrease(P_tilde, poly.vertices)) - _perturbation(P_tilde, poly)
        closed = 2.0 * float(spectral_norm(P_tilde @ setup.G)) / mu if mu > 0 else None
        details = {"mu": mu, "mu_sampled": mu_grid}
        fields = dict(L=-mu, R=R, P_tilde=P_tilde, closed_form_gamma=closed, details=details)
        if setup.bounds.failed:
            return self._result(
                plant, gains, region, setup, feasible=False, reason=_grid_failed_reason(setup.bounds), **fields
            )
        if not mu > 0:
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=False,
                reason=f"mu(Omega) = {mu:.4g} <= 0: P~ is not a common Lyapunov matrix on the region "
                f"({_bound_word(setup.bounds)})",
                **fields,
            )
        return self._checked_result(
            plant,
            gains,
            region,
            setup,
            (2.0 / mu) * P_tilde,
            closed,
            what="(2/mu) P~",
            reason=f"mu(Omega) = {mu:.4g} > 0: P~ decreases along every A_K on the region ({_bound_word(setup.bounds)})",
            **fields,
        )

    def batch_kernel(self, plant, region):
        return self._sound_kernel(_LyapunovKernel, plant, region)


@dataclass(frozen=True, eq=False)
class _LyapunovKernel(SoundKernel):
    """:meth:`LyapunovLevel.certify` for a chunk of gains."""

    def condition(self, o, M, group, alpha_sup, PG_norm):
        P = o.P_tilde[group.index]
        mu = _decrease(P, group.vertices, dedup=False)
        if self.polytope is not None:
            mu = mu - perturbation_bound(P, group.residual, group.residual_matrix)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            closed = np.where(mu > 0, 2.0 * PG_norm / mu, np.nan)
            storage = (2.0 / mu)[:, None, None] * P
        return GroupCondition(L=-mu, S=np.full(mu.shape, np.nan), closed=closed, P=storage, holds=mu > 0)
