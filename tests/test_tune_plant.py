"""Tuning for the plant with its actuators (issue 15 part 3): plant-scope objectives, their front, a simulation.

Cross-checks, not stored outputs: the objective is certify(scope="plant") for the same gains; the tuned gains are
re-certified for the plant and beat K* on the objective they optimise; a simulation of the plant with its
actuators under a disturbance inside the w_box stays in the proven boxes.
"""

import numpy as np
import pytest

import mimopi as mp
from mimopi._tuning._plant_scope import PlantScopeCertifier, plant_front
from mimopi.disturbances import Sinusoid
from mimopi.examples import K_STAR, REGIONS, uav_guidance

DEG = np.pi / 180
U_BOX = ([-15 * DEG, 0.8], [15 * DEG, 1.2])  # docs/levels.md's wide input box
A = 0.02  # |d_i| <= 0.02, docs/levels.md's wind-like amplitude


@pytest.fixture(scope="module")
def uav():
    return uav_guidance()


@pytest.fixture(scope="module")
def region():
    return REGIONS["Omega4"].with_u_box(U_BOX).with_w_box(([-A, -A], [A, A]))


@pytest.fixture(scope="module")
def tuned(uav, region):
    """A small plant-scope search at the lyapunov level (a few dozen closures), started from K*."""
    method = mp.DESearch(maxiter=1, popsize=1, local=mp.NelderMead(maxfev=6), start=K_STAR, gain_bound=8.0)
    objective = mp.MaxDisturbanceBudget(gamma_max=20.0)
    return mp.tune(uav, region, method, level="lyapunov", objective=objective, structure="coupled", seed=0,
                   progress=False)  # fmt: skip


def test_objective_is_the_plant_scope_certificate(uav, region):
    gains = [K_STAR, K_STAR.perturbed(0.2), mp.PIGains(-K_STAR.KP, -K_STAR.KI)]
    objective = mp.MaxDisturbanceBudget(gamma_max=25.0)
    for level, some in (("lyapunov", gains), ("lmi", gains[:1])):
        batch = PlantScopeCertifier(uav, region, level, needs_closure=objective.needs_closure)(some)
        for i, K in enumerate(some):
            c = mp.certify(uav, K, region, level=level, scope="plant")
            closed = c.feasible and c.gamma <= objective.gamma_max  # the ones above the bound are not closed
            assert batch.feasible[i] == closed and batch.level_feasible[i] == (i < 2)
            if closed:
                assert batch.gamma[i] == pytest.approx(c.gamma, rel=1e-12)
                assert batch.energy[i] == pytest.approx(c.validity.max_energy, rel=1e-12)
            else:
                assert np.isinf(batch.gamma[i]) and np.isnan(batch.energy[i])
        assert batch.feasible[0]
        model = mp.certify_many(uav, some, region, level=level)  # the level's columns are certify_many's
        assert np.array_equal(batch.level_gamma, model.gamma) and np.array_equal(batch.I, model.I, equal_nan=True)
        if level == "lyapunov":
            values = objective.penalized(batch)
    # K* (gamma 17.3) is scored by its energy; K* - 0.2 [I, I] (gamma 42.6) is above the bound: infeasible, never a
    # gamma; -K* is not Hurwitz: the last band
    assert values[0] == pytest.approx(-np.log(mp.certify(uav, K_STAR, region, level="lyapunov").validity.max_energy))
    assert values[1] >= mp._tuning.PENALTY_UNCERTIFIED and values[2] >= mp._tuning.PENALTY_UNSTABLE
    assert values[1] < values[2] and objective.from_score(values[1]) is None


def test_tuned_gains_are_certified_for_the_plant_and_beat_k_star(uav, region, tuned):
    c = tuned.certificate
    assert c.scope == "plant" and c.feasible and tuned.objective == "budget"
    again = mp.certify(uav, tuned.K, region, level="lyapunov", scope="plant")
    assert tuned.objective_value == pytest.approx(again.validity.max_energy, rel=1e-12)
    assert again.gamma <= 20.0
    k_star = mp.certify(uav, K_STAR, region, level="lyapunov", scope="plant").validity.max_energy
    assert tuned.objective_value > k_star  # started from K*: never worse, and the search improves on it
    assert tuned.rate_check["available"] and tuned.rate_check["holds"]  # the closure caps rho at the rate limits
    assert "budget" in tuned.summary() and tuned.summary().splitlines()[1].startswith("scope ")
    back = mp.TuneResult.from_dict(tuned.to_dict())
    assert back.objective_bound == {"gamma_max": 20.0} and back.objective_value == tuned.objective_value


