"""tune: the paper's search and the LMI synthesis, re-certified independently."""

import json

import numpy as np
import pytest

import mimopi
from mimopi import PIGains
from mimopi._batch import certify_many
from mimopi._closedloop import disturbance_matrix, velocity_form
from mimopi._indices import attractor_index
from mimopi._levels import LEVELS
from mimopi._limits import Limits
from mimopi._tuning import (
    PENALTY_UNCERTIFIED,
    PENALTY_UNSTABLE,
    TuneResult,
    default_bounds,
    jacobian_vertices,
    penalized_objective,
    rate_limit_check,
    tune,
    vertex_gamma,
)
from mimopi._tuning._structures import make_structure
from mimopi.examples import K_STAR, REGIONS, linear_plant, uav_guidance

SMALL = dict(maxiter=5, popsize=6, local_maxfev=150)


@pytest.fixture(scope="module")
def uav():
    return uav_guidance()


@pytest.fixture(scope="module")
def searched(uav):
    return tune(uav, REGIONS["Omega1"], structure="coupled", seed=0, **SMALL)


@pytest.fixture(scope="module")
def synthesised(uav):
    return tune(uav, REGIONS["Omega1"], method="lmi")


# ------------------------------------------------------------------ search
def test_search_beats_k_star_on_omega1(uav, searched):
    star = mimopi.certify(uav, K_STAR, REGIONS["Omega1"])
    print(f"\ngamma_paper(Omega1): K* {star.gamma:.6g}, search {searched.gamma:.6g}")
    assert star.feasible and searched.certificate.feasible
    assert searched.gamma < star.gamma
    # Independent of the search's own bookkeeping: certify the returned gains afresh.
    again = mimopi.certify(uav, searched.K, REGIONS["Omega1"])
    assert again.feasible and again.gamma == searched.gamma
    assert make_structure("coupled", uav).contains(searched.K)
    assert searched.objective_value == searched.gamma
    # The global stage's candidates are kept; the local stage's are counted on top.
    assert searched.n_evaluations > len(searched.evaluated) == 5 * 6 * 6 + 6 * 6


def test_search_is_seeded(uav, searched):
    again = tune(uav, REGIONS["Omega1"], structure="coupled", seed=0, **SMALL)
    assert again.K == searched.K and again.n_evaluations == searched.n_evaluations
    np.testing.assert_array_equal(again.evaluated.gamma, searched.evaluated.gamma)


def test_search_certificates_at_every_level(searched):
    assert {k for k, c in LEVELS.items() if c.compared} <= set(
        searched.certificates
    ) and "paper-code" in searched.certificates
    assert searched.certificates["paper"] is searched.certificate
    for name, c in searched.certificates.items():
        assert c.K == searched.K, name


def test_search_history_and_result(searched):
    h = searched.history
    assert h[0]["stage"] == "global" and h[-1]["stage"] == "local"
    best = [r["best_value"] for r in h]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))  # the best never gets worse
    assert h[-1]["best_objective"] == pytest.approx(searched.gamma, rel=1e-12)
    assert not searched.interrupted
    assert searched.bounds.shape == (6, 2) and searched.theta.shape == (6,)
    assert set(searched.timings) == {"global", "local", "certify"}
    assert "gamma" in searched.summary()


def test_default_bounds(uav):
    s = make_structure("coupled", uav)
    b, theta0 = default_bounds(uav, s)
    np.testing.assert_allclose(theta0, s.from_K(K_STAR))
    # Diagonal gains (> 1) range over [0, 2 theta0]; the couplings (< 1) over theta0 -+ 1.
    np.testing.assert_allclose(b[[0, 1, 3, 4]], [[0, 3.3936], [0, 3.9112], [0, 6.9738], [0, 6.9738]], atol=1e-12)
    np.testing.assert_allclose(b[[2, 5]], [[-0.4094, 1.5906], [-0.8216, 1.1784]], atol=1e-12)


