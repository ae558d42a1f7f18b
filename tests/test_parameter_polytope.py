"""Parameterised polytopes (J = J_0 + sum theta_k E_k + R): affine arithmetic, the bases, the benchmarks' numbers.

The lower bounds the certificates are checked against are independent of the polytope: the H-infinity norm
of the loop linearised at the origin (tests/_hinf.py) and the best quadratic storage over the closed-loop
matrices A_K(e, u) of the region's corners and random points (an LMI over real matrices of the plant: no
quadratic storage valid on the whole region can do better).
"""

import itertools
import json

import numpy as np
import pytest
from _hinf import hinf_lower_bound

import mimopi as mp
from mimopi._affine import affine_boxes
from mimopi._bounds._parameterisation import parameter_ranges
from mimopi._closedloop import closed_loop_at_origin, compose, disturbance_matrix
from mimopi._gains import as_gains
from mimopi._interval import IntervalError
from mimopi._sdp import min_gain_storage
from mimopi.exceptions import InputError, InputTypeError


def sampled_lmi_gamma(plant, K, region, n_random=40, seed=0):
    """gamma of the best quadratic storage over A_K at the region's corners, random points and the origin."""
    lo, hi = np.asarray(region.lo, float), np.asarray(region.hi, float)
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    rand = lo + (hi - lo) * np.random.default_rng(seed).random((n_random, plant.n))
    e = np.concatenate([corners, rand, np.zeros((1, plant.n))])
    Je, Ju = plant.jacobians(e, np.tile(plant.u_ref, (e.shape[0], 1)))
    res = min_gain_storage(compose(Je, Ju, plant.integral_outputs, K), disturbance_matrix(plant), 0.0)
    assert res.ok
    return res.gamma


def tank_box(scale):
    hw = np.array([2.0, 2.0, 0.4, 0.4]) * scale
    return mp.Box(-hw, hw, samples=5)


# ------------------------------------------------------------------ affine arithmetic
@pytest.mark.parametrize(
    "fn",
    [
        lambda x, y: np.sqrt(2.0 + x) * np.exp(0.5 * y) - x * y,
        lambda x, y: np.sin(3 * x) * np.cos(y) + 1.0 / (2.5 + y),
        lambda x, y: np.tanh(x - y) ** 2 + np.arctan(x * y) - np.log(3.0 + x) / 7.0,
        lambda x, y: (x + y) ** 3 / (1.5 - np.cos(x)) + np.tan(0.4 * y),
    ],
)
def test_affine_ranges_contain_every_value(fn):
    rng = np.random.default_rng(1)
    lo = rng.uniform(-1.0, 0.5, (40, 2))
    hi = lo + rng.uniform(0.0, 0.5, (40, 2))
    X = affine_boxes(lo, hi)
    a_lo, a_hi = fn(X[0, 0], X[0, 1]).range()
    t = rng.random((40, 500, 2))
    pts = lo[:, None] + (hi - lo)[:, None] * t
    vals = fn(pts[..., 0], pts[..., 1])
    assert np.all(vals >= a_lo[:, None]) and np.all(vals <= a_hi[:, None])
    # Tight, not just sound: on these small boxes the enclosure is within 3x the sampled spread (+ rounding).
    spread = vals.max(axis=1) - vals.min(axis=1)
    assert np.all(a_hi - a_lo <= 3.0 * spread + 1e-9)


def test_affine_forms_keep_correlation():
    X = affine_boxes(np.array([[1.0, -1.0]]), np.array([[2.0, 1.0]]))
    x, y = X[0, 0], X[0, 1]
    lo, hi = ((x + y) - y - x).range()
    assert -1e-14 < lo[0] <= 0.0 <= hi[0] < 1e-14
    s = np.sqrt(x)
    lo, hi = (3.0 * s - 2.0 * s - s).range()  # an outflow derivative entering two entries with opposite signs
    assert hi[0] - lo[0] < 1e-13
    with pytest.raises(IntervalError):
        bool(x > 1.5)


