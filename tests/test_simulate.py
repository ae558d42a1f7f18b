import json

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

import mimopi as mp
from mimopi._simulation import PRESETS
from mimopi.disturbances import BandLimitedNoise, Pulse, Sinusoid, Step
from mimopi.examples import K_STAR, REGIONS, linear_plant

TIGHT = dict(rtol=1e-10, atol=1e-12)

# A linear plant with m = 1 < n = 2, so the integrator acts on C e = e_1.
A = np.array([[0.0, 1.0], [-2.0, -0.5]])
B = np.array([[0.0], [1.0]])
GAMMA = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
K_LIN = mp.PIGains([[-3.0, -2.0]], [[-2.0]])


@pytest.fixture(scope="module")
def lin():
    return linear_plant(A, B, Gamma=GAMMA, integral_outputs=C, u_trim=[0.0])


def closed_loop_matrices(amp=0.0, freq=0.0):
    """z = [e (2), u_int (1), int C e (1), sin, cos]: dz/dt = M z; s = H z; w = amp sin(freq t)."""
    M = np.zeros((6, 6))
    M[:2, :2] = A + B @ K_LIN.KP
    M[:2, 2:3] = B
    M[:2, 4:5] = GAMMA * amp
    M[2:3, :2] = K_LIN.KI @ C
    M[3:4, :2] = C
    M[4, 5], M[5, 4] = freq, -freq
    H = np.zeros((3, 6))
    H[:2] = M[:2]
    H[2:3, :2] = C
    return M, H


def van_loan_energy(M, H, z0, T, pieces=20):
    """int_0^T ||H exp(M t) z0||^2 dt by Van Loan's block exponential, a piece of T at a time.

    In one piece the block exponential holds exp(-M^T T), which grows like exp(|Re lambda| T) for
    this stable M: over T = 10 the cancellation in W costs about 2e-8 relative, over 0.5 s 1e-15.
    """
    k, h = M.shape[0], T / pieces
    big = np.zeros((2 * k, 2 * k))
    big[:k, :k] = -M.T
    big[:k, k:] = H.T @ H
    big[k:, k:] = M
    F = sla.expm(big * h)
    W, step = F[k:, k:].T @ F[:k, k:], F[k:, k:]  # the energy of one piece, exp(M h)
    total, z = 0.0, np.asarray(z0, dtype=float)
    for _ in range(pieces):
        total += float(z @ W @ z)
        z = step @ z
    return total


# ------------------------------------------------------------------ linear closed forms
@pytest.mark.parametrize("method", ["RK45", "DOP853", "RK4"])
def test_linear_plant_without_limits_matches_the_matrix_exponential(lin, method):
    e0 = np.array([0.3, -0.2])
    amp, freq = 0.4, 1.3
    opts = TIGHT if method != "RK4" else dict(step=0.005)
    tr = mp.simulate(lin, K_LIN, e0, 10.0, disturbance=Sinusoid(amp, freq), limits=None, method=method, **opts)
    M, H = closed_loop_matrices(amp, freq)
    z0 = np.r_[e0, 0.0, 0.0, 0.0, 1.0]
    Z = np.array([sla.expm(M * t) @ z0 for t in tr.t])
    # The states are within 1e-10 of the exponential for all three (rtol 1e-10; RK4's h^4 = 6e-10).
    tol = dict(atol=1e-9, rtol=0)
    np.testing.assert_allclose(tr.e, Z[:, :2], **tol)
    np.testing.assert_allclose(tr.u_int, Z[:, 2:3], **tol)
    np.testing.assert_allclose(tr.integral_e, Z[:, 3:4], **tol)
    np.testing.assert_allclose(tr.u, Z[:, :2] @ K_LIN.KP.T + Z[:, 2:3], **tol)
    np.testing.assert_allclose(tr.e_dot, Z @ M[:2].T, **tol)
    np.testing.assert_allclose(tr.omega[:, 0], amp * np.sin(freq * tr.t), atol=1e-15)
    # the quadrature states against closed forms (observed: 5e-10 and 3e-13 relative)
    T = tr.t[-1]
    assert tr.integrals["s_sq"][-1] == pytest.approx(van_loan_energy(M, H, z0, T), rel=1e-8)
    w_energy = amp**2 * freq**2 * (T / 2 + np.sin(2 * freq * T) / (4 * freq))
    assert tr.integrals["omega_dot_sq"][-1] == pytest.approx(w_energy, rel=1e-10)
    assert not tr.limit_active and tr.metadata["status"] == "completed"


