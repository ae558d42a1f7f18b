"""Level lmi-pd: the parameter-dependent storage P(theta) = P_0 + sum theta_k P_k, its SDP, its numpy check."""

import numpy as np
import pytest
from _hinf import hinf_lower_bound

import mimopi as mp
from mimopi._bounds import ParameterPolytope
from mimopi._bounds._parameter_rates import parameter_slopes
from mimopi._closedloop import disturbance_matrix
from mimopi._sdp import min_gain_storage
from mimopi._sdp._pd_storage import ParameterBoxes, check_pd_storage, min_pd_storage
from mimopi.exceptions import InputError

# A two-state family A(theta) = A0 + theta A1 on theta in [-1, 1] and a storage P0 + theta P1 that passes the
# dissipation LMI at both corners but not at theta = 0: its curvature A1^T P1 + P1 A1 is not >= 0.
A0 = np.array([[-0.3, 1.6], [-0.4, -0.7]])
A1 = np.array([[0.2, 1.0], [0.2, -0.6]])
P0_BAD = np.array([[10.49, -0.01], [-0.01, 7.33]])
P1_BAD = np.array([[-9.1, 1.99], [1.99, -2.95]])
G2 = np.array([[0.1], [0.0]])


def _boxes(A0, A1, G, lo=-1.0, hi=1.0):
    corners = np.array([[[lo], [hi]]])
    A = np.array([[A0 + lo * A1, A0 + hi * A1]])
    return ParameterBoxes(corners, A, A1[None], np.array([[lo]]), np.array([[hi]]), G, 0.0)


def _lmi_max_eig(A, P, G, gamma):
    q, l = G.shape
    top = A.T @ P + P @ A + np.eye(q)
    M = np.block([[top, P @ G], [G.T @ P, -(gamma**2) * np.eye(l)]])
    return float(np.linalg.eigvalsh(M)[-1])


def test_multi_convexity_matters_vertex_only_check_is_fooled():
    # Vertex-only: the LMI holds at both corners (gamma = 1) ...
    assert max(_lmi_max_eig(A0 + t * A1, P0_BAD + t * P1_BAD, G2, 1.0) for t in (-1.0, 1.0)) < -0.01
    # ... but fails inside, because the curvature is not positive semidefinite.
    assert _lmi_max_eig(A0, P0_BAD, G2, 1.0) > 1.0
    assert np.linalg.eigvalsh(A1.T @ P1_BAD + P1_BAD @ A1)[0] < 0
    assert all(np.linalg.eigvalsh(P0_BAD + t * P1_BAD)[0] > 0 for t in (-1.0, 1.0))
    # The check turns the negative curvature into a margin and refuses it, at rate 0 and for any gamma.
    Q = -P1_BAD  # >= +-P1 (P1 is negative definite)
    out = check_pd_storage(P0_BAD, P1_BAD[None], Q[None], _boxes(A0, A1, G2), np.zeros(1))
    assert not out.ok and "fails" in out.details["failure"]
    assert out.details["curvature_shortfall"][0] > 1.0


def test_zero_rates_never_above_the_quadratic_storage_and_tampering_is_refused():
    # Where a common quadratic storage exists, P(theta) with frozen parameters is never worse ...
    small = _boxes(A0, 0.3 * A1, G2)
    quad = min_gain_storage(small.A[0], G2)
    store, info = min_pd_storage(small, np.zeros(1))
    assert quad.ok and store.ok and store.gamma <= quad.gamma * (1 + 1e-7)
    # ... and on the wider family there is none, while P(theta) certifies.
    boxes = _boxes(A0, A1, G2)
    assert not min_gain_storage(boxes.A[0], G2).ok
    store, info = min_pd_storage(boxes, np.zeros(1))
    assert info["status"] == "optimal" and store.ok
    # Each condition re-verified by eigenvalues: multi-convexity, Q >= +-P, the corners, P_lo <= P(theta) <= P_hi.
    M = A1.T @ store.Pk[0] + store.Pk[0] @ A1
    assert np.linalg.eigvalsh(M)[0] >= -1e-9 * np.abs(M).max()
    for th in np.linspace(-1, 1, 21):
        P = store.P_at([th])
        assert _lmi_max_eig(A0 + th * A1, P, G2, store.gamma) < 0
        assert np.linalg.eigvalsh(P - store.P_lo)[0] >= 0 and np.linalg.eigvalsh(store.P_hi - P)[0] >= 0
    # A tampered P_1 is refused by the numpy check.
    bad = check_pd_storage(store.P0, 3.0 * store.Pk + np.eye(2), store.Qk, boxes, np.zeros(1))
    assert not bad.ok


def test_rate_term_costs_gain_and_is_checked():
    boxes = _boxes(A0, A1, G2)
    slow, _ = min_pd_storage(boxes, np.zeros(1))
    fast, _ = min_pd_storage(boxes, np.array([0.5]))
    assert fast.ok and fast.gamma >= slow.gamma * (1 - 1e-6)
    # The storage for rate 0.5 passes at rate 0.5; with its P_k != 0 it fails at a much larger rate.
    assert check_pd_storage(fast.P0, fast.Pk, fast.Qk, boxes, np.array([0.5])).ok
    assert np.abs(fast.Pk).max() > 1.0  # no common quadratic storage exists here: P_1 carries the certificate
    assert not check_pd_storage(fast.P0, fast.Pk, fast.Qk, boxes, np.array([1e6])).ok