# ------------------------------------------------------------------ the quadruple tank
def test_quadruple_tank_model_and_published_operating_point():
    tank = mp.examples.quadruple_tank()
    h = tank.params["h_set"]
    # Johansson (2000), Table II measures (12.4, 12.7, 1.8, 1.4) cm at P-; the model's own equilibrium:
    np.testing.assert_allclose(h, [12.26, 12.78, 1.63, 1.41], atol=0.006)
    np.testing.assert_allclose(tank.f(np.zeros((1, 4)), tank.u_ref[None]), 0.0, atol=1e-12)
    # The declared parameters reproduce the Jacobian (checked when the plant is built, and here at random points).
    e = np.random.default_rng(0).uniform(-1, 1, (50, 4)) * [2, 2, 0.4, 0.4]
    assert tank.parameters.check(tank, e, np.tile(tank.u_ref, (50, 1))) < 1e-14


def test_quadruple_tank_parameterised_vs_box_vs_sampled_lower_bound():
    tank = mp.examples.quadruple_tank()
    K, box = tank.reference_gains.K, tank_box(1.0)
    par = mp.certify(tank, K, box, level="lmi")  # the default picks the declared parameters
    assert par.details["polytope"]["parameters"]["source"] == "declared"
    assert par.details["polytope"]["n_vertices"] == 16
    entry = mp.certify(tank, K, box, level="lmi", polytope=mp.BoxPolytope())
    assert entry.details["polytope"]["n_vertices"] == 64
    lower = sampled_lmi_gamma(tank, K, box)
    hinf = hinf_lower_bound(closed_loop_at_origin(tank, K), disturbance_matrix(tank))
    assert hinf == pytest.approx(18.36, abs=0.01)
    assert lower == pytest.approx(18.457, abs=0.002)
    assert hinf <= lower * (1 + 1e-6)
    # Sound, and as tight as the storage allows: within 0.1 % of the sampled lower bound.
    assert lower * (1 - 1e-6) <= par.gamma <= 1.001 * lower
    # The per-entry box loses the coupling of the outflow derivatives: 1.79x the parameterised gamma.
    assert entry.gamma == pytest.approx(33.02, rel=0.01)
    assert entry.gamma / par.gamma > 1.7
    assert any("declared by the plant" in a for a in par.assumptions)


def test_quadruple_tank_span_finds_the_physical_parameters_on_a_large_box():
    tank = mp.examples.quadruple_tank()
    K, box = tank.reference_gains.K, tank_box(3.5)  # h4 down to 0.01 cm: the largest box below empty tanks
    span = mp.certify(tank, K, box, level="lmi", polytope=mp.ParameterPolytope("span"))
    info = span.details["polytope"]["parameters"]
    assert (info["source"], info["rank"], info["r"]) == ("span", 4, 4)
    lower = sampled_lmi_gamma(tank, K, box)
    assert lower == pytest.approx(21.863, abs=0.002)
    assert lower * (1 - 1e-6) <= span.gamma <= 1.001 * lower
    declared = mp.certify(tank, K, box, level="lmi")
    assert declared.gamma == pytest.approx(span.gamma, rel=1e-4)
    # The per-entry box cannot certify there (nor from 2.5x the default box on).
    entry = mp.certify(tank, K, tank_box(2.5), level="lmi", polytope=mp.BoxPolytope())
    assert not entry.feasible and "not Hurwitz" in entry.reason


def test_partition_refinement_never_widens_the_parameter_boxes():
    tank = mp.examples.quadruple_tank()
    K, box = tank.reference_gains.K, tank_box(3.0)
    method = mp.ParameterPolytope("span")
    gammas, ranges = {}, {}
    for p in (1, 2, 4):
        level = mp.LMILevel(partition=p, polytope=method)
        if p < 4:
            gammas[p] = level.certify(tank, K, box).gamma
        jb = level._prepare(tank, as_gains(K, tank), box).bounds
        rg = parameter_ranges(tank, jb, method.basis(jb, tank), method.budget)
        ranges[p] = (rg.theta_lo, rg.theta_hi, jb.cell_boxes)
    assert gammas[2] <= gammas[1] * (1 + 1e-7)
    # Each cell of a refinement lies in a cell of the coarser partition, and its parameter box in that cell's box:
    # the finer polytope lies in the coarser one, so with one storage over all cells gamma cannot grow.
    for fine, coarse in ((2, 1), (4, 2)):
        lo_f, hi_f, cells_f = ranges[fine]
        lo_c, hi_c, cells_c = ranges[coarse]
        for c in range(cells_f.shape[0]):
            inside = np.all((cells_c[:, :, 0] <= cells_f[c, :, 0]) & (cells_f[c, :, 1] <= cells_c[:, :, 1]), axis=1)
            parent = int(np.nonzero(inside)[0][0])
            assert np.all(lo_f[c] >= lo_c[parent]) and np.all(hi_f[c] <= hi_c[parent])


