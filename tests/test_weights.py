"""Weights on s and on dw/dt (certify(..., weights=Weights(s=W_z, w=W_w))): what gamma then measures.

Cross-checks: the weighted lmi gamma of random LTI loops against the H-infinity norm of the weighted loop
``diag(I, W_z) (sI - A_K)^-1 G W_w^-1`` (Hamiltonian bisection, independent of the library), and weighted
certificates against the unweighted certificates of the hand-transformed plant (C -> W_z C, K_I -> K_I W_z^-1,
Gamma -> Gamma W_w^-1, w_box -> W_w w_box) at every level and in plant scope.
"""

from dataclasses import replace

import numpy as np
import pytest
from _hinf import hinf_norm

import mimopi as mp
from mimopi.examples import linear_plant, lqr_gains
from mimopi.exceptions import InputError, InputTypeError

A = np.array([[-1.0, 0.5], [0.0, -2.0]])
B = np.array([[1.0, 0.2], [0.0, 1.0]])
BOX = mp.Box([-1.0, -1.0], [1.0, 1.0])


def _spd(rng, k):
    M = rng.normal(size=(k, k))
    return M @ M.T + 0.3 * np.eye(k)


def _random_loop(rng, n, m):
    while True:
        Am = rng.normal(size=(n, n)) - 1.5 * np.eye(n)  # well-posed loops: gamma of order 1-100
        Bm = rng.normal(size=(n, m))
        if np.linalg.matrix_rank(Bm) == m:
            break
    plant = linear_plant(Am, Bm, Gamma=rng.normal(size=(n, 2)), integral_outputs=np.eye(n)[:m], name="random")
    return plant, lqr_gains(plant)


@pytest.mark.parametrize("seed,n,m", [(0, 2, 1), (1, 2, 2), (2, 3, 2), (3, 3, 1)])
def test_weighted_lmi_gamma_is_the_hinf_norm_of_the_weighted_loop(seed, n, m):
    rng = np.random.default_rng(seed)
    plant, K = _random_loop(rng, n, m)
    W_z = _spd(rng, m) if seed % 2 else np.diag(rng.uniform(0.3, 3.0, m))  # full and diagonal
    W_w = _spd(rng, 2) if seed % 2 == 0 else rng.uniform(0.3, 3.0, 2)
    cert = mp.certify(plant, K, mp.Box(-np.ones(n), np.ones(n)), level="lmi", weights=mp.Weights(s=W_z, w=W_w))
    A_K = mp.closed_loop_matrix(plant, K, np.zeros(n))[0]
    G = mp.disturbance_matrix(plant) @ np.linalg.inv(W_w if np.ndim(W_w) == 2 else np.diag(W_w))
    C_s = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((m, n)), W_z]])
    norm = hinf_norm(A_K, G, C_s)
    assert cert.feasible and norm * (1 - 1e-9) <= cert.gamma <= norm * (1 + 1e-7)
    plain = mp.certify(plant, K, mp.Box(-np.ones(n), np.ones(n)), level="lmi")
    assert plain.gamma == pytest.approx(hinf_norm(A_K, mp.disturbance_matrix(plant), np.eye(n + m)), rel=1e-7)
    assert abs(cert.gamma / plain.gamma - 1) > 1e-3  # the weights change the number


def _by_hand(plant_kwargs, W_z, W_w, K):
    """The plant with C -> W_z C and Gamma -> Gamma W_w^-1, the gains with K_I -> K_I W_z^-1 (docs/control.md)."""
    C = plant_kwargs.get("integral_outputs", np.eye(2))
    G = plant_kwargs.get("Gamma", np.eye(2))
    hand = linear_plant(
        A, B, **{**plant_kwargs, "integral_outputs": W_z @ C, "Gamma": G @ np.linalg.inv(W_w)}, name="linear"
    )
    return hand, mp.PIGains(K.KP, K.KI @ np.linalg.inv(W_z))


