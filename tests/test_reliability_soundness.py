"""Soundness defects found by attack (issue: reliability and security), each with the run that showed it.

Item 1: a certificate from sampled ranges called "sound". Item 2: loaded certificates trusted. Item 5: Gamma = 0.
"""

import json
import math
import warnings

import numpy as np
import pytest

import mimopi as mp
from mimopi._interval import Interval, IntervalError

# ---------------------------------------------------------------- item 1: a narrow spike between samples

H_SPIKE, W_SPIKE = 3e4, 1e-5
REGION_1D = mp.Box([-1.0], [1.0])
# Between two samples of the default 4095-point grid of [-1, 1], away from the midpoint the sampled
# method checks: the spike of J_e (height H_SPIKE) is invisible to every sample.
E_SPIKE = 0.27 * 2.0 / 4094
K_SPIKE = mp.PIGains(KP=[[2.0]], KI=[[1.0]])


def _spike_f(e, u):
    x = e[:, 0]
    step = H_SPIKE * W_SPIKE * (np.tanh((x - E_SPIKE) / W_SPIKE) - np.tanh(-E_SPIKE / W_SPIKE))
    return (-x - 0.1 * x**2 + step - u[:, 0])[:, None]


def _spike_plant():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # complex-step overflows in tanh: central differences, with a warning
        return mp.Plant(_spike_f, n=1, m=1, Gamma=np.eye(1), u_trim=[0.0], name="spike")


def _run_across_spike(plant, edot0=1e-3):
    """A run that starts just below the spike with a small rate, so it crosses it: from rest, almost no storage."""
    e0 = E_SPIKE - 5e-5
    f0 = float(_spike_f(np.array([[e0]]), np.zeros((1, 1)))[0, 0])
    u_int0 = f0 - 2.0 * e0 - edot0  # de/dt(0) = f(e0, K_P e0 + u_int0) = edot0
    return mp.simulate(
        plant, K_SPIKE, [e0], 10.0, disturbance=None, limits=None, rtol=1e-10, atol=1e-12, u_int0=[u_int0]
    )


def test_spike_between_samples_is_not_certified_by_default():
    # Before: certified at level lmi (gamma = 1.0034, "sound bound over the polytope") from J_e in [-1.2, -0.8];
    # the run below violated the inequality (int ||s||^2 = 0.12 against a bound of 3e-6).
    plant = _spike_plant()
    cert = mp.certify(plant, K_SPIKE, REGION_1D, level="lmi")
    jb = cert.details["bounds"]
    assert jb["sound"] and jb["entries"][0]["method"] == "interval"
    assert jb["entries"][0]["hi"] >= 0.99 * H_SPIKE  # the spike itself, enclosed
    assert not cert.feasible and cert.gamma is None
    assert not mp.check_dissipation(_run_across_spike(plant), cert).applies


def test_sampled_certificate_says_so_first_and_is_broken_by_simulation():
    # The same plant through the sampled method: a certificate, but one that says what it is at the top.
    plant = _spike_plant()
    level = mp.LMILevel(bounds="sampled")
    cert = mp.certify(plant, K_SPIKE, REGION_1D, level=level)
    assert cert.feasible  # the samples miss the spike ...
    assert cert.caveat.startswith("sampled, not a guarantee")
    assert cert.summary().splitlines()[0] == cert.caveat
    assert "sound bound" not in cert.reason and "not a guarantee" in cert.reason
    assert next(iter(json.loads(cert.to_json()))) == "caveat"
    assert mp.Certificate.from_dict(cert.to_dict()).caveat == cert.caveat
    chk = mp.check_dissipation(_run_across_spike(plant), cert)
    assert chk.applies and chk.holds is False  # ... and simulation breaks it: it was never a guarantee
    assert chk.lhs > 1e3 * chk.rhs