def test_objectives_r_and_i(uav):
    star = mimopi.certify(uav, K_STAR, REGIONS["Omega1"])
    r = tune(uav, REGIONS["Omega1"], objective="R", structure="coupled", seed=1, **SMALL)
    assert r.certificate.feasible and r.objective_value == r.certificate.R
    assert r.objective_value > star.R  # K* is in the first population; the search only improves
    i = tune(uav, REGIONS["Omega1"], objective="I", structure="coupled", seed=1, **SMALL)
    assert i.certificate.feasible
    # The result's I_K (attractor_index) is the one the search optimised (the batch kernel's), bit for bit.
    assert i.objective_value == attractor_index(uav, i.K) == certify_many(uav, i.K, REGIONS["Omega1"]).I[0]
    assert i.objective_value <= attractor_index(uav, K_STAR)


def test_search_level_lyapunov(uav):
    r = tune(uav, REGIONS["Omega2"], level="lyapunov", structure="diagonal", seed=2, **SMALL)
    assert r.certificate.level == "lyapunov" and r.certificate.feasible
    assert r.gamma < mimopi.certify(uav, K_STAR, REGIONS["Omega2"], level="lyapunov").gamma


def test_grid_strategy_finds_the_grid_minimum(uav):
    mask = np.zeros((2, 4), dtype=bool)
    mask[0, 0] = mask[1, 1] = True  # K_P diagonal entries; the rest fixed at K*
    s = make_structure(mask, uav, base=K_STAR)
    bounds = np.array([[1.0, 3.0], [1.0, 3.0]])
    r = tune(uav, REGIONS["Omega1"], structure=s, bounds=bounds, strategy="grid", grid_points=7, local=False)
    axes = [np.linspace(1.0, 3.0, 7)] * 2
    theta = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    b = certify_many(uav, s.to_K(theta), REGIONS["Omega1"])
    assert r.n_evaluations == 49
    assert r.gamma == b.gamma.min()
    np.testing.assert_array_equal(r.theta, theta[np.argmin(b.gamma)])
    with pytest.raises(ValueError, match="^grid_points:"):
        tune(uav, structure="full", strategy="grid", grid_points=10)  # 10**8 candidates


def test_multistart(uav):
    r = tune(
        uav,
        REGIONS["Omega3"],
        structure="diagonal",
        strategy="multistart",
        n_starts=2,
        seed=3,
        popsize=5,
        local_maxfev=80,
    )
    assert r.certificate.feasible
    assert sum(1 for h in r.history if h["stage"] == "global") == 1


def test_callback_stops_with_best_so_far(uav):
    seen = []

    def stop_after_two(record):
        seen.append(record)
        return len(seen) >= 2

    r = tune(uav, structure="coupled", seed=0, callback=stop_after_two, **SMALL)
    assert r.interrupted and "callback" in r.message
    assert len(r.history) == 2 and "local" not in r.timings
    assert r.gamma == pytest.approx(seen[-1]["best_objective"], rel=1e-12)


def test_ctrl_c_returns_best_so_far(uav):
    calls = []

    def interrupt(record):
        calls.append(record)
        if len(calls) == 3:
            raise KeyboardInterrupt

    r = tune(uav, structure="coupled", seed=0, callback=interrupt, **SMALL)
    assert r.interrupted and "Ctrl-C" in r.message
    assert r.certificate.feasible and r.gamma == pytest.approx(calls[-1]["best_objective"], rel=1e-12)


def test_penalty_ordering(uav):
    K = np.stack([K_STAR.K, K_STAR.perturbed(1.2).K, K_STAR.perturbed(1.0).K, -K_STAR.K, -2 * K_STAR.K])
    b = certify_many(uav, K, REGIONS["Omega1"])
    assert b.feasible.tolist() == [True, False, False, False, False]
    v = penalized_objective(b, "gamma")
    assert v[0] == pytest.approx(np.log(b.gamma[0]))
    assert PENALTY_UNCERTIFIED <= v[1] < PENALTY_UNSTABLE and PENALTY_UNCERTIFIED <= v[2] < PENALTY_UNSTABLE
    assert v[2] < v[1]  # closer to L < 0
    assert PENALTY_UNSTABLE <= v[3] < v[4]  # less unstable is better


