"""Verification: a candidate re-simulated with :func:`mimopi.simulate` (actuator limits on) and checked."""

from __future__ import annotations

from .._simulation import check_dissipation, simulate
from ._results import FalsificationRun
from ._score import box_ratio, breach_text, running_ratio


def verify(prob, run, index, params):
    """The :class:`FalsificationRun` of ``run`` re-simulated with the verification integrator."""
    dist = run.disturbance
    tr = simulate(
        prob.sim_plant,
        prob.gains,
        run.e0,
        prob.T,
        disturbance=dist,
        limits=prob.limits,
        method=prob.integrator,
        u_int0=run.u_int0,
        dt=prob.T / prob.n_out,
    )
    chk = check_dissipation(tr, prob.cert)
    s0 = tr.s[0]
    energy = float(tr.integrals["omega_dot_sq"][-1])
    valid, ratio, rt = chk.applies, None, None
    # a valid run's reason is empty, unless it breaks a plant-scope certificate's boxes
    reason = chk.reason if not chk.applies or chk.details.get("plant_scope_breach") else ""
    if valid and tr.metadata.get("status") != "completed":
        valid, reason = False, f"the run did not complete ({tr.metadata.get('status')})"
    if valid:
        ratio, k = running_ratio(tr.t, chk.details["lhs_t"], chk.details["rhs_t"])
        if chk.details.get("plant_scope"):  # the worse of the inequality and the boxes, as in the screening
            boxed, kb, what = box_ratio(prob, tr.t, tr.e[None], tr.u[None], tr.u_dot[None])
            params = dict(params, dissipation_ratio=ratio, box_ratio=float(boxed[0]), box_ratio_of=what[0])
            if boxed[0] > ratio:
                ratio, k = float(boxed[0]), int(kb[0])
            reason = breach_text(tr.t, float(boxed[0]), int(kb[0]), what[0]) or reason
        rt = None if k is None else float(tr.t[k])
    return FalsificationRun(
        index=index,
        family=run.family,
        phase="verify",
        valid=valid,
        ratio=ratio,
        ratio_time=rt,
        reason=reason,
        disturbance=dist,
        e0=run.e0,
        u0=run.u0,
        u_int0=run.u_int0,
        s0=s0,
        s0_target=run.s0_target,
        level0=float(s0 @ prob.P @ s0) / prob.rho,
        energy=energy,
        params=params,
        trajectory=tr,
        check=chk,
    )
