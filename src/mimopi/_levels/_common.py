"""What the levels' ``certify`` share: the origin's Lyapunov solution, the J_u probe, assumptions and reasons."""

from __future__ import annotations

import weakref

import numpy as np

from .._certificate import Certificate
from .._linalg import eigenvector_condition, lambda_max_sym, solve_lyapunov
from .._sdp import perturbation_bound


def _ju_varies_with_u(plant, region):
    """Whether J_u changes when u moves away from u_ref, on a few points of the region.

    A cheap probe, not a proof: it decides whether the frozen-J_u assumption deserves a
    warning, never whether a certificate is issued. It does not depend on K, so it is
    cached with the plant's bounds (certifying many gains on one region probes once).
    """
    lim = plant.limits
    key = (
        region.lo.tobytes(),
        region.hi.tobytes(),
        plant.u_ref.tobytes(),
        None if lim is None else (lim.u_min.tobytes(), lim.u_max.tobytes()),
    )
    return _per_plant_cached(plant, "ju_probe", key, lambda: _probe_ju(plant, region))


def _je_varies_with_u(plant, region):
    """Whether J_e changes when u moves away from u_ref (a robot arm's M(q)^-1 tau term), probed like J_u."""
    key = (region.lo.tobytes(), region.hi.tobytes(), plant.u_ref.tobytes())
    return _per_plant_cached(plant, "je_probe", key, lambda: _probe_ju(plant, region, "jac_e"))


def _probe_ju(plant, region, which="jac_u"):
    lim = plant.limits
    if lim is not None and np.all(np.isfinite(lim.u_min)) and np.all(np.isfinite(lim.u_max)):
        span = 0.5 * (np.asarray(lim.u_max, dtype=float) - np.asarray(lim.u_min, dtype=float))
    else:
        span = np.maximum(1.0, np.abs(plant.u_ref))
    e = np.array([np.zeros(plant.n), region.lo, region.hi, 0.5 * (region.lo + region.hi)])
    rng = np.random.default_rng(0)
    du = span * rng.uniform(-0.5, 0.5, size=(e.shape[0], plant.m))
    jac = getattr(plant, which)
    try:
        with np.errstate(all="ignore"):
            j0 = jac(e, np.tile(plant.u_ref, (e.shape[0], 1)))
            j1 = jac(e, plant.u_ref + du)
    except ValueError:
        return True  # J_u does not even exist off u_ref: certainly not constant in u
    scale = max(1.0, float(np.max(np.abs(j0))))
    return bool(np.max(np.abs(j1 - j0)) > 1e-9 * scale)


def _grid_caveat(n_points):
    return f"sampled, not a guarantee: the sup over the region is taken on {n_points} grid samples, not bounded"


def _je_note(plant, region):
    """The frozen-input note's addition when J_e itself depends on u ("" when it does not)."""
    if not _je_varies_with_u(plant, region):
        return ""
    return (
        "; J_e of this plant depends on u too (it is taken at u_ref as well), so without an input box the "
        "certificate is about the model frozen at u_ref in both Jacobians"
    )


def _base_assumptions(plant, region, n_points):
    return (
        f"the sup over the region is taken on {n_points} sampled points, not bounded over the continuous box",
        f"J_u is frozen at u_ref = {np.round(plant.u_ref, 6).tolist()} while u moves"
        + (
            "; J_u of this plant varies with u, so this is a statement about the frozen-J_u model, not the plant"
            if _ju_varies_with_u(plant, region)
            else ""
        )
        + _je_note(plant, region),
        "the trajectory stays in the region",
        "no actuator magnitude or rate limit is active",
    )


def _not_hurwitz(plant, gains, region, level, convention, alpha0, n_points, M=np.nan, M_method=""):
    return Certificate(
        feasible=False,
        gamma=None,
        L=np.nan,
        S=np.nan,
        M=float(M),
        R=np.nan,
        P=None,
        eps=None,
        level=level,
        convention=convention,
        reason=_not_hurwitz_reason(alpha0),
        alpha0=alpha0,
        M_method=M_method,
        K=gains,
        region=region,
        plant=plant.name,
        u_ref=tuple(plant.u_ref.tolist()),
        n_points=n_points,
        assumptions=_base_assumptions(plant, region, n_points),
        caveat=_grid_caveat(n_points),
    )