def test_bad_arguments(uav):
    with pytest.raises(ValueError, match="^method:"):
        tune(uav, method="bayes")
    with pytest.raises(ValueError, match="^objective:"):
        tune(uav, objective="W")
    with pytest.raises(ValueError, match="^level:"):
        tune(uav, level="nope")
    with pytest.raises(ValueError, match="^bounds:"):
        tune(uav, structure="coupled", bounds=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="^limits:"):
        tune(uav, limits="table1")
    with pytest.raises(ValueError, match="^structure:"):
        tune(uav, method="lmi", structure="coupled")


# --------------------------------------------------------------------- LMI
def test_lmi_bound_verified_at_every_sample(uav, synthesised):
    """The synthesis storage P = X^-1 satisfies the bounded-real inequality at every region sample."""
    syn = synthesised.synthesis
    print(f"\nLMI synthesis on Omega1: gamma bound {syn['gamma_bound']:.6g} (solver {syn['gamma_solver']:.6g})")
    assert syn["status"] == "optimal"
    # The exact vertex minimum for P = X^-1 differs from the solver's 1/sqrt(zeta) by the LMI margin
    # (LMI_MARGIN) and the solver's tolerance: 7e-7 relative with CLARABEL.
    assert syn["gamma_bound"] == pytest.approx(syn["gamma_solver"], rel=1e-5)
    P, K, gamma = np.asarray(syn["P"]), synthesised.K.K, syn["gamma_bound"]
    region = REGIONS["Omega1"]
    D1, D2 = velocity_form(uav, np.vstack([region.grid(), np.zeros((1, 2))]))
    A = D1 + D2 @ K
    G = disturbance_matrix(uav)
    q, l = G.shape
    top = np.swapaxes(A, -1, -2) @ P + P @ A + np.eye(q)
    PG = np.broadcast_to(P @ G, (A.shape[0], q, l))
    M = np.block([[top, PG], [np.swapaxes(PG, -1, -2), np.broadcast_to(-(gamma**2) * np.eye(l), (A.shape[0], l, l))]])
    assert np.linalg.eigvalsh(M)[:, -1].max() <= 0.0
    # ... and gamma cannot be lowered by 1 % with this storage.
    M[:, q:, q:] = -((0.99 * gamma) ** 2) * np.eye(l)
    assert np.linalg.eigvalsh(M)[:, -1].max() > 0.0


def test_lmi_independent_analysis_is_at_most_the_bound(uav, synthesised):
    """For the returned K alone, the best quadratic storage (a separate SDP) gives gamma <= the synthesis bound."""
    import cvxpy as cp

    K = synthesised.K.K
    V = jacobian_vertices(uav, REGIONS["Omega1"])
    G = disturbance_matrix(uav)
    q, l = G.shape
    P = cp.Variable((q, q), symmetric=True)
    t = cp.Variable()
    cons = [P >> 1e-9 * np.eye(q)]
    for D1, D2 in zip(V.D1, V.D2):
        A = D1 + D2 @ K
        blk = cp.bmat([[A.T @ P + P @ A + np.eye(q), P @ G], [G.T @ P, -t * np.eye(l)]])
        cons.append(0.5 * (blk + blk.T) << 0)
    cp.Problem(cp.Minimize(t), cons).solve(solver="CLARABEL")
    gamma_analysis = float(np.sqrt(t.value))
    bound = synthesised.synthesis["gamma_bound"]
    print(f"\nfixed-K analysis {gamma_analysis:.6g} <= synthesis bound {bound:.6g}")
    assert gamma_analysis <= bound * (1 + 1e-6)
    # Exact check of the analysis storage too (no solver tolerance in the claim).
    g, _ = vertex_gamma(V.D1, V.D2, K, P.value, G)
    assert g == pytest.approx(gamma_analysis, rel=1e-6)  # only the solver's tolerance on t: 1e-9 measured


def test_lmi_level_respects_synthesis_bound(synthesised):
    assert "lmi" in LEVELS
    c = synthesised.certificates["lmi"]
    print(f"\ngamma_lmi {c.gamma} vs synthesis bound {synthesised.synthesis['gamma_bound']}")
    assert c.feasible and c.gamma <= synthesised.synthesis["gamma_bound"] * (1 + 1e-6)
    assert synthesised.synthesis["bound_respected"] is True