def test_step_disturbance_is_integrated_across_its_jump(lin):
    """The solution with a step in w at t0 (a breakpoint of the integration) in closed form."""
    e0 = np.array([0.1, 0.0])
    t0, a = 2.5, 0.7
    tr = mp.simulate(lin, K_LIN, e0, 8.0, disturbance=Step(a, time=t0), limits=None, **TIGHT)
    M, _ = closed_loop_matrices()
    Mx = M[:4, :4]
    Maug = np.zeros((5, 5))  # the step as a constant state switched on at t0
    Maug[:4, :4], Maug[:2, 4] = Mx, GAMMA[:, 0] * a
    z0 = np.r_[e0, 0.0, 0.0]
    z_t0 = sla.expm(Mx * t0) @ z0
    ref = [sla.expm(Mx * t) @ z0 if t < t0 else (sla.expm(Maug * (t - t0)) @ np.r_[z_t0, 1.0])[:4] for t in tr.t]
    ref = np.array(ref)
    np.testing.assert_allclose(tr.e, ref[:, :2], atol=1e-8)
    # the jump puts a Dirac impulse into dw/dt: its energy is infinite from t0 on
    assert np.isinf(tr.integrals["omega_dot_sq"][-1]) and tr.integrals["omega_dot_sq"][tr.t < t0].max() == 0
    assert tr.metrics().empirical_gain == 0.0


def test_paper_preset_matches_an_independent_integration(uav):
    """The paper's set-up written out by hand (positional PI, integrator from 0, magnitude
    saturation only, no anti-windup) and integrated by solve_ivp on (e, u_int) alone."""
    from scipy.integrate import solve_ivp

    tr = mp.simulate(uav, preset="paper", **TIGHT)
    KP, KI = K_STAR.KP, K_STAR.KI
    lim = uav.limits
    dist = Sinusoid.paper()

    def rhs(t, x):
        e, v = x[:2], x[2:]
        u = np.clip(KP @ e + v, lim.u_min, lim.u_max)
        return np.r_[uav.f(e[None], u[None])[0] - dist.value(t), KI @ e]

    x0 = np.r_[[-np.pi / 3, -np.pi / 6], 0.0, 0.0]
    sol = solve_ivp(rhs, (0, 40), x0, rtol=1e-11, atol=1e-13, t_eval=tr.t, method="DOP853")
    np.testing.assert_allclose(tr.e, sol.y[:2].T, atol=1e-7)
    np.testing.assert_allclose(tr.u_int, sol.y[2:].T, atol=1e-7)
    # the figures' ITAE (time average of |e_i|) against the sampled trajectory
    m = tr.metrics()
    np.testing.assert_allclose(m.itae_e, np.trapezoid(np.abs(sol.y[:2]), tr.t, axis=1) / 40.0, rtol=1e-4)


# ------------------------------------------------------------------ the rate limiter
def integrator_plant():
    """de/dt = w (u has no effect): the command u = kp e(t) is a known function of time."""
    return mp.Plant(lambda e, u: 0.0 * e + 0.0 * u, 1, 1, Gamma=[[1.0]], name="pure")


@pytest.mark.parametrize("method", ["RK45", "RK4"])
def test_rate_limiter_catches_a_ramp_command_exactly(method):
    # u_cmd = 2 (0.5 + 0.1 t) = 1 + 0.2 t; the actuator starts at 0 and slews at 0.5 /s:
    # it meets the command at t* = 1 / 0.3 and tracks it from then on.
    plant = integrator_plant()
    lim = mp.Limits([-10.0], [10.0], [-0.5], [0.5])
    tr = mp.simulate(
        plant,
        mp.PIGains([[2.0]], [[0.0]]),
        [0.5],
        8.0,
        disturbance=Sinusoid(0.0, 0.0, offset=0.1),
        limits=lim,
        u0=[0.0],
        method=method,
        anti_windup=None,
        **({} if method == "RK4" else TIGHT),
    )
    t_star = 1.0 / 0.3
    expected = np.minimum(0.5 * tr.t, 1.0 + 0.2 * tr.t)
    np.testing.assert_allclose(tr.u[:, 0], expected, atol=1e-9)
    np.testing.assert_allclose(tr.u_dot[:, 0], np.where(tr.t < t_star, 0.5, 0.2), atol=1e-9)
    np.testing.assert_array_equal(tr.rate_limited[:, 0], tr.t < t_star)
    (sw,) = tr.metadata["rate_limiter_switches"]
    assert sw["event"] == "catch" and sw["from"] == 1 and sw["to"] == 0
    assert sw["t"] == pytest.approx(t_star, abs=1e-9)
    assert tr.integrals["rate_limited_time"][-1, 0] == pytest.approx(t_star, abs=1e-9)


