"""Do the actuator rate limits hold on the validity region of a quadratic storage?"""

from __future__ import annotations

import numpy as np

from .._gains import as_gains
from .._limits import resolve_limits
from .._weights import storage_scaling


def _rate_limits(limits):
    """Symmetric rate bounds r_j = min(-du_min_j, du_max_j) (inf when unbounded)."""
    if limits is None:
        return None
    return np.minimum(-limits.du_min, limits.du_max)


def _box_halfwidths(region):
    """Half-widths of the largest origin-centred box inside the region."""
    return np.minimum(-region.lo, region.hi)


def _e_rows(plant):
    """Rows of s = [de/dt; C e] that hold e itself (C = I), or None."""
    C = plant.integral_outputs
    if C.shape == (plant.n, plant.n) and np.array_equal(C, np.eye(plant.n)):
        return np.arange(plant.n, 2 * plant.n)
    return None


def rate_limit_check(plant, K, region, P, limits="plant", level_set=None, weights=None):
    """Do the actuator rate limits hold on the validity region of a storage ``s^T P s``?

    The validity region is the largest level set ``{s : s^T P s <= rho}`` whose
    projection on e lies in the region (``rho = min_i h_i^2 / (P^-1)_kk``, ``h`` the
    half-widths of the largest origin-centred box in the region). On it
    ``max |u_dot_j| = max |K_j s| = sqrt(rho K_j P^-1 K_j^T)``. This is a check for
    a storage that decreases pointwise (levels lyapunov and lmi, and the LMI
    synthesis); the paper level's storage does not.

    Parameters
    ----------
    P : array (q, q)
        Positive definite storage matrix (its scale does not matter).
    level_set : float, optional
        Use ``{s^T P s <= level_set}`` instead of the largest one in the region.
    weights : Weights, optional
        ``P`` is a weighted certificate's storage of ``s~ = [de/dt; W_z C e]`` (``Certificate.weights``):
        it is the storage ``s^T (T P T) s``, ``T = diag(I, W_z)``, of the same loop.

    Returns
    -------
    dict
        ``available``, ``rho``, ``e_halfwidths`` (projection of the set on e),
        ``max_rate``, ``rate_limit``, ``holds`` (all channels), ``holds_channel``; or
        ``available=False`` and the ``reason``.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> from mimopi._tuning import rate_limit_check
    >>> uav = uav_guidance()
    >>> c = mp.certify(uav, K_STAR, REGIONS["Omega1"], level="lyapunov")
    >>> out = rate_limit_check(uav, K_STAR, REGIONS["Omega1"], c.P)
    >>> out["holds"], [round(r, 2) for r in out["max_rate"]]
    (False, [1.11, 1.15])
    """
    gains = as_gains(K, plant)
    if weights is not None:
        T = storage_scaling(weights, plant)
        P = T @ np.asarray(P, dtype=float) @ T
    limits = resolve_limits(plant, limits)
    r = _rate_limits(limits)
    if r is None or not np.isfinite(r).any():
        return {"available": False, "reason": "the plant has no rate limits"}
    rows = _e_rows(plant)
    if rows is None:
        return {"available": False, "reason": "integral_outputs C is not the identity: the region does not bound s"}
    P = np.asarray(P, dtype=float)
    try:
        np.linalg.cholesky(0.5 * (P + P.T))
    except np.linalg.LinAlgError:
        return {"available": False, "reason": "the storage matrix is not positive definite"}
    Xe = np.linalg.inv(0.5 * (P + P.T))
    h = _box_halfwidths(region)
    diag = np.diag(Xe)[rows]
    rho = float(np.min(h**2 / diag)) if level_set is None else float(level_set)
    Km = gains.K
    rate = np.sqrt(rho * np.einsum("jq,qr,jr->j", Km, Xe, Km))
    holds_ch = rate <= r * (1 + 1e-9)
    return {
        "available": True,
        "rho": rho,
        "e_halfwidths": np.sqrt(rho * diag).tolist(),
        "max_rate": rate.tolist(),
        "rate_limit": r.tolist(),
        "holds_channel": holds_ch.tolist(),
        "holds": bool(holds_ch.all()),
    }


def _pointwise_storage(certificates):
    """A storage that decreases pointwise on the region: the lmi level's, else the lyapunov level's."""
    for name in ("lmi", "lyapunov"):
        c = certificates.get(name)
        if c is not None and c.feasible and c.P is not None:
            return name, c.P
    return None, None


__all__ = ["rate_limit_check"]
