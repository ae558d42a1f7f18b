"""The storage SDP assembled directly for CLARABEL equals the cvxpy route (issue 16).

Cross-checks: the PSD-triangle convention against problems whose optimum depends on it, the
assembled LMI blocks against numpy, gamma of both routes against each other on the UAV, the
four-tank and the attitude plant, and against the H-infinity norm (Hamiltonian bisection) of a
random linear loop; the same status on both routes where the SDP is infeasible or cut short.
"""

import numpy as np
import pytest

import mimopi as mp
from mimopi._gains import as_gains
from mimopi._sdp import min_gain_storage
from mimopi._sdp._conic import DirectClarabel
from mimopi._sdp._storage import SCALINGS, storage_program
from mimopi.examples import K_STAR, REGIONS, uav_guidance
from mimopi.exceptions import InputError


def _blocks(V, G, P, t, W, r_kappa=0.0):
    """The vertex LMI blocks in numpy."""
    q, l = G.shape
    top = np.swapaxes(V, 1, 2) @ P + P @ V + W + r_kappa * np.eye(q)
    PG = np.broadcast_to(P @ G, (V.shape[0], q, l))
    return np.block([[top, PG], [np.swapaxes(PG, 1, 2), np.broadcast_to(-t * np.eye(l), (V.shape[0], l, l))]])


# ---------------------------------------------------------------- the cone convention
def test_off_diagonal_scaling_sqrt2():
    # min t s.t. [[-t, 3], [3, -t]] <= 0: t = 3; an off-diagonal without sqrt(2) would give 3/sqrt(2).
    prob = DirectClarabel()
    t = prob.scalar()
    lmi = prob.lmi(1, 2)
    lmi.add_scaled_identity(0, 2, t, -1.0)
    lmi.add_constant(0, 1, np.array([[3.0]]))
    sol = prob.solve({t: 1.0})
    assert sol.outcome.status == "optimal"
    assert sol.x[t] == pytest.approx(3.0, rel=1e-7)


def test_column_major_upper_triangle_order():
    # min t s.t. C - t I <= 0: t = lambda_max(C); C's entries all distinct, so a wrong order changes the answer.
    C = np.array([[1.0, 0.3, -2.0], [0.3, 4.0, 0.7], [-2.0, 0.7, -1.0]])
    prob = DirectClarabel()
    t = prob.scalar()
    lmi = prob.lmi(1, 3)
    lmi.add_constant(0, 0, C)
    lmi.add_scaled_identity(0, 3, t, -1.0)
    _, b = lmi.coefficients(prob.n_vars)
    r2 = np.sqrt(2.0)
    assert b == pytest.approx(-np.array([1.0, 0.3 * r2, 4.0, -2.0 * r2, 0.7 * r2, -1.0]), abs=1e-15)
    sol = prob.solve({t: 1.0})
    assert sol.x[t] == pytest.approx(np.linalg.eigvalsh(C)[-1], rel=1e-7)


def test_assembled_blocks_equal_numpy():
    rng = np.random.default_rng(3)
    V, G = rng.normal(size=(5, 4, 4)), rng.normal(size=(4, 2))
    W = np.diag(rng.uniform(0.5, 2.0, 4))
    prob, P, t = storage_program(V, G, W, 0.1)
    x = rng.normal(size=prob.n_vars)
    Pm, kappa = P.value(x), x[-1]
    assert np.array_equal(Pm, Pm.T)
    vertex_stack, bound = prob.lmis[1], prob.lmis[2]
    expected = _blocks(V, G, Pm, x[t], W, 2 * 0.1 * kappa)
    assert np.allclose(vertex_stack.value(x, prob.n_vars), expected, rtol=1e-13, atol=1e-13)
    assert np.allclose(bound.value(x, prob.n_vars)[0], Pm - kappa * np.eye(4), atol=1e-14)
    assert np.allclose(prob.lmis[0].value(x, prob.n_vars)[0], -Pm, atol=1e-14)


# ---------------------------------------------------------------- both routes on plants
def _both(plant, K, region, **options):
    return [mp.LMILevel(assembly=a, **options).certify(plant, K, region) for a in ("direct", "cvxpy")]


def _assert_same(direct, reference, vertices, G):
    assert direct.feasible and reference.feasible
    assert direct.solver["assembly"] == "direct" and reference.solver["assembly"] == "cvxpy"
    assert direct.gamma == pytest.approx(reference.gamma, rel=1e-6)
    assert direct.solver["solver_gamma"] == pytest.approx(reference.solver["solver_gamma"], rel=1e-6)
    # The storage passes the LMI at every vertex in numpy, at its own verified gamma.
    B = _blocks(vertices, G, direct.P, direct.gamma**2, np.eye(vertices.shape[1]))
    assert np.linalg.eigvalsh(B)[:, -1].max() <= 0.0


def _polytope(plant, K, region, **options):
    setup = mp.LMILevel(**options)._prepare(plant, as_gains(K, plant), region)
    return setup.polytope, setup.G


def _vertices(plant, K, region, **options):
    poly, G = _polytope(plant, K, region, **options)
    return poly.vertices, G


@pytest.fixture(scope="module")
def four_tank_vertices():
    plant = mp.examples.quadruple_tank()
    return _vertices(plant, plant.reference_gains, plant.default_region)


