"""Certificates about the plant: the w_box, the Krawczyk closure of the input and state box, the scope.

Closed forms (a linear plant: the implied input box by hand), the UAV's box against the plant equation solved
on the level set, the certificate against simulations of the plant itself, and bad input.
"""

import json

import numpy as np
import pytest
from _cli import assert_usage_error, run

import mimopi as mp
from mimopi._certify import with_box_scale
from mimopi.disturbances import Step
from mimopi.examples import K_STAR, REGIONS, linear_plant, lqr_gains
from mimopi.exceptions import InputError

U_BOX = ([-0.2618, 0.8], [0.2618, 1.2])
A = np.array([[-1.0, 0.5], [0.0, -2.0]])
B = np.array([[1.0, 0.2], [0.0, 1.0]])
W = np.array([0.1, 0.05])


@pytest.fixture(scope="module")
def uav_cert(uav):
    region = REGIONS["Omega4"].with_u_box(U_BOX).with_w_box(([-0.02] * 2, [0.02] * 2))
    return mp.certify(uav, K_STAR, region, level="lmi")


@pytest.fixture(scope="module")
def lin():
    plant = linear_plant(A, B, limits=mp.Limits.symmetric(u_abs=[2.0, 2.0], du_abs=[50.0, 50.0]))
    return plant, lqr_gains(plant)


def _lin_region(u_half):
    return mp.Box([-1, -1], [1, 1], u_box=([-u_half] * 2, [u_half] * 2), w_box=(-W, W))


def _by_hand(P, rho):
    """u - u_ref = B^-1 (de/dt - A e - Gamma w) with e = C e = y: its extent over the level set and the w box."""
    Bi = np.linalg.inv(B)
    G = np.hstack([Bi, -Bi @ A])  # rows act on s = (de/dt, e)
    quad = np.einsum("ij,jk,ik->i", G, np.linalg.inv(P), G)
    return np.sqrt(rho * quad), np.abs(Bi) @ W


# ---------------------------------------------------------------- closed forms on a linear plant


def test_linear_input_box_is_the_closed_form(lin):
    plant, K = lin
    c = mp.certify(plant, K, _lin_region(1.5), level="lmi")
    assert c.scope == "plant" and c.feasible
    assert c.closure.rho == c.closure.rho_validity  # closes at the validity level
    s_ext, w_ext = _by_hand(c.P, c.validity.rho)
    np.testing.assert_allclose(c.input_box[1], s_ext + w_ext, rtol=1e-9)
    np.testing.assert_allclose(c.input_box[0], -(s_ext + w_ext), rtol=1e-9)
    # the errors: the level set's own extents (C = I covers every axis)
    np.testing.assert_allclose(c.state_box[1], c.validity.e_extent, rtol=1e-9)


def test_linear_level_lowered_to_where_the_box_fits(lin):
    plant, K = lin
    c = mp.certify(plant, K, _lin_region(0.4), level="lmi")
    s_ext, w_ext = _by_hand(c.P, 1.0)
    rho_star = float(((0.4 - w_ext) ** 2 / s_ext**2).min())  # the largest level whose input box fits in +-0.4
    cl = c.closure
    assert rho_star < cl.rho_validity
    assert rho_star - cl.rho_validity * 2.0**-13 <= cl.rho <= rho_star
    assert c.validity.rho == cl.rho and c.validity.scope == "plant"
    assert np.all(c.input_box[1] <= 0.4) and "of the validity level" in cl.reason


def test_linear_w_box_alone_too_large_is_not_certified(lin):
    plant, K = lin
    region = mp.Box([-1, -1], [1, 1], u_box=([-0.05] * 2, [0.05] * 2), w_box=(-W, W))
    c = mp.certify(plant, K, region, level="lmi")
    assert not c.feasible and c.gamma is None and c.scope == "plant"
    assert "even as rho -> 0 the w_box alone" in c.reason and "u1 reaches" in c.reason
    assert c.header()[0].startswith("scope: plant -- not certified for the plant")
    # the same region for the model: the level's inequality, with u in the box assumed
    m = mp.certify(plant, K, region, level="lmi", scope="model")
    assert m.feasible and m.scope == "model" and "assumes u stays in the input box" in m.scope_note


def test_p_less_than_m_says_why_not(lin):
    plant0, _ = lin
    plant = linear_plant(A, B, integral_outputs=[[1.0, 0.0]], limits=plant0.limits)
    K = mp.PIGains(KP=[[-2.0, 0.0], [0.0, -2.0]], KI=[[-1.0], [0.0]])
    c = mp.certify(plant, K, _lin_region(1.5), level="lmi")
    assert not c.feasible and "as many integrated outputs as inputs (p = 1, m = 2)" in c.reason