def test_lmi_constraints_hold(uav, synthesised):
    syn = synthesised.synthesis
    X, K = np.asarray(syn["X"]), synthesised.K.K
    r = np.minimum(-uav.limits.du_min, uav.limits.du_max)
    # Rate limits on the invariant ellipsoid s^T X^-1 s <= 1 ...
    assert np.all(np.sqrt(np.einsum("jq,qr,jr->j", K, X, K)) <= r)
    # ... which lies in the region.
    assert np.all(np.sqrt(np.diag(X)[2:]) <= np.minimum(-REGIONS["Omega1"].lo, REGIONS["Omega1"].hi))
    assert synthesised.rate_check["holds"] and syn["rate_check_on_ellipsoid"]["holds"]
    np.testing.assert_allclose(synthesised.K.K, np.linalg.solve(X, np.asarray(syn["Y"]).T).T, atol=1e-9)
    assert {k for k, c in LEVELS.items() if c.compared} <= set(synthesised.certificates)


def test_lmi_gain_bound(uav):
    r = tune(uav, REGIONS["Omega2"], method="lmi", limits=None, gain_bound=5.0)
    assert np.linalg.norm(r.K.K, 2) <= 5.0 * (1 + 1e-6)
    assert r.synthesis["rate_limit"] is None
    with pytest.raises(ValueError, match="^limits: the LMI synthesis needs rate limits or a gain_bound"):
        tune(uav, method="lmi", limits=None)


def test_lmi_tighter_rate_limits_cost_gamma(uav, synthesised):
    slow = Limits(du_min=[-np.pi / 12, -0.5], du_max=[np.pi / 12, 0.5])
    r = tune(uav, REGIONS["Omega1"], method="lmi", limits=slow)
    assert r.synthesis["gamma_bound"] > synthesised.synthesis["gamma_bound"]
    assert np.all(np.asarray(r.synthesis["ellipsoid_max_rate"]) <= [np.pi / 12, 0.5])


def test_jacobian_vertices(uav):
    region = REGIONS["Omega1"]
    V = jacobian_vertices(uav, region)
    assert V.D1.shape == (2, 4, 4) and not V.sound
    (entry,) = V.entries
    assert (entry["matrix"], entry["row"], entry["col"]) == ("D1", 1, 1)
    g = uav.params["g"] / uav.params["V"]
    gc = uav.params["gamma_c"]
    # J_e[1, 1] = (g/V) sin(gamma_c - e_gamma) is monotone on the box: its range is at the edges.
    assert entry["lo"] == pytest.approx(g * np.sin(gc - 0.3)) and entry["hi"] == pytest.approx(g * np.sin(gc + 0.3))
    # Every sample lies in the box of the entry ranges.
    D1, D2 = velocity_form(uav, region.grid())
    assert np.all((D1[:, 1, 1] >= entry["lo"]) & (D1[:, 1, 1] <= entry["hi"]))
    wide = region.with_u_box(([-0.3, 0.8], [0.3, 1.2]))
    Vu = jacobian_vertices(uav, wide, u_samples=3)
    assert {(e["matrix"], e["row"], e["col"]) for e in Vu.entries} >= {
        ("D1", 1, 1),
        ("D2", 0, 0),
        ("D2", 1, 0),
        ("D2", 1, 1),
    }


def test_vertex_gamma_closed_form():
    # Scalar loop s' = -a s + w: P = p, gamma^2 = p^2 / (2 a p - 1), minimal at p = 1/a: gamma = 1/a.
    a = 2.0
    D1 = np.array([[[-a]]])
    D2 = np.zeros((1, 1, 1))
    g, per = vertex_gamma(D1, D2, np.zeros((1, 1)), np.array([[1 / a]]), np.eye(1))
    assert g == pytest.approx(1 / a, rel=1e-12)
    g2, _ = vertex_gamma(D1, D2, np.zeros((1, 1)), np.array([[1.0]]), np.eye(1))
    assert g2 == pytest.approx(np.sqrt(1.0 / (2 * a - 1)), rel=1e-12)
    g3, _ = vertex_gamma(D1, D2, np.zeros((1, 1)), np.array([[0.1]]), np.eye(1))  # 2 a p < 1: no gamma
    assert g3 == np.inf


