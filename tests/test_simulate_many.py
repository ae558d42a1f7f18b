"""simulate_many against the per-run simulate: the same loop model, so every run agrees to the integration
tolerance (fixed-step RK4: to rounding), whatever varies per run (initial error, gains, disturbance), with the
actuator limits and anti-windup active; chunks and a process pool change nothing."""

import numpy as np
import pytest

import mimopi as mp
from mimopi.disturbances import ChirpSumBatch
from mimopi.examples import K0, K_STAR, uav_guidance
from mimopi.exceptions import InputError

UAV = uav_guidance()
TIGHT = {"rtol": 1e-9, "atol": 1e-12}


def _e0s(N, seed=3):
    return np.random.default_rng(seed).uniform(-1, 1, (N, 2)) * [np.pi / 3, np.pi / 6]


def _chirps(N, seed=5):
    rng = np.random.default_rng(seed)
    batch = ChirpSumBatch.zeros(N, 2, 2)
    batch.amplitude[:] = rng.uniform(-0.3, 0.3, batch.amplitude.shape)
    batch.frequency[:] = rng.uniform(0.1, 2.0, batch.frequency.shape)
    batch.sweep[:] = rng.uniform(0.0, 0.2, batch.sweep.shape)
    batch.phase[:] = rng.uniform(0, 2 * np.pi, batch.phase.shape)
    return batch


def _agree(many, one, tol):
    assert many.metadata["status"] == one.metadata["status"]
    assert many.t.shape == one.t.shape and np.array_equal(many.t, one.t)
    for name in ("e", "u", "u_cmd", "u_int", "omega"):
        a, b = getattr(many, name), getattr(one, name)
        assert np.abs(a - b).max() <= tol * max(1.0, np.abs(b).max()), name
    assert np.array_equal(many.saturated, one.saturated) or tol > 1e-10


@pytest.fixture(scope="module")
def embedded():
    """Five runs of the UAV at K* from the paper's range of initial attitudes, with chirp disturbances and the
    plant's actuator limits (saturation and rate limits are active in most of them)."""
    e0s, chirps = _e0s(4), _chirps(4)
    runs = mp.simulate_many(UAV, K_STAR, e0s, t_end=5.0, disturbances=chirps, dt=0.05, **TIGHT)
    return e0s, chirps, runs


def test_embedded_pair_agrees_with_simulate_per_run(embedded):
    e0s, chirps, runs = embedded
    assert len(runs) == 4 and runs.completed.all() and runs.e.shape == (4, 101, 2)
    active = 0
    for i in range(4):
        one = mp.simulate(UAV, K_STAR, e0s[i], t_end=5.0, disturbance=chirps.chirp_sum(i), dt=0.05, **TIGHT)
        _agree(runs[i], one, 1e-6)
        active += bool(one.limit_active)
    assert active >= 2  # the comparison covers the actuator model, not only the smooth loop


def test_batched_fields_are_the_runs_fields(embedded):
    _, _, runs = embedded
    for i in (0, 3):
        assert np.array_equal(runs.e[i], runs[i].e)
        assert np.array_equal(runs.u_int[i], runs[i].u_int)


@pytest.mark.parametrize("method", ["RK23", "DOP853"])
def test_other_pairs_agree_at_their_tolerance(method):
    e0s = _e0s(2, seed=8)
    kw = dict(t_end=2.0, method=method, dt=0.05, rtol=1e-8, atol=1e-11)
    runs = mp.simulate_many(UAV, K_STAR, e0s, **kw)
    for i in range(2):
        one = mp.simulate(UAV, K_STAR, e0s[i], **kw)
        _agree(runs[i], one, 1e-5)


def test_fixed_step_rk4_agrees_to_rounding():
    e0s = _e0s(3, seed=9)
    runs = mp.simulate_many(UAV, K_STAR, e0s, t_end=2.0, method="RK4", dt=0.01)
    for i in range(3):
        one = mp.simulate(UAV, K_STAR, e0s[i], t_end=2.0, method="RK4", dt=0.01)
        _agree(runs[i], one, 1e-12)


def test_per_run_gains_and_back_calculation():
    """Different gains per run, magnitude saturation only and back-calculation anti-windup (its tracking time
    follows each run's gains)."""
    e0s = _e0s(2, seed=11)
    gains = np.stack([K_STAR.K, K0.K])
    tight_box = mp.Limits(u_min=[-0.3, 0.7], u_max=[0.3, 1.3])  # phi and n_z ranges the runs' commands exceed
    kw = dict(t_end=4.0, limits=tight_box, anti_windup="back-calculation", dt=0.05, **TIGHT)
    runs = mp.simulate_many(UAV, gains, e0s, **kw)
    for i, K in enumerate((K_STAR, K0)):
        one = mp.simulate(UAV, K, e0s[i], **kw)
        assert one.saturated.any()
        _agree(runs[i], one, 1e-6)