def test_vertex_cap_is_named_in_the_reason():
    tank = mp.examples.quadruple_tank()
    c = mp.certify(tank, None, None, level="lmi", polytope=mp.BoxPolytope(max_vertices=8))
    assert "vertex cap max_vertices=8" in c.reason and "bounded in norm" in c.reason
    c = mp.certify(tank, None, None, level="lmi", polytope=mp.ParameterPolytope("span", max_vertices=4))
    moved = c.details["polytope"]["parameters"]["moved_to_residual"]
    assert len(moved) == 2 and c.details["polytope"]["n_vertices"] <= 4
    assert "by the vertex cap max_vertices=4" in c.reason
    # Nothing is capped: the reason has no norm note (the exact declared parameters leave only rounding out).
    assert "bounded in norm" not in mp.certify(tank, None, None, level="lmi").reason


# ------------------------------------------------------------------ the two-link arm
@pytest.mark.parametrize("scale,slack", [(0.1, 1.05), (0.3, 1.05)])
def test_two_link_arm_parameterised_within_15_percent_of_sampled_lower_bound(scale, slack):
    # The arm's sampled variations have numerical rank 10: all ten are kept as parameters (1024 vertices,
    # solved on an active set), so only rounding is left to the residual; along the principal axes of the
    # variations measured 0.1764 vs 0.1757 at 0.1, 0.1805 vs 0.1781 at 0.3 (entry coordinates: 0.1811, 0.1967).
    arm = mp.examples.two_link_arm()
    K = arm.reference_gains.K
    hw = scale * np.array([0.1, 0.1, 0.2, 0.2])
    box = mp.Box(-hw, hw, samples=5)
    c = mp.certify(arm, K, box, level="lmi", polytope=mp.ParameterPolytope("span"))
    info = c.details["polytope"]["parameters"]
    assert c.feasible and info["r"] == 10 and c.details["polytope"]["n_vertices"] <= 1024
    assert info["coordinates"] == "principal" and info["excursions"]["principal"] < info["excursions"]["entries"]
    assert c.details["vertex_selection"]["used"] < c.details["polytope"]["n_vertices"]
    lower = sampled_lmi_gamma(arm, K, box)
    hinf = hinf_lower_bound(closed_loop_at_origin(arm, K), disturbance_matrix(arm))
    assert hinf <= lower * (1 + 1e-6) <= c.gamma * (1 + 1e-6)
    assert c.gamma <= slack * lower


def test_two_link_arm_default_box_within_15_percent_with_the_default_polytope():
    # Its whole default box, 3.2x (per axis) the largest the per-entry box polytope certifies (0.3125 of it)
    # and 10x the +-0.01 rad where nothing but lmi certified before the parameters. Measured 0.1993 against
    # the lower bound 0.1866 (+6.8 %; in the entries' coordinates 0.6545, 3.5x).
    arm = mp.examples.two_link_arm()
    c = mp.certify(arm, None, None, level="lmi")
    assert c.feasible, c.reason
    info = c.details["polytope"]["parameters"]
    assert info["r"] == 10 and info["coordinates"] == "principal"
    assert "along its principal axes" in " ".join(c.assumptions)
    lower = sampled_lmi_gamma(arm, arm.reference_gains.K, arm.default_region)
    assert lower <= c.gamma <= 1.15 * lower