# ------------------------------------------------------------- rate check
def test_rate_limit_check_closed_form():
    plant = linear_plant(np.array([[-1.0]]), np.array([[1.0]]), limits=Limits(du_min=[-2.0], du_max=[3.0]))
    region = mimopi.Box([-0.5], [0.4])
    K = PIGains([[1.0]], [[2.0]])
    out = rate_limit_check(plant, K, region, np.eye(2))
    # P = I: rho = h^2 = 0.4^2; max |K s| on |s| <= 0.4 is 0.4 ||K|| = 0.4 sqrt(5) < r = 2.
    assert out["rho"] == pytest.approx(0.16)
    assert out["max_rate"][0] == pytest.approx(0.4 * np.sqrt(5.0))
    assert out["holds"] and out["rate_limit"] == [2.0]
    big = rate_limit_check(plant, PIGains([[4.0]], [[4.0]]), region, np.eye(2))
    assert not big["holds"]
    assert not rate_limit_check(plant, K, region, np.eye(2), limits=None)["available"]


def test_k_star_rate_limits_on_its_validity_region(uav, searched):
    c = mimopi.certify(uav, K_STAR, REGIONS["Omega1"], level="lyapunov")
    out = rate_limit_check(uav, K_STAR, REGIONS["Omega1"], c.P)
    assert out["available"] and not out["holds"]
    assert searched.rate_check["storage"] in ("lyapunov", "lmi")


# ------------------------------------------------------------------- I/O
def test_json_roundtrip(tmp_path, searched, synthesised):
    for res in (searched, synthesised):
        path = tmp_path / f"{res.method}.json"
        res.to_json(path)
        data = json.loads(path.read_text())
        assert data["K"] == res.K.to_dict() and data["method"] == res.method
        assert PIGains.from_json(path) == res.K
        back = TuneResult.from_json(path)
        assert back.K == res.K and back.gamma == res.gamma
        assert back.certificates.keys() == res.certificates.keys()
        assert back.interrupted == res.interrupted
    assert "evaluated" in searched.to_dict(include_evaluated=True)
    # A result read without "elapsed" (NaN) still writes strict JSON.
    d = searched.to_dict()
    del d["elapsed"]
    assert json.loads(TuneResult.from_dict(d).to_json())["elapsed"] is None


def test_convergence_plot(searched, tmp_path):
    from mimopi.plots import save

    fig = searched.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "candidates certified" and "gamma" in ax.get_ylabel()
    save(fig, tmp_path / "conv.png")
    assert (tmp_path / "conv.png").stat().st_size > 0


def test_search_without_certified_candidate_says_so(uav):
    r = tune(
        uav, structure="diagonal", bounds=np.array([[-0.1, 0.1]] * 4), seed=0, maxiter=3, popsize=5, local_maxfev=50
    )
    assert not r.certificate.feasible and r.gamma is None and np.isnan(r.objective_value)
    assert "no certified candidate" in r.message
    assert r.history[-1]["best_objective"] is None


def test_search_with_process_pool_equals_in_process(uav, searched):
    r = tune(uav, REGIONS["Omega1"], structure="coupled", seed=0, executor="process", max_workers=2, **SMALL)
    assert r.K == searched.K and r.n_evaluations == searched.n_evaluations


def test_lmi_synthesis_uses_sound_vertices_by_default(uav, synthesised):
    from mimopi._tuning import sound_jacobian_vertices

    V = sound_jacobian_vertices(uav, REGIONS["Omega1"])
    assert V.sound and V.D1.shape == (2, 4, 4)
    assert synthesised.synthesis["vertices"] == V.to_dict()  # tune(method="lmi") used these
    (entry,) = V.entries
    k, gc = 9.81 / 25, np.pi / 12
    # the only varying entry, (g/V) sin(gamma_c - e_gamma) on |e_gamma| <= 0.3, enclosed by its sound range
    assert entry["lo"] <= k * np.sin(gc - 0.3) and entry["hi"] >= k * np.sin(gc + 0.3)
    assert entry["hi"] - entry["lo"] <= k * (np.sin(gc + 0.3) - np.sin(gc - 0.3)) * (1 + 1e-9)
    assert synthesised.synthesis["vertices_sound"] is True
    assert synthesised.synthesis["bound_respected"]


