"""Level ``paper``: the paper's Theorem 1 with the closed form of eq. (EVPs), for one gain and batched."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._certificate import Certificate
from .._closedloop import check_disturbance_enters, closed_loop_at_origin, compose, distinct_jacobians
from .._gains import as_gains
from .._indices import CONVENTIONS, lk_excess, lk_field, squares, transient_method
from .._linalg import lambda_max_sym, lyapunov_paper_code, spectral_abscissa, spectral_norm, transient_constant
from .._validation import check_choice
from ..exceptions import InputError
from ._batched import GroupCondition, OriginJacobians, SoundKernel, by_eigen_type, transient_constants
from ._common import (
    _NO_FINITE_M,
    _base_assumptions,
    _bound_word,
    _grid_caveat,
    _grid_failed_reason,
    _lyapunov_at_origin,
    _m_note,
    _not_hurwitz,
    _not_hurwitz_reason,
)
from ._kernel import BatchColumns, BatchKernel
from ._sound import _SoundLevel


class PaperLevel(_SoundLevel):
    """The paper's Theorem 1 with the closed form of eq. (EVPs).

    ``L_K(Omega) = sup alpha(A_K(e)) + S_K(Omega)``; if negative,
    ``gamma = 2 (1 - S/L) ||P~ G||`` with storage ``P = 2 (1 - S/L) P~``
    (``P~`` solves ``A_K(0)^T P~ + P~ A_K(0) + I = 0``).

    With ``convention="theorem"`` (default) ``S_K`` is a sound bound: the
    maximum of ``||A - A_K(0)|| M_K^2`` over the vertices of the polytope that
    contains every ``A_K(e, u)`` (the norm is convex in A). ``sup alpha`` is
    taken on samples (it is not convex) -- which is enough: the proof needs
    only ``k = |a| / (|a| - S)`` with ``a = alpha(A_K(0))``, and the paper's
    ``1 - S/L`` is at least that whenever the origin is a sample. Finally the
    storage ``(P, gamma)`` is checked directly on the polytope.

    Parameters
    ----------
    convention : {"theorem", "paper-code"}
        ``"paper-code"`` reproduces the published numbers: ``M_K`` from
        eigenvectors scaled to last entry 1, ``L`` the max of the pointwise
        ``L_K(e)`` over the region samples (``J_u`` at ``u_ref``), and
        ``gamma = |2 (1 - S/L)| lambda_max(P_c)`` with ``A P_c + P_c A^T + I = 0``.
        Not a certificate.
    m_method : {"auto", "unit", "last", "exact"}, optional
        Override how ``M_K`` is computed (:func:`mimopi.transient_constant`).
    bounds : {"auto", "interval", "sampled", "grid"}, BoundMethod or JacobianBounds, optional
        How the Jacobian entries are bounded (default "auto"; convention
        "theorem" only, as are the other options).
    **options
        ``max_vertices``, ``include_rates``, ``partition``, ``u_samples``,
        ``safety``, ``interval_budget``, ``polytope``: see :class:`LyapunovLevel`.

    See Also
    --------
    certify : ``certify(plant, K, region, level="paper")``.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.PaperLevel().certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
    >>> c.feasible, round(c.gamma, 2)
    (True, 10.56)
    >>> round(mp.PaperLevel(convention="paper-code").certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).gamma, 2)
    16.0
    """

    name = "paper"
    conventions = CONVENTIONS

    def __init__(self, convention="theorem", m_method=None, bounds=None, **options):
        self.convention = check_choice(convention, "convention", CONVENTIONS)
        self.m_method = transient_method(convention, m_method)
        if convention == "paper-code":
            if bounds not in (None, "grid") or options:
                raise InputError(
                    "bounds: convention 'paper-code' reproduces the paper's grid sup; it takes no bound options"
                )
            bounds = "grid"
        super().__init__(bounds="auto" if bounds is None else bounds, **options)

    def __repr__(self):
        return f"PaperLevel(convention={self.convention!r}, m_method={self.m_method!r}, bounds={self.bound_method!r})"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        if self.convention == "paper-code":
            return self._certify_paper_code(plant, gains, region)
        setup = self._prepare(plant, gains, region)
        A0, poly, alpha0 = setup.A0, setup.polytope, setup.alpha0
        M, M_method = transient_constant(A0, self.m_method)
        M, M_method = float(M), str(M_method)
        if not alpha0 < 0:
            return self._result(
                plant, gains, region, setup, feasible=False, M=M, M_method=M_method, reason=_not_hurwitz_reason(alpha0)
            )
        P_tilde, R = _lyapunov_at_origin(A0)
        alpha = setup.alpha_grid
        alpha_sup = float(alpha.max())
        fields = dict(M=M, R=R, M_method=M_method, P_tilde=P_tilde, alpha_sup=alpha_sup)
        if not np.isfinite(M):
            return self._result(
                plant, gains, region, setup, feasible=False, L=np.nan, S=np.nan, reason=_NO_FINITE_M, **fields
            )
        excess = lk_excess(setup.A_grid, A0, M)
        S = float(_polytope_excess(poly.vertices, A0, poly.residual, M, poly.exact))
        L, factor, closed = (float(x) for x in _closed_form(alpha_sup, S, spectral_norm(P_tilde @ setup.G)))
        details = {
            "pointwise_L_max": float((alpha + excess).max()),
            "factor_1_minus_S_over_L": factor,
            "S_sampled": float(excess.max()),
            "S_bound": S,
        }
        if abs(alpha0) > S:
            # The proof's own factor |a| / (|a| - S) (a = alpha(A_K(0))): also valid, never larger.
            details["gamma_alpha0_factor"] = (
                2.0 * abs(alpha0) / (abs(alpha0) - S) * float(spectral_norm(P_tilde @ setup.G))
            )
        # 1 - S/L < 0 where L > 0: the expression is then no gamma of anything, and is not reported as one.
        fields.update(
            L=L, S=S, closed_form_gamma=closed if np.isfinite(closed) and closed > 0 else None, details=details
        )
        if setup.bounds.failed:
            return self._result(
                plant, gains, region, setup, feasible=False, reason=_grid_failed_reason(setup.bounds), **fields
            )
        if not L < 0:
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=False,
                reason=(
                    f"L_K(Omega) = {L:.4g} >= 0: Theorem 1's condition fails on the region "
                    f"(sup alpha = {alpha_sup:.4g}, S_K = {S:.4g}){_m_note(M, M_method, A0)}"
                ),
                **fields,
            )
        return self._checked_result(
            plant,
            gains,
            region,
            setup,
            2.0 * factor * P_tilde,
            closed,
            what="P = 2 (1 - S/L) P~",
            reason=(
                f"L_K(Omega) = {L:.4g} < 0 (sup alpha = {alpha_sup:.4g}, S_K = {S:.4g}, {_bound_word(setup.bounds)})"
                f"{_m_note(M, M_method, A0)}"
            ),
            **fields,
        )

    def _certify_paper_code(self, plant, gains, region):
        if region.u_box is not None:
            raise InputError("region: convention 'paper-code' freezes J_u at u_ref as the paper does; drop the u_box")
        check_disturbance_enters(plant)
        pts = region.grid()
        Je, Ju = plant.jacobians(pts, None)
        A = compose(Je, Ju, plant.integral_outputs, gains.K)
        A0 = closed_loop_at_origin(plant, gains.K)
        n_points = pts.shape[0]
        alpha0 = float(spectral_abscissa(A0))
        M, M_method = transient_constant(A0, self.m_method)
        M, M_method = float(M), str(M_method)
        if not alpha0 < 0:
            return _not_hurwitz(plant, gains, region, self.name, self.convention, alpha0, n_points, M, M_method)
        P_tilde, R = _lyapunov_at_origin(A0)
        alpha_sup, S, L = (float(x) for x in _paper_code_terms(*_paper_code_field(A, A0, M)))
        common = dict(
            L=L,
            S=S,
            M=M,
            R=R,
            level=self.name,
            convention=self.convention,
            alpha0=alpha0,
            alpha_sup=alpha_sup,
            M_method=M_method,
            P_tilde=P_tilde,
            K=gains,
            region=region,
            plant=plant.name,
            u_ref=tuple(plant.u_ref.tolist()),
            n_points=n_points,
            assumptions=_base_assumptions(plant, region, n_points),
            caveat=_grid_caveat(n_points),
        )
        if not np.isfinite(M):
            return Certificate(feasible=False, gamma=None, P=None, eps=None, reason=_NO_FINITE_M, **common)
        factor = float(_factor(L, S))
        closed = abs(2.0 * factor) * float(lambda_max_sym(lyapunov_paper_code(A0)))
        details = {"pointwise_L_max": L, "factor_1_minus_S_over_L": factor}
        if not L < 0:
            return Certificate(
                feasible=False,
                gamma=None,
                P=None,
                eps=None,
                reason=(
                    f"L_K(Omega) = {L:.4g} >= 0: Theorem 1's condition fails on the region "
                    f"(sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})"
                ),
                closed_form_gamma=closed if np.isfinite(closed) else None,
                details=details,
                **common,
            )
        return Certificate(
            feasible=True,
            gamma=float(closed),
            P=2.0 * factor * P_tilde,
            eps=2.0,
            reason=f"L_K(Omega) = {L:.4g} < 0 (sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})",
            closed_form_gamma=float(closed),
            details=details,
            **common,
        )

    def batch_kernel(self, plant, region):
        """The part of this level's certificates on ``region`` that does not depend on the gains.

        Convention "theorem": the bounds and polytope ingredients of the sound condition; "paper-code": the
        distinct ``(J_e, J_u)`` of the region's samples (with an input box, which this convention refuses,
        the default loop over :meth:`certify`, so that each gain gets its error).

        Parameters
        ----------
        plant : Plant
            The controlled plant.
        region : Box
            The region of the certificates.

        Returns
        -------
        BatchKernel
            ``kernel(K)`` certifies gains ``K`` (NK, m, q), equal to :meth:`certify` per gain.
        """
        if self.convention == "theorem":
            return self._sound_kernel(_PaperKernel, plant, region, m_method=self.m_method)
        if region.u_box is not None:
            return super().batch_kernel(plant, region)  # certify refuses it (J_u frozen at u_ref): its error, per gain
        pts = region.grid()
        Je, Ju, _ = distinct_jacobians(*plant.jacobians(pts, None))
        return _PaperCodeKernel(
            origin=OriginJacobians.of(plant),
            Je=Je,
            Ju=Ju,
            C=np.array(plant.integral_outputs, dtype=float),
            m_method=self.m_method,
            n_points=pts.shape[0],
            n_distinct=Je.shape[0],
        )


# ----------------------------------------------------------- the formulas, for one gain and for stacks
def _factor(L, S):
    """``1 - S/L`` (inf where ``L = 0``)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.where(L != 0, 1.0 - S / L, np.inf)


