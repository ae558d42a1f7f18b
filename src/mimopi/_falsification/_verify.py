"""Verification: candidates re-simulated with the actuator limits on (together, with :func:`mimopi.simulate_many`,
when the verification method has a batched form) and checked by :func:`mimopi.check_dissipation`."""

from __future__ import annotations

import numpy as np

from .._simulation import BatchIntegrator, BatchRK, SolveIVP, check_dissipation, simulate, simulate_many
from ..disturbances import ChirpSumBatch
from ._results import FalsificationRun
from ._score import box_ratio, breach_text, running_ratio


def batched(integrator):
    """The batched form of a verification integrator (the same method and settings), or None."""
    if isinstance(integrator, BatchIntegrator):
        return integrator
    if type(integrator) is SolveIVP and integrator.name in BatchRK.METHODS:
        return BatchRK(integrator.name, integrator.rtol, integrator.atol, integrator.max_step)
    return None


def verify_all(prob, runs, first_index, params):
    """The :class:`FalsificationRun` of each of ``runs`` re-simulated (indices from ``first_index``)."""
    if not runs:
        return []
    method = batched(prob.integrator)
    if method is None:  # an implicit method, or an integrator without a batched form: one run at a time
        trs = [_simulate_one(prob, r) for r in runs]
    else:
        atoms = ChirpSumBatch.concatenate([ChirpSumBatch(**r.disturbance.params()) for r in runs])
        trs = simulate_many(
            prob.sim_plant,
            prob.gains,
            np.array([r.e0 for r in runs]),
            prob.T,
            disturbances=atoms,
            limits=prob.limits,
            method=method,
            u_int0=np.array([r.u_int0 for r in runs]),
            dt=prob.T / prob.n_out,
        )
    return [_checked(prob, r, first_index + k, p, tr) for k, (r, p, tr) in enumerate(zip(runs, params, trs))]


def verify(prob, run, index, params):
    """The :class:`FalsificationRun` of ``run`` re-simulated with the verification integrator."""
    return verify_all(prob, [run], index, [params])[0]


def _simulate_one(prob, run):
    return simulate(
        prob.sim_plant,
        prob.gains,
        run.e0,
        prob.T,
        disturbance=run.disturbance,
        limits=prob.limits,
        method=prob.integrator,
        u_int0=run.u_int0,
        dt=prob.T / prob.n_out,
    )


def _checked(prob, run, index, params, tr):
    dist = run.disturbance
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