@pytest.mark.parametrize("method", ["RK45", "RK4"])
def test_rate_limiter_slews_down_then_tracks_then_saturates(method):
    # u_cmd = -1 + 0.2 t; the actuator starts at 1.5 and slews down at 0.5 /s to meet it at
    # t* = 2.5 / 0.7; it tracks until the command reaches u_max = 2 at t = 15 and saturates.
    plant = integrator_plant()
    lim = mp.Limits([-2.0], [2.0], [-0.5], [0.5])
    tr = mp.simulate(
        plant,
        mp.PIGains([[2.0]], [[0.0]]),
        [-0.5],
        20.0,
        disturbance=Sinusoid(0.0, 0.0, offset=0.1),
        limits=lim,
        u0=[1.5],
        method=method,
        anti_windup=None,
        **({} if method == "RK4" else TIGHT),
    )
    t_star = 2.5 / 0.7
    cmd = -1.0 + 0.2 * tr.t
    expected = np.where(tr.t < t_star, 1.5 - 0.5 * tr.t, np.minimum(cmd, 2.0))
    np.testing.assert_allclose(tr.u[:, 0], expected, atol=1e-9)
    np.testing.assert_allclose(tr.u_cmd[:, 0], cmd, atol=1e-9)
    clear = np.abs(cmd - 2.0) > 1e-9  # away from the instant the command reaches the limit
    np.testing.assert_array_equal(tr.saturated[clear, 0], cmd[clear] > 2.0)
    assert tr.integrals["rate_limited_time"][-1, 0] == pytest.approx(t_star, abs=1e-9)
    assert tr.integrals["magnitude_excess"][-1, 0] == pytest.approx(0.1 * 5.0**2, rel=1e-8)  # int_15^20 0.2 (t - 15)


def test_command_faster_than_the_rate_limit_slews_from_the_start():
    plant = integrator_plant()
    lim = mp.Limits(None, None, [-0.5], [0.5])
    tr = mp.simulate(
        plant,
        mp.PIGains([[1.0]], [[0.0]]),
        [0.0],
        5.0,
        disturbance=Sinusoid(0.0, 0.0, offset=1.0),
        limits=lim,
        anti_windup=None,
        **TIGHT,
    )
    np.testing.assert_allclose(tr.u[:, 0], 0.5 * tr.t, atol=1e-10)
    assert tr.rate_limited[:, 0].all()


def assert_within_limits(tr, lim):
    # magnitude and rate of the applied input at every output time
    assert np.all(tr.u >= lim.u_min) and np.all(tr.u <= lim.u_max)
    assert np.all(tr.u_dot >= lim.du_min - 1e-12) and np.all(tr.u_dot <= lim.du_max + 1e-12)
    # and the applied input really moves no faster than the rate limit between output times
    dq = np.diff(tr.u, axis=0) / np.diff(tr.t)[:, None]
    slack = 1e-9 * np.maximum(1.0, np.abs(lim.du_max))
    assert np.all(dq <= lim.du_max + slack) and np.all(dq >= lim.du_min - slack)


@pytest.mark.parametrize("method", ["RK45", "RK4"])
def test_uav_limits_are_never_exceeded(uav, method):
    # a fast, large disturbance makes the rate limiter switch dozens of times
    tr = mp.simulate(uav, t_end=20.0, disturbance=Sinusoid([0.3, 0.3], [1.5, 2.0]), method=method)
    assert len(tr.metadata["rate_limiter_switches"]) > 20
    assert tr.rate_limited.any() and tr.saturated.any()
    assert_within_limits(tr, uav.limits)


@settings(max_examples=8, deadline=None)
@given(
    e0=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    u_abs=st.floats(0.2, 3.0),
    du_abs=st.floats(0.2, 3.0),
    method=st.sampled_from(["RK45", "RK4"]),
)
def test_limits_hold_for_random_linear_runs(e0, u_abs, du_abs, method):
    plant = linear_plant(A, np.eye(2), Gamma=np.eye(2))
    K = mp.PIGains([[-2.0, 0.3], [-0.3, -2.5]], [[-1.5, 0.0], [0.0, -1.5]])
    lim = mp.Limits.symmetric([u_abs, u_abs], [du_abs, du_abs])
    tr = mp.simulate(
        plant, K, e0, 6.0, disturbance=Sinusoid([0.5, 0.3], [2.0, 3.0]), limits=lim, method=method, dt=0.02
    )
    assert_within_limits(tr, lim)


