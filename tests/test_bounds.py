"""Sound ranges of the varying Jacobian entries (mimopi.bounds)."""

import numpy as np
import pytest

from mimopi import Box, Plant
from mimopi._bounds import jacobian_bounds
from mimopi.examples import REGIONS, TABLE1_LIMITS, linear_plant, rigid_body_attitude, uav_guidance

UAV = uav_guidance()
TABLE1_U = (TABLE1_LIMITS.u_min, TABLE1_LIMITS.u_max)
SMALL_U = ([-np.pi / 12, 0.8], [np.pi / 12, 1.2])


def _dense(plant, region, n=60_000, seed=0):
    """Random points of the (e, u) box plus all its corners."""
    rng = np.random.default_rng(seed)
    lo, hi = list(region.lo), list(region.hi)
    if region.u_box is not None:
        lo += list(region.u_box[0])
        hi += list(region.u_box[1])
    lo, hi = np.array(lo), np.array(hi)
    d = lo.size
    X = lo + (hi - lo) * rng.random((n, d))
    bits = (np.arange(2**d)[:, None] >> np.arange(d)[None, :]) & 1
    X = np.vstack([X, np.where(bits == 1, hi, lo)])
    e = X[:, : plant.n]
    u = X[:, plant.n :] if region.u_box is not None else None
    Je, Ju = plant.jacobians(e, u)
    return X, Je, Ju


def _assert_contains(jb, plant, region, **kw):
    X, Je, Ju = _dense(plant, region, **kw)
    assert jb.contains(Je, Ju).all(), "a sampled Jacobian lies outside the sound bounds"
    # Cell by cell too: every point lies in some cell whose own bounds contain it.
    cell = jb.cell_of(X)
    assert (cell >= 0).all()
    vals = np.concatenate([Je.reshape(len(X), -1), Ju.reshape(len(X), -1)], axis=1)
    assert np.all(vals >= jb.cell_lo[cell]) and np.all(vals <= jb.cell_hi[cell])


@pytest.mark.parametrize("u_box", [None, SMALL_U, TABLE1_U])
@pytest.mark.parametrize("method", ["auto", "sampled"])
@pytest.mark.parametrize("region", ["Omega1", "Omega4"])
def test_uav_bounds_contain_dense_sample(region, method, u_box):
    r = REGIONS[region].with_u_box(u_box)
    jb = jacobian_bounds(UAV, r, method=method)
    assert not jb.failed
    _assert_contains(jb, UAV, r)


def test_uav_varying_entries_found_and_methods_recorded():
    jb = jacobian_bounds(UAV, REGIONS["Omega1"])
    assert [e.label for e in jb.entries] == ["J_e[1,1]"]
    assert jb.entries[0].method == "interval"
    # (g/V) sin(gamma_c - e_gamma) on e_gamma in [-0.3, 0.3]: monotone, so the exact range is the end values.
    k = 9.81 / 25
    exact = sorted([k * np.sin(np.pi / 12 + 0.3), k * np.sin(np.pi / 12 - 0.3)])
    assert jb.entries[0].lo <= exact[0] and jb.entries[0].hi >= exact[1]
    assert jb.entries[0].hi - jb.entries[0].lo == pytest.approx(exact[1] - exact[0], rel=1e-12)
    # The sampled route verifies the monotonicity and lands on the same range.
    js = jacobian_bounds(UAV, REGIONS["Omega1"], method="sampled")
    assert js.entries[0].method == "monotone"
    assert js.entries[0].lo == pytest.approx(exact[0], rel=1e-12) and js.entries[0].hi == pytest.approx(
        exact[1], rel=1e-12
    )

    ju = jacobian_bounds(UAV, REGIONS["Omega1"].with_u_box(TABLE1_U))
    assert [e.label for e in ju.entries] == ["J_e[1,1]", "J_u[0,0]", "J_u[1,0]", "J_u[1,1]"]
    by = {e.label: e for e in ju.entries}
    # -(g/V) sec^2 phi on |phi| <= pi/4: [-2k, -k]; (g/V) n_z sin phi: +-2.1 k sin(pi/4); -(g/V) cos phi: [-k, -k cos(pi/4)].
    assert by["J_u[0,0]"].lo == pytest.approx(-2 * k, rel=1e-12) and by["J_u[0,0]"].hi == pytest.approx(-k, rel=1e-12)
    assert by["J_u[1,0]"].hi == pytest.approx(2.1 * k * np.sin(np.pi / 4), rel=1e-12)
    assert by["J_u[1,1]"].lo == pytest.approx(-k, rel=1e-12)
    assert by["J_u[1,1]"].hi == pytest.approx(-k * np.cos(np.pi / 4), rel=1e-12)