def _m_note(M, M_method, A0):
    """Say so when M_K is the exact sup because A_K(0) is nearly defective (kappa(V) unusable)."""
    if M_method != "exact":
        return ""
    kappa = float(eigenvector_condition(A0, "unit"))
    return (
        f"; M_K = {M:.4g} is the exact sup_t ||exp((A_K(0) - alpha I) t)||: A_K(0) is nearly defective "
        f"(eigenvector condition kappa(V) = {kappa:.3g})"
    )


def _check_failed_reason(what, check, P_tilde):
    """Why a storage failed the storage check (``verify_storage``): the numbers, and whether P~ was on shaky ground."""
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(P_tilde)) if np.isfinite(P_tilde).all() else float("inf")
    if check["worst_eig"] < -check["tolerance"] or not np.isfinite(check["worst_eig"]):
        # The eigenvalue passed; what failed is the arithmetic (an entry overflowed or is not finite).
        text = (
            f"the storage {what} cannot be checked in floating point: the dissipation LMI's entries overflow "
            "or are not finite (gains or Jacobians too large)"
        )
    else:
        text = (
            f"the storage {what} fails the direct check on the polytope: the dissipation LMI's largest eigenvalue "
            f"{check['worst_eig']:.3g} is not below -{check['tolerance']:.3g} (its rounding tolerance)"
        )
    if check.get("p_min_eig") is not None and not check["p_min_eig"] > 0:
        text += "; P is not positive definite"
    if cond > 1e8:
        text += (
            f"; P~ is ill-conditioned (condition number {cond:.3g}): the Lyapunov solution is too inaccurate "
            "to certify in floating point (level lmi may still succeed)"
        )
    return text


def _perturbation(P, poly):
    """Bound of ``dA^T P + P dA`` over the polytope's perturbations (``perturbation_bound``)."""
    E = None if poly.residual_matrix is None else poly.residual_matrix[None]
    return float(perturbation_bound(P[None], np.array([poly.residual]), E)[0])


def _grid_failed_reason(jb):
    return (
        f"the sampled bound of {', '.join(jb.failed)} failed its midpoint check (the curvature assumption is false there): "
        "refine the region samples or use interval bounds"
    )


_NO_FINITE_M = "no finite transient constant M_K: the rightmost eigenvalue of A_K(0) is defective"


def _lyapunov_at_origin(A0):
    """``P~`` with ``A_K(0)^T P~ + P~ A_K(0) + I = 0`` and ``R_K = 1 / lambda_max(P~)``."""
    P_tilde = solve_lyapunov(A0)
    return P_tilde, float(1.0 / lambda_max_sym(P_tilde))


def _decrease(P_tilde, V, dedup=True):
    """``min -lambda_max(A^T P~ + P~ A)`` over the vertices ``V``: the ``mu`` of the lyapunov level before residuals.

    ``P_tilde`` (..., q, q) and ``V`` (..., nv, q, q): one gain or a stack of gains.
    """
    P = P_tilde[..., None, :, :]
    return -lambda_max_sym(np.swapaxes(V, -1, -2) @ P + P @ V, dedup=dedup).max(axis=-1)


def _not_hurwitz_reason(alpha0):
    return (
        f"A_K(0) is not Hurwitz: spectral abscissa {alpha0:.6g} >= 0, so this K does not stabilise the loop "
        "linearised at the origin (check the signs: e = r - y, u = K_P e + K_I int e)"
    )


def _bound_word(jb):
    """How the condition was taken over the region, for the reason line (from the bounds' own soundness)."""
    if not jb.between_samples:
        return "sampled sup, not a bound"
    return "sound bound over the polytope" if jb.sound else "sampled ranges, not a guarantee"


def _sampled_caveat(jb):
    """The certificate's first line when its bounds rest on samples ("" when they are a guarantee)."""
    return "" if jb.sound else f"sampled, not a guarantee: {jb.not_guaranteed()}"


_PLANT_CACHE = weakref.WeakKeyDictionary()
_PLANT_CACHE_SIZE = 16


def _per_plant_cached(plant, kind, key, compute):
    """``compute()``, remembered for ``plant`` under ``(kind, key)``; at most ``_PLANT_CACHE_SIZE`` keys per kind, oldest out."""
    try:
        per_plant = _PLANT_CACHE.setdefault(plant, {})
    except TypeError:  # not weak-referenceable: no cache
        return compute()
    entries = per_plant.setdefault(kind, {})
    if key not in entries:
        if len(entries) >= _PLANT_CACHE_SIZE:
            entries.pop(next(iter(entries)))
        entries[key] = compute()
    return entries[key]