# ------------------------------------------------------------------ the paper's UAV run
def test_paper_run_with_table1_limits_settles(uav):
    tr = mp.simulate(uav, t_end=40.0)  # K*, e(0) = (-pi/3, -pi/6), paper disturbance, Table 1 limits, anti-windup
    np.testing.assert_allclose(tr.e[0], [-np.pi / 3, -np.pi / 6])
    assert tr.metadata["limits"]["du_max"] == pytest.approx([np.pi / 6, 1.0])
    assert tr.rate_limited.any()  # the rate limits are really active in this run
    # the sinusoidal disturbance's residual: 0.0115854 at rtol 1e-6 and at 1e-10 alike
    assert tr.final_error == pytest.approx(0.011585, abs=1e-5)


def test_paper_preset_is_the_figures_set_up(uav):
    tr = mp.simulate(uav, preset="paper")
    meta = tr.metadata
    assert tr.t_end == 40.0 and meta["rtol"] == 1e-3 and meta["anti_windup"] is None
    assert meta["limits"]["du_max"] == [None, None] and meta["limits"]["u_max"] == pytest.approx([np.pi / 4, 2.1])
    # the integrator starts at 0: u(0) = sat(K_P e(0)), no trim input added
    np.testing.assert_array_equal(tr.u_int[0], 0.0)
    np.testing.assert_allclose(tr.u[0], np.clip(K_STAR.KP @ tr.e[0], [-np.pi / 4, -2.1], [np.pi / 4, 2.1]))
    assert tr.u[0, 0] == -np.pi / 4  # roll saturated at the start
    assert tr.final_error == pytest.approx(0.011585, abs=1e-5)  # rtol 1e-3 lands 2e-6 from the tight value
    # ... and the integrator winds up by itself to the input that holds e = 0 against w(40)
    k, (d_chi, d_gamma) = 9.81 / 25, Sinusoid.paper().value(40.0)
    phi = np.arctan(-d_chi / k)
    u_eq = [phi, (np.cos(np.pi / 12) - d_gamma / k) / np.cos(phi)]
    np.testing.assert_allclose(tr.u[-1], u_eq, atol=0.01)


def test_rate_limits_without_anti_windup_make_k_star_fail(uav):
    """The paper's figure run with Table 1's rate limits applied and no anti-windup: |e(40 s)| ~ 1.9 rad.

    The paper lists the rate limits (|dphi/dt| <= pi/6 rad/s, |dn_z/dt| <= 1 /s) but its figures do not
    apply them; applied, the integrator winds up against the roll-rate limit and K* fails, while
    back-calculation settles to |e| ~ 0.01 (the sinusoidal disturbance).

    Without anti-windup the loop is in a large sustained oscillation, so this needs an accurate
    integration (RK45 at the paper's rtol 1e-3 lands elsewhere on the orbit); two
    independent integrators agree.
    """
    tight = mp.simulate(uav, preset="paper", limits="plant", rtol=1e-9, atol=1e-12)
    rk4 = mp.simulate(uav, preset="paper", limits="plant", method="RK4", step=0.01)
    assert tight.final_error == pytest.approx(1.87, abs=0.03)
    assert rk4.final_error == pytest.approx(tight.final_error, abs=1e-3)
    assert np.abs(tight.u[tight.t > 20, 0]).max() == pytest.approx(np.pi / 4)  # roll bangs between its limits
    fixed = mp.simulate(uav, preset="paper", limits="plant", anti_windup="back-calculation", **TIGHT)
    assert fixed.final_error < 0.02