def test_stated_curvature_bound_is_sound_and_recorded():
    # A curvature bound the user states is a guarantee (given it); a false one is caught where the samples show it.
    plant = mp.examples.linear_plant([[-1.0]], [[1.0]])
    ok = mp.jacobian_bounds(plant, REGION_1D, method=mp.SampledBounds(curvature=2.0))
    assert ok.sound and any("stated by the user" in a for a in ok.assumptions)
    uav = mp.examples.uav_guidance()
    r = mp.examples.REGIONS["Omega1"]
    stated = mp.jacobian_bounds(uav, r, method=mp.SampledBounds(curvature=0.5))  # |d2/de2 of (g/V) sin| <= 0.39
    exact = mp.jacobian_bounds(uav, r, method="interval")
    assert stated.J_e_lo[1, 1] <= exact.J_e_lo[1, 1] and stated.J_e_hi[1, 1] >= exact.J_e_hi[1, 1]
    with pytest.raises(ValueError, match="curvature"):
        mp.SampledBounds(curvature=1.0, lipschitz=1.0)
    with pytest.raises(ValueError, match="curvature"):
        mp.SampledBounds(curvature=-1.0)


def test_grid_bounds_and_paper_code_say_sampled_first():
    uav = mp.examples.uav_guidance()
    K = mp.examples.K_STAR
    r = mp.examples.REGIONS["Omega1"]
    for cert in (
        mp.certify(uav, K, r, convention="paper-code"),
        mp.certify(uav, K, r, level=mp.LyapunovLevel(bounds="grid")),
    ):
        assert cert.caveat.startswith("sampled, not a guarantee"), cert.caveat
        assert cert.summary().startswith("sampled, not a guarantee")
    assert mp.certify(uav, K, r).caveat == ""


def test_cli_certify_prints_sampled_first(tmp_path, capsys):
    from _cli import run

    src = tmp_path / "branchy.py"
    src.write_text(
        "import numpy as np, mimopi as mp, warnings\n"
        "def make():\n"
        "    def f(e, u):\n"
        "        return (-e[:, 0] + np.where(e[:, 0] > 0.3, 0.2, 0.0) * e[:, 0] ** 2 - u[:, 0])[:, None]\n"
        "    with warnings.catch_warnings():\n"
        "        warnings.simplefilter('ignore')\n"
        "        return mp.Plant(f, 1, 1, [[1.0]], name='branchy', reference_gains=mp.PIGains([[1.0]], [[1.0]]),\n"
        "                        default_region=mp.Box([-1.0], [1.0]))\n"
    )
    code, out, err = run(capsys, "certify", "--plant", f"{src}:make", "--level", "lmi")
    assert code == 0, err
    assert out.splitlines()[0].startswith("sampled, not a guarantee")
    code, out, err = run(capsys, "certify", "--plant", f"{src}:make", "--level", "lmi", "--json")
    assert code == 0 and next(iter(json.loads(out))) == "caveat" and json.loads(out)["caveat"]


# ---------------------------------------------------------------- item 1: interval arithmetic for numpy plant code


def _points(lo, hi, k=9):
    return np.linspace(lo, hi, k)