def test_principal_axes_span_the_entries_span_and_their_ranges_are_sound():
    """Both orientations: the same span and residual; every theta(e) of the box in its box, J rebuilt from theta."""
    arm = mp.examples.two_link_arm()
    box = mp.Box(-np.array([0.2, 0.2, 0.4, 0.4]), np.array([0.2, 0.2, 0.4, 0.4]), samples=5)
    jb = mp.jacobian_bounds(arm, box)
    e = box.lo + (box.hi - box.lo) * np.random.default_rng(3).random((500, 4))
    Je, Ju = arm.jacobians(e, np.tile(arm.u_ref, (500, 1)))
    J = np.concatenate([Je.reshape(500, -1), Ju.reshape(500, -1)], axis=1)
    projectors, found = [], {}
    for coordinates in ("entries", "principal"):
        rg = mp.ParameterPolytope("span", coordinates=coordinates).ranges(jb, arm)
        b = rg.basis
        assert b.details["coordinates"] == coordinates and b.r == 10
        np.testing.assert_allclose(b.functional @ b.directions.T, np.eye(b.r), atol=1e-9)
        projectors.append(b.directions.T @ b.functional)
        theta = (J - b.J0) @ b.functional.T
        assert np.all(theta >= rg.theta_lo[0]) and np.all(theta <= rg.theta_hi[0])
        assert np.all(np.abs(J - b.J0 - theta @ b.directions) <= rg.residual[0] + 1e-12)
        found[coordinates] = rg
    np.testing.assert_allclose(projectors[0], projectors[1], atol=1e-8)
    np.testing.assert_allclose(found["entries"].residual, found["principal"].residual, rtol=1e-6, atol=1e-12)
    # The principal box is thin where the variations are: its corners lie far nearer the sampled Jacobians.
    widths = found["principal"].theta_hi[0] - found["principal"].theta_lo[0]
    assert widths.min() < 0.05 * widths.max()  # measured 2.4 %
    auto = mp.ParameterPolytope("span").ranges(jb, arm).basis.details
    assert auto["coordinates"] == "principal" and auto["excursions"]["principal"] < 0.2 * auto["excursions"]["entries"]


def test_attitude_keeps_entry_coordinates():
    # Rank 14 > 10 parameters: the principal axes' corners lie farther from the samples (mean scaled distance
    # 3.72 against 3.46, measured), and "auto" keeps the entries (their gamma is 0.3 % the smaller).
    plant = mp.examples.rigid_body_attitude()
    jb = mp.jacobian_bounds(plant, plant.default_region)
    details = mp.ParameterPolytope("span").basis(jb, plant).details
    assert details["coordinates"] == "entries" and set(details["excursions"]) == {"entries", "principal"}


def test_coordinates_are_validated():
    with pytest.raises(InputError, match="coordinates"):
        mp.ParameterPolytope(coordinates="diagonal")
    with pytest.raises(InputError, match="coordinates"):
        mp.AutoPolytope(coordinates=3)


def test_two_link_arm_partition_is_monotone_along_principal_axes():
    # The orientation is chosen on the whole box, so every partition has the same basis and nested boxes.
    arm = mp.examples.two_link_arm()
    K, box = arm.reference_gains.K, mp.Box(-np.array([0.2, 0.2, 0.4, 0.4]), np.array([0.2, 0.2, 0.4, 0.4]), samples=5)
    one = mp.LMILevel().certify(arm, K, box)
    two = mp.LMILevel(partition=2).certify(arm, K, box)
    assert one.feasible and two.feasible
    p1, p2 = one.details["polytope"]["parameters"], two.details["polytope"]["parameters"]
    assert p1["coordinates"] == p2["coordinates"] == "principal" and not p2["moved_to_residual"]
    assert two.details["polytope"]["n_vertices"] > 4096  # 16 cells' corners: no vertex cap, no qhull
    assert two.gamma <= one.gamma * (1 + 1e-7)
    # What the orientation is chosen on, the box of theta over all sub-boxes, is the same for both partitions.
    h1, h2 = (mp.ParameterPolytope().ranges(mp.jacobian_bounds(arm, box, partition=p), arm) for p in (1, 2))
    # (equal to rounding: the matrix products of the affine forms may round differently from run to run)
    np.testing.assert_allclose(h1.hull_lo, h2.hull_lo, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(h1.hull_hi, h2.hull_hi, rtol=1e-13, atol=1e-15)
    slack = 1e-13 * np.abs(h1.theta_hi[0] - h1.theta_lo[0])
    assert h2.theta_lo.shape[0] == 16
    assert np.all(h2.theta_lo >= h1.theta_lo[0] - slack) and np.all(h2.theta_hi <= h1.theta_hi[0] + slack)


# ------------------------------------------------------------------ declarations and fallbacks
def cubic_plant(parameters=None):
    return mp.Plant(
        lambda e, u: -e - e**3 + u,
        1,
        1,
        [[1.0]],
        jac_e=lambda e, u: (-1 - 3 * e**2)[:, :, None],
        jac_u=lambda e, u: np.ones((e.shape[0], 1, 1)),
        parameters=parameters,
    )


def test_declared_parameters_are_checked_and_validated():
    ok = mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-3.0]]], names=["e^2"])
    assert cubic_plant(ok).parameters.r == 1
    with pytest.raises(InputError, match="parameters: .*not affine in the declared parameters"):
        cubic_plant(mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-2.0]]]))
    with pytest.raises(InputTypeError, match="theta"):
        mp.JacobianParameters(3.0, E_e=[[[-3.0]]])
    with pytest.raises(InputError, match="names"):
        mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-3.0]]], names=["a", "b"])
    with pytest.raises(InputError, match="E_e"):
        cubic_plant(mp.JacobianParameters(lambda e, u: e**2, E_e=np.zeros((1, 2, 2))))
    with pytest.raises(InputTypeError, match="parameters"):
        cubic_plant(parameters="e^2")


