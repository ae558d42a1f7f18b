"""``certify``: one gain, one region, one level."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._gains import as_gains
from ._levels import make_level
from ._plant import Plant
from ._region import Box
from .exceptions import InputError, InputTypeError


def resolve_region(plant, region, name="region"):
    """``region``, or the plant's ``default_region`` when None, checked against the plant."""
    if region is None:
        if plant.default_region is None:
            raise InputError(f"{name}: plant '{plant.name}' has no default region; pass a Box")
        region = plant.default_region
    if not isinstance(region, Box):
        raise InputTypeError(f"{name}: expected a mimopi.Box, got {type(region).__name__}")
    return region.check_fits(plant, name)


def certify(plant, K=None, region=None, level="paper", convention="theorem", **options):
    """Certify that gains ``K`` make ``plant`` γ-dissipative on ``region``.

    Parameters
    ----------
    plant : Plant
        The controlled plant.
    K : PIGains or array (m, n + p), optional
        Default: the plant's ``reference_gains``.
    region : Box, optional
        Default: the plant's ``default_region``. With an input box
        (``region.with_u_box``) the sound levels cover ``J_u`` over it.
    level : {"paper", "lyapunov", "lmi"}, a registered name, or CertificateLevel
        Which sufficient condition to test: Theorem 1 with the closed form of
        eq. (EVPs) (:class:`PaperLevel`), the origin's Lyapunov matrix over the
        region (:class:`LyapunovLevel`) or the best quadratic storage, an SDP
        (:class:`LMILevel`); each at least as tight as the one before it.
    convention : {"theorem", "paper-code"}
        For level "paper": the sound reading of the text, or the conventions
        that reproduce the published numbers.
    **options
        Passed to the level (e.g. ``m_method``, ``bounds``, ``partition``).

    Returns
    -------
    Certificate
        ``gamma`` is None unless the condition holds; ``reason`` says why.

    See Also
    --------
    certify_many : many gains at once, the same numbers.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"], level="lyapunov")
    >>> c.feasible, round(c.gamma, 3)
    (True, 3.779)
    >>> print(c.reason)
    mu(Omega) = 0.715 > 0: P~ decreases along every A_K on the region (sound bound over the polytope)
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    if K is None:
        if plant.reference_gains is None:
            raise InputError(f"K: plant '{plant.name}' has no reference gains; pass PIGains")
        K = plant.reference_gains
    gains = as_gains(K, plant)
    region = resolve_region(plant, region)
    lvl = make_level(level, convention, **options)
    # Overflow inside an intermediate (huge gains) is judged by the level's own finiteness checks, in
    # its reason: no RuntimeWarning on top of it.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return lvl.certify(plant, gains, region)


def with_gamma(certificate, gamma):
    """A copy of a feasible certificate with another gamma (for tests of the checks).

    The validity region's gamma (its energy budget) follows; its level rho does not depend on gamma.
    """
    validity = certificate.validity
    if validity is not None:
        validity = replace(validity, gamma=float(gamma))
    return replace(certificate, gamma=float(gamma), validity=validity)