def test_front_of_the_search_is_monotone(tuned):
    b = tuned.evaluated
    assert b is not None and b.feasible.any()
    on = plant_front(b.gamma, b.energy, b.feasible)
    order = np.argsort(b.energy[on])
    g, e = b.gamma[on][order], b.energy[on][order]
    assert np.all(np.diff(e) > 0) and np.all(np.diff(g) > 0)  # more energy admitted costs a larger gamma
    ok = b.feasible
    for i in np.nonzero(ok & ~on)[0]:  # every other certified candidate is dominated by a front point
        assert np.any((g <= b.gamma[i]) & (e >= b.energy[i]))
    fig = tuned.plot()
    assert len(fig.axes) == 2 and fig.get_layout_engine() is not None


def test_simulation_of_the_plant_stays_in_the_proven_boxes(uav, region, tuned):
    c = tuned.certificate
    # w(0) = 0 (at rest at the set-point), |w_i| <= A, int ||dw/dt||^2 = A^2 f^2 (T/2 + sin(2 f T)/(4 f)) a channel
    freq, t_end = 0.05, 40.0
    energy = 2 * A**2 * freq**2 * (t_end / 2 + np.sin(2 * freq * t_end) / (4 * freq))
    assert energy < c.validity.max_energy
    w = Sinusoid(amplitude=[A, -A], frequency=[freq, freq])
    traj = mp.simulate(uav, tuned.K, e0=[0.0, 0.0], t_end=t_end, disturbance=w, dt=0.05)
    assert traj.integrals["omega_dot_sq"][-1] == pytest.approx(energy, rel=1e-3)
    (u_lo, u_hi), (e_lo, e_hi) = c.input_box, c.state_box
    assert np.all(traj.u >= u_lo - 1e-9) and np.all(traj.u <= u_hi + 1e-9)
    assert np.all(traj.e >= e_lo[: uav.n] - 1e-9) and np.all(traj.e <= e_hi[: uav.n] + 1e-9)
    assert not traj.saturated.any() and not traj.rate_limited.any()
    assert np.max(np.abs(traj.e)) > 1e-3  # the run does move


def test_min_plant_gamma_scores_the_gamma_of_the_gains_meeting_the_budget(tuned):
    b = tuned.evaluated
    budget = float(np.nanmedian(b.energy[b.feasible]))
    objective = mp.MinPlantGamma(budget)
    values = objective.penalized(b)
    meets = b.feasible & (b.energy >= budget)
    assert np.array_equal(values[meets], np.log(b.gamma[meets]))
    assert np.all(values[~meets] >= mp._tuning.PENALTY_UNCERTIFIED)  # short of the budget: infeasible
    best = int(np.argmin(values))
    assert meets[best] and b.gamma[best] == b.gamma[meets].min()


def test_plant_scope_front_of_named_gains(uav, region):
    gains = {"K*": K_STAR, "eps=0.8": K_STAR.perturbed(0.8)}  # eps = 0.8 is not certified for the plant here
    f = mp.plant_scope_front(uav, region, gains, level="lyapunov")
    for lab, row in zip(f.labels, f.rows()):
        c = mp.certify(uav, gains[lab], region, level="lyapunov", scope="plant")
        assert row["certified"] == c.feasible
        if c.feasible:
            assert row["energy"] == pytest.approx(c.validity.max_energy, rel=1e-12)
    assert f.feasible.tolist() == [True, False] and f.front.tolist() == [True, False]


def test_bad_input(uav, region):
    with pytest.raises(mp.InputError, match="gamma_max"):
        mp.MaxDisturbanceBudget(gamma_max=-1.0)
    with pytest.raises(mp.InputError, match="budget"):
        mp.MinPlantGamma(budget=float("nan"))
    with pytest.raises(mp.InputError, match="^objective: 'budget' needs its bound"):
        mp.tune(uav, region, objective="budget")
    with pytest.raises(mp.InputError, match=r"^objective: 'plant-gamma' needs its bound; pass MinPlantGamma\(budget="):
        mp.tune(uav, region, objective="plant-gamma")
    with pytest.raises(mp.InputError, match=r"^region: .*w_box"):
        mp.tune(uav, REGIONS["Omega4"].with_u_box(U_BOX), objective=mp.MaxDisturbanceBudget(5.0), progress=False)
    # sampled Jacobian ranges are no guarantee: refused for the plant as certify(scope="plant") refuses them
    for call in (lambda: mp.plant_scope_front(uav, region, {"K*": K_STAR}, level="lyapunov", bounds="sampled"),
                 lambda: mp.certify(uav, K_STAR, region, level="lyapunov", bounds="sampled", scope="plant")):  # fmt: skip
        with pytest.raises(mp.InputError, match="^bounds: sampled Jacobian ranges are not a guarantee"):
            call()
    with pytest.raises(mp.InputError, match="^objective: method 'lmi' minimises gamma"):
        mp.tune(uav, region, method="lmi", objective=mp.MaxDisturbanceBudget(5.0))
