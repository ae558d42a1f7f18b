"""tune solved to its optimum: the wide default box and its ray test, gain bounds, iterated LMI, headlines, budgets."""

import io
import json

import numpy as np
import pytest
from _cli import run

import mimopi
from mimopi import _progress
from mimopi._batch import BatchCertifier
from mimopi._tuning import SearchSpace, default_bounds, make_objective, make_structure, ray_test, tune
from mimopi._tuning._search import Tracker
from mimopi.examples import K_STAR, REGIONS, uav_guidance

OMEGA1 = REGIONS["Omega1"]
#: Gains a default search (coupled, seed 0) returned far out in its wide box: gamma_paper there keeps falling as
#: c K grows (about 0.0069 / c), so the paper's problem has no minimiser without a bound on the gains.
FAR_OUT = np.array([[1684.2622, 1000.5906, 1292.8487, 779.236], [-1000.5906, 1597.6886, -779.236, 1257.477]])


@pytest.fixture(scope="module")
def uav():
    return uav_guidance()


def _tracker(uav, structure="coupled"):
    s = make_structure(structure, uav)
    box, theta0 = default_bounds(uav, s)
    space = SearchSpace.around(s, theta0, box[:, 1] - theta0)
    certifier = BatchCertifier(uav, OMEGA1, "paper", "theorem")
    return Tracker(certifier, space, make_objective("gamma"), _progress.progress_bar(enable=False), None, 0.0)


# ---------------------------------------------------------------- the box
def test_default_box_is_wide_and_log_scaled(uav):
    s = make_structure("coupled", uav)
    space, x0 = mimopi.DESearch().space(uav, s)
    core, theta0 = default_bounds(uav, s)
    scale = core[:, 1] - theta0
    edges = space.bounds_as_gains()
    np.testing.assert_allclose(edges[:, 1] - theta0, 1000 * scale, rtol=1e-12)  # span 1000 either side
    np.testing.assert_allclose(edges[:, 0] - theta0, -1000 * scale, rtol=1e-12)
    np.testing.assert_allclose(space.theta(x0)[0], theta0, atol=1e-12)  # K* is the start
    # Half of a sample lies in the core theta0 +- scale, the rest across the whole box.
    theta = space.theta(space.sample(200, np.random.default_rng(0)))
    near = np.all(np.abs(theta - theta0) <= scale * (1 + 1e-12), axis=1)
    assert near[:100].all() and near[100:].mean() < 0.1


def test_ray_test_detects_a_missing_minimiser(uav):
    tracker = _tracker(uav)
    s = tracker.structure
    theta = s.from_K(FAR_OUT)
    g1 = tracker(tracker.space.coords(theta)[None])[0]
    ray = ray_test(tracker, tracker.best_theta)
    assert ray["improving"] and ray["factors"][:3] == [1.0, 2.0, 4.0]
    obj = np.array(ray["objective"])
    assert obj[0] == pytest.approx(np.exp(g1))
    # gamma_paper ~ 1/c along the ray (the far-out K rejects the disturbance ever better).
    np.testing.assert_allclose(obj * np.array(ray["factors"]), obj[0], rtol=0.15)
    # Along K*'s ray gamma grows at 2 K* (15.7 > 10.6): a minimiser may exist, so the test says nothing.
    tracker = _tracker(uav)
    tracker(tracker.space.coords(s.from_K(K_STAR.K))[None])
    assert not ray_test(tracker, tracker.best_theta)["improving"]


def test_parameter_on_a_face_of_a_user_box_is_named(uav):
    s = make_structure("diagonal", uav)
    theta0 = s.from_K(K_STAR.K)
    box = np.stack([theta0 * 0.9, theta0 * 1.1], axis=1)  # gamma falls with the gains: the upper faces
    r = tune(
        uav, OMEGA1, mimopi.DESearch(maxiter=4, popsize=4, bounds=box), structure="diagonal", seed=0, progress=False
    )
    assert r.on_bound and all("upper bound" in name for name in r.on_bound)
    assert any(n.startswith("on the search box: ") for n in r.notes)
    assert r.ray_test is None  # a user's box: the user chose it
    assert r.gamma < mimopi.certify(uav, K_STAR, OMEGA1).gamma


def test_gain_bound_answer_does_not_depend_on_box_or_seed(uav):
    """Under ||K||_2 <= 8 the optimum lies on the bound, inside every box: two boxes, two seeds, one answer."""
    results = [
        tune(
            uav,
            OMEGA1,
            mimopi.DESearch(maxiter=10, popsize=6, gain_bound=8.0, bounds=box, local=mimopi.NelderMead(maxfev=300)),
            structure="diagonal",
            seed=seed,
            progress=False,
        )
        for seed, box in ((0, None), (1, (-20.0, 20.0)))
    ]
    g = [r.gamma for r in results]
    assert g[1] == pytest.approx(g[0], rel=5e-3)
    for r in results:
        assert not r.on_bound and r.ray_test is None
        assert np.linalg.norm(r.K.K, 2) == pytest.approx(8.0, rel=1e-6)  # active: repaired onto the bound
        assert any("gain bound ||K||_2 <= 8 is active" in n for n in r.notes)
        assert mimopi.certify(uav, r.K, OMEGA1).gamma == r.gamma
    # Below the unconstrained-box answer of the same budget only by leaving the gain bound: never above it.
    star = mimopi.certify(uav, K_STAR, OMEGA1)
    assert max(g) < star.gamma / 3


