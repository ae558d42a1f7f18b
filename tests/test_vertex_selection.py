"""The lmi level's vertex selection (issue 16): an active set of vertex LMIs grown until every vertex passes.

The SDP on a subset of the vertices is a relaxation of the full one, so when its storage passes the
numpy check at every vertex it solves the full problem: gamma equals the all-vertex solve's to solver
accuracy (UAV with cells, four-tank per-entry box, attitude plant), the certificate's storage passes
every vertex block in numpy, and where the full problem is not certified the active set reports it
with the same reason.
"""

import numpy as np
import pytest

import mimopi as mp
from mimopi._gains import as_gains
from mimopi._sdp import verify_storage
from mimopi._sdp._check import vertex_margins
from mimopi.examples import K_STAR, REGIONS, TABLE1_LIMITS, uav_guidance
from mimopi.exceptions import InputError, InputTypeError


def _setup(plant, K, region, **options):
    s = mp.LMILevel(**options)._prepare(plant, as_gains(K, plant), region)
    return s.polytope, s.G


def _both(plant, K, region, active, **options):
    return [mp.LMILevel(vertices=v, **options).certify(plant, K, region) for v in (mp.AllVertices(), active)]


def _assert_same_optimum(full, active, poly, G, rel):
    assert full.feasible and active.feasible
    assert active.gamma == pytest.approx(full.gamma, rel=rel)
    sel = active.details["vertex_selection"]
    assert sel["selection"] == "active-set" and sel["total"] == poly.n_vertices
    assert sel["rounds"] == 1 + len(sel["added"]) == len(sel["seconds"]) and "fallback" not in sel
    # The storage passes the check at every vertex, not only the ones it was solved on ...
    args = (poly.vertices, G, poly.residual, poly.residual_matrix)
    assert verify_storage(active.P, active.gamma, *args).ok
    # ... and, independently, every vertex block [[A^T P + P A + I, P G], [G^T P, -gamma^2 I]] is negative in numpy.
    V, P, q, l = poly.vertices, active.P, G.shape[0], G.shape[1]
    top = np.swapaxes(V, 1, 2) @ P + P @ V + np.eye(q)
    PG = np.broadcast_to(P @ G, (V.shape[0], q, l))
    B = np.block(
        [[top, PG], [np.swapaxes(PG, 1, 2), np.broadcast_to(-(active.gamma**2) * np.eye(l), (V.shape[0], l, l))]]
    )
    assert np.linalg.eigvalsh(B)[:, -1].max() < 0.0
    return sel


@pytest.fixture(scope="module")
def tank_box():
    """The four-tank's per-entry box (64 vertices): its polytope, and the certificates of both selections."""
    plant = mp.examples.quadruple_tank()
    K, region = plant.reference_gains, plant.default_region
    poly, G = _setup(plant, K, region, polytope=mp.BoxPolytope())
    return poly, G, *_both(plant, K, region, mp.ActiveSet(initial=8, per_round=8), polytope=mp.BoxPolytope())


def test_vertex_margins_are_the_check_vertex_by_vertex(tank_box):
    poly, G, full, _ = tank_box
    args = (poly.vertices, G, poly.residual, poly.residual_matrix)
    for gamma in (full.gamma, full.gamma * (1 - 1e-3), full.gamma * 0.5):
        worst, tol = vertex_margins(full.P, gamma, *args)
        chk = verify_storage(full.P, gamma, *args)
        assert worst.shape == (64,)
        assert worst.max() == chk.worst_eig and tol == chk.tolerance  # the same kernel, bit for bit
        assert bool((worst <= -tol).all()) == chk.ok
    assert chk.ok is False and (worst > -tol).sum() >= 1  # below the optimum some vertex fails