def test_partitioned_bounds_contain_dense_sample():
    r = REGIONS["Omega2"].with_u_box(TABLE1_U)
    for method in ("auto", "sampled"):
        jb = jacobian_bounds(UAV, r, method=method, partition=3)
        assert jb.n_cells == 27  # e_gamma, phi, n_z split; e_chi (no entry depends on it) not
        _assert_contains(jb, UAV, r)


def test_numeric_jacobian_plant_runs_f_on_intervals():
    # The UAV without analytic Jacobians: f itself runs on intervals with forward-mode derivatives.
    k, gc = 9.81 / 25, np.pi / 12

    def f(e, u):
        return np.stack([-k * np.tan(u[:, 0]), -k * (u[:, 1] * np.cos(u[:, 0]) - np.cos(gc - e[:, 1]))], axis=-1)

    p = Plant(f, 2, 2, -np.eye(2), u_trim=[0.0, np.cos(gc)], name="uav-numeric")
    r = REGIONS["Omega3"].with_u_box(SMALL_U)
    jb = jacobian_bounds(p, r)
    assert {e.method for e in jb.entries} == {"interval"} and jb.sound and not jb.sampled_entries
    assert jb.details["interval_unavailable"] == {}
    _assert_contains(jb, p, r)
    # Against the plant's analytic Jacobians: the same entries, the f route at most slightly wider.
    ref = jacobian_bounds(uav_guidance(), r)
    assert np.all(jb.J_u_lo <= ref.J_u_lo + 1e-12) and np.all(jb.J_u_hi >= ref.J_u_hi - 1e-12)
    assert np.allclose(jb.J_u_lo, ref.J_u_lo, atol=1e-3) and np.allclose(jb.J_u_hi, ref.J_u_hi, atol=1e-3)


def test_plant_that_branches_on_values_falls_back_to_sampled_bounds():
    # np.where on a comparison that has two outcomes on a sub-box cannot run on intervals.
    def f(e, u):
        return np.stack(
            [-e[:, 0] + np.where(e[:, 1] > 0, 0.1, -0.1) * e[:, 1] ** 2 + u[:, 0], -e[:, 1] + u[:, 1]], axis=-1
        )

    with pytest.warns(UserWarning, match="central differences"):
        p = Plant(f, 2, 2, np.eye(2), name="branchy")
    r = Box.symmetric([1.0, 1.0])
    jb = jacobian_bounds(p, r)
    assert not jb.sound and "J_e[0,1]" in jb.sampled_entries
    assert "e" in jb.details["interval_unavailable"]
    assert jb.summary().startswith("sampled, not a guarantee")
    with pytest.raises(ValueError, match="interval bounds unavailable"):
        jacobian_bounds(p, r, method="interval")


def test_attitude_bounds_contain_dense_sample():
    p = rigid_body_attitude()
    jb = jacobian_bounds(p, p.default_region)
    assert {e.method for e in jb.entries} == {"interval"}
    _assert_contains(jb, p, p.default_region, n=20_000)