def _closed_form(alpha_sup, S, PG_norm):
    """Theorem 1's ``L = sup alpha + S``, the factor ``1 - S/L`` and ``gamma = 2 (1 - S/L) ||P~ G||``."""
    L = alpha_sup + S
    factor = _factor(L, S)
    with np.errstate(invalid="ignore", over="ignore"):
        return L, factor, 2.0 * factor * PG_norm


def _polytope_excess(V, A0, residual, M, exact, dedup=True):
    """The sound ``S_K``: ``max ||V_i - A_K(0)|| M^2`` over the vertices, plus the residual and rounded up unless exact.

    ``V`` (..., nv, q, q), ``A0`` (..., q, q), ``residual`` and ``M`` (...). The
    rounding is monotone, so ``max(x_i) M^2 = max(x_i M^2)``: with exact
    vertices this is the sampled max of the excess, bit for bit.
    """
    norm = spectral_norm(V - A0[..., None, :, :], dedup=dedup).max(axis=-1)
    M2 = squares(M)
    with np.errstate(invalid="ignore", over="ignore"):
        return norm * M2 if exact else np.nextafter((norm + residual) * M2, np.inf)


def _paper_code_field(A, A0, M, dedup=True):
    """``alpha(A)`` and the excess of the paper's code: ``L_K(e)`` is infinite where there is no finite ``M_K``."""
    alpha, excess = lk_field(A, A0, M, dedup)
    return alpha, np.where(np.isfinite(np.asarray(M, dtype=float))[..., None], excess, np.inf)


