"""``certify``: one gain, one region, one level."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._bounds import JacobianBounds, as_bound_method
from ._gains import as_gains
from ._levels import make_level
from ._plant import Plant
from ._region import Box
from ._scope import resolve_scope, scoped
from ._weights import as_weights, weighted_loop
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


def certify(plant, K=None, region=None, level="paper", convention="theorem", scope=None, weights=None, **options):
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
    scope : {"plant", "model"}, optional
        What the certificate is about. "plant" (the default when the region
        has a ``w_box``): the plant with its actuators -- the level set of the
        storage is closed through the plant equation, proving that the inputs
        stay in ``region.u_box`` inside the magnitude limits, the rates within
        the rate limits and the errors in the region (the validity level is
        lowered until they do; ``gamma`` is the level's), so no limit is active;
        if no level closes, the certificate is not issued and ``reason`` says
        where it fails. A certificate about the plant must be a guarantee:
        ``scope="plant"`` with sampled Jacobian bounds (``bounds="sampled"``,
        ``"grid"``) is refused, and a region with a ``w_box`` then gives the
        model-scope certificate with the sampled caveat. "model" (the default
        otherwise, and always for convention "paper-code"): the level's
        inequality under the listed assumptions (u in the input box, or J_u
        frozen at ``u_ref``).
    weights : Weights, optional
        Weights on the performance output and on ``dw/dt``: gamma then bounds the
        gain from ``W_w dw/dt`` to ``W_s s``, ``W_s = diag(I, W_z)`` (see
        :class:`Weights`). They belong to the certificate, not to the plant: the
        loop and its trajectories are the same, only what gamma measures changes.
        The certificate states them first; identity weights are no weights.
    **options
        Passed to the level (e.g. ``m_method``, ``bounds``, ``partition``).

    Returns
    -------
    Certificate
        ``gamma`` is None unless the condition holds; ``reason`` says why;
        ``scope``, ``input_box``, ``state_box`` say what it is about.

    Raises
    ------
    InputError
        A bad argument; ``scope="plant"`` without ``region.w_box`` or ``region.u_box``, or with
        bounds that are sampled, not a guarantee.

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

    For the plant itself: an input box (over which J_u is bounded) and a disturbance amplitude bound.

    >>> region = REGIONS["Omega4"].with_u_box(([-0.2618, 0.8], [0.2618, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> p = mp.certify(uav_guidance(), K_STAR, region, level="lmi")
    >>> p.scope, round(p.gamma, 3), p.input_box[1].round(3).tolist()
    ('plant', 3.381, [0.132, 1.135])
    """
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    if K is None:
        if plant.reference_gains is None:
            raise InputError(f"K: plant '{plant.name}' has no reference gains; pass PIGains")
        K = plant.reference_gains
    gains = as_gains(K, plant)
    region = resolve_region(plant, region)
    weights = as_weights(weights, plant)
    if weights is not None:  # the same loop in the weighted coordinates; the certificate records the user's K, region
        loop, loop_gains, loop_region = weighted_loop(weights, plant, gains, region)
        cert = certify(loop, loop_gains, loop_region, level, convention, scope, **options)
        return replace(cert, K=gains, region=region, weights=weights)
    lvl = make_level(level, convention, **options)
    method = _closure_bounds(lvl)
    explicit_scope = scope is not None
    scope = resolve_scope(
        scope, region, getattr(lvl, "convention", convention), method.sound and method.between_samples
    )
    # Overflow inside an intermediate (huge gains) is judged by the level's own finiteness checks, in
    # its reason: no RuntimeWarning on top of it.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        cert = lvl.certify(plant, gains, region)
    if scope == "plant" and cert.caveat:  # sound bounds that fell back to samples on some entry
        if explicit_scope:
            raise InputError(f"bounds: a plant-scope certificate must be a guarantee; {cert.caveat}")
        scope = "model"
    return scoped(cert, plant, gains, region, scope, method)


def _closure_bounds(level):
    """The range method the closure bounds its Jacobians with: the level's own (sound ones), else "auto"."""
    bounds = getattr(level, "bounds", "auto")
    if isinstance(bounds, JacobianBounds):
        bounds = bounds.method
    return as_bound_method(bounds)


def with_gamma(certificate, gamma):
    """``certificate.with_gamma(gamma)`` (kept for scripts and tests that import it from here)."""
    return certificate.with_gamma(gamma)


def with_w_box(certificate, factor):
    """A copy of a plant-scope certificate whose claims are tested for a w_box ``factor`` times as large.

    NOT a certificate (its boxes were proven for the original w_box): the falsifier then searches the larger
    disturbance box, and a breach shows that the search has teeth.
    """
    region = certificate.region
    if certificate.scope != "plant" or region is None or region.w_box is None:
        raise InputError("certificate: only a plant-scope certificate has a w_box to scale")
    lo, hi = region.w_box
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return replace(certificate, region=region.with_w_box((mid - factor * half, mid + factor * half)))


def with_box_scale(certificate, factor):
    """A copy of a plant-scope certificate whose input and state boxes are scaled by ``factor`` about the closure's
    expansion point (``factor < 1``: a claim the proof does not support, to show that the falsifier catches a
    run leaving a box).
    """
    if certificate.scope != "plant" or certificate.closure is None or certificate.input_box is None:
        raise InputError("certificate: only a plant-scope certificate has input and state boxes to scale")
    z_ref = np.asarray(certificate.closure.details["z_ref"], dtype=float)
    n = certificate.state_box[0].size

    def scaled(box, ref):
        return ref + factor * (box[0] - ref), ref + factor * (box[1] - ref)

    return replace(
        certificate,
        input_box=scaled(certificate.input_box, z_ref[n:]),
        state_box=scaled(certificate.state_box, z_ref[:n]),
    )