# ---------------------------------------------------------------- the UAV: the fixed point against the plant equation


def _solved_inputs(P, rho, w, n=20000, seed=0):
    """The UAV's inputs solved exactly from the plant equation on the level set's boundary, w at box corners."""
    k, gc = 9.81 / 25, np.pi / 12
    rng = np.random.default_rng(seed)
    Z = rng.standard_normal((n, 4))
    Z /= np.linalg.norm(Z, axis=1)[:, None]
    S = np.linalg.solve(np.linalg.cholesky(P).T, Z.T).T * np.sqrt(rho)
    d = rng.choice([-w, w], size=(n, 2))
    ed, e = S[:, :2], S[:, 2:]
    phi = np.arctan(-(ed[:, 0] + d[:, 0]) / k)  # de_chi/dt = -k tan(phi) - d_chi
    nz = (np.cos(gc - e[:, 1]) - (ed[:, 1] + d[:, 1]) / k) / np.cos(phi)
    return np.stack([phi, nz], axis=1)


def test_uav_closure_contains_the_plant_equations_solutions(uav_cert):
    c = uav_cert
    cl = c.closure
    assert c.scope == "plant" and cl.closed and cl.iterations >= 1
    u = _solved_inputs(c.P, cl.rho, 0.02)
    lo, hi = c.input_box
    assert np.all(u >= lo) and np.all(u <= hi)
    # not loose: the solutions reach more than 85 % of the box's half-widths around trim
    trim = np.array([0.0, np.cos(np.pi / 12)])
    reach = np.maximum(np.abs(u - trim).max(axis=0) / np.maximum(hi - trim, trim - lo), 0)
    assert np.all(reach > 0.85), reach
    # the input box lies in U and the magnitude limits, the start box contains it and the trim input
    assert np.all(lo >= U_BOX[0]) and np.all(hi <= U_BOX[1])
    e_lo, e_hi, u_lo, u_hi = cl.start_box
    assert np.all(u_lo <= lo) and np.all(u_hi >= hi) and np.all((u_lo < trim) & (trim < u_hi))
    # a larger level would not close: the bisection stopped where the plant equation needs more than U
    assert cl.rho < cl.rho_validity and "n_z reaches" in cl.reason


def test_uav_assumptions_and_header(uav_cert):
    c = uav_cert
    head = c.summary().splitlines()[0]
    assert head.startswith("scope: plant -- the plant with its actuators")
    text = " ".join(c.assumptions)
    assert "w(t) stays in the disturbance box" in text and "closure's start box" in text
    for gone in (
        "u(t) stays in the input box",
        "no actuator magnitude limit",
        "no actuator rate limit",
        "J_u is frozen",
    ):
        assert gone not in text
    assert c.validity.rates_covered and c.validity.rho < c.validity.rho_region
    d = json.loads(c.to_json())
    assert list(d)[:3] == ["caveat", "scope", "header"] and d["caveat"] == "" and d["header"][0] == head
    back = mp.Certificate.from_dict(d)
    assert back.scope == "plant" and back.closure.iterations == c.closure.iterations
    np.testing.assert_array_equal(back.input_box[1], c.input_box[1])
    np.testing.assert_array_equal(back.closure.start_box[3], c.closure.start_box[3])


def test_model_scope_says_what_model_at_the_top(uav):
    c = mp.certify(uav, K_STAR, REGIONS["Omega4"])
    assert c.scope == "model" and c.summary().splitlines()[0].startswith(
        "scope: model -- J_u of this plant varies with u: this certifies the frozen-J_u model"
    )
    paper = mp.certify(uav, K_STAR, REGIONS["Omega1"], convention="paper-code")
    head = paper.header()  # the paper's sup over grid samples: "sampled, not a guarantee" first, then the scope
    assert head[0].startswith("sampled, not a guarantee") and head[1].startswith("scope: model -- the paper's model")
    assert round(paper.gamma, 2) == 16.0
    plant = linear_plant(A, B)
    lin = mp.certify(plant, lqr_gains(plant), mp.Box([-1, -1], [1, 1]), level="lyapunov")
    assert "frozen-J_u" not in lin.scope_note and lin.scope == "model"


# ---------------------------------------------------------------- the certificate against the plant itself