@pytest.mark.parametrize("level", ["paper", "lyapunov", "lmi"])
def test_weighted_certificate_is_the_certificate_of_the_hand_transformed_plant(level):
    kwargs = {"limits": mp.Limits.symmetric(u_abs=[2.0, 2.0], du_abs=[50.0, 50.0])}
    plant = linear_plant(A, B, **kwargs)
    K = lqr_gains(plant)
    W_z, W_w = np.array([[2.0, 0.5], [0.5, 1.0]]), np.diag([3.0, 0.5])
    region = BOX.with_u_box(([-2.0] * 2, [2.0] * 2)).with_w_box(([-0.05, -0.1], [0.05, 0.1]))
    cert = mp.certify(plant, K, region, level=level, weights=mp.Weights(s=W_z, w=np.diag(W_w)))
    hand, K_hand = _by_hand(kwargs, W_z, W_w, K)
    hand_region = region.with_w_box(([-0.15, -0.05], [0.15, 0.05]))  # W_w w_box
    ref = mp.certify(hand, K_hand, hand_region, level=level)
    assert cert.feasible and cert.scope == "plant" and ref.scope == "plant"
    np.testing.assert_allclose(cert.gamma, ref.gamma, rtol=1e-9)
    if level != "lmi":  # closed forms: the same numbers to rounding (the SDP's P is not unique: gamma only)
        np.testing.assert_allclose(cert.P, ref.P, rtol=1e-12, atol=1e-14 * np.abs(ref.P).max())
        np.testing.assert_allclose(cert.input_box, ref.input_box, rtol=1e-12, atol=1e-14)
    assert cert.K == K and cert.region == region  # what the user gave: the certificate records the physical loop
    assert cert.header()[0].startswith("weights: gamma bounds the gain from W_w dw/dt to diag(I, W_z) s")


def test_identity_weights_are_no_weights_exactly():
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    plain = mp.certify(plant, K, BOX, level="lmi")
    for W in (mp.Weights(), mp.Weights(s=np.eye(2), w=[1.0, 1.0]), mp.Weights(s=np.eye(4))):
        cert = mp.certify(plant, K, BOX, level="lmi", weights=W)
        assert cert.weights is None and cert.gamma == plain.gamma and np.array_equal(cert.P, plain.P)


def test_whole_s_weight_with_identity_on_de_dt_is_the_integral_weight():
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    W_s = np.diag([1.0, 1.0, 4.0, 0.25])
    a = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=W_s))
    b = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=[4.0, 0.25]))
    assert a.gamma == b.gamma and a.weights.s.tolist() == [[4.0, 0.0], [0.0, 0.25]]


def test_weighted_certificate_round_trips_and_verifies(tmp_path):
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    cert = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=[5.0, 1.0], w=[[2.0, 0.5], [0.5, 1.0]]))
    path = tmp_path / "cert.json"
    cert.to_json(path)
    back = mp.Certificate.from_json(path)
    assert np.array_equal(back.weights.s, cert.weights.s) and np.array_equal(back.weights.w, cert.weights.w)
    assert back.header() == cert.header() and back.summary().splitlines()[0].startswith("weights:")
    assert mp.verify_certificate(back, plant).ok
    # its gamma is not a certificate of the unweighted gain (nor of a lighter disturbance weight)
    light = mp.Certificate.from_dict({**cert.to_dict(), "weights": {"s": [[5.0, 0.0], [0.0, 1.0]], "w": None}})
    assert not mp.verify_certificate(light, plant).ok
    # the vertices as python-control systems carry the weighted G
    pytest.importorskip("control")
    (sys,) = cert.closed_loop(plant)
    np.testing.assert_allclose(sys.B, mp.disturbance_matrix(plant) @ np.linalg.inv(cert.weights.w) @ np.eye(2))


def _sine(amplitude):
    return mp.disturbances.Sinusoid(amplitude, 1.3)  # w(0) = 0: from rest, s(0) = 0


RUN = dict(e0=[0.0, 0.0], t_end=3.0, limits=None, dt=0.05, rtol=1e-10, atol=1e-12)


