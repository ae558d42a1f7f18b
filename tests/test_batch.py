"""certify_many: the batched kernel equals certify, whatever the chunking or executor."""

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mimopi
from mimopi._batch import BatchCertifier, CertificateBatch, certify_many, chunk_size_for
from mimopi._bounds import PreparedPolytope
from mimopi._indices import attractor_index, robust_rate
from mimopi._levels import LEVELS, LyapunovLevel, register_level
from mimopi.examples import K_STAR, REGIONS, rigid_body_attitude, uav_guidance

FIELDS = ("L", "S", "M", "R", "alpha0", "alpha_sup", "closed_form_gamma")
ROUTES = [("paper", "theorem"), ("paper", "paper-code"), ("lyapunov", "theorem")]


@pytest.fixture(scope="module")
def uav():
    return uav_guidance()


def _num(x):
    return np.nan if x is None else float(x)


def assert_same_as_certify(plant, K, region, level, convention):
    batch = certify_many(plant, K, region, level=level, convention=convention)
    assert len(batch) == K.shape[0]
    for i, k in enumerate(K):
        c = mimopi.certify(plant, k, region, level=level, convention=convention)
        assert batch.feasible[i] == c.feasible, i
        assert batch.gamma[i] == (c.gamma if c.feasible else np.inf), i
        for name in FIELDS:
            # Bit for bit: the batch runs the same kernels on the same matrices.
            np.testing.assert_array_equal(
                getattr(batch, name)[i], _num(getattr(c, name)), err_msg=f"{name} of candidate {i}"
            )
        assert batch.n_points == c.n_points
    return batch


def random_gains(seed, n, scale, base=K_STAR.K):
    rng = np.random.default_rng(seed)
    return base[None] + scale * rng.standard_normal((n,) + base.shape)


def test_sample_has_every_outcome(uav):
    """The candidates of the agreement tests cover certified, uncertified and unstable A_K(0)."""
    K = np.concatenate([random_gains(1, 30, 0.3), random_gains(2, 10, 3.0), -K_STAR.K[None]])
    b = certify_many(uav, K, REGIONS["Omega1"])
    hurwitz = b.alpha0 < 0
    assert b.feasible.any() and (hurwitz & ~b.feasible).any() and (~hurwitz).any()
    assert np.all(np.isinf(b.gamma[~b.feasible]))
    assert np.all(np.isnan(b.L[~hurwitz])) and np.all(np.isnan(b.R[~hurwitz]))


@pytest.mark.parametrize("level,convention", ROUTES)
def test_agrees_with_certify_uav(uav, level, convention):
    K = np.concatenate([random_gains(1, 25, 0.3), random_gains(2, 8, 3.0), -K_STAR.K[None], K_STAR.K[None]])
    b = assert_same_as_certify(uav, K, REGIONS["Omega1"], level, convention)
    assert b.route == "batched"
    # K* itself: the published-convention value is the one certify gives.
    assert b.gamma[-1] == mimopi.certify(uav, K_STAR, REGIONS["Omega1"], level=level, convention=convention).gamma


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    scale=st.floats(0.05, 4.0),
    region=st.sampled_from(list(REGIONS)),
    route=st.sampled_from(ROUTES),
)
def test_agrees_with_certify_random(seed, scale, region, route):
    plant = uav_guidance()
    K = random_gains(seed, 6, scale)
    assert_same_as_certify(plant, K, REGIONS[region], *route)


@pytest.mark.parametrize("level", ["paper", "lyapunov"])
def test_agrees_with_certify_attitude(level):
    """n = 6, m = 3, integral outputs C = [I, 0]; eigenvalues real for some candidates, complex for others."""
    plant = rigid_body_attitude()
    K0 = plant.reference_gains.K
    K = K0[None] * (1 + 0.3 * np.random.default_rng(0).standard_normal((16,) + K0.shape))
    A0 = np.stack([mimopi._closedloop.closed_loop_at_origin(plant, k) for k in K])
    real = np.all(np.linalg.eigvals(A0).imag == 0, axis=-1)
    assert real.any() and not real.all()  # both LAPACK routes are exercised
    b = assert_same_as_certify(plant, K, plant.default_region, level, "theorem")
    assert b.n_distinct < b.n_points