# ------------------------------------------------------------------ metrics
def test_metrics_of_an_exponential_decay_have_closed_forms():
    lam, e0, T = 0.8, 0.5, 10.0
    plant = mp.Plant(lambda e, u: u + 0.0 * e, 1, 1, Gamma=[[1.0]], name="int")
    tr = mp.simulate(plant, mp.PIGains([[-lam]], [[0.0]]), [e0], T, disturbance=None, limits=None, dt=0.001, **TIGHT)
    np.testing.assert_allclose(tr.e[:, 0], e0 * np.exp(-lam * tr.t), rtol=1e-8)
    m = tr.metrics()
    assert m.itae == pytest.approx(e0 * (1 - np.exp(-lam * T)) / (lam * T), rel=1e-8)
    assert m.itae_e[0] == pytest.approx(m.itae, rel=1e-12)
    assert m.itae_e_dot[0] == pytest.approx(e0 * (1 - np.exp(-lam * T)) / T, rel=1e-8)
    assert m.settling_time == pytest.approx(np.log(50) / lam, abs=1.01e-3)  # 2 % band, on the 1 ms grid
    assert m.overshoot[0] == 0.0 and np.isnan(m.empirical_gain)
    tail = tr.t >= 0.75 * T
    assert m.std_e[0] == pytest.approx(np.std(e0 * np.exp(-lam * tr.t[tail])), rel=1e-6)
    assert m.s_energy == pytest.approx(e0**2 * (1 + lam**2) * (1 - np.exp(-2 * lam * T)) / (2 * lam), rel=1e-8)


def test_overshoot_of_an_underdamped_pi_loop():
    # de/dt = u, u = kp e + ki int e: e'' - kp e' - ki e = 0, with e(0) = 1, e'(0) = kp
    zeta, wn = 0.3, 2.0
    kp, ki = -2 * zeta * wn, -(wn**2)
    plant = mp.Plant(lambda e, u: u + 0.0 * e, 1, 1, Gamma=[[1.0]], name="int")
    tr = mp.simulate(plant, mp.PIGains([[kp]], [[ki]]), [1.0], 15.0, disturbance=None, limits=None, dt=1e-3, **TIGHT)
    sigma, wd = zeta * wn, wn * np.sqrt(1 - zeta**2)
    # e = exp(-sigma t)(cos wd t + b sin wd t), b from e'(0) = kp
    b = (kp + sigma) / wd
    t = np.linspace(0, 15, 300001)
    exact = np.exp(-sigma * t) * (np.cos(wd * t) + b * np.sin(wd * t))
    np.testing.assert_allclose(tr.e[:, 0], np.interp(tr.t, t, exact), atol=1e-6)
    m = tr.metrics()
    assert m.overshoot[0] == pytest.approx(-exact.min(), abs=1e-6)
    assert m.overshoot_percent[0] == pytest.approx(100 * -exact.min(), abs=1e-4)


# ------------------------------------------------------------------ the dissipation check
@pytest.fixture(scope="module")
def lin_cert(lin):
    cert = mp.certify(lin, K_LIN, mp.Box([-1.0, -1.0], [1.0, 1.0], samples=5))
    assert cert.feasible and cert.S == 0.0  # linear: A_K is constant
    return cert


@pytest.mark.parametrize(
    "disturbance",
    [Pulse(1.0, start=1.0, width=2.0), BandLimitedNoise(0.3, 5.0, seed=3), Sinusoid(0.5, 1.3)],
    ids=["pulse", "noise", "sine"],
)
def test_dissipation_holds_for_the_linear_plant_and_fails_with_too_small_gamma(lin, lin_cert, disturbance):
    tr = mp.simulate(lin, K_LIN, [0.0, 0.0], 20.0, disturbance=disturbance, limits=None, **TIGHT)
    check = mp.check_dissipation(tr, lin_cert)
    assert check.applies and check.holds and check.inside_region and not check.limit_active
    assert check.margin >= 0 and check.relative_margin > 0.3
    assert check.storage_margin >= 0  # the sharper form with the final storage holds too
    gain = tr.metrics().empirical_gain
    assert 0 < gain < lin_cert.gamma
    if check.storage0 < 1e-20:  # s(0) = 0: the bound is gamma^2 int ||dw/dt||^2 alone
        bad = mp.check_dissipation(tr, lin_cert.with_gamma(0.9 * gain))
        assert bad.applies and bad.holds is False and bad.margin < 0
        assert "fails" in bad.reason


def test_dissipation_check_from_a_nonzero_initial_state(lin, lin_cert):
    tr = mp.simulate(lin, K_LIN, [0.4, -0.3], 15.0, disturbance=Sinusoid(0.2, 0.7), limits=None, **TIGHT)
    check = mp.check_dissipation(tr, lin_cert)
    assert check.applies and check.holds
    s0 = tr.s[0]
    assert check.storage0 == pytest.approx(s0 @ lin_cert.P @ s0, rel=1e-12)
    assert check.rhs == pytest.approx(lin_cert.gamma**2 * tr.integrals["omega_dot_sq"][-1] + check.storage0)
    # the margins are the minima over t > 0 of the running sides
    d, later = check.details, tr.t > 0
    gap = d["rhs_t"] - d["lhs_t"]
    assert check.margin == gap[later].min() and check.margin_time == tr.t[later][np.argmin(gap[later])]
    assert check.relative_margin == pytest.approx((gap[later] / d["rhs_t"][later]).min(), rel=1e-15)