def test_code_that_does_not_run_on_affine_forms():
    def jac_e(e, u):
        return np.where(e > 0, -1 - 3 * e**2, -1 - 3 * e**2)[:, :, None]  # a branch on a value

    plant = mp.Plant(
        lambda e, u: -e - e**3 + u, 1, 1, [[1.0]], jac_e=jac_e, jac_u=lambda e, u: np.ones((e.shape[0], 1, 1))
    )
    box = mp.Box([-0.5], [0.5], samples=5)
    with pytest.raises(InputError, match="polytope: the parameters of plant .* cannot be bounded"):
        mp.certify(plant, np.array([[-1.0, -1.0]]), box, level="lmi", polytope=mp.ParameterPolytope())
    # The default falls back to the box of the entries' ranges.
    assert mp.certify(plant, np.array([[-1.0, -1.0]]), box, level="lmi").feasible


def coupled_plant(seed):
    """``f = A e + B u + w sat(c^T e)`` with ``sat = tanh``: every entry of J_e in a column of ``c`` moves together."""
    rng = np.random.default_rng(seed)
    A = -np.diag(rng.uniform(1.0, 2.0, 3)) + 0.3 * rng.standard_normal((3, 3))
    w, c = rng.standard_normal(3), rng.standard_normal(3)
    B = np.eye(3)[:, :2] + 0.1 * rng.standard_normal((3, 2))

    def f(e, u):
        return e @ A.T + u @ B.T + np.tanh(e @ c)[:, None] * w

    def jac_e(e, u):
        d = 1.0 - np.tanh(e @ c) ** 2
        return A[None] + d[:, None, None] * np.outer(w, c)[None]

    return mp.Plant(
        f,
        3,
        2,
        np.eye(3),
        jac_e=jac_e,
        jac_u=lambda e, u: np.tile(B, (e.shape[0], 1, 1)),
        integral_outputs=np.eye(3)[:2],
        name=f"coupled-{seed}",
    )


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_sound_gamma_below_the_linearised_hinf_norm(seed):
    plant = coupled_plant(seed)
    K = np.hstack([-0.5 * np.eye(2, 3), -0.2 * np.eye(2)])
    box = mp.Box(-0.6 * np.ones(3), 0.6 * np.ones(3), samples=5)
    hinf = hinf_lower_bound(closed_loop_at_origin(plant, K), disturbance_matrix(plant))
    c = mp.certify(plant, K, box, level="lmi")
    poly = c.details["polytope"]
    # Nine entries vary with one quantity: the default takes one parameter (2 vertices) instead of 2^9.
    assert poly["parameters"]["r"] == 1 and poly["n_vertices"] == 2
    assert c.feasible
    lower = sampled_lmi_gamma(plant, K, box)
    assert hinf * (1 - 1e-6) <= lower <= c.gamma * (1 + 1e-6)