@pytest.mark.parametrize(
    ("fn", "df", "lo", "hi"),
    [
        (np.tanh, lambda x: 1 - np.tanh(x) ** 2, -2.0, 1.5),
        (np.sinh, np.cosh, -1.0, 2.0),
        (np.cosh, np.sinh, -1.0, 2.0),
        (np.arctan, lambda x: 1 / (1 + x**2), -3.0, 0.5),
        (np.exp, np.exp, -1.0, 1.0),
        (np.log, lambda x: 1 / x, 0.5, 3.0),
        (np.sqrt, lambda x: 0.5 / np.sqrt(x), 0.2, 4.0),
        (np.abs, np.sign, -1.0, 2.0),
        (lambda x: x**3, lambda x: 3 * x**2, -1.0, 2.0),
        (lambda x: x**-1.5, lambda x: -1.5 * x**-2.5, 0.5, 2.0),
        (lambda x: np.maximum(x, -5.0), lambda x: np.ones_like(x), -1.0, 2.0),
        (lambda x: np.clip(x, -5.0, 5.0), lambda x: np.ones_like(x), -1.0, 2.0),
        (lambda x: np.where(x > -3.0, x**2, 0.0), lambda x: 2 * x, -1.0, 2.0),
        (np.log1p, lambda x: 1 / (1 + x), -0.5, 2.0),
        (np.expm1, np.exp, -0.5, 2.0),
    ],
)
def test_dual_encloses_values_and_derivatives(fn, df, lo, hi):
    from mimopi._interval_dual import dual_bounds, dual_inputs

    X = dual_inputs([[lo]], [[hi]])
    v_lo, v_hi, g_lo, g_hi = dual_bounds(fn(X[:, 0]), 1)
    xs = _points(lo, hi)
    with np.errstate(all="ignore"):
        vals, ders = fn(xs), df(xs)
    assert np.all(v_lo[0] <= vals) and np.all(vals <= v_hi[0])
    ok = np.isfinite(ders)
    assert np.all(g_lo[0, 0] <= ders[ok]) and np.all(ders[ok] <= g_hi[0, 0])


def test_undecidable_branch_raises_and_decided_comparisons_answer():
    from mimopi._interval_dual import Dual

    X = Interval(-1.0, 1.0)
    with pytest.raises(IntervalError):
        _ = X > 0
    assert (Interval(1.0, 2.0) > 0.5) is True and (Interval(1.0, 2.0) < 0.5) is False
    d = Dual.variable(-1.0, 1.0, 0, 1)
    with pytest.raises(IntervalError):
        np.maximum(np.array([d], dtype=object), 0.0)
    assert math.isclose(np.maximum(np.array([d], dtype=object), 5.0)[0], 5.0)


# ---------------------------------------------------------------- item 2: loaded certificates are re-verified

UAV = mp.examples.uav_guidance()
REGIONS = mp.examples.REGIONS


def _tampered(cert, **changes):
    d = cert.to_dict()
    d.update(changes)
    return d


def test_tampered_certificate_from_the_issue_is_refused():
    # Before: feasible true, gamma 1e9, P = I for a gain with L_K(Omega) = +0.036 loaded and printed "certified yes".
    K = mp.PIGains(mp.examples.K0.KP - 0.8 * np.eye(2), mp.examples.K0.KI - 0.8 * np.eye(2))
    cert = mp.certify(UAV, K, REGIONS["Omega1"])
    assert not cert.feasible and cert.L > 0.03
    with pytest.raises(ValueError, match="certificate: does not verify: L_K"):
        mp.Certificate.from_dict(_tampered(cert, feasible=True, gamma=1e9, P=np.eye(4).tolist()))
    # With L edited too, the recorded vertices give it away.
    assert cert.vertices is not None
    with pytest.raises(ValueError, match="does not verify: A_i"):
        mp.Certificate.from_dict(_tampered(cert, feasible=True, gamma=1e9, P=np.eye(4).tolist(), L=-1.0))


@pytest.mark.parametrize(
    ("P", "needle"),
    [
        (-np.eye(4), "not positive definite"),
        (np.full((4, 4), None).tolist(), "NaN"),
        (np.triu(np.ones((4, 4))) + np.eye(4), "not symmetric"),
    ],
)
def test_bad_storage_matrices_are_refused(P, needle):
    cert = mp.certify(UAV, mp.examples.K_STAR, REGIONS["Omega1"], level="lyapunov")
    P = P if isinstance(P, list) else P.tolist()
    with pytest.raises(ValueError, match=needle):
        mp.Certificate.from_dict(_tampered(cert, P=P))


