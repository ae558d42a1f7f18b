"""Falsification, numerics, user code and messages (issue: reliability and security, items 6-12 and 17)."""

import importlib.util
import os
import sys
import warnings

import numpy as np
import pytest

import mimopi as mp

sys.path.insert(0, os.path.dirname(__file__))
import _benchmark_plants as bench  # noqa: E402

# ---------------------------------------------------------------- item 6: runs that leave the plant's domain


def test_falsify_excludes_runs_whose_initial_state_leaves_the_domain():
    # Before: PlantCodeError "f returned NaN or inf at e=[-0.6712], u=[-0.2147]" from the initial-state solve.
    def f(e, u):
        return -e + np.sqrt(u) - 1.0  # defined for u >= 0 only

    p = mp.Plant(f, 1, 1, [[1.0]], u_trim=[1.0], name="sqrt-input")
    K = mp.PIGains(KP=[[-1.0]], KI=[[-1.0]])
    cert = mp.certify(p, K, mp.Box([-3.0], [3.0], u_box=([0.3], [8.0])), level="lmi")
    assert cert.feasible
    r = mp.falsify(p, K, cert, budget=20, seed=0)
    out = [x for x in r.excluded if x.reason.startswith("its initial state leaves the plant's domain")]
    assert out and "f returned NaN or inf at e=" in out[0].reason
    assert r.n_valid > 0 and not r.violated
    assert "its initial state leaves the plant's domain" in r.summary()


# ---------------------------------------------------------------- item 7: Jacobians outside f's domain


def test_complex_step_outside_the_domain_is_refused_naming_the_point():
    # Before: certify on a box where f is undefined reported L_K = 2.1e31 (complex-step through sqrt(-1)).
    p = mp.Plant(lambda e, u: -np.sqrt(1.0 + e) + 1.0 + u, 1, 1, [[1.0]], name="root")
    assert p.jacobian_methods["e"] == "complex-step"
    with pytest.raises(mp.PlantCodeError, match=r"f is not finite \(outside its domain\?\).*at e=\[-2\.\]"):
        mp.certify(p, mp.PIGains([[-2.0]], [[-1.0]]), mp.Box([-2.0], [0.5]))
    with pytest.raises(mp.PlantCodeError, match="outside its domain"):
        p.jacobians(np.array([[0.0], [-1.5]]))


def test_the_failing_point_is_named_even_deep_in_a_batch():
    # Before: past the 2000th point the message named the batch's first point.
    def f(e, u):
        if np.any(e[:, 0] > 0.9):
            raise ZeroDivisionError("boom")
        return -e + u

    p = mp.Plant(f, 1, 1, [[1.0]], name="fails")
    with pytest.raises(mp.PlantCodeError, match=r"at e=\[0\.900"):
        mp.certify(p, mp.PIGains([[-2.0]], [[-1.0]]), mp.Box([-1.0], [1.0]))


# ---------------------------------------------------------------- item 8: the falsification horizon


def _slow_loop():
    p = mp.examples.linear_plant([[-0.001]], [[1.0]])
    K = mp.PIGains([[-0.004]], [[-0.0004]])  # A_K(0) eigenvalues -0.0025 +- 0.0198j: a 320 s period
    cert = mp.certify(p, K, mp.Box([-1.0], [1.0]), level="lmi")
    return p, K, cert.with_gamma(0.8 * cert.gamma)  # below the true gain: (||T||_inf/gamma)^2 = 1.56


def test_default_horizon_reaches_the_hinf_peak_period_and_finds_the_violation():
    # Before: the horizon was capped at 200 s, shorter than the 320 s period: "no violation found".
    p, K, low = _slow_loop()
    r = mp.falsify(p, K, low, budget=3, seed=0)
    period = 2 * np.pi / r.predictions["hinf_frequency"]
    assert r.settings["t_end"] >= period > 200.0
    assert r.predictions["hinf_ratio"] > 1.5 and r.violated


def test_a_short_horizon_flags_the_contradiction():
    p, K, low = _slow_loop()
    r = mp.falsify(p, K, low, budget=3, seed=0, t_end=100.0)
    assert not r.violated
    assert any(n.startswith("CONTRADICTION") and "shorter than that frequency's period" in n for n in r.notes)
    assert "CONTRADICTION" in r.summary()


# ---------------------------------------------------------------- item 9: f writing into its argument