def test_runs_of_the_plant_stay_in_the_boxes(uav, uav_cert):
    c = uav_cert
    # from rest at trim, a slow constant offset at the corner of the w box (energy far below the budget)
    d = Step([0.02, -0.02], time=1.0, rise_time=20.0)
    tr = mp.simulate(uav, K_STAR, [0.0, 0.0], 60.0, disturbance=d, rtol=1e-10, atol=1e-12)
    assert tr.integrals["omega_dot_sq"][-1] < c.validity.max_energy
    chk = mp.check_dissipation(tr, c)
    assert chk.applies and chk.holds
    assert np.all(tr.u >= c.input_box[0]) and np.all(tr.u <= c.input_box[1]) and not tr.limit_active
    # five times the w box: the inputs leave the input box (and the certificate does not speak about the run)
    tr = mp.simulate(uav, K_STAR, [0.0, 0.0], 60.0, disturbance=Step([0.1, -0.1], time=1.0, rise_time=20.0))
    assert tr.u[:, 1].max() > c.input_box[1][1] + 0.05
    chk = mp.check_dissipation(tr, c)
    assert not chk.applies and "input box" in chk.reason


def test_a_run_it_speaks_about_that_leaves_the_box_breaks_it(uav, uav_cert):
    from dataclasses import replace

    c = uav_cert
    d = Step([0.02, 0.0], time=1.0, rise_time=20.0)  # phi settles at -0.05
    tr = mp.simulate(uav, K_STAR, [0.0, 0.0], 30.0, disturbance=d, rtol=1e-10, atol=1e-12)
    narrow = replace(c, input_box=(np.array([-0.01, c.input_box[0][1]]), c.input_box[1]))  # a claim it cannot keep
    chk = mp.check_dissipation(tr, narrow)
    assert chk.applies and chk.holds is False and "u leaves the certificate's input box" in chk.reason


def test_falsify_plant_scope_and_its_teeth():
    plant = linear_plant(A, B, limits=mp.Limits.symmetric(u_abs=[2.0, 2.0], du_abs=[5.0, 5.0]))
    K = mp.PIGains(KP=-2.0 * np.eye(2), KI=-1.5 * np.eye(2))
    c = mp.certify(plant, K, _lin_region(1.5), level="lmi")
    kw = dict(budget=4, t_end=8.0, n_out=160, verify=1, families=["initial-state"])
    res = mp.falsify(plant, K, c, **kw)
    assert not res.violated and res.model == "plant" and res.settings["scope"] == "plant"
    assert res.n_valid > 0 and any("w_box" in n for n in res.notes)
    assert 0.5 < res.worst_ratio < 1.0  # the box ratio: the runs go most of the way to a face
    # a claim the proof does not support (the boxes halved) is caught
    res = mp.falsify(plant, K, with_box_scale(c, 0.5), **kw)
    assert res.violated and res.breach.startswith("breaks the plant-scope certificate:")


def test_falsify_plant_scope_gamma_halved(uav, uav_cert):
    c = uav_cert.with_gamma(uav_cert.gamma / 2)
    kw = dict(budget=2, t_end=15.0, n_out=150, verify=1, families=["linear-worst-case"], rtol=1e-8, atol=1e-10)
    res = mp.falsify(uav, K_STAR, c, **kw)
    assert res.violated and res.worst_ratio > 1.1 and not res.breach and res.n_excluded == 0


# ---------------------------------------------------------------- the integrator at trim


def test_simulate_starts_at_trim_and_stays_at_rest(uav):
    tr = mp.simulate(uav, K_STAR, [0.0, 0.0], 5.0, disturbance=None)
    assert np.abs(tr.e).max() == 0.0 and np.abs(tr.u - uav.u_trim).max() == 0.0
    paper = mp.simulate(uav, K_STAR, [0.0, 0.0], 1.0, preset="paper", disturbance=None)
    assert paper.metadata["u_int0"] == [0.0, 0.0] and np.abs(paper.e).max() > 1e-3


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "w_box, match",
    [
        (([0.1, -0.1], [-0.1, 0.1]), "w_box: channel 0 is inverted"),
        (([np.nan, -0.1], [0.1, 0.1]), "w_box lo: contains NaN"),
        (([-0.1], [0.1, 0.1]), "w_box: lo has 1 entries but hi has 2"),
        ("0.1", "w_box: expected a pair"),
    ],
)
def test_bad_w_box(w_box, match):
    with pytest.raises(InputError, match=match):
        mp.Box([-1, -1], [1, 1], w_box=w_box)


