"""mimopi.falsify: the search never breaks a certificate, and does break one with gamma halved."""

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import mimopi as mp
from mimopi._falsification import FAMILY_CLASSES
from mimopi._falsification._candidates import prepare
from mimopi._falsification._model import frozen_plant
from mimopi._falsification._problem import Problem
from mimopi.disturbances import ChirpSum, Pulse, Sinusoid, chirp_sum_eval
from mimopi.examples import K_STAR, REGIONS, linear_plant

# The linear plant of test_simulate: m = 1 < n = 2, the integrator acts on C e = e_1 (a null space of C).
A = np.array([[0.0, 1.0], [-2.0, -0.5]])
B = np.array([[0.0], [1.0]])
GAMMA = np.array([[0.0], [1.0]])
C = np.array([[1.0, 0.0]])
K_LIN = mp.PIGains([[-3.0, -2.0]], [[-2.0]])
U_BOX = ([-0.2618, 0.8], [0.2618, 1.2])
FAST = dict(t_end=10.0, verify=2)


@pytest.fixture(scope="module")
def lin():
    return linear_plant(A, B, Gamma=GAMMA, integral_outputs=C, u_trim=[0.0])


@pytest.fixture(scope="module")
def lin_lmi(lin):
    cert = mp.certify(lin, K_LIN, mp.Box([-1.0, -1.0], [1.0, 1.0], samples=5), level="lmi")
    assert cert.feasible
    return cert


@pytest.fixture(scope="module")
def uav_certs(uav):
    out = {lvl: mp.certify(uav, K_STAR, REGIONS["Omega4"], level=lvl) for lvl in ("paper", "lyapunov", "lmi")}
    out["lmi-u-box"] = mp.certify(uav, K_STAR, REGIONS["Omega4"].with_u_box(U_BOX), level="lmi")
    assert all(c.feasible for c in out.values())
    return out


# ------------------------------------------------------------------ the disturbance family
def test_chirp_sum_contains_sinusoids_and_pulses():
    t = np.linspace(0.0, 10.0, 2001)
    cs = ChirpSum([[0.1, 0.2]], [1.3], phase=[[0.0, 0.5]])
    s = Sinusoid([0.1, 0.2], [1.3, 1.3], [0.0, 0.5])
    np.testing.assert_allclose(cs.value(t), s.value(t), atol=1e-15)
    np.testing.assert_allclose(cs.derivative(t), s.derivative(t), atol=1e-15)
    p = ChirpSum([[0.3, -0.1]], [0.0], phase=np.pi / 2, start=1.0, width=2.0)
    pp = Pulse([0.3, -0.1], 1.0, 2.0)
    np.testing.assert_allclose(p.value(t), pp.value(t), atol=1e-15)
    np.testing.assert_allclose(p.derivative(t), pp.derivative(t), atol=1e-15)
    assert p.breakpoints == (1.0, 3.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 3), st.integers(1, 2), st.integers(0, 2**31 - 1))
def test_chirp_sum_derivative_round_trip_and_batch(K, l, seed):
    rng = np.random.default_rng(seed)
    width = np.where(rng.random(K) < 0.5, np.inf, rng.uniform(1.0, 6.0, K))
    cs = ChirpSum(
        rng.normal(size=(K, l)),
        rng.uniform(0.0, 3.0, K),
        phase=rng.uniform(0, 6, (K, l)),
        sweep=rng.uniform(-0.2, 0.2, K),
        start=rng.uniform(0.0, 3.0, K),
        width=width,
        offset=rng.normal(size=l),
    )
    t = np.sort(rng.uniform(0.0, 8.0, 50))
    h = 1e-6
    numeric = (cs.value(t + h) - cs.value(t - h)) / (2 * h)
    # exact away from the window ends (where d^2w/dt^2 jumps)
    ends = np.concatenate([cs.start, cs.start + cs.width])
    away = np.min(np.abs(t[:, None] - ends[None, :]), axis=1) > 1e-4
    np.testing.assert_allclose(numeric[away], cs.derivative(t)[away], atol=1e-6)
    back = ChirpSum.from_dict(json.loads(json.dumps(cs.to_dict())))
    np.testing.assert_array_equal(back.value(t), cs.value(t))
    w, wd = chirp_sum_eval(t, {k: np.concatenate([v, v]) for k, v in cs.params().items()})  # a batch of 2
    np.testing.assert_allclose(w[1], cs.value(t), atol=1e-14)
    np.testing.assert_allclose(wd[0], cs.derivative(t), atol=1e-14)