def test_quadruple_tank_from_the_command_line_and_in_batches(capsys):
    from _cli import run

    code, out, err = run(capsys, "certify", "--plant", "quadruple-tank", "--level", "lmi", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["feasible"] and len(d["vertices"]) == 16
    tank = mp.examples.quadruple_tank()
    batch = mp.certify_many(tank, tank.reference_gains.K[None], tank.default_region, level="lmi")
    np.testing.assert_allclose(batch.gamma[0], d["gamma"], rtol=1e-6)


def test_symbolic_declared_and_span_parameters_agree():
    sp = pytest.importorskip("sympy")
    e1, e2, u1, u2 = sp.symbols("e1 e2 u1 u2")
    exprs = [-2 * e1 + sp.sin(e2) + u1, -e2 - sp.sin(e2) + u2]  # cos(e2) in two entries, opposite signs
    kw = dict(integral_outputs=np.eye(2), name="coupled-sympy")
    sym = mp.Plant.from_sympy(exprs, [e1, e2], [u1, u2], np.eye(2), **kw)
    K = np.hstack([-1.0 * np.eye(2), -0.5 * np.eye(2)])
    box = mp.Box([-0.5, -1.0], [0.5, 1.0], samples=5)
    c_sym = mp.certify(sym, K, box, level="lmi", polytope=mp.ParameterPolytope("symbolic"))
    info = c_sym.details["polytope"]["parameters"]
    assert (info["source"], info["r"], c_sym.details["polytope"]["n_vertices"]) == ("symbolic", 1, 2)
    c_span = mp.certify(sym, K, box, level="lmi", polytope=mp.ParameterPolytope("span"))
    declared = mp.JacobianParameters(lambda e, u: np.cos(e[:, 1:2]), E_e=[[[0.0, 1.0], [0.0, -1.0]]])
    plain = mp.Plant(
        lambda e, u: np.stack([-2 * e[:, 0] + np.sin(e[:, 1]), -e[:, 1] - np.sin(e[:, 1])], axis=-1) + u,
        2,
        2,
        np.eye(2),
        jac_e=lambda e, u: np.stack(
            [np.stack([-2 + 0 * e[:, 0], np.cos(e[:, 1])], -1), np.stack([0 * e[:, 0], -1 - np.cos(e[:, 1])], -1)], 1
        ),
        jac_u=lambda e, u: np.tile(np.eye(2), (e.shape[0], 1, 1)),
        parameters=declared,
        **kw,
    )
    c_dec = mp.certify(plain, K, box, level="lmi")
    assert c_dec.details["polytope"]["parameters"]["source"] == "declared"
    assert c_sym.gamma == pytest.approx(c_dec.gamma, rel=1e-6)  # the same exact parameter
    assert c_dec.gamma <= c_span.gamma <= 1.001 * c_dec.gamma  # found from samples: within 0.1 %
    assert c_dec.gamma >= sampled_lmi_gamma(plain, K, box) * (1 - 1e-6)


def test_corners_inside_another_cell_are_dropped_soundly_in_many_dimensions():
    """Above qhull's dimensions the kept corners still hold every corner in their hull (an LP per dropped corner)."""
    import scipy.optimize

    from mimopi._bounds._parameter_polytope import QHULL_MAX_DIMENSION, _corners, _hull_vertices

    rng = np.random.default_rng(5)
    r = QHULL_MAX_DIMENSION + 2
    center = rng.normal(size=(6, r)) * 0.3
    lo, hi = center - rng.uniform(0.2, 1.0, (6, r)), center + rng.uniform(0.2, 1.0, (6, r))
    pts = _corners(lo, hi)
    kept = _hull_vertices(pts, lo, hi)
    assert 0 < kept.shape[0] < pts.shape[0]
    dropped = pts[~(pts[:, None, :] == kept[None]).all(-1).any(1)]
    for p in dropped[rng.choice(dropped.shape[0], 12, replace=False)]:
        # p = kept^T lam, sum lam = 1, lam >= 0 is feasible
        A = np.vstack([kept.T, np.ones(kept.shape[0])])
        res = scipy.optimize.linprog(np.zeros(kept.shape[0]), A_eq=A, b_eq=np.append(p, 1.0), bounds=(0, None))
        assert res.status == 0
    # Every extreme point of the hull (a maximiser of a random direction) is kept.
    for w in rng.normal(size=(50, r)):
        best = pts[np.argmax(pts @ w)]
        assert (kept == best).all(axis=1).any()
