"""Output feedback: Plant(..., outputs=C_y), K_P acting on y = C_y e, checked against full-state routes."""

import numpy as np
import pytest

import mimopi as mp
from mimopi.examples import linear_plant

# three states, two inputs; positions measured, the velocity-like third state not
A = np.array([[-1.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.5, 0.0, -3.0]])
B = -np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])  # e = r - y: the inputs enter de/dt with a minus sign
CY = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
REGION = mp.Box(-np.ones(3), np.ones(3))
K_Y = mp.PIGains(KP=[[1.5, 0.2], [-0.1, 2.0]], KI=[[0.8, 0.0], [0.1, 0.6]])


def measured_plant(**kwargs):
    return linear_plant(A, B, integral_outputs=CY, outputs=CY, name="three", **kwargs)


def test_output_gain_is_the_full_state_gain_kp_cy():
    plant = measured_plant()
    assert plant.r == 2 and plant.describe()["outputs"] == CY.tolist()
    full = K_Y.check_fits(plant)
    np.testing.assert_array_equal(full.KP, K_Y.KP @ CY)
    np.testing.assert_array_equal(
        mp.closed_loop_matrix(plant, K_Y, np.zeros(3)), mp.closed_loop_matrix(plant, full, np.zeros(3))
    )
    # the same numbers as the full-state plant given the gain K_P C_y, for every level
    state = linear_plant(A, B, integral_outputs=CY, name="three")
    for level in ("paper", "lyapunov", "lmi"):
        a, b = mp.certify(plant, K_Y, REGION, level=level), mp.certify(state, full, REGION, level=level)
        assert a.feasible and a.gamma == b.gamma
    # stacked arrays [K_P, K_I] of width r + p, single and batched
    stacked = np.hstack([K_Y.KP, K_Y.KI])
    assert mp.certify(plant, stacked, REGION).gamma == mp.certify(plant, K_Y, REGION).gamma
    batch = mp.certify_many(plant, stacked[None], REGION)
    assert batch.gamma[0] == pytest.approx(mp.certify(plant, K_Y, REGION).gamma, rel=1e-12)


def test_lmi_gamma_of_output_feedback_is_the_hinf_norm_of_its_loop():
    """Closed-loop A_K = D1 + D2 [K_P C_y, K_I] built by hand; its H-infinity norm by frequency sweep."""
    from _hinf import hinf_lower_bound

    plant = measured_plant()
    cert = mp.certify(plant, K_Y, REGION, level="lmi")
    q = plant.q
    A_K = np.zeros((q, q))
    A_K[:3, :3] = A + B @ K_Y.KP @ CY
    A_K[:3, 3:] = B @ K_Y.KI
    A_K[3:, :3] = CY
    np.testing.assert_allclose(cert.vertices[0], A_K, rtol=1e-14, atol=1e-15)
    G = np.vstack([np.eye(3), np.zeros((2, 3))])
    peak = hinf_lower_bound(A_K, G)
    assert peak <= cert.gamma <= peak * (1 + 1e-7)


def test_simulation_applies_kp_to_the_measured_outputs():
    plant = measured_plant()
    e0 = np.array([0.2, -0.1, 0.3])  # the unmeasured third error must not move u
    tr = mp.simulate(plant, K_Y, e0, 0.5, limits=None, u_int0=[0.0, 0.0])
    np.testing.assert_allclose(tr.u_cmd[0], K_Y.KP @ (CY @ e0), rtol=1e-12, atol=1e-14)


def test_full_state_gains_that_use_unmeasured_errors_are_refused():
    plant = measured_plant()
    assert mp.PIGains(KP=K_Y.KP @ CY, KI=K_Y.KI).check_fits(plant).KP.shape == (2, 3)  # acts through y: accepted
    bad = mp.PIGains(KP=[[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]], KI=K_Y.KI)
    with pytest.raises(mp.InputError, match="does not measure"):
        mp.certify(plant, bad, REGION)
    with pytest.raises(mp.InputError, match=r"needs \(2, 2\) on its outputs"):
        mp.certify(plant, mp.PIGains(KP=[[1.0]] * 2, KI=K_Y.KI), REGION)
    with pytest.raises(mp.InputError, match="outputs: a square C_y"):
        linear_plant(A, B, outputs=np.eye(3))
    with pytest.raises(mp.InputError, match=r"outputs: expected shape \(r, 3\)"):
        linear_plant(A, B, outputs=np.eye(2))


