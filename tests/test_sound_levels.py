"""The sound certificate levels: paper (sound S_K), lyapunov, lmi; validity region."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mimopi import Box, Certificate, PIGains, Plant, certify
from mimopi._bounds import jacobian_bounds
from mimopi._closedloop import closed_loop_matrix, disturbance_matrix
from mimopi._levels import PaperLevel
from mimopi._sdp import verify_storage
from mimopi.examples import K0, K_STAR, REGIONS, TABLE1_LIMITS, linear_plant, lqr_gains, uav_guidance

UAV = uav_guidance()
TABLE1_U = (TABLE1_LIMITS.u_min, TABLE1_LIMITS.u_max)
SMALL_U = ([-np.pi / 12, 0.8], [np.pi / 12, 1.2])
LEVEL_NAMES = ("paper", "lyapunov", "lmi")


def _three(plant, K, region, **kw):
    return {lvl: certify(plant, K, region, level=lvl, **kw) for lvl in LEVEL_NAMES}


def _assert_ordered(certs, rel=1e-9):
    """gamma_lmi <= gamma_lyapunov <= gamma_paper wherever the looser one exists.

    ``rel`` covers only the verification bump (each level's gamma is enlarged by
    at most ~1e-10 relative so that it passes the floating-point check).
    """
    p, y, m = certs["paper"], certs["lyapunov"], certs["lmi"]
    if p.feasible:
        assert y.feasible, y.reason
        assert y.gamma <= p.gamma * (1 + rel)
    if y.feasible:
        assert m.feasible, m.reason
        assert m.gamma <= y.gamma * (1 + rel)


@pytest.mark.parametrize("u_box", [None, SMALL_U])
@pytest.mark.parametrize("region", list(REGIONS))
def test_uav_levels_are_ordered(region, u_box):
    certs = _three(UAV, K_STAR, REGIONS[region].with_u_box(u_box))
    _assert_ordered(certs)
    assert certs["lmi"].feasible
    if u_box is None:
        # Without an input box every level certifies K* on every region, and strictly tighter each time.
        assert certs["paper"].feasible
        assert certs["lmi"].gamma < certs["lyapunov"].gamma < certs["paper"].gamma


def test_uav_published_numbers_unchanged_without_u_box():
    # J_e varies monotonically and the grid contains the box edges: the sound S_K equals the sampled one.
    for region in REGIONS.values():
        sound = certify(UAV, K_STAR, region, level="paper")
        grid = certify(UAV, K_STAR, region, level="paper", bounds="grid")
        assert sound.S >= grid.S
        assert sound.S == pytest.approx(grid.S, rel=1e-12)
        assert sound.gamma == pytest.approx(grid.gamma, rel=1e-12)


def test_paper_code_convention_untouched_and_refuses_u_box():
    c = certify(UAV, K0, REGIONS["Omega1"], level="paper", convention="paper-code")
    assert c.feasible and c.validity is None and c.vertices is None
    with pytest.raises(ValueError, match="^region: convention 'paper-code'"):
        certify(UAV, K0, REGIONS["Omega1"].with_u_box(SMALL_U), level="paper", convention="paper-code")
    with pytest.raises(ValueError, match="^bounds"):
        PaperLevel(convention="paper-code", bounds="interval")


def test_k_paper_cannot_certify_but_lmi_can():
    K = K0.perturbed(0.8)
    certs = _three(UAV, K, REGIONS["Omega1"])
    assert not certs["paper"].feasible and certs["paper"].L > 0
    assert certs["paper"].gamma is None and certs["paper"].P is None
    assert certs["lyapunov"].feasible and certs["lmi"].feasible
    assert certs["lmi"].gamma < certs["lyapunov"].gamma


def test_table1_input_box_not_certified_at_any_level():
    # Over the whole Table 1 input box no common quadratic storage exists for the box polytope.
    certs = _three(UAV, K_STAR, REGIONS["Omega1"].with_u_box(TABLE1_U))
    for c in certs.values():
        assert not c.feasible and c.gamma is None
    assert "infeasible" in certs["lmi"].reason


def _hinf_norm(A, B, tol=1e-10):
    """||(sI - A)^-1 B||_inf (C = I, D = 0) by Hamiltonian bisection."""
    q = A.shape[0]

    def has_imag_eig(g):
        H = np.block([[A, B @ B.T / g**2], [-np.eye(q), -A.T]])
        lam = np.linalg.eigvals(H)
        return np.any(np.abs(lam.real) < 1e-9 * max(1.0, np.abs(lam).max()))

    w = np.concatenate([[0.0], np.logspace(-3, 3, 2000)])
    lo = max(np.linalg.svd(np.linalg.solve(1j * wi * np.eye(q) - A, B), compute_uv=False)[0] for wi in w)
    hi = 2 * lo + 1
    while has_imag_eig(hi):
        hi *= 2
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if has_imag_eig(mid) else (lo, mid)
    return hi, lo


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_lmi_equals_hinf_norm_for_linear_plant(seed):
    rng = np.random.default_rng(seed)
    n = 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n)) + 2 * np.eye(n)
    Gam = rng.normal(size=(n, 2))
    p = linear_plant(A, B, Gam)
    K = lqr_gains(p)
    c = certify(p, K, Box.symmetric([1.0, 1.0], samples=3), level="lmi")
    assert c.feasible and c.vertices.shape[0] == 1
    AK = closed_loop_matrix(p, K, np.zeros((1, n)))[0]
    hinf_hi, hinf_sweep = _hinf_norm(AK, disturbance_matrix(p))
    assert hinf_sweep <= hinf_hi  # the frequency sweep is a lower bound, the bisection an upper one
    assert c.gamma >= hinf_sweep * (1 - 1e-9)  # a certificate can never beat the true gain
    # The LMI's optimum is the H-infinity norm (bounded-real lemma); CLARABEL reaches it to ~1e-8 (measured <= 9.9e-9).
    assert c.gamma == pytest.approx(hinf_hi, rel=1e-7)
    # With one vertex and no residual all three levels exist; paper = lyapunov = 2 ||P~ G||.
    certs = _three(p, K, Box.symmetric([1.0, 1.0], samples=3))
    assert certs["paper"].gamma == pytest.approx(certs["lyapunov"].gamma, rel=1e-9)
    _assert_ordered(certs)


def test_failed_or_inaccurate_solve_is_never_certified():
    # K0 - 0.8 [I, I] on Omega4 with an input box: the lyapunov level fails, only the SDP could certify.
    region = REGIONS["Omega4"].with_u_box(SMALL_U)
    assert not certify(UAV, K0.perturbed(0.8), region, level="lyapunov").feasible
    for kw in ({"max_iter": 1}, {"solver": "SCS", "max_iters": 5}):
        c = certify(UAV, K0.perturbed(0.8), region, level="lmi", **kw)
        assert not c.feasible and c.gamma is None and c.P is None and c.validity is None
        assert c.solver["status"] != "optimal"
        assert "never used" in c.reason and "not certified" in c.reason
        # Where the lyapunov level certifies, its storage (a feasible point of the same LMI) is used instead.
        c = certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi", **kw)
        y = certify(UAV, K_STAR, REGIONS["Omega1"], level="lyapunov")
        assert c.feasible and c.gamma == y.gamma and np.array_equal(c.P, y.P)
        assert c.solver["status"] != "optimal" and c.solver["storage_from"].startswith("lyapunov")
        assert "never used" in c.reason and "lyapunov level's storage" in c.reason
    # A bad solver parameter is the user's error, reported as such.
    with pytest.raises(ValueError, match="^solver_params"):
        certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi", no_such_option=3)


def test_lmi_other_solver_agrees():
    a = certify(UAV, K_STAR, REGIONS["Omega2"], level="lmi")
    b = certify(UAV, K_STAR, REGIONS["Omega2"], level="lmi", solver="SCS", eps=1e-9, max_iters=200000)
    assert b.feasible and b.solver["solver"] == "SCS"
    assert b.gamma == pytest.approx(a.gamma, rel=1e-6)  # two solvers, one SDP: measured 1.1e-9 apart


@pytest.mark.parametrize("level", LEVEL_NAMES)
def test_storage_holds_on_dense_samples(level):
    """The certified (P, gamma) satisfies the dissipation LMI at sampled A_K(e, u) directly."""
    u_box = ([-0.05, 0.94], [0.05, 0.99])  # small enough for the paper level too
    region = REGIONS["Omega4"].with_u_box(u_box)
    c = certify(UAV, K_STAR, region, level=level)
    assert c.feasible, c.reason
    rng = np.random.default_rng(1)
    N = 4000
    e = region.lo + (region.hi - region.lo) * rng.random((N, 2))
    u = u_box[0] + (np.array(u_box[1]) - u_box[0]) * rng.random((N, 2))
    A = closed_loop_matrix(UAV, K_STAR, e, u)
    assert verify_storage(c.P, c.gamma, A, disturbance_matrix(UAV)).ok  # ok: worst eigenvalue <= -its tolerance


def test_validity_region_geometry():
    c = certify(UAV, K_STAR, REGIONS["Omega2"], level="lmi", include_rates=False)
    v = c.validity
    P, rho = c.P, v.rho
    # Points on the boundary of {s^T P s = rho}: e = lower block of s stays in the box, and the binding face is reached.
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(200_000, 4))
    L = np.linalg.cholesky(P)
    S = scipy.linalg.solve_triangular(L.T, Z.T, lower=False).T
    S *= np.sqrt(rho / np.einsum("ni,ij,nj->n", S, P, S))[:, None]
    e = S[:, 2:]
    h = REGIONS["Omega2"].hi
    assert np.all(np.abs(e) <= h * (1 + 1e-12))
    assert np.max(np.abs(e) / h) > 0.99
    assert v.e_extent == pytest.approx(np.max(np.abs(e), axis=0), rel=2e-2)
    assert np.all(v.e_extent <= h * (1 + 1e-12))
    assert v.max_energy == pytest.approx(rho / c.gamma**2)
    assert v.level(v.boundary_points(10, rng=0)) == pytest.approx(np.full(10, rho), rel=1e-12)
    assert v.contains(np.zeros(4), 0.99 * v.max_energy) and not v.contains(np.zeros(4), 1.01 * v.max_energy)
    s0 = S[0] * 0.5  # a quarter of the level: three quarters left for the disturbance
    assert v.energy_budget(s0) == pytest.approx(0.75 * rho / c.gamma**2)
    # The rate bound: max |K_j s| on the ellipsoid.
    rates = np.abs(S @ K_STAR.K.T).max(axis=0)
    assert v.rate_extent == pytest.approx(rates, rel=2e-2)
    assert np.all(rates <= v.rate_extent * (1 + 1e-12))


def test_validity_region_caps_rho_at_the_rate_limits():
    with_rates = certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi")
    without = certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi", include_rates=False)
    v, w = with_rates.validity, without.validity
    assert w.rates_could_be_active and not w.rates_covered
    assert v.rates_covered and v.rho == pytest.approx(v.rho_rate, rel=1e-12) and v.rho < w.rho
    assert np.all(v.rate_extent <= v.rate_limit * (1 + 1e-12))
    assert "rate limit" in v.binding
    assert not any("rate limit is active" in a for a in with_rates.assumptions)
    assert any("rate limit is active" in a for a in without.assumptions)


def test_validity_summary_writes_the_rate_of_a_named_input():
    from dataclasses import replace

    v = certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi").validity
    rates = v.summary_lines()[-1]
    assert rates.startswith("rates: |dphi/dt| <= ") and ", |dn_z/dt| <= " in rates  # identifiers: as written
    named = replace(v, input_names=("pump 1", "n_z")).summary_lines()[-1]
    assert named.startswith("rates: |d(pump 1)/dt| <= ") and ", |dn_z/dt| <= " in named


def test_integral_outputs_leave_axes_uncovered():
    from mimopi.examples import rigid_body_attitude

    p = rigid_body_attitude()
    c = certify(p, None, None, level="lyapunov")
    assert c.feasible
    assert c.validity.uncovered_axes == ("p", "q", "r")
    assert np.isnan(c.validity.e_extent[3:]).all() and np.all(c.validity.e_extent[:3] <= 0.01 * (1 + 1e-12))
    assert any("not determined by s" in a for a in c.assumptions)


def test_certificate_roundtrip_keeps_validity_and_vertices():
    c = certify(UAV, K_STAR, REGIONS["Omega3"].with_u_box(SMALL_U), level="lmi")
    d = c.to_dict()
    import json

    back = Certificate.from_dict(json.loads(json.dumps(d)))
    assert back.gamma == c.gamma and np.array_equal(back.P, c.P)
    assert back.vertices.shape == (16, 4, 4) and np.array_equal(back.vertices, c.vertices)
    assert back.validity.rho == c.validity.rho and back.validity.max_energy == pytest.approx(c.validity.max_energy)
    assert back.solver["status"] == "optimal"
    assert back.region.u_box is not None
    assert "u(t) stays in the input box" in back.assumptions[0]


def test_unbounded_validity_level_round_trips_through_json():
    # C = [1, 1] determines neither e1 nor e2 and there are no rate limits: no face bounds s, rho = inf.
    # The certificate stands (the axes' staying in the region is an assumption) and must still serialise.
    import json

    p = linear_plant([[-1.0, 0.3], [0.0, -2.0]], [[1.0], [0.5]], integral_outputs=[[1.0, 1.0]])
    c = certify(p, lqr_gains(p), Box([-1, -1], [1, 1], samples=3), level="lyapunov")
    assert c.feasible and c.validity.rho == np.inf and c.validity.uncovered_axes == ("e1", "e2")
    d = json.loads(c.to_json())
    assert d["validity"]["rho"] is None and d["validity"]["max_energy"] is None
    back = Certificate.from_dict(d)
    assert back.validity.rho == np.inf and back.validity.rho_region == np.inf
    assert json.loads(back.to_json()) == d


def test_assumptions_name_what_is_covered():
    frozen = certify(UAV, K_STAR, REGIONS["Omega1"], level="lyapunov")
    boxed = certify(UAV, K_STAR, REGIONS["Omega3"].with_u_box(SMALL_U), level="lyapunov")
    assert any("frozen at u_ref" in a for a in frozen.assumptions)
    assert not any("frozen" in a for a in boxed.assumptions)
    assert any("input box" in a and "magnitude limits" in a for a in boxed.assumptions)
    assert any("interval arithmetic" in a for a in boxed.assumptions)
    grid = certify(UAV, K_STAR, REGIONS["Omega1"], level="lyapunov", bounds="grid")
    assert any("NOT bounded" in a for a in grid.assumptions)


def test_frozen_ju_warning_only_where_ju_varies_with_u():
    # The UAV's J_u depends on u (cos/sin of the bank angle): without an input box every level
    # must say it certifies the frozen-J_u model; a linear plant's J_u is constant, so no warning.
    warn = "J_u of this plant varies with u"
    for level in ("paper", "lyapunov", "lmi"):
        c = certify(UAV, K_STAR, REGIONS["Omega4"], level=level)
        assert c.feasible and any(warn in a for a in c.assumptions), level
    paper_code = certify(UAV, K_STAR, REGIONS["Omega4"], convention="paper-code")
    assert any(warn in a for a in paper_code.assumptions)
    boxed = certify(UAV, K_STAR, REGIONS["Omega4"].with_u_box(SMALL_U), level="lmi")
    assert not any(warn in a for a in boxed.assumptions)
    lin = linear_plant([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.2, 1.0]])
    c = certify(lin, lqr_gains(lin), Box([-1.0, -1.0], [1.0, 1.0]), level="lyapunov")
    assert c.feasible and not any(warn in a for a in c.assumptions)


def test_ju_probe_runs_once_per_plant_and_region(monkeypatch):
    import sys

    module = sys.modules["mimopi._levels._common"]
    calls = []
    probe = module._probe_ju
    monkeypatch.setattr(
        module, "_probe_ju", lambda plant, region, which="jac_u": calls.append(which) or probe(plant, region, which)
    )
    lin = linear_plant([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.2, 1.0]])
    K = lqr_gains(lin)
    box = Box([-1.0, -1.0], [1.0, 1.0])
    for level in LEVEL_NAMES[:2]:
        for eps in (0.0, 0.1, 0.2):
            certify(lin, K.perturbed(eps), box, level=level)
    certify(lin, K, box, convention="paper-code")
    assert sorted(calls) == ["jac_e", "jac_u"]  # each probe once: it does not depend on K or the level
    certify(lin, K, Box([-0.5, -1.0], [1.0, 1.0]), level="lyapunov")
    assert len(calls) == 4


def test_precomputed_bounds_are_reused_and_checked():
    r = REGIONS["Omega2"].with_u_box(SMALL_U)
    jb = jacobian_bounds(UAV, r, partition=2)
    a = certify(UAV, K_STAR, r, level="lmi", bounds=jb)
    b = certify(UAV, K_STAR, r, level="lmi", partition=2)
    # The same bounds either way, so the same polytope and the same (deterministic) solve.
    assert np.array_equal(a.vertices, b.vertices) and a.gamma == b.gamma
    with pytest.raises(ValueError, match="^bounds"):
        certify(UAV, K_STAR, REGIONS["Omega1"], level="lmi", bounds=jb)

    # Another plant's bounds on the same box: its C would build the polytope of another closed loop.
    lin = linear_plant([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.2, 1.0]])
    box = Box([-1.0, -1.0], [1.0, 1.0])
    other = linear_plant([[-1.0, 0.5], [0.0, -2.0]], [[1.0, 0.0], [0.2, 1.0]], integral_outputs=5.0 * np.eye(2))
    with pytest.raises(ValueError, match="^bounds: .*integral_outputs"):
        certify(lin, lqr_gains(lin), box, level="lyapunov", bounds=jacobian_bounds(other, box))


def test_partition_tightens_the_lmi():
    r = REGIONS["Omega1"].with_u_box(([-np.pi / 6, 0.5], [np.pi / 6, 1.5]))
    box = certify(UAV, K_STAR, r, level="lmi")
    cells = certify(UAV, K_STAR, r, level="lmi", partition=3, max_vertices=512)
    assert box.feasible and cells.feasible
    assert cells.gamma < box.gamma
    assert cells.vertices.shape[0] == 27 * 16


def test_not_hurwitz_is_not_certified_at_every_level():
    K = PIGains(KP=[[-1.0, 0.0], [0.0, -1.0]], KI=[[-1.0, 0.0], [0.0, -1.0]])
    for lvl in LEVEL_NAMES:
        c = certify(UAV, K, REGIONS["Omega4"], level=lvl)
        assert not c.feasible and "not Hurwitz" in c.reason


# ------------------------------------------------------------- random plants
@st.composite
def random_loop(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    nonlinear = draw(st.booleans())
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 3))
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, n)) + 2.0 * np.eye(n)
    Gam = rng.normal(size=(n, n))
    a = 0.5 * rng.normal(size=n) if nonlinear else np.zeros(n)
    b = 0.3 * rng.random(n) if nonlinear else np.zeros(n)

    def f(e, u):
        # A e + B (u + b u^3 / 3) + a sin(e)^2: f(0, 0) = 0, J_e and J_u vary with e and u.
        return e @ A.T + (u + b * u**3 / 3) @ B.T + a * np.sin(e) ** 2

    def jac_e(e, u):
        J = np.zeros((e.shape[0], n, n), dtype=np.result_type(e, u)) + A
        for i in range(n):
            J[:, i, i] = A[i, i] + 2 * a[i] * np.sin(e[:, i]) * np.cos(e[:, i])
        return J

    def jac_u(e, u):
        J = np.zeros((e.shape[0], n, n), dtype=np.result_type(e, u))
        for j in range(n):
            J[:, :, j] = B[None, :, j] * (1 + b[j] * u[:, j] ** 2)[:, None]
        return J

    p = Plant(f, n, n, Gam, jac_e=jac_e, jac_u=jac_u, u_trim=np.zeros(n), name=f"random-{seed}")
    K = lqr_gains(p, input_weight=float(rng.uniform(0.1, 10.0)))
    h = float(rng.uniform(0.05, 0.6))
    u_box = (-h * np.ones(n), h * np.ones(n)) if nonlinear else None
    return p, K, Box.symmetric([h] * n, samples=9, u_box=u_box)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_loop())
def test_random_loops_levels_are_ordered(loop):
    p, K, region = loop
    certs = _three(p, K, region, u_samples=5)
    _assert_ordered(certs)
    for c in certs.values():
        if c.feasible:
            A_check = c.vertices
            assert verify_storage(c.P, c.gamma, A_check, disturbance_matrix(p)).ok