@pytest.fixture(scope="module")
def cert_omega4(uav):
    cert = mp.certify(uav, region=REGIONS["Omega4"])
    assert cert.feasible
    return cert


def test_uav_run_inside_omega4_satisfies_the_paper_certificate(uav, cert_omega4):
    # start on the trajectory's own equilibrium: e = 0, the integrator at the input that
    # cancels w(0) = (0, 0.1), so s(0) = 0 and the bound is gamma^2 int ||dw/dt||^2 alone
    k = 9.81 / 25
    u_int0 = [0.0, np.cos(np.pi / 12) - 0.1 / k]
    tr = mp.simulate(uav, e0=[0.0, 0.0], t_end=40.0, u_int0=u_int0, **TIGHT)
    assert np.abs(tr.s[0]).max() < 1e-15
    check = mp.check_dissipation(tr, cert_omega4)
    assert check.applies and check.inside_region and not check.limit_active
    assert check.holds and check.relative_margin > 0.5
    gain = tr.metrics().empirical_gain
    assert gain < cert_omega4.gamma
    bad = mp.check_dissipation(tr, cert_omega4.with_gamma(0.9 * gain))
    assert bad.applies and bad.holds is False


def test_uav_pulse_inside_omega4(uav, cert_omega4):
    tr = mp.simulate(uav, e0=[0.0, 0.0], t_end=30.0, u_int0="trim", disturbance=Pulse([0.05, 0.03], 1.0, 3.0), **TIGHT)
    check = mp.check_dissipation(tr, cert_omega4)
    assert check.applies and check.holds
    bad = mp.check_dissipation(tr, cert_omega4.with_gamma(0.9 * tr.metrics().empirical_gain))
    assert bad.applies and bad.holds is False


def test_dissipation_check_does_not_apply_outside_its_conditions(uav, cert_omega4, lin, lin_cert):
    # the paper's run leaves Omega4 (it starts far outside) and hits the limits
    tr = mp.simulate(uav, t_end=5.0)
    check = mp.check_dissipation(tr, cert_omega4)
    assert not check.applies and check.holds is None and check.margin is None
    assert "leaves the certificate's region Omega4" in check.reason
    # inside the region but a limit is active
    small = mp.Limits.symmetric([0.01], [10.0])
    tr = mp.simulate(lin, K_LIN, [0.3, 0.0], 5.0, disturbance=None, limits=small)
    check = mp.check_dissipation(tr, lin_cert)
    assert check.inside_region and check.limit_active and not check.applies and check.holds is None
    # a step disturbance: infinite int ||dw/dt||^2
    tr = mp.simulate(lin, K_LIN, [0.0, 0.0], 5.0, disturbance=Step(0.1, time=1.0), limits=None)
    assert not mp.check_dissipation(tr, lin_cert).applies
    # a certificate that does not exist promises nothing
    bad_K = K_STAR.perturbed(0.8)
    not_cert = mp.certify(uav, bad_K, REGIONS["Omega1"])
    assert not not_cert.feasible
    tr = mp.simulate(uav, bad_K, [0.0, 0.0], 5.0, u_int0="trim")
    check = mp.check_dissipation(tr, not_cert)
    assert not check.applies and check.holds is None and "not feasible" in check.reason
    # a certificate for other gains is a usage error
    tr = mp.simulate(uav, K_STAR.perturbed(0.5), [0.0, 0.0], 2.0, u_int0="trim")
    with pytest.raises(ValueError, match="^certificate: .*other gains"):
        mp.check_dissipation(tr, cert_omega4)


# ------------------------------------------------------------------ reproducibility, I/O, errors
def test_seeded_random_disturbance_is_reproducible(uav):
    runs = [
        mp.simulate(uav, e0=[0.05, 0.02], t_end=10.0, u_int0="trim", disturbance=BandLimitedNoise(0.05, 2.0, seed=s))
        for s in (7, 7, 8)
    ]
    for name in ("e", "u", "omega", "omega_dot"):
        np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name))
    assert np.abs(runs[0].e - runs[2].e).max() > 1e-4