# ------------------------------------------------------------------ initial states
@settings(max_examples=20, deadline=None)
@given(
    st.sampled_from(FAMILY_CLASSES), st.integers(0, 2**31 - 1), st.sampled_from(["uav-frozen", "uav-plant", "linear"])
)
def test_initial_states_are_reached_exactly(uav, uav_certs, lin, lin_lmi, family, seed, which):
    """The run's s(0) = [f(e0, u0) + Gamma w(0); C e0] is the state the search asked for."""
    plant, K, cert, model = {
        "uav-frozen": (uav, K_STAR, uav_certs["lmi"], "auto"),
        "uav-plant": (uav, K_STAR, uav_certs["lmi-u-box"], "plant"),
        "linear": (lin, K_LIN, lin_lmi, "auto"),
    }[which]
    prob = Problem(
        plant, mp._gains.as_gains(K, plant), cert, model, plant.limits, 8.0, 200, 1.0, mp.SolveIVP("DOP853"), 1e-7
    )
    fam = family()
    X = np.random.default_rng(seed).random((5, fam.dimension(prob)))
    b = prepare(prob, fam.decode(prob, X, "screen"))
    w0 = chirp_sum_eval([0.0], b.atoms.params())[0][:, 0, :]
    s0 = np.concatenate([prob.sim_plant.f(b.e0, b.u0) + w0 @ plant.Gamma.T, b.e0 @ plant.integral_outputs.T], axis=1)
    np.testing.assert_allclose(s0, b.s0_target, atol=1e-12 * max(1.0, np.abs(b.s0_target).max()))
    np.testing.assert_allclose(b.u0, b.e0 @ K.KP.T + b.u_int0, atol=1e-15)
    # the level is spent exactly: s0^T P s0 + gamma^2 int ||dw/dt||^2 = level rho (the constant that sets w(0)
    # costs nothing), every candidate having some disturbance or some initial state; rounding only
    total = prob.storage(b.s0_target) + prob.gamma**2 * prob.energy(b.atoms)[0]
    np.testing.assert_allclose(total, b.level * prob.rho, rtol=1e-10)
    assert np.all(b.level <= prob.max_level)


