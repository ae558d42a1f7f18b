"""simulate_many(): N runs of the loop in one vectorised integration, in chunks, in process or on an executor."""

from __future__ import annotations

from .._executor import check_executor, map_chunks, n_workers
from .._validation import as_positive_int
from ..exceptions import InputError
from ._batch_loop import LoopProblem
from ._batch_setup import resolve_many
from ._loop import StateLayout
from ._options import PRESET
from ._setup import MAX_OUTPUT_BYTES
from ._trajectory_batch import TrajectoryBatch

#: Default bound (bytes) on one chunk's stored states.
DEFAULT_MEMORY_BUDGET = 256 * 2**20


def simulate_many(
    plant,
    K=None,
    e0s=None,
    t_end=None,
    disturbances="plant",
    limits=PRESET,
    method=None,
    preset=None,
    *,
    anti_windup=PRESET,
    tracking_time=None,
    u_int0=PRESET,
    u0=None,
    dt=0.01,
    t_eval=None,
    rtol=None,
    atol=None,
    step=None,
    max_step=None,
    max_events=20000,
    e_bound=None,
    stop_outside=None,
    reduce=None,
    executor=None,
    max_workers=None,
    chunk_size=None,
    memory_budget=DEFAULT_MEMORY_BUDGET,
    progress=False,
    label=None,
):
    """Simulate N runs of the MIMO-PI loop together: :func:`simulate` for many initial states, signals or gains.

    The runs share the loop model of :func:`simulate` (the plant under the PI law, magnitude saturation,
    the exact rate limiter, anti-windup) and are integrated in one vectorised pass: every run keeps its own
    step size, accepts or rejects its own steps, stops at its own breakpoints and has its actuator
    switches located on its own dense output, so each run agrees with :func:`simulate` to the integration
    tolerance (docs/simulation.md). Runs that finish drop out of the batch. The runs are split into chunks
    (bounded memory), run in process or on ``executor``.

    Parameters
    ----------
    plant : Plant
    K : PIGains, array (m, n + p), array (N, m, n + p) or sequence of PIGains, optional
        One gain for every run (default the plant's ``reference_gains``) or one per run.
    e0s : array_like (N, n), optional
        The initial errors, one row per run; default one run from the plant's ``default_initial_error``.
    t_end : float, optional
        Horizon (s); required unless a preset gives it.
    disturbances : Disturbance, "plant", None, ChirpSumBatch or sequence of Disturbance
        One disturbance for every run (as in :func:`simulate`), or one per run: a
        :class:`~mimopi.disturbances.ChirpSumBatch` of N signals (evaluated together) or N disturbances.
    limits : "plant", "magnitude", Limits or None
        As in :func:`simulate`.
    method : BatchIntegrator or str, optional
        A batched integrator (:class:`BatchRK`, :class:`BatchRK4`) or the name of one: ``"RK45"``
        (default), ``"RK23"``, ``"DOP853"`` (embedded pairs with per-run error control, the methods of
        ``solve_ivp``), ``"RK4"`` (fixed step). Only explicit methods: stiff plants need :func:`simulate`
        with an implicit method (an embedded pair ends a run whose step collapses on a stiff plant, with a
        ``"failed: ..."`` status that says so).
    preset : {"paper"} or None
        As in :func:`simulate`.
    anti_windup : AntiWindup, "back-calculation" or None
        As in :func:`simulate`; the default tracking time follows each run's gains.
    tracking_time : float, optional
        Tracking time of ``"back-calculation"``.
    u_int0 : array (m,), array (N, m), "auto", "trim" or None
        Initial integrator output, for every run or per run; as in :func:`simulate` (default ``"auto"``: the
        plant's trim input when it has one, else zeros; preset paper: zeros).
    u0 : array (m,) or (N, m), optional
        Initial actuator output of rate-limited channels.
    dt : float
        Spacing of the output times (s), common to all runs, used when ``t_eval`` is None.
    t_eval : array, optional
        Output times in [0, t_end]; 0 and t_end are added.
    rtol, atol : float, optional
        Tolerances of an embedded method given by name (default 1e-6, 1e-9).
    step : float, optional
        Step of ``"RK4"`` (s); default the output spacing.
    max_step : float, optional
        Largest step of an embedded method given by name.
    max_events : int
        Bound on each run's actuator events.
    e_bound : float, optional
        A run stops (status ``"diverged: ..."``) when some ``|e_i|`` reaches it; default
        ``100 max(1, ||e0||_inf)`` per run.
    stop_outside : Box, optional
        A run stops (status ``"stopped: ..."``) when its error leaves this box, or its command ``u_cmd``
        the box's ``u_box``.
    reduce : callable, optional
        ``reduce(batch)`` is called on each chunk's :class:`TrajectoryBatch` (in the worker, with an
        executor) and ``simulate_many`` returns the list of what it returned, one entry per chunk: the
        way to evaluate many long runs without keeping them all.
    executor : None, "process", concurrent.futures.Executor or dask.distributed.Client
        Where the chunks run. ``"process"`` forks a pool whose workers receive the plant in memory (plants
        built from closures work); another executor pickles it (with cloudpickle when installed).
    max_workers : int, optional
        Size of the pool of ``executor="process"``.
    chunk_size : int, optional
        Runs per chunk; default from ``memory_budget`` (and at least one chunk per worker).
    memory_budget : int
        Bytes of stored states per chunk.
    progress : bool
        Report on stderr how many runs' worth of horizon have been simulated.
    label : str, optional
        Name used in plot legends (run i gets ``"label [i]"``).

    Returns
    -------
    TrajectoryBatch or list
        The runs (``batch[i]`` is run i's :class:`Trajectory`), or the ``reduce`` results per chunk.

    Raises
    ------
    InputError
        A bad argument. A run that cannot be finished does not raise: its status says why
        (``"failed: ..."``), the other runs go on.

    See Also
    --------
    simulate, TrajectoryBatch, BatchRK, BatchRK4

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> e0s = np.random.default_rng(0).uniform(-0.2, 0.2, (50, 2))
    >>> runs = mp.simulate_many(uav, mp.examples.K_STAR, e0s, t_end=5.0)
    >>> len(runs), bool(runs.completed.all()), runs.e.shape
    (50, True, (50, 501, 2))
    >>> one = mp.simulate(uav, mp.examples.K_STAR, e0s[7], t_end=5.0)
    >>> bool(np.abs(runs[7].e - one.e).max() < 1e-6)
    True
    >>> mp.simulate_many(uav, e0s=e0s, t_end=1.0, reduce=lambda b: b.e[:, -1].max(), chunk_size=20)[:2]
    [..., ...]
    """
    setup = resolve_many(plant, K, e0s, t_end, disturbances, limits, method, preset, anti_windup, tracking_time,
                         u_int0, u0, dt, t_eval, rtol, atol, step, max_step, max_events, e_bound, stop_outside,
                         progress, label)  # fmt: skip
    if reduce is not None and not callable(reduce):
        from ..exceptions import InputTypeError

        raise InputTypeError(f"reduce: expected a callable, got {type(reduce).__name__}")
    executor = check_executor(executor)
    N = setup.n_runs
    size = _chunk_size(setup, chunk_size, memory_budget, n_workers(executor, max_workers))
    _check_memory(setup, size, keep_all=reduce is None)
    chunks = [slice(a, min(N, a + size)) for a in range(0, N, size)]
    from .._progress import progress_bar

    bar = progress_bar(total=N, desc="simulate_many", enable=setup.template.progress)
    payload = (setup, reduce, bar if executor is None else None)  # in process, the chunks report to the bar
    try:
        results = []
        for c, out in zip(chunks, map_chunks(_run_chunk, payload, chunks, executor, max_workers)):
            if executor is not None:
                bar.update(c.stop - c.start)
            results.append(out if reduce is not None else _received(setup.take(c), out))
    finally:
        bar.close()
    return results if reduce is not None else TrajectoryBatch.concatenate(results)