def test_check_dissipation_of_a_weighted_certificate_is_the_check_of_the_weighted_loop():
    # Two routes to the same numbers: the physical run with the weighted sides from its Gram integrals, and the
    # run of the loop in the weighted coordinates (C -> W_z C, K_I -> K_I W_z^-1, Gamma -> Gamma W_w^-1 driven by
    # w~ = W_w w, a sinusoid of amplitude W_w a) checked as an unweighted loop with the same P and gamma.
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    W_z, W_w = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([[1.5, 0.4], [0.4, 0.8]])
    cert = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=W_z, w=W_w))
    a = np.array([0.3, -0.2])
    tr = mp.simulate(plant, K, disturbance=_sine(a), **RUN)
    chk = mp.check_dissipation(tr, cert)
    hand, K_hand = _by_hand({}, W_z, W_w, K)
    ref_cert = replace(cert, K=K_hand, weights=None)
    ref = mp.check_dissipation(mp.simulate(hand, K_hand, disturbance=_sine(W_w @ a), **RUN), ref_cert)
    assert chk.applies and chk.holds and ref.holds
    np.testing.assert_allclose([chk.lhs, chk.rhs], [ref.lhs, ref.rhs], rtol=1e-8)
    np.testing.assert_allclose(chk.details["lhs_t"], ref.details["lhs_t"], rtol=1e-7, atol=1e-12)
    assert abs(chk.lhs / tr.integrals["s_sq"][-1] - 1) > 0.1  # the weights change the sides
    assert "int ||W_s s||^2" in chk.summary() and chk.details["weights"] == cert.weights.to_dict()
    # a false claim of the same certificate fails on the same run: gamma below what the run needs
    energy = chk.rhs / cert.gamma**2  # s(0) = 0: rhs = gamma^2 int ||W_w dw/dt||^2
    false = cert.with_gamma(0.9 * np.sqrt(chk.lhs / energy))
    bad = mp.check_dissipation(tr, false)
    assert bad.applies and bad.holds is False and bad.summary().startswith("dissipation inequality FAILS")
    # the falsifier on the weighted certificate is the falsifier of the hand-transformed loop's certificate
    # (its disturbances are the weighted w~ = W_w w): the same search, the same worst ratio
    opts = dict(budget=2, t_end=2.0, n_out=30, verify=1, seed=3, families=["linear-worst-case", "initial-state"])
    res = mp.falsify(plant, K, cert, **opts)
    res_ref = mp.falsify(hand, K_hand, ref_cert, **opts)
    # the weighted linear worst case nearly attains the weighted gamma (measured 0.99975) and never exceeds it
    assert not res.violated and 0.99 < res.worst_ratio <= 1.0 and res.worst.check.holds
    np.testing.assert_allclose(res.worst_ratio, res_ref.worst_ratio, rtol=1e-9)
    assert res.settings["weights"] == cert.weights.to_dict() and res.settings["K"] == K.to_dict()
    assert any(n.startswith("weighted certificate: the runs are of the same loop") for n in res.notes)


def test_check_dissipation_of_a_scalar_integral_weight_is_the_loop_with_C_scaled():
    # W_z = c I, W_w = I: the weighted inequality of a run is the unweighted one of the loop integrating c C e
    # with K_I / c (the same run), with the same gamma and P
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    c = 3.0
    cert = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=[c, c]))
    K_c = mp.PIGains(K.KP, K.KI / c)
    scaled = linear_plant(A, B, integral_outputs=c * np.eye(2))
    ref_cert = replace(cert, K=K_c, weights=None)
    run = dict(RUN, e0=[0.2, -0.1])  # from a non-zero start: the storage term counts, in the weighted s~(0)
    chk = mp.check_dissipation(mp.simulate(plant, K, disturbance=_sine([0.2, 0.1]), **run), cert)
    ref = mp.check_dissipation(mp.simulate(scaled, K_c, disturbance=_sine([0.2, 0.1]), **run), ref_cert)
    assert chk.holds and ref.holds and chk.storage0 > 0
    np.testing.assert_allclose([chk.lhs, chk.rhs, chk.storage0], [ref.lhs, ref.rhs, ref.storage0], rtol=1e-8)


def test_falsify_breaks_a_false_weighted_claim():
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    cert = mp.certify(plant, K, BOX, level="lmi", weights=mp.Weights(s=[[2.0, 0.5], [0.5, 1.0]], w=[1.5, 0.5]))
    opts = dict(budget=2, t_end=3.0, n_out=40, verify=1, seed=0, families=["linear-worst-case"])
    # the weighted linear worst case breaks a claim 30 % below the weighted gamma (tests/test_falsify.py: the
    # unweighted search on the unweighted certificate)
    res = mp.falsify(plant, K, cert.with_gamma(0.7 * cert.gamma), **opts)
    assert res.violated and res.worst_ratio > 1.5