def test_symbolic_plant_runs_on_intervals():
    sp = pytest.importorskip("sympy")
    e1, e2, u1, u2 = sp.symbols("e1 e2 u1 u2")
    k, gc = sp.Rational(981, 2500), sp.pi / 12
    exprs = [-k * sp.tan(u1), -k * (u2 * sp.cos(u1) - sp.cos(gc - e2))]
    p = Plant.from_sympy(exprs, [e1, e2], [u1, u2], -np.eye(2), u_trim=[0.0, float(sp.cos(gc))])
    r = REGIONS["Omega2"].with_u_box(SMALL_U)
    jb = jacobian_bounds(p, r)
    assert {e.method for e in jb.entries} == {"interval"}
    _assert_contains(jb, p, r)


def test_linear_plant_has_no_varying_entry():
    p = linear_plant([[0.0, 1.0], [-1.0, -0.5]], [[0.0], [1.0]], integral_outputs=[[1.0, 0.0]])
    jb = jacobian_bounds(p, Box.symmetric([1.0, 1.0]))
    assert jb.entries == ()
    assert jb.polytope(np.ones((1, 3))).n_vertices == 1


def test_sampled_bound_that_misses_a_bump_is_flagged():
    # A narrow bump of J_e exactly halfway between two grid points: the grid and the
    # finite differences at the grid points cannot see it; the midpoint check does.
    c, w = 0.05, 0.002

    def f(e, u):
        x = e[:, 0]
        return (-x + 0.5 * w * np.sqrt(np.pi) / 2 * _erf((x - c) / w) + u[:, 0])[:, None]

    def _erf(z):
        from scipy.special import erf

        return erf(z)

    def jac_e(e, u):
        x = e[:, 0]
        return (-1.0 + 0.5 * np.exp(-(((x - c) / w) ** 2)))[:, None, None]

    def jac_u(e, u):
        return np.ones((e.shape[0], 1, 1))

    p = Plant(f, 1, 1, [[1.0]], jac_e=jac_e, jac_u=jac_u, name="bump")
    r = Box([-1.0], [1.0], samples=21)  # grid step 0.1: points at 0.0 and 0.1, midpoint 0.05
    jb = jacobian_bounds(p, r, method="sampled")
    assert jb.failed == ("J_e[0,0]",)
    from mimopi import certify

    cert = certify(p, [[-2.0, -1.0]], r, level="lyapunov", bounds="sampled")
    assert not cert.feasible and "midpoint check" in cert.reason


def test_grid_method_is_not_sound_and_says_so():
    jb = jacobian_bounds(UAV, REGIONS["Omega1"].with_u_box(TABLE1_U), method="grid")
    assert not jb.sound
    assert any("NOT bounded" in a for a in jb.assumptions)


def test_vertex_cap_absorbs_entries_in_norm():
    p = rigid_body_attitude()
    jb = jacobian_bounds(p, p.default_region)
    poly = jb.polytope(p.reference_gains.K, max_vertices=64)
    assert poly.n_vertices == 64
    capped = [a for a in poly.absorbed if a[2] != "negligible"]
    # One cell: the residual is the sum of every absorbed entry's impact (largest first, then the
    # negligible ones) plus rounding, so it is at least the capped ones' sum in the same order, exactly.
    assert capped and poly.residual >= sum(w for _, w, _ in capped)
    with pytest.raises(ValueError, match="max_vertices"):
        jacobian_bounds(UAV, REGIONS["Omega1"].with_u_box(TABLE1_U), partition=8).polytope(
            np.ones((2, 4)), max_vertices=64
        )


def test_bad_arguments():
    with pytest.raises(ValueError, match="^method"):
        jacobian_bounds(UAV, REGIONS["Omega1"], method="magic")
    with pytest.raises(ValueError, match="^safety"):
        jacobian_bounds(UAV, REGIONS["Omega1"], safety=0.5)
    with pytest.raises(ValueError, match="^partition"):
        jacobian_bounds(UAV, REGIONS["Omega1"], partition=(2, 2, 2))
    with pytest.raises(TypeError, match="^region"):
        jacobian_bounds(UAV, "Omega1")