def test_widened_region_and_bogus_level_do_not_verify_against_the_plant():
    cert = mp.certify(UAV, mp.examples.K_STAR, REGIONS["Omega4"], level="lmi")
    wide = mp.Certificate.from_dict(
        _tampered(cert, region=REGIONS["Omega1"].to_dict())
    )  # loads: plant-free checks pass
    verdict = mp.verify_certificate(wide, UAV)
    assert not verdict.ok and "does not verify" in verdict.reason
    bogus = mp.Certificate.from_dict(_tampered(cert, level="bogus"))
    assert not mp.verify_certificate(bogus, UAV).ok
    # A run inside Omega1 that the widened certificate would be judged on: not judged at all.
    run = mp.simulate(UAV, mp.examples.K_STAR, [0.05, 0.02], 5.0, disturbance=None, limits=None)
    chk = mp.check_dissipation(run, wide)
    assert not chk.applies and "does not verify" in chk.reason


@pytest.mark.parametrize(
    ("level", "kw"),
    [("paper", {}), ("lyapunov", {}), ("lmi", {}), ("paper", {"convention": "paper-code"})],
)
def test_genuine_certificates_verify_after_a_round_trip(level, kw):
    cert = mp.certify(UAV, mp.examples.K_STAR, REGIONS["Omega2"], level=level, **kw)
    back = mp.Certificate.from_dict(json.loads(cert.to_json()))
    v = mp.verify_certificate(back, UAV)
    assert v.ok, v.reason
    assert v.gamma == pytest.approx(cert.gamma, rel=1e-9)


def test_cli_simulate_refuses_a_certificate_that_does_not_verify(tmp_path, capsys):
    from _cli import assert_usage_error, run

    cert = mp.certify(UAV, mp.examples.K_STAR, REGIONS["Omega4"], level="lmi")
    path = tmp_path / "wide.json"
    path.write_text(json.dumps(_tampered(cert, region=REGIONS["Omega1"].to_dict())))
    code, out, err = run(
        capsys, "simulate", "--certificate", str(path), "--e0", "0.05,0.02", "--t-end", "2", "--strict"
    )
    assert_usage_error(code, err, "--certificate:")
    assert "does not verify" in err


# ---------------------------------------------------------------- item 5: Gamma = 0


def _no_disturbance_plant():
    return mp.examples.linear_plant([[-1.0]], [[1.0]], Gamma=np.zeros((1, 1)))


@pytest.mark.parametrize(
    "call",
    [
        lambda p, K, r: mp.certify(p, K, r, level="paper"),
        lambda p, K, r: mp.certify(p, K, r, level="paper", convention="paper-code"),
        lambda p, K, r: mp.certify(p, K, r, level="lyapunov"),
        lambda p, K, r: mp.certify(p, K, r, level="lmi"),
        lambda p, K, r: mp.certify_many(p, np.array([K.K]), r),
        lambda p, K, r: mp.tune(p, r, seed=0),
        lambda p, K, r: mp.tune(p, r, method="lmi", gain_bound=10.0),
    ],
)
def test_zero_gamma_is_refused_with_one_clear_message(call):
    # Before: ZeroDivisionError (paper, lyapunov, tune), gamma = 4.94e-324 with a RuntimeWarning (lmi).
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(mp.InputError, match="Gamma: .*no disturbance enters"):
            call(_no_disturbance_plant(), mp.PIGains([[-2.0]], [[-3.0]]), mp.Box([-1.0], [1.0]))


def test_cli_zero_gamma_exits_2(tmp_path, capsys):
    from _cli import assert_usage_error, run

    src = tmp_path / "nodist.py"
    src.write_text(
        "import numpy as np, mimopi as mp\n"
        "def make():\n"
        "    return mp.examples.linear_plant([[-1.0]], [[1.0]], Gamma=np.zeros((1, 1)),\n"
        "        reference_gains=mp.PIGains([[-2.0]], [[-3.0]]), default_region=mp.Box([-1.0], [1.0]))\n"
    )
    for cmd in ("certify", "tune"):
        code, out, err = run(capsys, cmd, "--plant", f"{src}:make")
        assert_usage_error(code, err, "Gamma:")