# ------------------------------------------------------- method objects
TINY = dict(structure="diagonal", seed=4, progress=False)


@pytest.mark.parametrize(
    "options,method",
    [
        (
            dict(maxiter=2, popsize=3, local_maxfev=20),
            mimopi.DESearch(maxiter=2, popsize=3, local=mimopi.NelderMead(20)),
        ),
        (
            dict(strategy="multistart", n_starts=2, popsize=2, local_maxfev=15),
            mimopi.MultiStart(n_starts=2, popsize=2, local=mimopi.NelderMead(maxfev=15)),
        ),
        (dict(strategy="grid", grid_points=2, local=False), mimopi.GridSearch(grid_points=2, local=None)),
    ],
)
def test_method_object_equals_its_keyword_form(uav, options, method):
    by_options = tune(uav, REGIONS["Omega1"], **options, **TINY)
    by_object = tune(uav, REGIONS["Omega1"], method=method, **TINY)
    assert by_object.K == by_options.K and by_object.n_evaluations == by_options.n_evaluations
    assert [h["best_value"] for h in by_object.history] == [h["best_value"] for h in by_options.history]
    np.testing.assert_array_equal(by_object.evaluated.gamma, by_options.evaluated.gamma)
    assert by_object.method == "search"


def test_lmi_object_equals_string_form(uav, synthesised):
    r = tune(uav, REGIONS["Omega1"], method=mimopi.LMISynthesis())
    assert r.K == synthesised.K and r.synthesis["gamma_bound"] == synthesised.synthesis["gamma_bound"]
    assert r.method == "lmi"


def test_string_method_is_the_default_object():
    from mimopi._tuning import METHODS, STRATEGIES

    assert METHODS == {"search": mimopi.DESearch, "lmi": mimopi.LMISynthesis, "iterated-lmi": mimopi.IteratedLMI}
    assert STRATEGIES["multistart"] is mimopi.MultiStart and STRATEGIES["grid"] is mimopi.GridSearch
    assert repr(mimopi.DESearch()) == (
        "DESearch(maxiter=60, popsize=15, tol=0.0001, bounds=None, local=NelderMead(maxfev=None, restarts=2), "
        "gain_bound=None, span=1000.0, start=None)"
    )


def test_objective_objects_equal_their_names(uav):
    b = certify_many(uav, np.stack([K_STAR.K, K_STAR.perturbed(0.5).K, -K_STAR.K]), REGIONS["Omega1"])
    for name, obj in (("gamma", mimopi.MinGamma()), ("R", mimopi.MaxRobustRate()), ("I", mimopi.MinAttractorIndex())):
        np.testing.assert_array_equal(penalized_objective(b, obj), penalized_objective(b, name))
        assert obj.name == name
    assert penalized_objective(b, "R")[0] == -np.log(b.R[0])
    r = tune(uav, REGIONS["Omega1"], objective=mimopi.MaxRobustRate(), method=mimopi.DESearch(2, 3, local=None), **TINY)
    assert r.objective == "R" and r.objective_value == r.certificate.R