def test_simulate_is_not_fooled_by_an_f_that_writes_into_e():
    # Before: e(0) came back as 0 and the run stayed at 0.
    def f(e, u):
        out = -e + u
        e[:] = 0.0
        return out

    p = mp.Plant(f, 1, 1, [[1.0]])
    tr = mp.simulate(p, mp.PIGains([[-2.0]], [[-1.0]]), [0.5], 1.0, disturbance=None, limits=None)
    ref = mp.simulate(
        mp.examples.linear_plant([[-1.0]], [[1.0]]), mp.PIGains([[-2.0]], [[-1.0]]), [0.5], 1.0,
        disturbance=None, limits=None,
    )  # fmt: skip
    assert tr.e[0, 0] == 0.5 and np.allclose(tr.e, ref.e, atol=1e-8)


# ---------------------------------------------------------------- item 10: a stiff plant under an explicit method


def test_stiff_plant_under_rk45_stops_early_and_names_an_implicit_method():
    # Before: RK45 took 435 s for 0.01 s with no word.
    p = mp.examples.linear_plant([[-1e8, 0.0], [0.0, -1.0]], np.eye(2))
    K = mp.PIGains(-np.eye(2), -np.eye(2))
    with pytest.raises(
        mp.IntegrationError, match=r"stiff for an explicit method; use an implicit one \(method='Radau'"
    ):
        mp.simulate(p, K, [0.1, 0.1], 0.01, disturbance=None, limits=None)
    tr = mp.simulate(p, K, [0.1, 0.1], 0.01, disturbance=None, limits=None, method="Radau")
    assert abs(tr.e[-1, 0]) < 1e-6


# ---------------------------------------------------------------- item 11: J_e depending on u


def test_frozen_input_note_says_when_J_e_depends_on_u():
    # The two-link arm: J_e contains d(M(q)^-1 tau)/dq, which moves with the torque u.
    arm = bench.two_link_arm()
    K = mp.PIGains(KP=[[20, 0, 5, 0], [0, 20, 0, 5]], KI=[[10, 0], [0, 10]])
    c = mp.certify(arm, K, mp.Box([-0.05] * 4, [0.05] * 4, samples=3), level="lyapunov")
    assert any("J_e of this plant depends on u too" in a for a in c.assumptions)
    uav = mp.certify(mp.examples.uav_guidance(), mp.examples.K_STAR, mp.examples.REGIONS["Omega1"])
    assert not any("J_e of this plant depends on u" in a for a in uav.assumptions)


# ---------------------------------------------------------------- item 12: messages that say what happened


def test_messages_say_what_happened():
    p = mp.examples.linear_plant([[-1.0]], [[1.0]])
    box = mp.Box([-1.0], [1.0])
    c = mp.certify(p, mp.PIGains([[2.0]], [[3.0]]), box)  # the wrong sign
    assert "this K does not stabilise" in c.reason and "e = r - y" in c.reason
    assert "no gain K" not in c.reason
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning leaks out
        for level in ("paper", "lyapunov"):
            huge = mp.certify(p, mp.PIGains([[-1e300]], [[-1e300]]), box, level=level)
            assert "cannot be checked in floating point" in huge.reason and "is not below" not in huge.reason
        with pytest.raises(mp.SolverError, match="cannot be formed in floating point") as info:
            mp.certify(p, mp.PIGains([[-1e300]], [[-1e300]]), box, level="lmi")
        assert "solver_params" not in str(info.value)
    with pytest.raises(mp.InputError, match="^region: axis 0 .* too wide for floating point"):
        mp.Box([-1.7e308], [1.7e308])


# ---------------------------------------------------------------- item 17: small things from the same runs


def test_metrics_from_rest_say_none_not_nan():
    tr = mp.simulate(mp.examples.uav_guidance(), mp.examples.K_STAR, [0.0, 0.0], 2.0)
    text = mp.metrics(tr).summary()
    assert "nan" not in text and "none (starts at 0)" in text and "not defined" in text


def test_falsify_progress_weighs_verifications():
    from mimopi._falsification._falsify import VERIFY_COST

    assert VERIFY_COST > 10  # a verification (a tight re-simulation) costs tens of screened runs


def test_falsify_table_bolds_violations_only():
    path = os.path.join(os.path.dirname(__file__), "..", "docs", "falsify_table.py")
    spec = importlib.util.spec_from_file_location("falsify_table", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.violation(0.94) == "0.94" and mod.violation(1.66) == "**1.66**" and mod.violation(None) == "-"