def test_rk4_and_rk45_agree_on_the_default_run(uav):
    a = mp.simulate(uav, t_end=20.0, **TIGHT)
    b = mp.simulate(uav, t_end=20.0, method="RK4", step=0.005)
    np.testing.assert_allclose(a.e, b.e, atol=1e-7)
    assert [s["event"] for s in a.metadata["rate_limiter_switches"]] == [
        s["event"] for s in b.metadata["rate_limiter_switches"]
    ]


def test_explicit_arguments_override_the_preset(uav):
    tr = mp.simulate(uav, preset="paper", limits="plant", t_end=5.0, rtol=1e-6)
    assert tr.t_end == 5.0 and tr.metadata["rtol"] == 1e-6
    assert tr.metadata["limits"]["du_max"] == pytest.approx([np.pi / 6, 1.0])
    assert tr.metadata["anti_windup"] is None
    assert set(PRESETS) == {"paper"}


def _same_run(a, b):
    for name in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.metadata == b.metadata


@pytest.mark.parametrize(
    "by_name, by_object",
    [
        (dict(method="DOP853", rtol=1e-8, max_step=0.5), dict(method=mp.SolveIVP("DOP853", rtol=1e-8, max_step=0.5))),
        (dict(method="RK4", step=0.02), dict(method=mp.RK4(step=0.02))),
        (dict(method="RK4"), dict(method=mp.RK4())),  # the step defaults to the output spacing either way
        (dict(tracking_time=0.3), dict(anti_windup=mp.BackCalculation(tracking_time=0.3))),
        (dict(anti_windup=None), dict(anti_windup=mp.NoAntiWindup())),
        (dict(anti_windup="none"), dict(anti_windup=None)),
    ],
)
def test_the_string_forms_are_aliases_of_the_objects(uav, by_name, by_object):
    _same_run(mp.simulate(uav, t_end=3.0, **by_name), mp.simulate(uav, t_end=3.0, **by_object))