def _bytes_per_run(setup):
    """Bytes of one run's stored states and actuator modes at the output times."""
    p = setup.template.plant
    return setup.template.times.size * (8 * StateLayout.of(p.n, p.m, p.p).size + 2 * p.m)


def _check_memory(setup, size, keep_all):
    """Refuse a batch whose stored states would not fit in :data:`MAX_OUTPUT_BYTES` before anything is allocated:
    a chunk of ``size`` runs (naming ``dt``), or all runs when the batch is kept whole (naming ``e0s``)."""
    per_run = _bytes_per_run(setup)
    limit = f"{MAX_OUTPUT_BYTES / 2**30:g} GiB"
    if per_run * min(size, setup.n_runs) > MAX_OUTPUT_BYTES:
        raise InputError(
            f"dt: {setup.template.times.size:.3g} output times per run would need about "
            f"{per_run * min(size, setup.n_runs) / 2**30:.3g} GiB per chunk of {min(size, setup.n_runs)} runs (at "
            f"most {limit}); use a larger dt, give t_eval or a smaller chunk_size"
        )
    if keep_all and per_run * setup.n_runs > MAX_OUTPUT_BYTES:
        raise InputError(
            f"e0s: {setup.n_runs} runs of {setup.template.times.size} output times would need about "
            f"{per_run * setup.n_runs / 2**30:.3g} GiB (at most {limit}); pass reduce= to keep a summary per chunk, "
            f"fewer runs, or a larger dt"
        )


def _chunk_size(setup, chunk_size, memory_budget, workers):
    N = setup.n_runs
    if chunk_size is not None:
        return as_positive_int(chunk_size, "chunk_size")
    budget = as_positive_int(memory_budget, "memory_budget")
    size = max(1, int(budget // _bytes_per_run(setup)))
    return max(1, min(size, -(-N // workers)))


def _run_chunk(payload, rows):
    """Worker entry point: simulate the runs ``rows`` of the batch; their batch, reduced or as arrays."""
    setup, reduce, bar = payload
    sub = setup.take(rows)
    problem = LoopProblem(sub, bar)
    sub.template.integrator.integrate_many(problem)
    batch = TrajectoryBatch.of_problem(problem)
    if reduce is not None:
        return reduce(batch)
    return batch if bar is not None else _Arrays.of(batch)


class _Arrays:
    """What a worker sends back for a chunk: the arrays of its batch (the parent has the plant)."""

    FIELDS = ("states", "modes", "status", "t_stop", "x_stop", "modes_stop", "switches")

    @classmethod
    def of(cls, batch):
        out = cls()
        for f in cls.FIELDS:
            setattr(out, f, getattr(batch, f))
        return out


def _received(setup, out):
    if isinstance(out, TrajectoryBatch):
        return out
    from ._batch_loop import BatchLoop

    return TrajectoryBatch(setup, BatchLoop(setup), *(getattr(out, f) for f in _Arrays.FIELDS))
