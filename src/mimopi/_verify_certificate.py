"""Re-verification of a certificate against its plant: :func:`verify_certificate`."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._certificate import Certificate
from ._certify import certify
from ._closedloop import disturbance_matrix
from ._closure import close_inputs
from ._plant import check_plant
from ._sdp import verify_storage
from ._validity import validity_region
from ._weights import weighted_loop
from .exceptions import InputTypeError, MimopiError


@dataclass(frozen=True)
class CertificateVerification:
    """The outcome of :func:`verify_certificate`.

    Attributes
    ----------
    ok : bool
        True when the certificate's ``(P, gamma)`` passes the dissipation inequality on the polytope
        recomputed from the plant (and its validity level is not above the one ``P`` gives), or when
        the certificate is not feasible (it claims nothing).
    reason : str
        One line: what was checked, or why it does not verify.
    gamma : float or None
        The gamma of the re-certification at the certificate's own level (None if not certified).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> cert = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega4"], level="lmi")
    >>> wide = mp.Certificate.from_dict({**cert.to_dict(), "region": REGIONS["Omega1"].to_dict()})
    >>> v = mp.verify_certificate(wide, uav_guidance())
    >>> v.ok, v.reason.split(":")[0]
    (False, 'does not verify')
    """

    ok: bool
    reason: str
    gamma: float | None = None


def _options_of(cert):
    """The level options recorded in the certificate's details (the bound method and partition)."""
    bounds = cert.details.get("bounds") if isinstance(cert.details, dict) else None
    if not isinstance(bounds, dict):
        return {}
    out = {}
    if isinstance(bounds.get("method"), str):
        out["bounds"] = bounds["method"]
    partition = (bounds.get("details") or {}).get("partition")
    if isinstance(partition, list) and partition and all(isinstance(x, int) and x >= 1 for x in partition):
        out["partition"] = tuple(partition)
    return out