def test_chunks_and_process_pool_change_nothing(embedded):
    e0s, chirps, runs = embedded
    kw = dict(t_end=5.0, disturbances=chirps, dt=0.05, **TIGHT)
    chunked = mp.simulate_many(UAV, K_STAR, e0s, chunk_size=2, **kw)
    pooled = mp.simulate_many(UAV, K_STAR, e0s, executor="process", max_workers=2, **kw)
    for other in (chunked, pooled):
        assert np.abs(other.e - runs.e).max() <= 1e-9 and other.status == runs.status
    sums = mp.simulate_many(UAV, K_STAR, e0s, chunk_size=2, reduce=lambda b: b.e[:, -1].sum(), **kw)
    assert len(sums) == 2 and np.isclose(sum(sums), runs.e[:, -1].sum(), rtol=1e-9, atol=1e-12)


def test_stop_outside_stops_only_the_runs_that_leave():
    box = mp.Box([-0.3, -0.3], [0.3, 0.3])
    e0s = np.array([[0.05, 0.02], [0.28, 0.0]])
    runs = mp.simulate_many(UAV, K_STAR, e0s, t_end=5.0, limits=None, stop_outside=box, dt=0.05)
    status = list(runs.status)
    one = mp.simulate(UAV, K_STAR, e0s[1], t_end=5.0, limits=None, dt=0.05)
    left = np.abs(one.e).max(axis=1) >= 0.3
    assert status[0] == "completed"
    assert status[1].startswith("stopped") == bool(left.any())


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"e0s": np.zeros((3, 3))}, "e0s"),
        ({"e0s": np.zeros((2, 2)), "K": np.zeros((3, 2, 4))}, "K"),
        ({"e0s": np.zeros((2, 2)), "method": "Radau"}, "method"),
        ({"e0s": np.zeros((2, 2)), "chunk_size": 0}, "chunk_size"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, name):
    kw = {"K": K_STAR, "t_end": 1.0, **kwargs}
    with pytest.raises(InputError, match=name):
        mp.simulate_many(UAV, **kw)


def test_batches_that_would_not_fit_in_memory_are_refused_before_they_start():
    # One run of 4e8 output samples (the simulate case of the reliability issue), and 20 000 runs kept whole.
    with pytest.raises(InputError, match=r"^dt: .* GiB"):
        mp.simulate_many(UAV, K_STAR, np.zeros((2, 2)), t_end=40.0, dt=1e-7)
    with pytest.raises(InputError, match=r"^e0s: 20000 runs .* pass reduce="):
        mp.simulate_many(UAV, K_STAR, np.zeros((20000, 2)), t_end=100.0, dt=0.01)


def test_stiff_plant_ends_each_run_early_and_names_an_implicit_method():
    # The plant of simulate's stiffness test: RK45's step collapses to ~3e-8 s on the -1e8 mode. Each run is ended
    # by the watch (status failed, the batch returns) long before the 2 million evaluations its pace projects.
    p = mp.examples.linear_plant([[-1e8, 0.0], [0.0, -1.0]], np.eye(2))
    K = mp.PIGains(-np.eye(2), -np.eye(2))
    runs = mp.simulate_many(p, K, [[0.1, 0.1], [-0.05, 0.2]], 0.01, disturbances=None, limits=None)
    assert not runs.completed.any()
    for status in runs.status:
        assert status.startswith("failed: RK45 is taking steps of about ")
        assert (
            "the plant looks stiff for an explicit method; use simulate with an implicit one (method='Radau'" in status
        )
        evaluations = int(status.split("(")[1].split(" evaluations")[0])
        assert 1000 <= evaluations < 2000


def test_bracketed_roots_equal_brentq_and_return_the_fallen_end():
    # Chandrupatla's vectorised root finder (event location of the batched integrators) against scipy's
    # brentq run one function at a time, on steep and shallow switching-like functions.
    import scipy.optimize

    from mimopi._simulation._batch_integrator import bracketed_roots

    rng = np.random.default_rng(0)
    k = 200
    c, s = rng.uniform(0.1, 0.9, k), rng.uniform(0.5, 30.0, k)
    idx = np.arange(k)

    def g(x, i):
        return np.tanh(s[i] * (c[i] - x)) + 0.1 * np.sin(7.0 * x) * (c[i] - x) ** 2

    a, b = np.zeros(k), np.ones(k)
    roots = bracketed_roots(g, a, b, g(a, idx), g(b, idx))
    ref = [scipy.optimize.brentq(lambda x, j=j: g(np.array([x]), np.array([j]))[0], 0.0, 1.0, xtol=1e-15) for j in idx]
    np.testing.assert_allclose(roots, ref, rtol=0, atol=4e-15)
    assert np.all(g(roots, idx) <= 0.0)  # the end where the value has fallen
    # a root at an end is that end; a linear function is solved exactly
    fa, fb = np.array([0.0, 1.0, 0.5]), np.array([-1.0, 0.0, -0.5])
    out = bracketed_roots(lambda x, i: 0.5 - x, np.zeros(3), np.ones(3), fa, fb)
    np.testing.assert_array_equal(out[:2], [0.0, 1.0])
    assert out[2] == pytest.approx(0.5, abs=1e-15)