def test_indices_match(uav):
    K = random_gains(3, 20, 0.5)
    b = certify_many(uav, K)
    for i, k in enumerate(K):
        assert b.I[i] == pytest.approx(attractor_index(uav, k), rel=0, abs=0, nan_ok=True)
        assert b.R[i] == pytest.approx(robust_rate(uav, k), rel=0, abs=0, nan_ok=True)


def test_distinct_samples_uav(uav):
    # J_e depends on e_gamma only: 20 distinct rows of the 40 x 20 grid plus the origin.
    b = certify_many(uav, K_STAR, REGIONS["Omega1"])
    assert (b.n_points, b.n_distinct) == (801, 21)
    b = certify_many(uav, K_STAR, REGIONS["Omega1"], convention="paper-code")
    assert (b.n_points, b.n_distinct) == (800, 20)


def test_chunking_invariance(uav):
    K = random_gains(4, 37, 0.8)
    ref = certify_many(uav, K)
    for size in (1, 5, 36, 1000):
        b = certify_many(uav, K, chunk_size=size)
        assert b.chunk_size == size
        for name in ("feasible", "gamma") + FIELDS:
            np.testing.assert_array_equal(getattr(b, name), getattr(ref, name))


def test_memory_budget_sets_chunk(uav):
    assert chunk_size_for(21, 4, memory_budget=1) == 1
    assert chunk_size_for(21, 4, memory_budget=21 * 16 * 8 * 12 * 10) == 10
    # The vertex phase (storage-check blocks of size q + l) sets the chunk when it is the larger.
    assert chunk_size_for(21, 4, memory_budget=21 * 16 * 8 * 12 * 10, n_vertices=2, l=2) == 10
    assert chunk_size_for(21, 4, memory_budget=1024 * 36 * 8 * 12 * 3, n_vertices=1024, l=2) == 3
    b = certify_many(uav, random_gains(5, 9, 0.3), memory_budget=21 * 16 * 8 * 12 * 4)
    assert b.chunk_size == 4


def _same(a, b):
    for name in ("feasible", "gamma", "I") + FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_process_executor_equals_in_process(uav):
    K = random_gains(6, 40, 0.5)
    ref = certify_many(uav, K)
    b = certify_many(uav, K, executor="process", max_workers=2)
    assert b.executor == "process" and b.chunk_size == 20
    _same(ref, b)


def test_thread_executor_equals_in_process(uav):
    K = random_gains(7, 30, 0.5)
    with ThreadPoolExecutor(2) as ex:
        b = certify_many(uav, K, executor=ex, chunk_size=7)
    _same(certify_many(uav, K), b)


def test_dask_local_cluster_equals_in_process(uav):
    distributed = pytest.importorskip("distributed")
    K = random_gains(8, 30, 0.5)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            b = certify_many(uav, K, executor=client)
    assert b.executor == "Client"
    _same(certify_many(uav, K), b)


class _CopyOfLyapunov(LyapunovLevel):
    name = "lyapunov-copy"


class _OwnCertify(LyapunovLevel):
    """Overrides certify but not the kernel: the parent's kernel would compute the parent's condition."""

    name = "lyapunov-own"

    def certify(self, plant, K, region):
        c = super().certify(plant, K, region)
        return replace(c, level=self.name)


@pytest.fixture
def extra_levels():
    register_level("lyapunov-copy", _CopyOfLyapunov)
    register_level("lyapunov-own", _OwnCertify)
    yield
    LEVELS.pop("lyapunov-copy", None)
    LEVELS.pop("lyapunov-own", None)