@pytest.mark.parametrize(
    "make, exc, match",
    [
        (lambda: mp.Weights(s=[1.0, -1.0]), InputError, r"^weights: s must have positive diagonal entries"),
        (lambda: mp.Weights(w=[[1.0, 2.0], [0.0, 1.0]]), InputError, r"^weights: w \(2x2\) must be symmetric"),
        (lambda: mp.Weights(w=[[1.0, 2.0], [2.0, 1.0]]), InputError, r"^weights: w \(2x2\) must be positive definite"),
        (lambda: mp.Weights(s=np.ones((2, 3))), InputError, r"^weights: s must be a vector .* got shape \(2, 3\)"),
        (lambda: mp.Weights(s=[np.nan, 1.0]), InputError, r"^s: contains NaN"),
    ],
)
def test_bad_weights(make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_weights_that_do_not_fit_the_plant():
    plant = linear_plant(A, B)
    K = lqr_gains(plant)
    with pytest.raises(InputError, match=r"^weights: s has shape \(3, 3\), plant 'linear' needs \(2, 2\) on C e"):
        mp.certify(plant, K, BOX, weights=mp.Weights(s=[1.0, 2.0, 3.0]))
    with pytest.raises(InputError, match=r"^weights: w has shape \(3, 3\), plant 'linear' needs \(2, 2\)"):
        mp.certify(plant, K, BOX, weights=mp.Weights(w=[1.0, 2.0, 3.0]))
    with pytest.raises(InputError, match=r"^weights: s weights de/dt .* a change of the error coordinates"):
        mp.certify(plant, K, BOX, weights=mp.Weights(s=[2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(InputTypeError, match=r"^weights: expected a mimopi.Weights, got list"):
        mp.certify(plant, K, BOX, weights=[1.0, 2.0])


@pytest.mark.parametrize("level", ["paper", "lyapunov", "lmi"])
def test_certify_many_with_weights_equals_weighted_certify_one_by_one(level):
    from mimopi.examples import K_STAR, REGIONS, uav_guidance

    uav = uav_guidance()
    # the paper level's M_K is not invariant under the change of integrator coordinates: it certifies a
    # scalar W_z here, the sound levels a full one
    W_z = [1.5, 1.5] if level == "paper" else [[2.0, 0.3], [0.3, 0.5]]
    W = mp.Weights(s=W_z, w=[1.5, 0.4])
    gains = [K_STAR.perturbed(eps) for eps in ((-1.0, 0.0, 0.6) if level != "lmi" else (-1.0, 0.6))]
    batch = mp.certify_many(uav, gains, REGIONS["Omega1"], level=level, weights=W)
    one = [mp.certify(uav, g, REGIONS["Omega1"], level=level, weights=W) for g in gains]
    plain = mp.certify_many(uav, gains, REGIONS["Omega1"], level=level)
    assert batch.weights is not None and np.array_equal(batch.weights.s, one[0].weights.s)
    assert batch.feasible.tolist() == [c.feasible for c in one] and batch.feasible.any()
    # bit for bit, as unweighted (tests/test_batch.py): the kernel runs on the same loop matrices
    np.testing.assert_array_equal(batch.gamma, [c.gamma if c.feasible else np.inf for c in one])
    for name in ("L", "S", "M", "R", "alpha0", "alpha_sup"):
        np.testing.assert_array_equal(
            getattr(batch, name), [np.nan if getattr(c, name) is None else getattr(c, name) for c in one], err_msg=name
        )
    np.testing.assert_array_equal(batch.K, np.stack([g.K for g in gains]))  # the physical gains, not the loop's
    assert np.all(np.abs(batch.gamma[batch.feasible] / plain.gamma[batch.feasible] - 1) > 1e-3)
    assert batch.to_dict()["weights"] == one[0].weights.to_dict() and "(weighted)" in batch.summary()


# ----------------------------------------------------------------------------- tune(..., weights=)
W_UAV = mp.Weights(s=[[1.5, 0.3], [0.3, 1.0]], w=[1.0, 2.0])


def test_tune_search_minimises_the_weighted_gamma():
    from mimopi.examples import K_STAR, REGIONS, uav_guidance

    uav, omega1 = uav_guidance(), REGIONS["Omega1"]
    opts = dict(structure="coupled", seed=0, maxiter=2, popsize=4, local_maxfev=20, progress=False)
    r = mp.tune(uav, omega1, level="lyapunov", weights=W_UAV, **opts)
    start = mp.certify(uav, K_STAR, omega1, level="lyapunov", weights=W_UAV)  # the search starts at K*
    again = mp.certify(uav, r.K, omega1, level="lyapunov", weights=W_UAV)
    assert r.certificate.weights is not None and r.certificate.gamma == again.gamma == r.gamma
    assert r.gamma <= start.gamma and all(c.weights is not None for c in r.certificates.values())
    plain = mp.tune(uav, omega1, level="lyapunov", **opts)
    assert plain.K != r.K and plain.certificate.weights is None  # another optimum: another question
    assert mp.tune(uav, omega1, level="lyapunov", weights=mp.Weights(), **opts).K == plain.K  # identity: none
    with pytest.raises(InputError, match=r"^objective: 'R' takes no weights: R_K = 1/lambda_max"):
        mp.tune(uav, omega1, objective="R", weights=W_UAV, **opts)


def test_tune_lmi_methods_minimise_the_weighted_gamma():
    from mimopi.examples import K_STAR, REGIONS, uav_guidance

    uav, omega2 = uav_guidance(), REGIONS["Omega2"]
    syn = mp.tune(uav, omega2, method=mp.LMISynthesis(gain_bound=5.0), limits=None, weights=W_UAV)
    plain = mp.tune(uav, omega2, method=mp.LMISynthesis(gain_bound=5.0), limits=None)
    weighted_of_plain = mp.certify(uav, plain.K, omega2, level="lmi", weights=W_UAV)
    assert syn.certificate.weights is not None and syn.synthesis["bound_respected"]
    assert syn.gamma <= syn.synthesis["gamma_bound"] and syn.gamma < 0.95 * weighted_of_plain.gamma
    assert np.linalg.norm(syn.K.K, 2) <= 5.0 * (1 + 1e-6)  # the gain bound is on the physical gains
    # the synthesis' own re-verified bound is the weighted one: vertex_gamma with S = diag(I, W_z), G W_w^-1
    ref = mp.tune(uav, REGIONS["Omega1"], mp.IteratedLMI(start=K_STAR, gain_bound=8.0, max_steps=2), weights=W_UAV,
                  progress=False)  # fmt: skip
    start = mp.certify(uav, K_STAR, REGIONS["Omega1"], level="lmi", weights=W_UAV)
    assert ref.refinement["start_gamma"] == pytest.approx(start.gamma, rel=1e-9)
    assert ref.certificate.weights is not None and ref.gamma < start.gamma


def test_plant_scope_certifier_with_weights_is_weighted_certify_for_the_plant():
    from mimopi._tuning._plant_scope import PlantScopeCertifier
    from mimopi.examples import K_STAR, REGIONS, uav_guidance

    uav = uav_guidance()
    deg = np.pi / 180
    region = REGIONS["Omega4"].with_u_box(([-15 * deg, 0.8], [15 * deg, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    W = mp.Weights(s=[2.0, 1.0], w=[1.0, 0.5])
    gains = [K_STAR, K_STAR.perturbed(0.1)]
    batch = PlantScopeCertifier(uav, region, "lyapunov", weights=W)(gains)
    for i, K in enumerate(gains):
        c = mp.certify(uav, K, region, level="lyapunov", scope="plant", weights=W)
        assert batch.feasible[i] == c.feasible
        if c.feasible:
            assert batch.gamma[i] == pytest.approx(c.gamma, rel=1e-12)
            assert batch.energy[i] == pytest.approx(c.validity.max_energy, rel=1e-12)
    assert batch.feasible[0] and batch.weights is not None
    closed = PlantScopeCertifier(uav, region, "lyapunov", weights=W).close(K_STAR.K)
    assert closed.weights is not None and closed.K == K_STAR and closed.region == region
