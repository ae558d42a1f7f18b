"""Which model a falsification simulates, and the operating points it searches."""

from __future__ import annotations

import numpy as np

from .._scope import jacobians_depend_on_u
from ..exceptions import InputError


def simulation_model(plant, cert, model):
    """(plant to simulate, "plant" | "frozen", notes)."""
    notes = []
    region = cert.region
    if cert.scope == "plant":
        if model == "frozen":
            raise InputError("model: a plant-scope certificate is about the plant itself; 'frozen' is for model scope")
        return (
            plant,
            "plant",
            (
                "plant-scope certificate: simulated on the plant itself with w(t) inside its w_box (constant offsets "
                "searched) and the actuator limits on; a run from its validity region that leaves its input or "
                "state box or activates a limit breaks it",
            ),
        )
    if model == "plant":
        if region.u_box is None and not _jacobians_independent_of_u(plant, region):
            notes.append(
                "the certificate takes J_u at u_ref (no input box); simulated on the plant itself, so the "
                "frozen-J_u assumption is tested too"
            )
        return plant, "plant", tuple(notes)
    if region.u_box is not None:
        if model == "frozen":
            raise InputError(
                "model: the certificate covers an input box; 'frozen' is for certificates that take J_u at u_ref"
            )
        return plant, "plant", ()
    if _jacobians_independent_of_u(plant, region):
        return plant, "plant", ()
    frozen, exact = frozen_plant(plant, region)
    if not exact:
        if model == "frozen":
            raise InputError(
                "model: J_u(e, u_ref) depends on e, so no plant has the certificate's frozen Jacobians; "
                "use model='plant'"
            )
        notes.append(
            "the certificate takes J_u at u_ref but J_u(e, u_ref) varies with e, so no model realises that "
            "assumption: simulated on the plant itself"
        )
        return plant, "plant", tuple(notes)
    notes.append(
        "the certificate takes J_u at u_ref (no input box): simulated on the model it is about, "
        "f(e, u_ref) + J_u(u_ref) (u - u_ref); model='plant' tests the plant itself"
    )
    return frozen, "frozen", tuple(notes)


def operating_box(plant, region, limits):
    """Equilibrium inputs to search, or None where the loop does not depend on them.

    A constant disturbance costs no energy and moves the equilibrium input; it matters only when
    the Jacobians depend on u. The box: the certificate's input box, else 90 % of the way from
    u_ref to the magnitude limits, else u_ref +- 0.5 max(1, |u_ref|).
    """
    if _jacobians_independent_of_u(plant, region):
        return None
    ref = np.asarray(plant.u_ref, dtype=float)
    if region.u_box is not None:
        lo, hi = np.asarray(region.u_box[0], dtype=float), np.asarray(region.u_box[1], dtype=float)
    else:
        half = 0.5 * np.maximum(1.0, np.abs(ref))
        lo, hi = ref - half, ref + half
        if limits is not None and limits.has_magnitude:
            lo = np.where(np.isfinite(limits.u_min), ref + 0.9 * (limits.u_min - ref), lo)
            hi = np.where(np.isfinite(limits.u_max), ref + 0.9 * (limits.u_max - ref), hi)
    return np.minimum(lo, ref), np.maximum(hi, ref)


def _jacobians_independent_of_u(plant, region):
    """True when J_e and J_u do not change with u (the probe the certificate's scope uses too)."""
    return not jacobians_depend_on_u(plant, region)


def frozen_plant(plant, region):
    """The plant with its input Jacobian frozen at u_ref, and whether it has exactly the certificate's Jacobians."""
    from .._plant import Plant

    E = region.sample_points()
    u_ref = np.array(plant.u_ref, dtype=float)
    _, Ju = plant.jacobians(E, np.broadcast_to(u_ref, (E.shape[0], plant.m)))
    Ju0 = plant.jacobians(np.zeros((1, plant.n)), u_ref[None])[1][0]
    exact = bool(np.abs(Ju - Ju0).max() <= 1e-12 * max(1.0, float(np.abs(Ju0).max())))
    n, m = plant.n, plant.m

    def f(e, u):
        # a failure of the user's f is reported once, by the plant itself, at the point it was evaluated (u_ref)
        return plant.f(e, np.broadcast_to(u_ref, (e.shape[0], m))) + (u - u_ref) @ Ju0.T

    def jac_e(e, u):
        return plant.jac_e(e, np.broadcast_to(u_ref, (e.shape[0], m)))

    def jac_u(e, u):
        return np.broadcast_to(Ju0, (e.shape[0], n, m)).copy()

    u_trim = plant.u_trim
    if u_trim is not None and np.linalg.norm(f(np.zeros((1, n)), np.asarray(u_trim)[None])) > 1e-10:
        u_trim = None
    frozen = Plant(
        f,
        n,
        m,
        plant.Gamma,
        jac_e=jac_e,
        jac_u=jac_u,
        u_ref=u_ref,
        name=plant.name,
        u_trim=u_trim,
        integral_outputs=plant.integral_outputs,
        limits=plant.limits,
        reference_gains=plant.reference_gains,
        default_region=plant.default_region,
        state_names=plant.state_names,
        input_names=plant.input_names,
        state_units=plant.state_units,
        input_units=plant.input_units,
    )
    return frozen, exact