def test_subclass_that_overrides_certify_loops_over_its_own_certify(uav, extra_levels, monkeypatch):
    K = random_gains(9, 8, 0.5)
    calls = []
    real = _OwnCertify.certify
    monkeypatch.setattr(_OwnCertify, "certify", lambda self, *a: calls.append(1) or real(self, *a))
    loop = certify_many(uav, K, level="lyapunov-own")
    assert loop.route == "loop" and "no batched kernel" in loop.notes[0] and len(calls) == K.shape[0]
    assert loop.chunk_size == 1 and loop.executor == "in-process"
    _same(certify_many(uav, K, level="lyapunov"), loop)
    # A loop is never shipped to an executor (it holds the plant): it runs in process.
    with ThreadPoolExecutor(2) as ex:
        assert certify_many(uav, K, level="lyapunov-own", executor=ex).executor == "in-process"


def test_subclass_that_keeps_certify_keeps_the_batched_kernel(uav, extra_levels):
    K = random_gains(9, 8, 0.5)
    b = certify_many(uav, K, level="lyapunov-copy")
    assert b.route == "batched" and b.level == "lyapunov-copy"
    _same(certify_many(uav, K, level="lyapunov"), b)


def test_register_level_takes_level_classes_only():
    with pytest.raises(TypeError, match="^cls:"):
        register_level("not-a-level", object)
    with pytest.raises(TypeError, match="^name:"):
        register_level("", LyapunovLevel)
    assert "not-a-level" not in LEVELS


def test_level_without_a_kernel_loops_and_reports_its_sample_count(uav):
    b = certify_many(uav, random_gains(9, 2, 0.3), REGIONS["Omega4"].with_samples((5, 5)), level="lmi")
    c = mimopi.certify(uav, K_STAR, REGIONS["Omega4"].with_samples((5, 5)), level="lmi")
    assert b.route == "loop" and b.n_points == b.n_distinct == c.n_points


def test_batch_result(uav):
    K = np.stack([K_STAR.K, -K_STAR.K, K_STAR.perturbed(-1.0).K])
    b = certify_many(uav, [K_STAR, PIGains_neg(), K_STAR.perturbed(-1.0)])
    np.testing.assert_array_equal(b.K, K)
    assert isinstance(b, CertificateBatch) and b.n_feasible == 2
    assert b.best() == 2 and b.gamma[2] < b.gamma[0]
    assert b.gains(2) == K_STAR.perturbed(-1.0)
    sub = b.select(b.feasible)
    assert len(sub) == 2 and sub.feasible.all()
    d = b.to_dict()
    assert d["gamma"][1] is None and d["feasible"] == [True, False, True]
    with pytest.raises(ValueError):
        b.gamma[0] = 1.0  # read-only arrays


def PIGains_neg():
    return mimopi.PIGains(-K_STAR.KP, -K_STAR.KI)


def test_certifier_reuse(uav):
    c = BatchCertifier(uav, REGIONS["Omega2"], level="lyapunov")
    K = random_gains(10, 5, 0.4)
    _same(c(K), certify_many(uav, K, REGIONS["Omega2"], level="lyapunov"))
    assert "lyapunov" in repr(c)


def test_bad_input(uav):
    with pytest.raises(ValueError, match="^gains: expected shape"):
        certify_many(uav, np.zeros((3, 2, 3)))
    with pytest.raises(ValueError, match="^gains: candidate 1 contains NaN"):
        certify_many(uav, np.stack([K_STAR.K, np.full((2, 4), np.nan)]))
    with pytest.raises(TypeError, match="^executor:"):
        certify_many(uav, K_STAR, executor=3)
    with pytest.raises(ValueError, match="^executor:"):
        certify_many(uav, K_STAR, executor="threads")
    with pytest.raises(ValueError, match="^chunk_size:"):
        certify_many(uav, K_STAR, chunk_size=0)
    with pytest.raises(ValueError, match="^level:"):
        certify_many(uav, K_STAR, level="nope")
    with pytest.raises(TypeError, match="^plant:"):
        certify_many("uav", K_STAR)