def _paper_code_terms(alpha, excess):
    """``sup alpha``, ``S = max excess`` and ``L = max (alpha + excess)`` over the samples (the last axis)."""
    return alpha.max(axis=-1), excess.max(axis=-1), (alpha + excess).max(axis=-1)


@dataclass(frozen=True, eq=False)
class _PaperKernel(SoundKernel):
    """Convention "theorem", batched: :meth:`PaperLevel.certify` for a chunk of gains."""

    m_method: str = "auto"

    def transient(self, o):
        M, _ = transient_constants(o.A0, self.m_method, real=o.real)
        return M, o.hurwitz & np.isfinite(M)

    def condition(self, o, M, group, alpha_sup, PG_norm):
        idx = group.index
        exact = self.polytope is None or self.polytope.exact
        S = _polytope_excess(group.vertices, o.A0[idx], group.residual, M[idx], exact, dedup=False)
        L, factor, closed = _closed_form(alpha_sup, S, PG_norm)
        with np.errstate(invalid="ignore", over="ignore"):
            P = (2.0 * factor)[:, None, None] * o.P_tilde[idx]
        return GroupCondition(L=L, S=S, closed=closed, P=P, holds=L < 0)


@dataclass(frozen=True, eq=False)
class _PaperCodeKernel(BatchKernel):
    """Convention "paper-code", batched: the distinct ``(J_e, J_u)`` of the region samples, ``L`` per gain."""

    origin: OriginJacobians
    Je: np.ndarray
    Ju: np.ndarray
    C: np.ndarray
    m_method: str
    n_points: int
    n_distinct: int

    def __call__(self, K):
        K = np.asarray(K, dtype=float)
        o = self.origin.at(K)
        M, _ = transient_constants(o.A0, self.m_method, real=o.real)
        alpha_sup, S, L = _paper_code_terms(
            *_paper_code_field(compose(self.Je, self.Ju, self.C, K), o.A0, M, dedup=False)
        )
        factor = _factor(L, S)
        P_code = np.where(
            o.hurwitz[:, None, None], by_eigen_type(lyapunov_paper_code, o.A0, real=o.real), np.eye(o.A0.shape[-1])
        )
        with np.errstate(invalid="ignore", over="ignore"):
            closed = np.abs(2.0 * factor) * lambda_max_sym(P_code, dedup=False)
        ok = o.hurwitz & np.isfinite(M)
        closed = np.where(ok & np.isfinite(closed), closed, np.nan)
        feasible = ok & (L < 0)
        nan = np.full(K.shape[0], np.nan)
        return BatchColumns(
            feasible=feasible,
            gamma=np.where(feasible, closed, np.inf),
            L=np.where(o.hurwitz, L, nan),
            S=np.where(o.hurwitz, S, nan),
            M=M,
            R=o.R,
            I=o.I,
            alpha0=o.alpha0,
            alpha_sup=np.where(o.hurwitz, alpha_sup, nan),
            closed_form_gamma=closed,
            n_points=self.n_points,
            n_distinct=self.n_distinct,
        )