def verify_certificate(certificate, plant):
    """Check a certificate, for instance one read from a file, against the plant it is about.

    The plant-free checks of :meth:`Certificate.storage_problems` run first; then the certificate's
    level re-certifies its gain on its region (and input box), and the certificate's own storage
    ``(P, gamma)`` must pass the numpy storage check (the dissipation LMI at every vertex of the
    recomputed polytope, its rounding margin and the polytope's residual included), and its validity
    level ``rho`` must not exceed the one its ``P`` gives on the region. Where the level works on
    samples only (no polytope), the re-certification must be feasible with a gamma no larger. For a
    plant-scope certificate its input and state box must close through the plant equation from its own
    ``P`` at its level and contain the boxes that closure gives.

    Parameters
    ----------
    certificate : Certificate
    plant : Plant
        The plant the certificate is about.

    Returns
    -------
    CertificateVerification

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> plant = uav_guidance()
    >>> cert = mp.certify(plant, K_STAR, REGIONS["Omega1"], level="lyapunov")
    >>> mp.verify_certificate(mp.Certificate.from_dict(cert.to_dict()), plant).ok
    True
    """
    if not isinstance(certificate, Certificate):
        raise InputTypeError(f"certificate: expected a mimopi.Certificate, got {type(certificate).__name__}")
    check_plant(plant)
    if not certificate.feasible:
        return CertificateVerification(True, "not feasible: the certificate claims nothing")
    problem = certificate.storage_problems()
    if problem:
        return CertificateVerification(False, f"does not verify: {problem}")
    if certificate.K is None or certificate.region is None:
        return CertificateVerification(False, "does not verify: the certificate records no gains or no region")
    if certificate.weights is not None:  # checked as made: the same loop in the weighted coordinates
        plant, K, region = weighted_loop(
            certificate.weights, plant, certificate.K.check_fits(plant), certificate.region
        )
        certificate = replace(certificate, K=K, region=region, weights=None)
    try:
        fresh = certify(
            plant,
            certificate.K,
            certificate.region,
            level=certificate.level,
            convention=certificate.convention,
            scope="model",  # the storage is checked here; a plant scope's boxes are re-derived from its own P
            **_options_of(certificate),
        )
    except (MimopiError, ValueError, TypeError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return CertificateVerification(False, f"does not verify: its level cannot re-certify it ({text})")
    fresh_gamma = fresh.gamma if fresh.feasible else None
    if fresh.vertices is None:
        if fresh_gamma is None or certificate.gamma < fresh_gamma * (1 - 1e-9):
            return CertificateVerification(
                False, f"does not verify: re-certified, gamma = {fresh_gamma} ({fresh.reason})", fresh_gamma
            )
        return CertificateVerification(True, "re-certified on the region's samples", fresh_gamma)
    return _check_storage(certificate, fresh, plant, fresh_gamma)


def _check_storage(cert, fresh, plant, fresh_gamma):
    P = np.asarray(cert.P, dtype=float)
    poly = fresh.details.get("polytope", {})
    if P.shape != fresh.vertices.shape[1:]:
        return CertificateVerification(
            False, f"does not verify: P has shape {P.shape}, the loop's state is {fresh.vertices.shape[1]}"
        )
    rm = poly.get("residual_matrix")
    chk = verify_storage(
        P,
        cert.gamma,
        fresh.vertices,
        disturbance_matrix(plant),
        float(poly.get("residual", 0.0) or 0.0),
        residual_matrix=None if rm is None else np.asarray(rm, dtype=float),
    )
    if not chk.ok:
        return CertificateVerification(
            False,
            f"does not verify: at gamma = {cert.gamma:.6g} its storage fails the dissipation inequality on the "
            f"plant's polytope (largest eigenvalue {chk.worst_eig:.3g}, tolerance {chk.tolerance:.3g})",
            fresh_gamma,
        )
    if cert.validity is not None:
        own = validity_region(plant, cert.K, cert.region, P, cert.gamma)
        if cert.validity.rho > own.rho * (1 + 1e-9):
            return CertificateVerification(
                False,
                f"does not verify: its validity level rho = {cert.validity.rho:.6g} exceeds {own.rho:.6g}",
                fresh_gamma,
            )
    n = fresh.vertices.shape[0]
    if cert.scope == "plant":
        problem = _closure_problem(cert, plant, P)
        if problem:
            return CertificateVerification(False, f"does not verify: {problem}", fresh_gamma)
        return CertificateVerification(
            True,
            f"its storage passes the dissipation inequality at all {n} vertices and its input and state box "
            "close through the plant equation",
            fresh_gamma,
        )
    return CertificateVerification(
        True, f"its storage passes the dissipation inequality at all {n} vertices", fresh_gamma
    )


def _closure_problem(cert, plant, P):
    """A plant-scope certificate's input and state box, re-derived from its own P at its level ("" when they hold)."""
    if cert.validity is None or cert.region.w_box is None or cert.region.u_box is None:
        return "a plant-scope certificate needs its validity region and a region with u_box and w_box"
    closure = close_inputs(plant, cert.K, cert.region, P, cert.validity, _options_of(cert).get("bounds", "auto"))
    if not closure.closed or closure.rho < cert.validity.rho * (1 - 1e-9):
        return f"its input and state box do not close at rho = {cert.validity.rho:.6g} ({closure.reason})"
    for what, claimed, derived in (
        ("input box", cert.input_box, closure.input_box),
        ("state box", cert.state_box, closure.state_box),
    ):
        lo, hi = (np.asarray(x, dtype=float) for x in claimed)
        tol = 1e-9 * np.maximum(1.0, np.abs(derived[1] - derived[0]))
        if np.any(derived[0] < lo - tol) or np.any(derived[1] > hi + tol):
            return f"its {what} does not contain the one the plant equation gives at its level"
    return ""


__all__ = ["CertificateVerification", "verify_certificate"]