@pytest.mark.parametrize("level", ["paper", "lyapunov"])
def test_region_with_input_box_is_batched(uav, level):
    """J_u over an input box: the bounding grid's samples and the polytope's vertices cover (e, u), batched too."""
    region = REGIONS["Omega3"].with_u_box(([-0.2, 0.9], [0.2, 1.1]))
    K = np.concatenate([random_gains(11, 6, 0.3), random_gains(12, 3, 3.0), -K_STAR.K[None]])
    b = assert_same_as_certify(uav, K, region, level, "theorem")
    assert b.route == "batched"
    assert b.n_points > np.prod(region.samples) + 1  # the (e, u) grid, not only the e grid
    if level == "lyapunov":
        assert b.feasible.any() and not b.feasible.all()


def test_paper_code_with_input_box_is_refused_as_certify_refuses_it(uav):
    region = REGIONS["Omega3"].with_u_box(([-0.2, 0.9], [0.2, 1.1]))
    with pytest.raises(ValueError, match="^region: convention 'paper-code'"):
        certify_many(uav, K_STAR, region, convention="paper-code")


@pytest.mark.parametrize("level", ["paper", "lyapunov"])
@pytest.mark.parametrize(
    "options",
    [
        {"partition": 3},  # several cells, each with its own vertices
        {"bounds": "grid"},  # the samples are the vertices (the paper's sampled sup)
        {"bounds": "sampled"},  # monotone / curvature bounds instead of intervals
        {"bounds": "interval", "max_vertices": 1},  # every varying entry bounded in norm, none a vertex
    ],
)
def test_agrees_with_certify_bound_options(uav, level, options):
    K = np.concatenate([random_gains(13, 8, 0.3), random_gains(14, 3, 3.0)])
    b = certify_many(uav, K, REGIONS["Omega2"], level=level, **options)
    assert b.route == "batched"
    for i, k in enumerate(K):
        c = mimopi.certify(uav, k, REGIONS["Omega2"], level=level, **options)
        assert b.feasible[i] == c.feasible and b.gamma[i] == (c.gamma if c.feasible else np.inf), i
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(b, name)[i], _num(getattr(c, name)), err_msg=f"{name} of {i}")
    assert b.feasible.any()


@pytest.mark.parametrize("level", ["paper", "lyapunov"])
def test_vertex_cap_groups_candidates(uav, level):
    """With a cap, which entries are vertices depends on K (row norms in the impact): mixed groups in one chunk."""
    from mimopi._levels import make_level

    region = REGIONS["Omega3"].with_u_box(([-0.2, 0.9], [0.2, 1.1]))
    K = np.concatenate([random_gains(15, 10, 0.3), random_gains(16, 10, 2.0)])
    kernel = make_level(level, max_vertices=4).batch_kernel(uav, region)
    assert len(kernel.polytope.groups(K)) > 1
    assert_same_as_certify_options(uav, K, region, level, max_vertices=4)


def assert_same_as_certify_options(plant, K, region, level, **options):
    b = certify_many(plant, K, region, level=level, **options)
    for i, k in enumerate(K):
        c = mimopi.certify(plant, k, region, level=level, **options)
        assert b.feasible[i] == c.feasible and b.gamma[i] == (c.gamma if c.feasible else np.inf), i
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(b, name)[i], _num(getattr(c, name)), err_msg=f"{name} of {i}")
    return b


def test_precomputed_bounds_and_failed_bounds(uav):
    """A JacobianBounds passed in is used as is; bounds whose sampled check failed certify nothing, as in certify."""
    from dataclasses import replace

    from mimopi._bounds import jacobian_bounds

    region = REGIONS["Omega2"]
    jb = jacobian_bounds(uav, region, method="sampled")
    K = random_gains(17, 6, 0.3)
    good = assert_same_as_certify_options(uav, K, region, "lyapunov", bounds=jb)
    assert good.feasible.any()
    bad = replace(jb, failed=("J_e[1,1]",))
    for level in ("paper", "lyapunov"):
        b = assert_same_as_certify_options(uav, K, region, level, bounds=bad)
        assert not b.feasible.any() and np.isfinite(b.L).all()