def test_reference_gains_on_outputs_and_json_round_trip(tmp_path):
    plant = measured_plant(reference_gains=K_Y, default_region=REGION)
    cert = mp.certify(plant, level="lmi")
    cert.to_json(tmp_path / "c.json")
    back = mp.Certificate.from_json(tmp_path / "c.json")
    # the certificate records the gain the loop applies, K_P C_y, which certifies again to the same gamma
    assert back.K.KP.shape == (2, 3)
    assert mp.certify(plant, back.K, level="lmi").gamma == cert.gamma


def test_weights_on_the_integrated_part_and_on_the_disturbance_are_exact():
    """integral_outputs = W_z C with K_I W_z^-1, Gamma = Gamma W_w^-1: the same loop, gamma of the weighted gain."""
    from _hinf import hinf_lower_bound

    W_z, W_w = np.diag([10.0, 0.5]), np.diag([2.0, 1.0, 4.0])
    base = linear_plant(A, B, integral_outputs=CY, name="three")
    weighted = linear_plant(A, B, Gamma=np.linalg.inv(W_w), integral_outputs=W_z @ CY, name="three")
    K = mp.PIGains(KP=K_Y.KP @ CY, KI=K_Y.KI)
    K_w = mp.PIGains(KP=K.KP, KI=K.KI @ np.linalg.inv(W_z))
    # the same controller: u_dot = K_P e_dot + K_I C e in both
    A_base = mp.closed_loop_matrix(base, K, np.zeros(3))[0]
    T = np.diag(np.r_[np.ones(3), np.diag(W_z)])  # s_weighted = T s
    np.testing.assert_allclose(mp.closed_loop_matrix(weighted, K_w, np.zeros(3))[0], T @ A_base @ np.linalg.inv(T))
    gamma_w = mp.certify(weighted, K_w, REGION, level="lmi").gamma
    # independent: the H-infinity norm from W_w w_dot to [e_dot; W_z C e] of the unweighted loop
    G = np.vstack([np.eye(3), np.zeros((2, 3))]) @ np.linalg.inv(W_w)
    peak = hinf_lower_bound(T @ A_base @ np.linalg.inv(T), T @ G)
    assert peak <= gamma_w <= peak * (1 + 1e-7)
    assert abs(gamma_w - mp.certify(base, K, REGION, level="lmi").gamma) > 0.1  # the weights matter


def _on_outputs(K):
    """The gains on y of full-state gains K_P = K_y C_y (exact when K_P acts through y)."""
    KY = K.KP @ np.linalg.pinv(CY)
    np.testing.assert_allclose(KY @ CY, K.KP, atol=1e-12 * max(1.0, np.abs(K.KP).max()))
    return KY


def test_tune_searches_output_feedback_gains_and_certifies_them():
    plant = measured_plant(reference_gains=K_Y)
    # a mask on [K_P (m, r), K_I]: both diagonal on y, from the diagonal of K_Y
    mask = np.array([[True, False, True, False], [False, True, False, True]])
    K_diag = mp.PIGains(KP=np.diag(np.diag(K_Y.KP)), KI=np.diag(np.diag(K_Y.KI)))
    masked = mp.tune(
        plant,
        REGION,
        mp.DESearch(maxiter=2, popsize=4, start=K_diag, local=mp.NelderMead(maxfev=30)),
        level="lyapunov",
        structure=mask,
        seed=0,
    )
    iterated = mp.tune(plant, REGION, method="iterated-lmi", start=K_Y)
    for r in (masked, iterated):  # the search methods share the structure: DE with start= and NelderMead
        cert = mp.certify(plant, r.K, REGION, level=r.level)
        assert r.K.KP.shape == (2, 3) and cert.feasible and cert.gamma == pytest.approx(r.gamma, rel=1e-9)
        _on_outputs(r.K)  # K_P acts through y only (certify would refuse it otherwise)
    assert masked.gamma <= mp.certify(plant, K_diag, REGION, level="lyapunov").gamma
    assert iterated.gamma <= mp.certify(plant, K_Y, REGION, level="lmi").gamma
    KY = _on_outputs(masked.K)
    assert abs(KY[0, 1]) + abs(KY[1, 0]) < 1e-12 and masked.K.KI[0, 1] == 0 and masked.K.KI[1, 0] == 0


def test_tune_on_outputs_refuses_what_it_cannot_search():
    plant = measured_plant(reference_gains=K_Y)
    with pytest.raises(mp.InputError, match="^plant: 'three' has outputs= .* method 'lmi' synthesises a full-state"):
        mp.tune(plant, REGION, method="lmi", gain_bound=10.0)
    with pytest.raises(mp.InputError, match=r"^structure: mask must have shape \(2, 4\) \(K_P on the 2 measured"):
        mp.tune(plant, REGION, structure=np.ones((2, 5), dtype=bool))