def test_uav_routes_agree_with_partition():
    plant = uav_guidance()
    gammas = []
    for partition in (1, 2):
        d, c = _both(plant, K_STAR, REGIONS["Omega1"], partition=partition)
        _assert_same(d, c, *_vertices(plant, K_STAR, REGIONS["Omega1"], partition=partition))
        gammas.append(d.gamma)
    assert round(gammas[0], 4) == 2.3334  # the published lmi-level value on Omega1 (README)
    assert gammas[1] <= gammas[0] * (1 + 1e-9)  # cells: a tighter polytope


def test_four_tank_routes_agree(four_tank_vertices):
    plant = mp.examples.quadruple_tank()
    d, c = _both(plant, plant.reference_gains, plant.default_region)
    _assert_same(d, c, *four_tank_vertices)
    assert d.details["polytope"]["n_vertices"] == 16


def test_attitude_small_box_routes_agree_with_norm_bound():
    plant = mp.examples.rigid_body_attitude()
    six = mp.AutoPolytope(max_parameters=6)  # 64 vertices with a norm-bounded residual
    poly, G = _polytope(plant, plant.reference_gains, mp.Box.symmetric([0.002] * 6, samples=2), polytope=six)
    assert poly.n_vertices == 64
    V = poly.vertices[:16]  # the SDP over 16 of the 64 vertices (with the residual): cheap, same structure
    d, c = (
        min_gain_storage(V, G, poly.residual, residual_matrix=poly.residual_matrix, assembly=a)
        for a in ("direct", "cvxpy")
    )
    assert d.status == c.status == "optimal"
    assert d.gamma == pytest.approx(c.gamma, rel=1e-6)
    assert d.solver_gamma == pytest.approx(c.solver_gamma, rel=1e-6)
    B = _blocks(V, G, d.P, d.gamma**2, np.eye(G.shape[0]))
    assert np.linalg.eigvalsh(B)[:, -1].max() <= 0.0
    # The norm-bounded residual (the kappa variable and its LMI) is part of this problem.
    assert d.details["norm_bound"] and c.details["norm_bound"]


@pytest.mark.parametrize("scaling", SCALINGS)
def test_every_scaling_agrees(scaling, four_tank_vertices):
    V, G = four_tank_vertices
    d, c = (min_gain_storage(V, G, scalings=(scaling,), assembly=a) for a in ("direct", "cvxpy"))
    assert d.status == c.status == "optimal"
    assert d.gamma == pytest.approx(c.gamma, rel=1e-6)
    assert d.details["scaling"] == scaling


# ---------------------------------------------------------------- closed forms and failures
def _hinf_norm(A, B, rtol=1e-10):
    """||(sI - A)^-1 B||_inf by bisection on the Hamiltonian's imaginary-axis eigenvalues (Boyd-Balakrishnan)."""
    n = A.shape[0]

    def above(g):  # True if g > the norm: no eigenvalue of H on the imaginary axis
        H = np.block([[A, B @ B.T / g**2], [-np.eye(n), -A.T]])
        ev = np.linalg.eigvals(H)
        return not np.any(np.abs(ev.real) < 1e-9 * max(1.0, np.abs(ev).max()))

    lo = np.linalg.norm(np.linalg.solve(A, B), 2)  # the gain at s = 0
    hi = 2 * lo
    while not above(hi):
        hi *= 2
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if above(mid) else (mid, hi)
    return hi


def _random_stable(rng, n):
    M = rng.normal(size=(n, n))
    return M - (np.linalg.eigvals(M).real.max() + 0.5) * np.eye(n)


def test_gamma_of_a_linear_loop_is_its_hinf_norm():
    # One vertex, W = I: min gamma is ||(sI - A)^-1 G||_inf (bounded real lemma with C = I).
    rng = np.random.default_rng(7)
    A, G = _random_stable(rng, 4), rng.normal(size=(4, 2))
    norm = _hinf_norm(A, G)
    for assembly in ("direct", "cvxpy"):
        res = min_gain_storage(A[None], G, assembly=assembly)
        assert res.status == "optimal"
        assert res.solver_gamma == pytest.approx(norm, rel=1e-6)
        # A verified bound is an upper bound of the true gain, and close to it.
        assert norm * (1 - 1e-9) <= res.gamma <= norm * (1 + 1e-5)


def test_infeasible_lmi_classified_alike():
    # One vertex is not Hurwitz: no common storage exists.
    rng = np.random.default_rng(1)
    A = _random_stable(rng, 3)
    V = np.stack([A, A + 1.0 * np.eye(3)])
    G = rng.normal(size=(3, 1))
    d, c = (min_gain_storage(V, G, assembly=a) for a in ("direct", "cvxpy"))
    assert not d.ok and not c.ok
    assert [a["status"] for a in d.details["attempts"]] == [a["status"] for a in c.details["attempts"]]
    assert d.status == c.status == "infeasible"


def test_iteration_limit_is_not_a_solution_on_either_route(four_tank_vertices):
    V, G = four_tank_vertices
    d, c = (min_gain_storage(V, G, scalings=("raw",), assembly=a, max_iter=2) for a in ("direct", "cvxpy"))
    assert d.status == c.status == "user_limit"
    assert d.gamma is None and c.gamma is None


def test_assembly_validation():
    with pytest.raises(InputError, match="assembly"):
        mp.LMILevel(solver="SCS", assembly="direct")
    with pytest.raises(InputError, match="assembly"):
        mp.LMILevel(assembly="sparse")
    assert mp.LMILevel(solver="SCS").assembly == "cvxpy"
    assert mp.LMILevel().assembly == "direct"
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="solver_params"):
        min_gain_storage(_random_stable(rng, 2)[None], np.ones((2, 1)), assembly="direct", no_such_setting=1)