def test_constant_jacobians_give_s_from_the_vertices():
    """No entry varies (a linear plant): S = ||V - A_K(0)|| M^2 exactly, no residual, as PaperLevel does."""
    from mimopi.examples import linear_plant, lqr_gains

    plant = linear_plant(np.array([[0.0, 1.0], [-2.0, -0.5]]), np.eye(2))
    region = mimopi.Box([-1.0, -1.0], [1.0, 1.0], samples=(5, 5))
    base = lqr_gains(plant).K
    K = base[None] * (1 + 0.2 * np.random.default_rng(0).standard_normal((8,) + base.shape))
    for level in ("paper", "lyapunov"):
        b = assert_same_as_certify_options(plant, K, region, level)
        assert b.feasible.any()
    np.testing.assert_array_equal(certify_many(plant, K, region).S[b.feasible], 0.0)


def test_progress_goes_to_stderr(uav, capsys):
    certify_many(uav, random_gains(12, 5, 0.3), progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "certify_many" in err


def test_builtin_progress_bar():
    import io

    from mimopi._progress import _SimpleBar, progress_bar

    stream = io.StringIO()
    bar = _SimpleBar(4, "work", stream=stream, min_interval=0.0)
    bar.update(2)
    bar.set_postfix_str("best 1.5")
    bar.close()
    text = stream.getvalue()
    assert "\rwork: 2/4 ( 50%)" in text and "best 1.5" in text and text.endswith("\n")
    assert type(progress_bar(3, "x", enable=False)).__name__ == "_NullBar"


# --------------------------------------- new parts plug in: no level or batch code changes
@dataclass(frozen=True)
class _Inflated(mimopi.PolytopeMethod):
    """The box polytope with residuals ten times larger: a second (looser, still sound) kind in one class."""

    def prepare(self, bounds, plant=None):
        return _InflatedPrepared(mimopi.BoxPolytope().prepare(bounds))


@dataclass(frozen=True, eq=False)
class _InflatedPrepared(PreparedPolytope):
    inner: object

    @property
    def n_vertices(self):
        return self.inner.n_vertices

    def groups(self, K):
        return [
            replace(g, residual=10 * g.residual, residual_matrix=10 * g.residual_matrix) for g in self.inner.groups(K)
        ]

    def polytope(self, K):
        p = self.inner.polytope(K)
        return replace(p, residual=10 * p.residual, residual_matrix=10 * p.residual_matrix)


@dataclass(frozen=True)
class _Widened(mimopi.BoundMethod):
    name = "widened"

    def bound(self, grid, options, need):
        r = mimopi.AutoBounds().bound(grid, options, need)
        return replace(r, cell_lo=r.cell_lo - 1e-3, cell_hi=r.cell_hi + 1e-3)


@pytest.mark.parametrize(
    "level,region",
    [("paper", REGIONS["Omega2"]), ("lyapunov", REGIONS["Omega2"].with_u_box(([-0.1, 0.95], [0.1, 1.05])))],
)
def test_a_new_polytope_or_range_method_is_batched_and_equals_certify(uav, level, region):
    K = random_gains(18, 6, 0.3)
    default = certify_many(uav, K, region, level=level)
    # The widened ranges keep the box polytope: with every entry varying, the default would take the
    # parameters, whose ranges come from the plant's code and not from the widened ranges.
    for options in ({"polytope": _Inflated()}, {"bounds": _Widened(), "polytope": mimopi.BoxPolytope()}):
        b = assert_same_as_certify_options(uav, K, region, level, **options)
        assert b.route == "batched" and b.feasible.any()
        # Looser parts, larger gammas: the new part is the one in use.
        assert np.all(b.gamma[b.feasible] >= default.gamma[b.feasible])
        assert np.any(b.gamma[b.feasible] > default.gamma[b.feasible])
        with ThreadPoolExecutor(2) as ex:
            _same(b, certify_many(uav, K, region, level=level, executor=ex, chunk_size=2, **options))