def test_w_box_of_the_wrong_length_and_scope_errors(uav):
    with pytest.raises(InputError, match="region: w_box has 1 channels, plant 'uav' has 2 disturbances"):
        mp.certify(uav, K_STAR, REGIONS["Omega4"].with_w_box(([-0.1], [0.1])))
    with pytest.raises(InputError, match="scope: 'plant' needs a disturbance amplitude bound region.w_box"):
        mp.certify(uav, K_STAR, REGIONS["Omega4"].with_u_box(U_BOX), scope="plant")
    with pytest.raises(InputError, match="region: a plant-scope certificate .* needs region.u_box"):
        mp.certify(uav, K_STAR, REGIONS["Omega4"].with_w_box(([-0.1] * 2, [0.1] * 2)))
    with pytest.raises(InputError, match="scope: must be one of 'plant', 'model'"):
        mp.certify(uav, K_STAR, REGIONS["Omega4"], scope="plants")
    with pytest.raises(InputError, match="scope: convention 'paper-code'"):
        mp.certify(uav, K_STAR, REGIONS["Omega4"], convention="paper-code", scope="plant")


def test_plant_scope_on_sampled_bounds_is_refused(lin):
    plant, K = lin
    with pytest.raises(InputError, match="^bounds: sampled Jacobian ranges are not a guarantee") as info:
        mp.certify(plant, K, _lin_region(2.0), level="lmi", scope="plant", bounds="sampled")
    assert "\n" not in str(info.value)


def test_default_plant_scope_on_sampled_bounds_falls_back_to_the_model(lin):
    plant, K = lin
    cert = mp.certify(plant, K, _lin_region(2.0), level="lmi", bounds="sampled")  # w_box: plant scope by default
    assert cert.feasible and cert.scope == "model" and cert.input_box is None
    head = cert.header()
    assert head[0].startswith("sampled, not a guarantee") and head[1].startswith("scope: model")
    sound = mp.certify(plant, K, _lin_region(2.0), level="lmi")  # the same region with sound bounds
    assert sound.scope == "plant" and not sound.caveat


def test_box_keeps_w_box_through_its_copies():
    box = mp.Box([-1, -1], [1, 1], u_box=([0, 0], [1, 1]), w_box=([-0.1, -0.2], [0.1, 0.2]), name="b")
    for b in (box.with_samples(5), box.with_u_box(None), mp.Box.from_dict(box.to_dict())):
        assert b.w_box[1].tolist() == [0.1, 0.2]
    assert "w_box=[[-0.1, -0.2], [0.1, 0.2]]" in repr(box)
    assert box.with_w_box(None).w_box is None and box.with_w_box(None).u_box is not None


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--u-box=-0.2618:0.2618,0.8:1.2", "--w-box=0.02:-0.02,-0.02:0.02"], "--w-box: interval 0 is inverted"),
        (["--u-box=-0.2618:0.2618,0.8:1.2", "--w-box=nan:0.02,-0.02:0.02"], "--w-box: interval 'nan:0.02' is not"),
        (["--u-box=-0.2618:0.2618,0.8:1.2", "--w-box=-0.02:0.02"], "--w-box: has 1 intervals, plant 'uav' has 2"),
        (["--scope", "plant"], "--scope: 'plant' needs --w-box"),
        (["--w-box=-0.02:0.02,-0.02:0.02"], "--w-box: a plant-scope certificate needs --u-box too"),
        (["--scope", "all"], "--scope: must be one of 'plant', 'model'"),
        (
            [
                "--u-box=-0.2618:0.2618,0.8:1.2",
                "--w-box=-0.02:0.02,-0.02:0.02",
                "--scope",
                "plant",
                "--bounds",
                "sampled",
            ],
            "--bounds: sampled ranges are not a guarantee",
        ),
    ],
)
def test_cli_bad_w_box_and_scope(capsys, extra, message):
    code, _, err = run(capsys, "certify", "--plant", "uav", *extra)
    assert_usage_error(code, err, message)


def test_cli_prints_the_scope_first(capsys):
    code, out, _ = run(
        capsys,
        "certify",
        "--plant",
        "uav",
        "--level",
        "lmi",
        "--region=-0.1:0.1,-0.06:0.06",
        "--u-box=-0.2618:0.2618,0.8:1.2",
        "--w-box=-0.02:0.02,-0.02:0.02",
    )
    assert code == 0 and out.startswith("scope: plant -- the plant with its actuators")
    assert "input box      phi in [-0.13237, 0.13237], n_z in [0.80001, 1.135]" in out


def test_verify_certificate_rederives_the_plant_scope_boxes(uav, uav_cert):
    d = uav_cert.to_dict()
    assert mp.verify_certificate(mp.Certificate.from_dict(d), uav).ok
    lo, hi = uav_cert.input_box
    tampered = {**d, "input_box": [lo.tolist(), (hi - [0.0, 0.05]).tolist()]}  # claims n_z stays lower
    v = mp.verify_certificate(mp.Certificate.from_dict(tampered), uav)
    assert not v.ok and "input box does not contain" in v.reason