def test_gain_bound_repair_keeps_fixed_entries():
    plant = uav_guidance()
    s = make_structure("coupled", plant)
    space = SearchSpace.for_gain_bound(s, 3.0)
    theta = space.theta(10 * np.ones((4, s.n_params)) * np.arange(1, 5)[:, None])
    np.testing.assert_allclose(np.linalg.norm(s.to_K(theta), 2, axis=(1, 2)), 3.0, rtol=1e-12)
    inside = space.theta(0.01 * np.ones((1, s.n_params)))
    np.testing.assert_array_equal(inside, 0.01 * np.ones((1, s.n_params)))  # inside the bound: unchanged


def test_search_at_a_tight_level_is_never_worse_than_its_start(uav):
    """Started from the paper level's optimum, a lyapunov search returns gains at least as good there."""
    paper = tune(
        uav, OMEGA1, mimopi.DESearch(maxiter=3, popsize=4, gain_bound=8.0), structure="diagonal", seed=0, progress=False
    )
    at_lyapunov = mimopi.certify(uav, paper.K, OMEGA1, level="lyapunov")
    for method in (mimopi.DESearch, mimopi.GridSearch):  # the start is certified in the code they share
        options = {"grid_points": 2} if method is mimopi.GridSearch else {"popsize": 2}
        options.update(maxiter=2) if method is mimopi.DESearch else None
        local = mimopi.NelderMead(maxfev=20)
        r = tune(
            uav,
            OMEGA1,
            method(gain_bound=8.0, start=paper.K, local=local, **options),
            level="lyapunov",
            structure="diagonal",
            seed=1,
            progress=False,
        )
        assert r.level == "lyapunov" and r.gamma <= at_lyapunov.gamma * (1 + 1e-12)
    with pytest.raises(ValueError, match="^start: the gains do not have structure 'diagonal'"):
        tune(uav, OMEGA1, mimopi.DESearch(start=K_STAR), structure="diagonal", progress=False)
    with pytest.raises(TypeError, match="^start: a search starts from gains"):
        mimopi.DESearch(start=mimopi.DESearch())


# ------------------------------------------------------------ iterated LMI
@pytest.fixture(scope="module")
def refined(uav):
    return tune(uav, OMEGA1, mimopi.IteratedLMI(start=K_STAR, gain_bound=8.0), progress=False)


def test_iterated_lmi_lowers_the_lmi_bound_and_certifies_it(uav, refined):
    ref = refined.refinement
    assert refined.level == "lmi" and refined.method == "iterated-lmi"
    assert ref["start_gamma"] == pytest.approx(mimopi.certify(uav, K_STAR, OMEGA1, level="lmi").gamma, rel=1e-9)
    steps = [h["best_objective"] for h in ref["history"]]
    assert len(steps) == ref["steps"] >= 2 and ref["stopped"].startswith("converged")
    assert all(b < a for a, b in zip([ref["start_gamma"], *steps], steps))  # every step is better
    # The final gains certified afresh by the lmi level (its own storage SDP for this K): at most the last step's
    # verified bound, which used the refinement's own P.
    again = mimopi.certify(uav, refined.K, OMEGA1, level="lmi")
    assert again.feasible and again.gamma == pytest.approx(refined.gamma, rel=1e-6)
    assert again.gamma <= steps[-1] * (1 + 1e-6)
    assert refined.gamma < 0.3 * ref["start_gamma"]
    assert np.linalg.norm(refined.K.K, 2) <= 8.0 * (1 + 1e-6)
    assert any("gain bound ||K||_2 <= 8 is active" in n for n in refined.notes)
    assert refined.rate_check["storage"] == "lmi"


def test_iterated_lmi_from_two_starts_meets_one_optimum(uav, refined):
    """From K* and from the LMI synthesis (gamma 2.33 and 1.44 at the start) the refinement ends at one value."""
    other = tune(
        uav,
        OMEGA1,
        mimopi.IteratedLMI(start=mimopi.LMISynthesis(gain_bound=8.0), gain_bound=8.0),
        limits=None,
        progress=False,
    )
    assert other.refinement["start_method"] == "lmi" and other.refinement["start_gamma"] > 1.3
    assert other.gamma == pytest.approx(refined.gamma, rel=5e-3)