@pytest.mark.parametrize(
    "options,message",
    [
        (dict(n_starts=2), r"^n_starts: not an option of DESearch \(method 'search'\); it is an option of MultiStart$"),
        (dict(strategy="grid", maxiter=3), "^maxiter: not an option of GridSearch"),
        (dict(method="lmi", maxiter=3), "^maxiter: not an option of LMISynthesis"),
        (dict(method="lmi", strategy="grid"), "^strategy: not an option of LMISynthesis"),
        (dict(refine_tol=2.0), "^refine_tol: not an option of DESearch"),
        (
            dict(method=mimopi.DESearch(), maxiter=3),
            "^maxiter: method is a DESearch object; give maxiter= to its constructor",
        ),
        (dict(method=mimopi.DESearch(), strategy="grid"), "^strategy: not an option of DESearch"),
        (dict(method=mimopi.DESearch), "^method: expected 'search', 'lmi', 'iterated-lmi' or a TuningMethod object"),
        (dict(method="lmi", m_method="exact"), "^m_method: not an option of LMISynthesis"),
        (dict(strategy="multistart", local=False), "^local: a multi-start refines each start locally"),
        (dict(local=mimopi.NelderMead(), local_maxfev=30), "^local_maxfev: give the budget to the NelderMead object"),
        (dict(objective=3), "^objective: expected a name or a TuningObjective"),
        (dict(method="lmi", objective="R"), "^objective: method 'lmi' minimises gamma"),
    ],
)
def test_misplaced_options_are_one_line_errors(uav, options, message):
    with pytest.raises(ValueError, match=message) as info:
        tune(uav, REGIONS["Omega1"], progress=False, **options)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "make,message",
    [
        (lambda: mimopi.DESearch(maxiter=0), "^maxiter: must be >= 1"),
        (lambda: mimopi.DESearch(popsize=1.5), "^popsize: expected an integer"),
        (lambda: mimopi.DESearch(tol=-1), "^tol: must be a finite number >= 0"),
        (lambda: mimopi.DESearch(bounds=[[0, 1, 2]]), r"^bounds: expected \(lo, hi\) pairs"),
        (lambda: mimopi.DESearch(bounds=[[1, 0]]), "^bounds: lo >= hi for parameter 0"),
        (lambda: mimopi.DESearch(local="yes"), "^local: expected True or False"),
        (lambda: mimopi.DESearch(local=mimopi.NelderMead), "^local: expected a NelderMead object"),
        (lambda: mimopi.MultiStart(n_starts=0), "^n_starts: must be >= 1"),
        (lambda: mimopi.MultiStart(local=None), "^local: a multi-start refines each start locally"),
        (lambda: mimopi.GridSearch(grid_points=1), "^grid_points: must be >= 2"),
        (lambda: mimopi.GridSearch(grid_points=[3, "a"]), "^grid_points: expected integers"),
        (lambda: mimopi.NelderMead(maxfev=0), "^maxfev: must be >= 1"),
        (lambda: mimopi.LMISynthesis(gain_bound=0), "^gain_bound: must be a finite number > 0"),
        (lambda: mimopi.LMISynthesis(refine="trace"), "^refine: must be one of"),
        (lambda: mimopi.LMISynthesis(refine_tol=np.inf), "^refine_tol:"),
        (lambda: mimopi.LMISynthesis(x_min=-1), "^x_min:"),
        (lambda: mimopi.LMISynthesis(u_samples=1), "^u_samples: must be >= 2"),
        (lambda: mimopi.LMISynthesis(vertices="sampled"), "^vertices: expected a callable"),
        (lambda: mimopi.LMISynthesis(initial_states=[[np.nan, 0, 0, 0]]), "^initial_states:"),
        (lambda: mimopi.LMISynthesis(solver_params=[1]), "^solver_params: expected a dict"),
    ],
)
def test_method_options_are_checked_by_the_constructor(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_level_options_reach_the_certifier(uav):
    """An option no method takes goes to the level: a bad one is the level's error, not scipy's RuntimeError."""
    with pytest.raises(ValueError, match="^m_method: must be one of"):
        tune(uav, REGIONS["Omega1"], m_method="nope", maxiter=1, popsize=1, local=False, **TINY)
    with pytest.raises(TypeError, match="^options: level 'paper' does not take 'foo'"):
        tune(uav, REGIONS["Omega1"], method=mimopi.DESearch(1, 1), foo=1, **TINY)
    a = tune(uav, REGIONS["Omega1"], m_method="exact", method=mimopi.DESearch(2, 3, local=None), **TINY)
    b = tune(uav, REGIONS["Omega1"], method=mimopi.DESearch(2, 3, local=None), **TINY)
    assert not np.array_equal(a.evaluated.gamma, b.evaluated.gamma)  # the search used the level option