def test_scalar_closed_form():
    # de/dt = -theta e + g w with theta in [1, 2] frozen (rate 0): gamma = g / min theta for any storage.
    g = 0.7
    corners = np.array([[[1.0], [2.0]]])
    A = np.array([[[[-1.0]], [[-2.0]]]])
    boxes = ParameterBoxes(corners, A, np.array([[[-1.0]]]), np.array([[1.0]]), np.array([[2.0]]), np.array([[g]]), 0.0)
    store, _ = min_pd_storage(boxes, np.zeros(1))
    assert store.gamma == pytest.approx(g, rel=1e-6) and store.gamma >= g * (1 - 1e-12)


def test_slopes_bound_finite_differences_on_the_tank():
    tank = mp.examples.quadruple_tank()
    jb = mp.jacobian_bounds(tank, tank.default_region)
    basis = ParameterPolytope().basis(jb, tank)
    S = parameter_slopes(tank, jb, basis, budget=16)
    rng = np.random.default_rng(0)
    lo, hi = tank.default_region.lo, tank.default_region.hi
    e = lo + (hi - lo) * rng.random((50, 4))
    u = np.tile(tank.u_ref, (50, 1))
    h = 1e-6
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        fd = (basis.theta(e + d, u) - basis.theta(e - d, u)) / (2 * h)
        assert np.all(np.abs(fd) <= S[:, j] * (1 + 1e-6) + 1e-12)
    # sqrt(g / (2 h)) has slope sqrt(g/8) h^(-3/2) along its own level only, largest at the lowest level.
    assert np.count_nonzero(S) == 4


def test_level_against_lmi_on_the_cubic_plant():
    plant, K, region = _cubic(), [[-1.0, -1.0]], mp.Box([-2.0], [2.0])
    c = mp.certify(plant, K, region, level="lmi-pd")
    q = mp.LMILevel(polytope=ParameterPolytope()).certify(plant, K, region)
    assert c.feasible and q.feasible
    assert c.gamma <= q.gamma
    assert np.allclose(c.P, c.validity.P) and c.validity.rho > 0
    # The least damping is at e = 0, where the quadratic storage is already optimal: P_k = 0 is kept (the
    # parameter-dependent branch, with its rate cap, is checked in the frozen-parameter test below).
    assert "pd_storage" not in c.details and not any("parameter rates" in a for a in c.assumptions)
    assert "quadratic storage of level lmi" in c.reason and c.gamma == q.gamma
    assert mp.Certificate.from_dict(c.to_dict()).storage_problems() == ""


@pytest.mark.parametrize(
    "options, match",
    [
        ({"rate_bound": -1.0}, "rate_bound"),
        ({"rate_bound": "fast"}, "rate_bound"),
        ({"rate_bound": [np.nan]}, "rate_bound"),
        ({"rate_budget": 0}, "rate_budget"),
        ({"rate_fraction": 0.0}, "rate_fraction"),
        ({"level_fraction": 1.0}, "level_fraction"),
        ({"rate_bound": 1.0, "rate_fraction": 0.5}, "rate_fraction"),
        ({"parameters": "magic"}, "parameters"),
        ({"solver_params": 3}, "solver_params"),
    ],
)
def test_bad_options(options, match):
    with pytest.raises((InputError, TypeError), match=match):
        mp.LMIPDLevel(**options)


def test_grid_bounds_refused():
    tank = mp.examples.quadruple_tank()
    with pytest.raises(InputError, match="bounds"):
        mp.LMIPDLevel(bounds="grid").certify(tank, tank.reference_gains, tank.default_region)


def test_auto_rates_without_a_quadratic_storage_start_from_frozen_parameters():
    class _Fails:
        def certify(self, plant, K, region):
            return mp.Certificate(
                feasible=False,
                gamma=None,
                L=np.nan,
                S=np.nan,
                M=np.nan,
                R=np.nan,
                P=None,
                eps=None,
                level="lmi",
                convention="theorem",
                reason="no quadratic storage (stand-in)",
                alpha0=-1.0,
                M_method="",
                K=None,
                region=None,
                plant=plant.name,
                u_ref=(),
                n_points=0,
            )

    plant = _cubic()
    level = mp.LMIPDLevel()
    level._quadratic = _Fails
    c = level.certify(plant, [[-1.0, -1.0]], mp.Box([-1.0], [1.0]))
    assert c.feasible and c.validity.rho > 0
    assert any("frozen parameters" in a for a in c.assumptions)
    pd = c.details["pd_storage"]
    assert c.validity.rho <= pd["rho_rates"] and np.linalg.eigvalsh(c.P - np.array(pd["P_lo"]))[0] >= 0
    # Never below the H-infinity norm of the loop linearised at the origin.
    A = np.array([[-2.0, -1.0], [1.0, 0.0]])
    G = disturbance_matrix(plant)
    assert c.gamma >= hinf_lower_bound(A, G) * (1 - 1e-9)


def _cubic():
    params = mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-3.0]]], names=["e^2"])
    return mp.Plant(
        lambda e, u: -e - e**3 + u,
        1,
        1,
        [[1.0]],
        jac_e=lambda e, u: (-1 - 3 * e**2)[:, :, None],
        jac_u=lambda e, u: np.ones((e.shape[0], 1, 1)),
        parameters=params,
    )