def test_an_integrator_is_any_object_with_the_interface(uav):
    """The driver calls only Integrator.integrate: a subclass that counts the segments it is given works."""

    class Counting(mp.SolveIVP):
        segments = 0

        def integrate(self, segment):
            Counting.segments += 1
            assert segment.t0 < segment.t1 and segment.x0.shape == segment.controlled.shape
            return super().integrate(segment)

    tr = mp.simulate(uav, t_end=3.0, method=Counting("RK45"))
    _same_run(tr, mp.simulate(uav, t_end=3.0))
    assert Counting.segments >= len(tr.metadata["rate_limiter_switches"]) + 1 > 1  # a segment per event, at least


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(method=mp.SolveIVP(), rtol=1e-8), "^rtol: SolveIVP"),
        (dict(method=mp.RK4(), step=0.1), "^step: RK4"),
        (dict(method=mp.SolveIVP(), max_step=1.0), "^max_step: "),
        (dict(anti_windup=mp.BackCalculation(), tracking_time=0.5), "^tracking_time: BackCalculation"),
        (
            dict(
                method=mp.SolveIVP,
            ),
            "^method: expected an Integrator",
        ),
        (dict(anti_windup=3), "^anti_windup: expected an AntiWindup"),
    ],
)
def test_an_object_with_its_own_settings_and_the_keywords_is_an_error(uav, kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        mp.simulate(uav, t_end=1.0, **kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: mp.SolveIVP("Euler"), "^method: must be one of"),
        (lambda: mp.SolveIVP(rtol=-1.0), "^rtol: "),
        (lambda: mp.SolveIVP(max_step=0.0), "^max_step: "),
        (lambda: mp.RK4(step=0.0), "^step: "),
        (lambda: mp.BackCalculation(-1.0), "^tracking_time: "),
    ],
)
def test_the_objects_check_their_settings(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_the_signature_shows_readable_defaults():
    import inspect

    text = str(inspect.signature(mp.simulate))
    assert "object at" not in text and "limits=<preset>" in text and "t_end=None" in text


def test_a_preset_leaves_an_integrator_object_alone(uav):
    tr = mp.simulate(uav, preset="paper", t_end=2.0, method=mp.SolveIVP("RK23", rtol=1e-5))
    assert (tr.metadata["method"], tr.metadata["rtol"], tr.metadata["anti_windup"]) == ("RK23", 1e-5, None)


def test_a_diverging_run_stops_early(uav):
    tr = mp.simulate(uav, t_end=40.0, limits=None, e_bound=20.0)
    assert tr.metadata["status"].startswith("diverged") and tr.t_end < 40.0
    assert np.abs(tr.e[-1]).max() == pytest.approx(20.0, rel=1e-6)


def test_csv_and_json_output(uav, tmp_path):
    tr = mp.simulate(uav, t_end=3.0, dt=0.1)
    path = tmp_path / "traj.csv"
    tr.to_csv(path)
    data = np.genfromtxt(path, delimiter=",", names=True)
    assert data.shape == (31,)
    np.testing.assert_allclose(data["t"], tr.t)
    np.testing.assert_allclose(data["e_gamma"], tr.e[:, 1], rtol=1e-11)
    np.testing.assert_allclose(data["dphi_dt"], tr.u_dot[:, 0], rtol=1e-11, atol=1e-14)
    np.testing.assert_array_equal(data["phi_saturated"], tr.saturated[:, 0])
    d = json.loads(tr.to_json(tmp_path / "traj.json"))
    assert d["metadata"]["plant"] == "uav" and d["metadata"]["K"] == K_STAR.to_dict()
    assert len(d["arrays"]["t"]) == 31 and d["final_error"] == pytest.approx(tr.final_error)
    assert json.loads((tmp_path / "traj.json").read_text()) == d
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".mimopi-")] == []
    # after a jump of w the stored int ||dw/dt||^2 is inf: written as "inf", read back as inf
    jump = mp.simulate(uav, t_end=2.0, dt=0.5, disturbance=Step(0.1, time=1.0))
    jump.to_csv(path)
    lines = path.read_text().splitlines()
    assert len(lines) == 6 and [ln.rsplit(",", 1)[1] for ln in lines[3:]] == ["inf"] * 3
    data = np.genfromtxt(path, delimiter=",", names=True)
    np.testing.assert_array_equal(data["int_omega_dot_sq"], jump.integrals["omega_dot_sq"])
    np.testing.assert_allclose(data["e_chi"], jump.e[:, 0], rtol=1e-11)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(e0=[1.0, 2.0, 3.0], t_end=1.0), ValueError, "^e0:"),
        (dict(t_end=None), ValueError, "^t_end:"),
        (dict(t_end=-1.0), ValueError, "^t_end:"),
        (dict(t_end=1.0, method="Euler"), ValueError, "^method:"),
        (dict(t_end=1.0, preset="fast"), ValueError, "^preset:"),
        (dict(t_end=1.0, limits="table1"), ValueError, "^limits:"),
        (dict(t_end=1.0, limits=42), TypeError, "^limits:"),
        (dict(t_end=1.0, anti_windup="clamping"), ValueError, "^anti_windup:"),
        (dict(t_end=1.0, u_int0="warm"), ValueError, "^u_int0:"),
        (dict(t_end=1.0, limits="magnitude", u0=[0.0, 1.0]), ValueError, "^u0:"),
        (dict(t_end=1.0, u0=[2.0, 1.0]), ValueError, "^u0:"),
        (dict(t_end=1.0, t_eval=[0.0, 0.5, 0.4]), ValueError, "^t_eval:"),
        (dict(t_end=1.0, disturbance="gusts"), ValueError, "^disturbance:"),
    ],
)
def test_bad_arguments_raise_one_line_errors(uav, kwargs, exc, match):
    with pytest.raises(exc, match=match) as info:
        mp.simulate(uav, **kwargs)
    assert "\n" not in str(info.value)


def test_plant_without_default_initial_error_needs_e0(lin):
    with pytest.raises(ValueError, match="^e0:"):
        mp.simulate(lin, K_LIN, t_end=1.0)


def test_check_dissipation_does_not_apply_when_u_leaves_the_input_box():
    # A certificate over an input box covers J_u only there: a run whose u leaves it is outside the
    # certificate's scope (not a pass, not a failure), like a run that leaves the region.
    p = linear_plant([[-1.0]], [[1.0]])
    K = mp.PIGains([[-2.0]], [[-3.0]])
    tr = mp.simulate(p, K, [0.5], 10, limits=None, rtol=1e-10, atol=1e-12)
    assert tr.u.min() == pytest.approx(-1.0) and tr.u.max() < 0.5  # u(0) = K_P e(0)
    wide = mp.certify(p, K, mp.Box([-1.0], [1.0], u_box=([-1.5], [0.5])), level="lyapunov")
    narrow = mp.certify(p, K, mp.Box([-1.0], [1.0], u_box=([-0.05], [0.05])), level="lyapunov")
    held = mp.check_dissipation(tr, wide)
    assert held.applies and held.holds
    out = mp.check_dissipation(tr, narrow)
    assert not out.applies and out.holds is None
    assert out.reason.startswith("u leaves the certificate's input box at t = 0 s")