# ------------------------------------------------------------------ the search against closed forms
def test_linear_worst_case_matches_its_eigenvalue(lin, lin_lmi):
    """The finite-horizon worst case of the LTI loop: simulated ratio = generalised eigenvalue."""
    # a tight screen: the screened start is compared with the closed form (the default screen is 1e-6 relative)
    res = mp.falsify(lin, K_LIN, lin_lmi, budget=6, seed=0, families=("linear-worst-case",), screen_rtol=1e-8, **FAST)
    lam = res.predictions["linear_worst_ratio"]
    start = res.history[0]
    assert start.family == "linear-worst-case" and start.phase == "start"
    assert start.ratio == pytest.approx(lam, rel=1e-6)
    # the lmi gamma is the H-infinity norm of the loop: the worst ratio approaches 1 from below
    assert res.predictions["hinf_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert 0.95 < lam < res.worst_ratio * (1 + 1e-6) < 1.0
    assert not res.violated and res.n_excluded == 0


def test_falsify_never_breaks_the_linear_certificates(lin, lin_lmi):
    paper = mp.certify(lin, K_LIN, lin_lmi.region, level="paper")
    for cert in (lin_lmi, paper):
        res = mp.falsify(lin, K_LIN, cert, budget=14, seed=3, **FAST)
        assert res.n_valid > 0 and not res.violated
        assert res.n_excluded == 0  # at max_level = 1 a correct certificate keeps every run in its region
        assert res.worst_ratio < 1.0
        assert res.worst_ratio >= res.predictions["linear_worst_ratio"] * (1 - 1e-6)


@pytest.mark.parametrize("level", ["paper", "lyapunov", "lmi", "lmi-u-box"])
def test_falsify_never_breaks_the_uav_certificates_on_omega4(uav, uav_certs, level):
    cert = uav_certs[level]
    res = mp.falsify(uav, K_STAR, cert, budget=16, seed=0, **FAST)
    assert res.model == ("plant" if level == "lmi-u-box" else "frozen")
    assert res.n_valid > 0 and not res.violated
    assert res.worst_ratio < 1.0
    assert not [r.reason for r in res.excluded if "leaves the region" in r.reason]  # max_level = 1
    # the search reaches the linearisation's finite-horizon worst case (the loop is nearly linear on Omega4)
    assert res.worst_ratio > 0.99 * res.predictions["linear_worst_ratio"]
    w = res.worst
    assert w.check.applies and w.check.holds and w.trajectory is not None
    assert w.level0 <= 1.0 + 1e-9


@pytest.mark.parametrize("case", ["linear-lmi", "uav-lmi", "uav-lmi-u-box", "uav-paper"])
def test_falsify_breaks_the_certificate_with_gamma_halved(uav, uav_certs, lin, lin_lmi, case):
    plant, K, cert = {
        "linear-lmi": (lin, K_LIN, lin_lmi),
        "uav-lmi": (uav, K_STAR, uav_certs["lmi"]),
        "uav-lmi-u-box": (uav, K_STAR, uav_certs["lmi-u-box"]),
        "uav-paper": (uav, K_STAR, uav_certs["paper"]),
    }[case]
    half = cert.with_gamma(cert.gamma / 2)
    res = mp.falsify(plant, K, half, budget=12, seed=0, **FAST)
    assert res.violated and res.worst_ratio > 1.0
    w = res.worst
    assert w.check.applies and w.check.holds is False and w.check.margin < 0
    # an independent re-run (another integrator) of the worst run breaks the inequality too
    sim = res.worst.trajectory.plant
    tr = mp.simulate(
        sim,
        K,
        w.e0,
        res.settings["t_end"],
        disturbance=w.disturbance,
        limits="plant",
        u_int0=w.u_int0,
        method="RK45",
        rtol=1e-11,
        atol=1e-13,
        dt=0.01,
    )
    again = mp.check_dissipation(tr, half)
    assert again.applies and again.holds is False
    assert 1.0 - again.relative_margin == pytest.approx(w.ratio, rel=1e-5)
    # and the certified gamma holds on that very run
    assert mp.check_dissipation(tr, cert).holds


def test_frozen_input_jacobian_is_an_assumption_the_plant_breaks(uav, uav_certs):
    """The UAV certificate with J_u at u_ref holds on the model it is about, not on the plant itself."""
    cert = uav_certs["lmi"]
    real = mp.falsify(uav, K_STAR, cert, budget=40, seed=0, model="plant", t_end=12.0, verify=2)
    assert real.model == "plant" and real.violated and real.worst_ratio > 1.0
    op = np.asarray(real.worst.params["operating_point"])
    assert np.abs(op - uav.u_ref).max() > 0.05  # found by moving the operating point away from trim
    assert any("frozen-J_u assumption is tested" in n for n in real.notes)
    with pytest.raises(ValueError, match="^model: .*input box"):
        mp.falsify(uav, K_STAR, uav_certs["lmi-u-box"], budget=2, model="frozen")


def test_frozen_model_reports_a_failing_user_f_once():
    def f(e, u):
        if np.any(e[:, 0] > 0.5):
            raise ZeroDivisionError("boom")
        return -e + np.sin(e) * u

    p = mp.Plant(f, 1, 1, np.ones((1, 1)), u_ref=[1.0], name="t")
    frozen, exact = frozen_plant(p, mp.Box([-0.4], [0.4]))
    assert not exact  # J_u(e, u_ref) = sin(e) varies with e
    np.testing.assert_allclose(frozen.f([[0.3]], [[1.2]]), [[-0.3 + np.sin(0.3)]], rtol=1e-15)  # J_u(0) = 0
    # reported once, by the plant whose code failed, at the point where it ran: the frozen model evaluates f at u_ref
    with pytest.raises(ValueError, match=r"^plant 't': f raised ZeroDivisionError: boom at e=\[0\.7\], u=\[1\.\]$"):
        frozen.f([[0.7]], [[1.2]])
    with pytest.raises(ValueError, match=r"^plant 't': f raised ZeroDivisionError: boom at e=\[0\.7\], u=\[1\.\]$"):
        frozen.jacobians([[0.7]], [[1.2]])  # complex-step through f (f itself checked first): not wrapped twice


# ------------------------------------------------------------------ bookkeeping
def test_falsify_is_deterministic_given_the_seed(uav, uav_certs):
    cert = uav_certs["lyapunov"]
    a = mp.falsify(uav, K_STAR, cert, budget=14, seed=7, t_end=8.0, verify=1)
    b = mp.falsify(uav, K_STAR, cert, budget=14, seed=7, t_end=8.0, verify=1)
    c = mp.falsify(uav, K_STAR, cert, budget=14, seed=8, t_end=8.0, verify=1)
    np.testing.assert_array_equal(a.ratios, b.ratios)
    assert a.worst_ratio == b.worst_ratio and a.worst.params == b.worst.params
    np.testing.assert_array_equal(a.worst.e0, b.worst.e0)
    assert a.worst.disturbance.to_dict() == b.worst.disturbance.to_dict()
    assert not np.array_equal(a.ratios, c.ratios)
    assert a.seed == 7 and a.budget == 14 and a.n_evaluated == 14


def test_excluded_runs_are_reported_apart_and_not_counted(uav, uav_certs):
    cert = uav_certs["lmi"]
    res = mp.falsify(uav, K_STAR, cert, budget=20, seed=1, max_level=40.0, t_end=8.0, verify=2)
    assert res.n_excluded > 0 and res.n_valid > 0
    assert res.n_valid + res.n_excluded == res.n_evaluated == 20
    assert len(res.excluded) == res.n_excluded
    assert all(r.ratio is None and not r.valid and "leaves the region" in r.reason for r in res.excluded)
    verified = [r.ratio for r in res.history if r.phase == "verify" and r.valid]
    assert res.worst_ratio == max(verified) < 1.0
    # an excluded run re-simulated: check_dissipation does not apply to it either
    r = res.excluded[0]
    tr = mp.simulate(
        res.worst.trajectory.plant,
        K_STAR,
        r.e0,
        8.0,
        disturbance=r.disturbance,
        u_int0=r.u_int0,
        limits="plant",
        rtol=1e-10,
        atol=1e-12,
        dt=0.008,
    )
    check = mp.check_dissipation(tr, cert)
    assert not check.applies and "leaves the certificate's region" in check.reason


def test_runs_that_would_hit_a_limit_are_excluded(lin):
    lim = mp.Limits.symmetric([0.004], [np.inf])
    plant = linear_plant(A, B, Gamma=GAMMA, integral_outputs=C, u_trim=[0.0], limits=lim)
    cert = mp.certify(plant, K_LIN, mp.Box([-1.0, -1.0], [1.0, 1.0], samples=5), level="lmi")
    res = mp.falsify(plant, K_LIN, cert, budget=12, seed=0, **FAST)
    hit = [r for r in res.excluded if "magnitude limit" in r.reason]
    assert hit and res.n_valid + res.n_excluded == res.n_evaluated
    r = hit[0]
    tr = mp.simulate(
        plant,
        K_LIN,
        r.e0,
        10.0,
        disturbance=r.disturbance,
        u_int0=r.u_int0,
        limits="plant",
        rtol=1e-10,
        atol=1e-12,
        dt=0.01,
    )
    assert tr.limit_active and not mp.check_dissipation(tr, cert).applies
    # without limits the same search counts every run
    free = mp.falsify(plant, K_LIN, cert, budget=12, seed=0, limits=None, **FAST)
    assert free.n_excluded == 0 and free.worst_ratio < 1.0


def test_tiny_budgets(lin, lin_lmi):
    one = mp.falsify(lin, K_LIN, lin_lmi, budget=1, seed=0, t_end=6.0)
    assert one.n_evaluated == 1 and one.history[0].phase == "verify" and one.worst is not None
    assert one.worst_ratio < 1.0
    three = mp.falsify(lin, K_LIN, lin_lmi, budget=3, seed=0, t_end=6.0)
    assert three.n_evaluated == 3 and [r.phase for r in three.history][-1] == "verify"


def test_result_to_dict_summary_and_plot(lin, lin_lmi, tmp_path):
    res = mp.falsify(lin, K_LIN, lin_lmi.with_gamma(lin_lmi.gamma / 2), budget=8, seed=0, **FAST)
    d = json.loads(res.to_json())
    assert d["violated"] is True and d["worst_ratio"] == res.worst_ratio
    assert d["worst"]["check"]["holds"] is False and len(d["history"]) == res.n_evaluated
    assert ChirpSum.from_dict(d["worst"]["disturbance"]).to_dict() == res.worst.disturbance.to_dict()
    assert "trajectory" in res.to_dict(trajectory=True)["worst"]
    text = res.summary()
    assert "VIOLATED" in text and f"{res.worst_ratio:.6g}" in text
    from mimopi.plots import save

    axes = res.plot()
    assert len(axes) == 4 and axes[0].get_yscale() == "log"
    path = tmp_path / "falsify.png"
    save(axes[0].figure, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_families_are_objects_and_names_are_aliases(lin, lin_lmi):
    by_name = mp.falsify(lin, K_LIN, lin_lmi, budget=8, seed=2, families=["pulses", "chirp"], **FAST)
    by_object = mp.falsify(
        lin, K_LIN, lin_lmi, budget=8, seed=2, families=[mp.ChirpFamily(), mp.PulsesFamily()], **FAST
    )
    np.testing.assert_array_equal(by_name.ratios, by_object.ratios)  # searched in the default set's order
    assert by_name.settings["families"] == ["pulses", "chirp"] and by_object.settings["families"] == ["chirp", "pulses"]
    assert {r.family for r in by_object.history} == {"pulses", "chirp"}


class OneSinusoid(mp.FalsificationFamily):
    """A user family: a sinusoid at a searched frequency on the first channel, from the origin."""

    name = "one-sinusoid"

    def parameter_count(self, prob):
        return 1

    def candidates(self, prob, X, level, phase):
        from mimopi.disturbances import ChirpSumBatch

        atoms = ChirpSumBatch.zeros(X.shape[0], 1, prob.l)
        atoms.frequency[:, 0] = prob.freq_from_unit(X[:, 0])
        atoms.amplitude[:, 0, 0] = 1.0
        return mp.FalsificationCandidates(self.name, phase, np.zeros((X.shape[0], prob.q)), atoms, level)


def test_a_user_family_is_searched_like_the_others(lin, lin_lmi):
    res = mp.falsify(lin, K_LIN, lin_lmi, budget=6, seed=0, families=[OneSinusoid()], **FAST)
    assert {r.family for r in res.history} == {"one-sinusoid"} and res.n_evaluated == 6
    assert res.n_valid == 6 and not res.violated
    # no start point: a budget too small to screen verifies the centre of the family's box
    one = mp.falsify(lin, K_LIN, lin_lmi, budget=1, seed=0, families=[OneSinusoid()], t_end=5.0)
    assert one.n_evaluated == 1 and one.history[0].params["x"] == [0.5, 0.5]


def test_family_settings_change_the_search_space(lin, lin_lmi):
    from mimopi._falsification._problem import Problem

    prob = Problem(lin, K_LIN, lin_lmi, "auto", None, 5.0, 100, 1.0, mp.SolveIVP("DOP853"), 1e-7)
    q, l = prob.q, prob.l
    assert mp.MultisineFamily(atoms=3).dimension(prob) == 3 * (3 + 2 * l) + q + 1 + prob.n_op + 1
    assert mp.PulsesFamily(atoms=1).dimension(prob) == (2 + l) + q + 1 + prob.n_op + 1
    assert [s.rank for s in mp.LinearWorstCaseFamily(vectors=1).starts(prob)] == [0, 2, 6]
    with pytest.raises(ValueError, match="^families: LinearWorstCaseFamily\\(vectors=999\\) combines 999"):
        mp.LinearWorstCaseFamily(vectors=999).decode(prob, np.full((1, 1000 + prob.n_op), 0.5), "start")


def test_the_verification_integrator_is_an_object_or_a_name(lin, lin_lmi):
    res = mp.falsify(lin, K_LIN, lin_lmi, budget=3, seed=0, t_end=5.0, method=mp.SolveIVP("RK45", rtol=1e-9))
    s = res.settings
    assert (s["method"], s["rtol"], s["atol"]) == ("RK45", 1e-9, 1e-9)
    assert res.worst.trajectory.metadata["method"] == "RK45"
    with pytest.raises(ValueError, match="^rtol: SolveIVP"):
        mp.falsify(lin, K_LIN, lin_lmi, method=mp.SolveIVP(), rtol=1e-8)
    with pytest.raises(ValueError, match="^method: must be one of"):
        mp.falsify(lin, K_LIN, lin_lmi, method="RK4")


def test_bad_input(uav, uav_certs, lin, lin_lmi):
    cert = uav_certs["lmi"]
    not_cert = mp.certify(uav, K_STAR.perturbed(0.8), REGIONS["Omega1"])
    assert not not_cert.feasible
    with pytest.raises(ValueError, match="^certificate: not certified .*nothing to falsify"):
        mp.falsify(uav, K_STAR.perturbed(0.8), not_cert)
    with pytest.raises(ValueError, match="^certificate: .*other gains"):
        mp.falsify(uav, K_STAR.perturbed(0.1), cert)
    with pytest.raises(ValueError, match="^certificate: it is for plant 'uav', not 'linear'"):
        mp.falsify(lin, K_LIN, replace(lin_lmi, plant="uav"))
    with pytest.raises(ValueError, match="^budget: must be >= 1"):
        mp.falsify(uav, K_STAR, cert, budget=0)
    with pytest.raises(TypeError, match="^budget: expected an integer"):
        mp.falsify(uav, K_STAR, cert, budget=2.5)
    with pytest.raises(ValueError, match="^model: must be one of"):
        mp.falsify(uav, K_STAR, cert, model="exact")
    with pytest.raises(ValueError, match="^families: must be one of"):
        mp.falsify(uav, K_STAR, cert, families=("noise",))
    with pytest.raises(ValueError, match="^families: 'chirp' is given twice"):
        mp.falsify(uav, K_STAR, cert, families=("chirp", mp.ChirpFamily()))
    with pytest.raises(TypeError, match="^families: expected a sequence"):
        mp.falsify(uav, K_STAR, cert, families="chirp")
    with pytest.raises(TypeError, match="^families: expected a FalsificationFamily"):
        mp.falsify(uav, K_STAR, cert, families=[3])
    with pytest.raises(ValueError, match="^families: give at least one"):
        mp.falsify(uav, K_STAR, cert, families=[])
    with pytest.raises(ValueError, match="^limits: must be one of"):
        mp.falsify(uav, K_STAR, cert, limits="magnitude")
    with pytest.raises(ValueError, match="^max_level: must be a finite number > 0"):
        mp.falsify(uav, K_STAR, cert, max_level=0.0)
    with pytest.raises(TypeError, match="^certificate: expected a mimopi.Certificate"):
        mp.falsify(uav, K_STAR, {"gamma": 1.0})
    with pytest.raises(TypeError, match="^seed: expected an integer"):
        mp.falsify(uav, K_STAR, cert, seed="x")
    with pytest.raises(ValueError, match="^seed: must be >= 0"):  # was numpy's error, after the set-up
        mp.falsify(uav, K_STAR, cert, seed=-1)
    with pytest.raises(TypeError, match="^progress: expected True or False"):
        mp.falsify(uav, K_STAR, cert, progress="yes")


@st.composite
def random_loop(draw):
    """A random stable loop, nonlinear in e and u (then certified over an input box), with LQR gains."""
    seed = draw(st.integers(0, 2**31 - 1))
    n = draw(st.sampled_from([1, 2]))
    nonlinear = draw(st.booleans())
    rng = np.random.default_rng(seed)
    A_ = rng.normal(size=(n, n))
    Gam = rng.normal(size=(n, draw(st.sampled_from([1, 2]))))
    a = rng.uniform(-0.5, 0.5, n) if nonlinear else np.zeros(n)
    b = rng.uniform(-0.5, 0.5, n) if nonlinear else np.zeros(n)

    def f(e, u):
        return e @ A_.T + u + b * u**3 / 3 + a * np.sin(e) ** 2

    def jac_e(e, u):
        J = np.zeros((e.shape[0], n, n), dtype=np.result_type(e, u)) + A_
        for i in range(n):
            J[:, i, i] = A_[i, i] + 2 * a[i] * np.sin(e[:, i]) * np.cos(e[:, i])
        return J

    def jac_u(e, u):
        J = np.zeros((e.shape[0], n, n), dtype=np.result_type(e, u))
        for j in range(n):
            J[:, j, j] = 1 + b[j] * u[:, j] ** 2
        return J

    p = mp.Plant(f, n, n, Gam, jac_e=jac_e, jac_u=jac_u, u_trim=np.zeros(n), name=f"random-{seed}")
    from mimopi.examples import lqr_gains

    K = lqr_gains(p, input_weight=float(rng.uniform(0.1, 10.0)))
    h = float(rng.uniform(0.05, 0.5))
    return p, K, mp.Box.symmetric([h] * n, samples=9, u_box=(-h * np.ones(n), h * np.ones(n)) if nonlinear else None)


@settings(max_examples=6, deadline=None)
@given(random_loop())
def test_falsify_never_breaks_an_lmi_certificate_on_random_loops(loop):
    p, K, region = loop
    cert = mp.certify(p, K, region, level="lmi")
    assume(cert.feasible)
    res = mp.falsify(p, K, cert, budget=8, seed=0, t_end=8.0, verify=2)
    assert res.n_valid + res.n_excluded == res.n_evaluated == 8
    # a verified run to judge (runs leaving the input box are excluded, but never all of them: 30 of 30
    # loops tried had one), and no run leaves the region: at max_level = 1 the certificate forbids it
    assert res.worst is not None
    assert not res.violated and res.worst_ratio < 1.0
    assert not [r.reason for r in res.excluded if "leaves the region" in r.reason]


# ------------------------------------------------------------------ batched screening and verification
def test_verified_runs_are_the_runs_simulate_gives(uav, uav_certs):
    """The picks are re-simulated together with simulate_many: the worst is the run simulate gives for the same
    initial state and disturbance (to the integration tolerance), and its ratio is that run's."""
    cert = uav_certs["lmi-u-box"]  # certified about the plant itself: falsify simulates the plant
    res = mp.falsify(uav, K_STAR, cert, budget=12, seed=3, t_end=6.0, verify=2)
    assert res.model == "plant"
    assert [r.phase for r in res.history].count("verify") == 2
    for r in [res.worst]:
        s = res.settings
        one = mp.simulate(
            uav,
            K_STAR,
            r.e0,
            6.0,
            disturbance=r.disturbance,
            u_int0=r.u_int0,
            dt=6.0 / s["n_out"],
            method=s["method"],
            rtol=s["rtol"],
            atol=s["atol"],
        )
        assert np.abs(r.trajectory.e - one.e).max() <= 1e-6 * max(1.0, np.abs(one.e).max())
        chk = mp.check_dissipation(one, cert)
        assert chk.applies and chk.holds
        lhs, rhs = chk.details["lhs_t"][1:], chk.details["rhs_t"][1:]
        assert r.ratio == pytest.approx(np.max(lhs[rhs > 0] / rhs[rhs > 0]), rel=1e-4)


def test_chunk_plan_shares_the_workers_between_the_batches_of_a_call():
    """The runs of the batches screened together are cut into chunks for the workers: the search's first call
    (the 35-atom linear worst case apart from the rest, 10^4-run search) and a generation (two groups of ~300:
    one chunk each, not two each, one group after the other)."""
    from mimopi._falsification._screen import MIN_CHUNK, chunk_plan

    assert chunk_plan([670, 3334], 2) == [(0, 0, 670), (1, 0, 1332), (1, 1332, 3334)]
    assert chunk_plan([273, 311], 2) == [(0, 0, 273), (1, 0, 311)]
    assert chunk_plan([273, 311], 1) == [(0, 0, 273), (1, 0, 311)]  # in process: every batch whole
    assert chunk_plan([130], 2) == [(0, 0, 65), (0, 65, 130)]
    assert chunk_plan([100], 2) == [(0, 0, 100)]  # halves would be shorter than MIN_CHUNK
    assert chunk_plan([0, 5], 2) == [(1, 0, 5)]
    rng = np.random.default_rng(0)
    for _ in range(300):
        sizes = rng.integers(0, 500, int(rng.integers(1, 4))).tolist()
        workers = int(rng.integers(1, 9))
        plan = chunk_plan(sizes, workers)
        target = -(-sum(sizes) // workers)
        for j, n in enumerate(sizes):  # every run in one chunk, in order
            mine = [(a, z) for b, a, z in plan if b == j]
            assert [a for a, _ in mine] == [0] + [z for _, z in mine[:-1]] if n else not mine
            assert not n or mine[-1][1] == n
            for a, z in mine:
                assert z - a >= MIN_CHUNK or len(mine) == 1
                assert z - a < max(target, 2 * MIN_CHUNK) + 2 * MIN_CHUNK  # short ends join a span
        assert len(plan) <= workers + len(sizes)


def _worker_blas_threads(_, chunk):
    import os

    from mimopi._executor import openblas_threads

    return openblas_threads(), os.environ.get("OPENBLAS_NUM_THREADS")


def test_pool_workers_run_their_blas_on_one_thread():
    """A pool runs one worker per core: a worker's multithreaded BLAS would put two busy threads on every core
    (on the 10^4-run UAV search a worker's OpenBLAS helper thread took a third of its CPU time)."""
    import scipy.linalg  # noqa: F401 - its own OpenBLAS is loaded too

    from mimopi._executor import Workers, openblas_threads

    here = openblas_threads()
    if not here:
        pytest.skip("no OpenBLAS loaded (another BLAS, or not Linux)")
    if all(h == 1 for h in here):
        pytest.skip("the parent already runs OpenBLAS on one thread: the workers' setting would show nothing")
    with Workers(None, "process", 2) as workers:
        seen = list(workers.map(_worker_blas_threads, [0, 1]))
    assert seen == [([1] * len(here), "1")] * 2
    assert openblas_threads() == here  # the parent's own BLAS is left alone


def test_falsify_on_a_process_pool_or_an_executor_equals_in_process(lin, lin_lmi):
    """The screening chunks run on the shared executor of certify_many (its Dask route is tested there)."""
    from concurrent.futures import ThreadPoolExecutor

    kw = dict(budget=16, seed=2, t_end=3.0, verify=2)
    here = mp.falsify(lin, K_LIN, lin_lmi, **kw)
    pool = mp.falsify(lin, K_LIN, lin_lmi, executor="process", max_workers=2, **kw)
    with ThreadPoolExecutor(2) as ex:
        threads = mp.falsify(lin, K_LIN, lin_lmi, executor=ex, **kw)
    for other in (pool, threads):
        np.testing.assert_allclose(other.ratios, here.ratios, rtol=1e-9)
        assert other.worst.params == here.worst.params
