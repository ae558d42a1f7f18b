"""What a certificate is about: the plant with its actuators (a closed input and state box) or a model of it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._certificate import SCOPES
from ._closure import close_inputs
from ._validation import check_choice
from ._validity import validity_region
from .exceptions import InputError


def resolve_scope(scope, region, convention, sound=True):
    """The scope of a certificate on ``region``: "plant" by default when the region bounds the disturbance
    amplitude (``w_box``) and the level's Jacobian bounds are a guarantee (``sound``), else "model"; the
    paper-code convention is always the paper's model.

    Raises
    ------
    InputError
        ``scope="plant"`` without ``region.w_box`` or ``region.u_box``, with convention paper-code, or with
        sampled bounds (a certificate about the plant must be a guarantee).
    """
    explicit = scope is not None
    if not explicit:
        scope = "plant" if region.w_box is not None and convention != "paper-code" and sound else "model"
    check_choice(scope, "scope", SCOPES)
    if scope == "model":
        return scope
    if convention == "paper-code":
        raise InputError(
            "scope: convention 'paper-code' reproduces the paper's frozen-J_u model; it has no plant scope"
        )
    if not sound:
        raise InputError(
            "bounds: sampled Jacobian ranges are not a guarantee, and a plant-scope certificate must be one; "
            "use sound bounds (bounds='auto' or 'interval') or scope='model'"
        )
    if region.w_box is None:
        raise InputError(
            "scope: 'plant' needs a disturbance amplitude bound region.w_box (int ||dw/dt||^2 alone does not "
            "bound w, and a constant w moves the equilibrium input)"
        )
    if region.u_box is None:
        name = "scope" if explicit else "region"
        raise InputError(
            f"{name}: a plant-scope certificate{'' if explicit else ' (asked for by the region w_box)'} needs "
            "region.u_box, the inputs J_u is bounded over (the closure proves u stays inside it); "
            "pass scope='model' for the model"
        )
    return scope


def jacobians_depend_on_u(plant, region):
    """Whether ``J_e`` or ``J_u`` changes when u moves away from ``u_ref`` (probed on region samples x perturbed inputs).

    A probe, not a proof: it decides what a model-scope certificate says about itself and which model the
    falsifier simulates, never whether a certificate is issued. Cached per plant and region.
    """
    from ._levels._common import _per_plant_cached

    key = (region.lo.tobytes(), region.hi.tobytes(), tuple(region.samples), plant.u_ref.tobytes())
    return _per_plant_cached(plant, "u_dependence", key, lambda: _probe_u_dependence(plant, region))


def _probe_u_dependence(plant, region):
    E = region.sample_points(100)
    rng = np.random.default_rng(0)
    scale = 0.2 * np.maximum(1.0, np.abs(plant.u_ref))
    try:
        with np.errstate(all="ignore"):
            Je0, Ju0 = plant.jacobians(E, np.broadcast_to(plant.u_ref, (E.shape[0], plant.m)))
            tol = 1e-12 * max(1.0, float(np.abs(Je0).max()), float(np.abs(Ju0).max()))
            for _ in range(3):
                U = plant.u_ref + scale * rng.uniform(-1.0, 1.0, size=(E.shape[0], plant.m))
                Je, Ju = plant.jacobians(E, U)
                if np.abs(Je - Je0).max() > tol or np.abs(Ju - Ju0).max() > tol:
                    return True
    except ValueError:
        return True  # the Jacobians do not even exist off u_ref: certainly not constant in u
    return False


def model_note(plant, region, convention):
    """The header line of a model-scope certificate: what it is about and what it leaves assumed."""
    if convention == "paper-code":
        return (
            "the paper's model (J_u frozen at u_ref, sup over grid samples): a reproduction of the published "
            "numbers, not a certificate about the plant"
        )
    if region.u_box is None and jacobians_depend_on_u(plant, region):
        return (
            "J_u of this plant varies with u: this certifies the frozen-J_u model f(e, u_ref) + J_u(u_ref) "
            "(u - u_ref), not the plant (region.u_box and region.w_box give a plant-scope certificate)"
        )
    if region.u_box is None:
        return (
            "J_u at u_ref; assumes e stays in the region and no actuator limit is active (region.u_box and "
            "region.w_box give a plant-scope certificate)"
        )
    return (
        "assumes u stays in the input box and no actuator limit is active (u is the integral of K s; "
        "region.w_box gives a plant-scope certificate, which proves it)"
    )


def scoped(cert, plant, gains, region, scope, method):
    """``cert`` (a level's model-scope answer) with the scope applied: for "plant", the closure or "not certified"."""
    if scope == "model":
        return replace(cert, scope="model", scope_note=model_note(plant, region, cert.convention))
    if not cert.feasible:
        return replace(cert, scope="plant", scope_note="not certified (the level's condition fails)")
    if cert.validity is None:
        return _not_for_plant(cert, None, "the level gives no validity region to close")
    closure = close_inputs(plant, gains, region, cert.P, cert.validity, method)
    if not closure.closed:
        return _not_for_plant(cert, closure, closure.reason)
    validity = validity_region(
        plant,
        gains,
        region,
        cert.P,
        cert.gamma,
        include_rates=True,
        rho_max=closure.rho,
        rho_max_reason="input closure (inputs and errors proven to stay in their boxes)",
    )
    details = {**cert.details, "validity": validity.to_dict(), "closure": closure.to_dict()}
    return replace(
        cert,
        scope="plant",
        scope_note=_plant_note(region, validity),
        validity=validity,
        input_box=closure.input_box,
        state_box=closure.state_box,
        closure=closure,
        assumptions=plant_assumptions(cert, region, validity, closure),
        reason=f"{cert.reason}; for the plant: the input and state box {closure.reason}",
        details=details,
    )


def _not_for_plant(cert, closure, why):
    return replace(
        cert,
        feasible=False,
        gamma=None,
        P=None,
        eps=None,
        validity=None,
        scope="plant",
        scope_note="not certified for the plant: its inputs are not proven to stay in the input box",
        closure=closure,
        reason=f"the level's condition holds ({cert.reason}), but not for the plant: {why}",
    )


def _fmt(box):
    return " x ".join(f"[{a:.6g}, {b:.6g}]" for a, b in zip(*box))


def _plant_note(region, validity):
    return (
        "the plant with its actuators: for w(t) in "
        f"{_fmt(region.w_box)} and s(0)^T P s(0) + gamma^2 int||dw/dt||^2 < rho = {validity.rho:.6g}, u and e stay "
        "in the boxes below and no actuator limit is active"
    )


def plant_assumptions(cert, region, validity, closure):
    """What a plant-scope certificate still assumes: the disturbance box, the initial state, the bounds' own."""
    bounds = cert.details.get("bounds") or {}
    out = list(bounds.get("assumptions", ()))
    e_lo, e_hi, u_lo, u_hi = closure.start_box
    out.append(f"w(t) stays in the disturbance box {_fmt(region.w_box)} and is differentiable (int ||dw/dt||^2 finite)")
    out.append(
        "the run starts in the validity region, s(0)^T P s(0) + gamma^2 int||dw/dt||^2 < rho = "
        f"{validity.rho:.6g}, with e(0) in {_fmt((e_lo, e_hi))} and u(0) in {_fmt((u_lo, u_hi))} (the closure's start "
        "box; at rest at the trim input it does)"
    )
    out.extend(closure.details.get("assumptions", ()))
    return tuple(out)


__all__ = ["SCOPES", "jacobians_depend_on_u", "model_note", "resolve_scope", "scoped"]