def test_iterated_lmi_is_never_worse_than_its_start(uav, refined):
    # Started from its own answer it cannot improve: no step, the same gains and bound.
    again = tune(uav, OMEGA1, mimopi.IteratedLMI(start=refined.K, gain_bound=8.0), progress=False)
    assert again.gamma <= refined.gamma * (1 + 1e-9)
    # A start the lmi level does not certify is returned as it is, with the reason.
    bad = tune(uav, OMEGA1, mimopi.IteratedLMI(start=-K_STAR.K), progress=False)
    assert bad.K == PIGains_of(-K_STAR.K) and not bad.certificate.feasible
    assert bad.refinement["steps"] == 0 and "not certified" in bad.refinement["stopped"]
    assert "refinement          none (the start is not certified at level lmi)" in bad.summary()
    assert bad.message == "no refinement: the start is not certified at level lmi"


def PIGains_of(K):
    return mimopi.PIGains.from_stacked(np.asarray(K), 2)


def test_iterated_lmi_keeps_the_structure(uav):
    r = tune(
        uav, OMEGA1, mimopi.IteratedLMI(start=K_STAR, gain_bound=8.0, max_steps=3), structure="coupled", progress=False
    )
    assert make_structure("coupled", uav).contains(r.K, tol=1e-9)
    assert r.gamma < mimopi.certify(uav, K_STAR, OMEGA1, level="lmi").gamma
    assert r.refinement["steps"] <= 3
    with pytest.raises(ValueError, match="^start: its gains do not have structure 'diagonal'"):
        tune(uav, OMEGA1, mimopi.IteratedLMI(start=K_STAR), structure="diagonal", progress=False)
    with pytest.raises(ValueError, match="^objective: method 'iterated-lmi' minimises gamma"):
        tune(uav, OMEGA1, mimopi.IteratedLMI(start=K_STAR), objective="R", progress=False)


# ---------------------------------------------------- headlines and budgets
def test_every_method_headlines_the_level_it_optimises(uav):
    r = tune(uav, OMEGA1, method="lmi")
    assert r.level == "lmi" and r.certificate is r.certificates["lmi"] and r.certificate.feasible
    d = r.to_dict()
    assert d["certified"] and d["gamma"] == r.certificates["lmi"].gamma
    assert all(c.get("closed_form_gamma") is None or c["closed_form_gamma"] > 0 for c in d["certificates"].values())
    asked = tune(uav, OMEGA1, method="lmi", level="lyapunov")
    assert asked.level == "lyapunov" and any("optimises the lmi level's bound" in n for n in asked.notes)


def test_cli_tune_lmi_headline_and_json_agree(capsys):
    code, out, err = run(capsys, "tune", "--method", "lmi", "--json", "--no-progress")
    assert code == 0, err
    d = json.loads(out)
    assert d["level"] == "lmi" and d["certified"] and d["gamma"] == pytest.approx(3.71318, rel=1e-5)
    assert d["certificates"]["paper"]["closed_form_gamma"] is None  # negative there: no gamma of anything
    code, out, err = run(capsys, "tune", "--method", "lmi", "--no-progress")
    assert code == 0, err
    head = dict(line.split(None, 1) for line in out.splitlines()[:5])  # plant, scope, method, level, gamma
    assert head["level"].startswith("lmi") and head["gamma"].startswith("3.713")


def test_max_seconds_returns_the_best_so_far(uav):
    r = tune(uav, OMEGA1, structure="coupled", seed=0, max_seconds=0.5, progress=False)
    assert r.interrupted and "time budget max_seconds=0.5 s spent" in r.message
    assert r.certificate.feasible  # K* is in the first population
    with pytest.raises(ValueError, match="^max_seconds: must be"):
        tune(uav, OMEGA1, max_seconds=0)


def test_progress_in_a_pipe_is_a_line_every_interval(monkeypatch):
    monkeypatch.setattr(_progress, "_auto_enabled", lambda: False)
    bar = _progress.progress_bar(10, "tune (de)", None, piped_interval=0.0)
    stream = io.StringIO()
    bar.stream = stream
    bar.update(3)
    bar.set_postfix_str("global best gamma 3.1")
    bar.close()
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("tune (de): 3/10 ") and lines[-1].endswith("best gamma 3.1")
    assert "\r" not in stream.getvalue()
    assert type(_progress.progress_bar(10, "x", False, piped_interval=5.0)).__name__ == "_NullBar"


def test_cli_iterated_lmi_from_the_synthesis(capsys, refined):
    argv = ["tune", "--method", "iterated-lmi", "--start", "lmi", "--gain-bound", "8", "--no-limits", "--json"]
    code, out, err = run(capsys, *argv, "--no-progress")
    assert code == 0, err
    d = json.loads(out)
    assert d["method"] == "iterated-lmi" and d["level"] == "lmi" and d["certified"]
    assert d["refinement"]["start_method"] == "lmi" and d["refinement"]["steps"] >= 2
    assert d["gamma"] == pytest.approx(refined.gamma, rel=5e-3)  # the optimum reached from K* too