def test_uav_with_cells_equals_all_vertices():
    plant = uav_guidance()
    poly, G = _setup(plant, K_STAR, REGIONS["Omega1"], partition=4)
    assert poly.n_vertices == 8
    full, active = _both(plant, K_STAR, REGIONS["Omega1"], mp.ActiveSet(initial=1, per_round=1), partition=4)
    sel = _assert_same_optimum(full, active, poly, G, rel=1e-6)
    assert sel["rounds"] >= 2 and sel["added"] == [1] * (sel["rounds"] - 1)
    assert round(active.gamma, 4) == 2.3334  # the published lmi-level value on Omega1 (README)
    # Out of rounds: the SDP is solved on all vertices, exactly as AllVertices solves it.
    capped = mp.LMILevel(vertices=mp.ActiveSet(initial=1, max_rounds=1), partition=4)
    c = capped.certify(plant, K_STAR, REGIONS["Omega1"])
    sel = c.details["vertex_selection"]
    assert sel["fallback"] == "solved on all vertices: max_rounds=1 reached" and sel["rounds"] == 2
    assert c.gamma == full.gamma and np.array_equal(c.P, full.P)


def test_four_tank_box_equals_all_vertices(tank_box):
    poly, G, full, active = tank_box
    sel = _assert_same_optimum(full, active, poly, G, rel=1e-6)
    assert sel["total"] == 64 and sel["used"] < 64
    assert f"solved on {sel['used']} of them in {sel['rounds']} rounds" in active.reason
    assert active.solver["n_vertices"] == 64  # the check it reports is the one over every vertex


def test_attitude_equals_all_vertices():
    plant = mp.examples.rigid_body_attitude()
    K, region = plant.reference_gains, plant.default_region
    six = mp.AutoPolytope(max_parameters=6)  # 64 vertices and a visible residual, so the full solve stays cheap
    poly, G = _setup(plant, K, region, polytope=six)
    assert poly.n_vertices == 64 and poly.residual > 0  # with the norm-bounded residual
    full, active = _both(plant, K, region, mp.ActiveSet(), polytope=six)
    sel = _assert_same_optimum(full, active, poly, G, rel=1e-6)
    assert sel["used"] < 64


def test_not_certified_with_all_vertices_is_not_certified_with_the_same_reason():
    # Over the whole Table 1 input box no common quadratic storage exists (the SDP is infeasible).
    uav = uav_guidance()
    region = REGIONS["Omega1"].with_u_box((TABLE1_LIMITS.u_min, TABLE1_LIMITS.u_max))
    full, active = _both(uav, K_STAR, region, mp.ActiveSet(initial=1, per_round=1), partition=2)
    assert not full.feasible and not active.feasible and active.gamma is None and active.P is None
    assert "infeasible" in full.reason and active.reason == full.reason
    assert active.details["vertex_selection"]["used"] < full.details["vertex_selection"]["total"] == 128
    # A solve cut short: the subset's failure falls back to all vertices, the outcome is the full solve's.
    region = REGIONS["Omega4"].with_u_box(([-np.pi / 12, 0.8], [np.pi / 12, 1.2]))
    K = mp.examples.K0.perturbed(0.8)
    full, active = _both(uav, K, region, mp.ActiveSet(initial=1), partition=2, max_iter=1)
    assert not full.feasible and not active.feasible and active.reason == full.reason
    sel = active.details["vertex_selection"]
    assert sel["used"] == sel["total"] and sel["fallback"].startswith("solved on all vertices: a subset solve failed")


def test_options_are_validated():
    with pytest.raises(InputTypeError, match="^vertices: expected a VertexSelection"):
        mp.LMILevel(vertices="active")
    with pytest.raises(InputError, match="^per_round: must be >= 1"):
        mp.ActiveSet(per_round=0)
    with pytest.raises(InputTypeError, match="^initial: expected an integer"):
        mp.ActiveSet(initial=2.5)
    assert mp.LMILevel().vertices == mp.AutoVertices()
    with pytest.raises(InputTypeError, match="^active: expected an ActiveSet"):
        mp.AutoVertices(active=mp.AllVertices())
    # The default: one solve up to 64 vertices, the active set beyond.
    assert mp.AutoVertices().choose(64) == mp.AllVertices() and mp.AutoVertices().choose(65) == mp.ActiveSet()
    assert "ActiveSet(initial=4" in repr(mp.LMILevel(vertices=mp.ActiveSet(initial=4)))
