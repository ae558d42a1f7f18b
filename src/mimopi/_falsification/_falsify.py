"""falsify(): deterministic starts, seeded screening, differential evolution, then verification."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from .._executor import Workers, check_executor
from .._gains import as_gains
from .._plant import check_plant
from .._simulation import SOLVE_IVP_METHODS, as_integrator
from .._validation import as_optional_bool, as_positive_float, as_positive_int, check_choice
from .._weights import weighted_loop
from ..exceptions import InputError, InputTypeError
from . import _evolution as evolution
from ._candidates import prepare
from ._families import as_families, search_order
from ._problem import Problem
from ._results import FalsificationResult
from ._search import Search, batch_run, verification_picks
from ._verify import verify as verify_run
from ._verify import verify_all

MODELS = ("auto", "plant", "frozen")
DEFAULT_BUDGET = 200


def _unshown_violation(prob, worst):
    """A note when the linearised loop predicts a violation that no run showed (a contradiction to flag)."""
    ratio = (prob.hinf_norm / prob.gamma) ** 2
    if worst is not None and worst.ratio > 1.0 or not ratio > 1.0:
        return []
    period = 2.0 * np.pi / prob.hinf_frequency if prob.hinf_frequency > 0 else float("inf")
    text = (
        f"CONTRADICTION: the linearised loop predicts a violation, (||T||_inf/gamma)^2 = {ratio:.4g} > 1 at "
        f"{prob.hinf_frequency:.4g} rad/s, that no run showed"
    )
    if prob.T < period:
        text += (
            f": the horizon {prob.T:.4g} s is shorter than that frequency's period {period:.4g} s (give t_end >= it)"
        )
    return [text]


#: Cost of one verification in screened runs (for the progress bar only).
VERIFY_COST = 40


def falsify(
    plant,
    K,
    certificate,
    budget=DEFAULT_BUDGET,
    seed=0,
    *,
    t_end=None,
    max_level=1.0,
    model="auto",
    limits="plant",
    families=None,
    verify=4,
    rtol=None,
    atol=None,
    method="DOP853",
    screen_rtol=1e-6,
    n_out=1000,
    progress=False,
    executor=None,
    max_workers=None,
):
    """Search for a simulated run that breaks a certificate's dissipation inequality.

    A certificate ``(P, gamma)`` on a region promises, for every run that stays in the region with no
    actuator limit active (and, for a certificate over an input box, with u in that box),

        int_0^t ||s||^2  <=  gamma^2 int_0^t ||dw/dt||^2 + s(0)^T P s(0)   for every t,   s = [de/dt; C e].

    A weighted certificate (``certify(..., weights=)``) promises it for ``||W_s s||``, ``||W_w dw/dt||`` and
    the storage of ``s~ = [de/dt; W_z C e]``: it is falsified on the same loop in the weighted coordinates
    (the runs' ``s``, ``dw/dt``, ``s0`` and disturbance are then the weighted ones; a note says so).

    The score of a run is the running ratio ``max_t lhs(t) / rhs(t)``; above 1 is a violation. Runs start
    in the validity region ``s^T P s <= rho`` with finite-energy disturbances from the ``families``;
    deterministic starts are followed by a seeded screening of every family (40 % of the budget) and
    differential evolution on the three most promising ones, each generation one batched integration.
    The best ``verify`` runs are re-simulated with :func:`simulate` (limits on) and checked by
    :func:`check_dissipation`; the verdict comes from those. docs/falsify.md explains the families, the
    initial states, which runs count and the two integrators.

    Parameters
    ----------
    plant : Plant
    K : PIGains or array (m, n + p)
        The certificate's gains.
    certificate : Certificate
        A feasible certificate (``certify(plant, K, region, level=...)``).
    budget : int
        Number of simulations (screening and verification).
    seed : int
        Seed of every random choice: the result is deterministic given it.
    t_end : float, optional
        Horizon (s); default ``max(10 / |alpha(A_K(0))|, 2 pi / w_peak)`` clipped to [5, 2000]
        (``w_peak`` the frequency of the linearised loop's H-infinity peak). When that loop predicts a
        violation, ``(||T||_inf / gamma)^2 > 1``, that no run shows, a note says so (with the period
        the horizon misses, if it does).
    max_level : float
        Largest searched ``(s0^T P s0 + gamma^2 int ||dw/dt||^2) / rho``; 1 keeps the search in the
        validity region (a correct certificate then keeps every run in its region).
    model : {"auto", "plant", "frozen"}
        What is simulated for a certificate without an input box: ``"auto"`` the model it is about (the
        plant with J_u frozen at u_ref, when that model exists), ``"plant"`` the plant itself (which
        tests the frozen-J_u assumption too), ``"frozen"`` the frozen model or an error.
    limits : "plant" or None
        ``"plant"``: runs that would activate one of the plant's actuator limits are excluded (the
        certificate assumes none is active); None: limits ignored.
    families : sequence of FalsificationFamily or str, optional
        The run families (objects, or the names of the default ones: ``"linear-worst-case"``,
        ``"hinf-sinusoid"``, ``"multisine"``, ``"pulses"``, ``"chirp"``, ``"initial-state"``);
        default all six.
    verify : int
        How many of the best screened runs are re-simulated with :func:`simulate`.
    rtol, atol : float, optional
        Tolerances of a verification ``method`` given by name (default 1e-10, 1e-12).
    method : Integrator or str
        The verification integrator: an object, or a ``solve_ivp`` method name (default DOP853).
    screen_rtol : float
        Per-component relative tolerance of the batched screening integration.
    n_out : int
        Output intervals over the horizon (where the inequality and the region are checked).
    progress : bool or None
        Progress bar on stderr (None: only when stderr is a terminal).
    executor : None, "process", concurrent.futures.Executor or dask.distributed.Client
        Where the screening batches run (:func:`simulate_many`'s chunks): ``"process"`` forks a pool whose
        workers get the plant in memory; another executor pickles it (cloudpickle handles closures).
    max_workers : int, optional
        Size of the pool of ``executor="process"``.

    Returns
    -------
    FalsificationResult

    Raises
    ------
    InputError
        A bad argument, or a certificate that is not feasible, is for other gains or another plant.

    See Also
    --------
    check_dissipation, certify, FalsificationFamily

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant, lqr_gains
    >>> plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], np.eye(2))
    >>> K = lqr_gains(plant)
    >>> cert = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    >>> res = mp.falsify(plant, K, cert, budget=4, t_end=3.0, n_out=60, verify=1,
    ...                  families=[mp.LinearWorstCaseFamily(), "initial-state"])
    >>> print(res.violated, res.n_evaluated, res.worst.family, round(res.worst_ratio, 3))
    False 4 linear-worst-case 0.667
    >>> print(round(res.predictions["linear_worst_ratio"], 3))  # the linearisation's finite-horizon worst case
    0.667
    """
    t_start = time.perf_counter()
    check_plant(plant)
    gains = as_gains(K, plant)
    cert = _checked_certificate(plant, gains, certificate)
    weights, physical_gains = cert.weights, gains
    if weights is not None:  # the same loop in the weighted coordinates: its s and dw/dt are W_s s and W_w dw/dt
        plant, gains, region = weighted_loop(weights, plant, gains, cert.region)
        cert = replace(cert, K=gains, region=region, weights=None)
    budget = as_positive_int(budget, "budget")
    seed = as_positive_int(seed, "seed", minimum=0)  # not as_seed: None would make the search unrepeatable
    if t_end is not None:
        t_end = as_positive_float(t_end, "t_end")
    max_level = as_positive_float(max_level, "max_level")
    check_choice(model, "model", MODELS)
    if limits is not None:
        check_choice(limits, "limits", ("plant",))
    lim = plant.limits if limits == "plant" else None
    if lim is not None and not (lim.has_magnitude or lim.has_rate):
        lim = None
    fams = as_families(families)
    verify = as_positive_int(verify, "verify")
    integrator = as_integrator(
        method, rtol=rtol, atol=atol, default_rtol=1e-10, default_atol=1e-12, names=SOLVE_IVP_METHODS
    )
    screen_rtol = as_positive_float(screen_rtol, "screen_rtol")
    n_out = as_positive_int(n_out, "n_out", minimum=10)
    progress = as_optional_bool(progress, "progress")
    executor = check_executor(executor)
    if max_workers is not None:
        max_workers = as_positive_int(max_workers, "max_workers")

    from .._progress import progress_bar

    prob = Problem(plant, gains, cert, model, lim, t_end, n_out, max_level, integrator, screen_rtol)
    rng = np.random.default_rng(seed)
    n_verify = 1 if budget < 5 else min(verify, max(1, budget // 5))
    # The bar counts work in screened-run units: a verification (a tight re-simulation) costs about
    # VERIFY_COST screened runs (UAV, budget 100: 96 screened runs took 9.8 s, 4 verifications 18 s).
    bar = progress_bar(total=budget - n_verify + n_verify * VERIFY_COST, desc="falsify", enable=progress)
    search = Search(prob, budget, n_verify, bar)
    try:
        with Workers(prob, executor, max_workers) as prob.workers:  # the workers get the problem once
            _explore(search, search_order(fams), rng)
        verified = _verify_best(search, search_order(fams), n_verify)
    finally:
        prob.workers = Workers(None)
        bar.close()
    settings = {
        "t_end": prob.T,
        "n_out": prob.n_out,
        "max_level": max_level,
        "limits": limits,
        **{k: v for k, v in integrator.settings().items() if k in ("method", "rtol", "atol")},
        "screen_rtol": screen_rtol,
        "verify": n_verify,
        "families": [f.name for f in fams],
        "frequency_range": [prob.w_lo, prob.w_hi],
        "n_freq": prob.n_freq,
        "level": cert.level,
        "region": cert.region.name or repr(cert.region),
        "region_lo": cert.region.lo.tolist(),
        "region_hi": cert.region.hi.tolist(),
        "u_box": None if prob.u_box is None else [prob.u_box[0].tolist(), prob.u_box[1].tolist()],
        "scope": cert.scope,
        "w_box": None if prob.w_box is None else [prob.w_box[0].tolist(), prob.w_box[1].tolist()],
        "plant": plant.name,
        "K": physical_gains.to_dict(),
        "weights": None if weights is None else weights.to_dict(),
    }
    result = _result(prob, search, verified, seed, budget, settings, time.perf_counter() - t_start)
    if weights is None:
        return result
    note = (
        "weighted certificate: the runs are of the same loop in the weighted coordinates (integrated C e -> W_z C e, "
        "K_I -> K_I W_z^-1, disturbance w~ = W_w w through Gamma W_w^-1): their s, dw/dt, s0, energy and "
        "disturbance are the weighted ones (the physical w is W_w^-1 w~); they are not runs of the physical loop, "
        "so check_dissipation(run.trajectory, certificate) refuses them (other gains): re-simulate a run's physical "
        "inputs with simulate to check it against the weighted certificate"
    )
    return replace(result, notes=tuple(result.notes) + (note,))


def _checked_certificate(plant, gains, cert):
    from .._certificate import Certificate

    if not isinstance(cert, Certificate):
        raise InputTypeError(f"certificate: expected a mimopi.Certificate, got {type(cert).__name__}")
    if not cert.feasible or cert.gamma is None or cert.P is None:
        raise InputError(f"certificate: not certified ({cert.reason}): nothing to falsify")
    if cert.K is not None and cert.K != gains:
        raise InputError("certificate: it was computed for other gains than K")
    if cert.region is None:
        raise InputError("certificate: has no region")
    if cert.plant and cert.plant != plant.name:
        raise InputError(f"certificate: it is for plant '{cert.plant}', not '{plant.name}'")
    if np.shape(cert.P) != (plant.q, plant.q):
        raise InputError(f"certificate: P has shape {np.shape(cert.P)}, expected ({plant.q}, {plant.q})")
    if cert._loaded:  # read from a file: checked against the plant before a search is spent on it
        from .._verify_certificate import verify_certificate

        verdict = verify_certificate(cert, plant)
        if not verdict.ok:
            raise InputError(f"certificate: {verdict.reason} for plant '{plant.name}'")
    return cert


def _starts(prob, families):
    """(family, unit-box row) of every deterministic start, in rank order."""
    ranked = [(rank, i, fam, x) for i, fam in enumerate(families) for rank, x in fam.start_points(prob)]
    return [(fam, x) for _, _, fam, x in sorted(ranked, key=lambda s: (s[0], s[1]))]


def _explore(search, families, rng):
    """1. deterministic starts and 2. a seeded random screening of every family, in one batch; 3. differential
    evolution on the most promising families, together (:mod:`._evolution`): half of what is left to the best, then
    a quarter each to the next two (a share too small for DE is screened at random)."""
    prob = search.prob
    starts = _starts(prob, families)[: max(0, search.left)]
    batches = []
    for fam in families:
        xs = [x for f, x in starts if f is fam]
        if xs:
            batches.append(fam.decode(prob, np.array(xs), "start"))
    rest = max(0, search.left - len(starts))
    if rest:
        n_screen = int(math.ceil(0.4 * rest)) if rest > 2 * len(families) else rest
        per = np.full(len(families), n_screen // len(families))
        per[: n_screen % len(families)] += 1
        for fam, k in zip(families, per):
            if k > 0:
                batches.append(fam.decode(prob, rng.random((int(k), fam.dimension(prob))), "screen"))
    if batches:
        search.evaluate(*batches)
    ranked = sorted(families, key=lambda f: -search.family_worst(f.name))
    plans, left = [], search.left
    for i, fam in enumerate(ranked[:3]):
        if left <= 0:
            break
        share = left if i == min(2, len(ranked) - 1) else max(1, left // 2)
        p = evolution.plan(search, fam, share, rng)
        if p is None:  # a share too small for DE: screened at random
            search.evaluate(fam.decode(prob, rng.random((share, fam.dimension(prob))), "screen"))
        else:
            plans.append(p)
        left -= share if p is None else p.uses
    evolution.run(search, plans)
    if search.left > 0:  # DE stopped early (converged population): screen the best family
        search.evaluate(ranked[0].decode(prob, rng.random((search.left, ranked[0].dimension(prob))), "screen"))


def _verify_best(search, families, n_verify):
    """4. the best screened runs re-simulated and checked (with no screened run, the first start)."""
    prob = search.prob
    valid = sorted([r for r in search.runs if r.valid], key=lambda r: -r.ratio)
    picks = verification_picks(valid, n_verify)
    params = [dict(r.params, screened_index=r.index, screened_ratio=r.ratio) for r in picks]
    verified = verify_all(prob, picks, len(search.runs), params)
    search.bar.update(VERIFY_COST * len(verified))
    if not search.runs:  # budget too small to screen: verify the first start (else the centre of a family's box)
        fam, x = next(iter(_starts(prob, families)), (families[0], np.full(families[0].dimension(prob), 0.5)))
        start = batch_run(prob, prepare(prob, fam.decode(prob, x[None], "start")), 0, 0)
        verified.append(verify_run(prob, start, 0, start.params))
        search.bar.update(VERIFY_COST)
    return verified


def _result(prob, search, verified, seed, budget, settings, seconds):
    good = [v for v in verified if v.valid]
    worst = max(good, key=lambda v: v.ratio) if good else None
    history = tuple(
        r if r is worst or r.trajectory is None else replace(r, trajectory=None) for r in list(search.runs) + verified
    )
    excluded = tuple(r for r in history if not r.valid)
    notes = list(prob.notes)
    if worst is None and search.runs:
        notes.append(
            "no verified valid run" + ("" if any(r.valid for r in search.runs) else ": every screened run was excluded")
        )
    scr_worst = max([r.ratio for r in search.runs if r.valid], default=None)
    if worst is not None and scr_worst is not None and scr_worst > 1.0 and not worst.ratio > 1.0:
        notes.append(f"a screened run reached ratio {scr_worst:.6g} but its verification did not confirm it")
    notes.extend(_unshown_violation(prob, worst))
    predictions = {
        "hinf_norm": prob.hinf_norm,
        "hinf_frequency": prob.hinf_frequency,
        "hinf_ratio": (prob.hinf_norm / prob.gamma) ** 2,
        "linear_worst_ratio": float(prob.lwc.values[0]),
        "initial_state_worst_ratio": float(prob.lwc.ic_values[0]),
    }
    breach = worst.reason if worst is not None and worst.reason.startswith("breaks the plant-scope") else ""
    return FalsificationResult(
        violated=bool(worst is not None and worst.ratio > 1.0),
        breach=breach,
        worst_ratio=None if worst is None else float(worst.ratio),
        worst=worst,
        n_evaluated=len(history),
        n_valid=sum(1 for r in history if r.valid),
        n_excluded=len(excluded),
        excluded=excluded,
        history=history,
        seed=seed,
        budget=budget,
        seconds=seconds,
        gamma=prob.gamma,
        rho=prob.rho,
        model=prob.model,
        settings=settings,
        predictions=predictions,
        notes=tuple(notes),
    )
