"""simulate_many's arguments resolved and checked: what every run of a batch is, and each run as simulate sees it."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._gains import PIGains, as_gains
from .._validation import as_float_array, as_positive_float, check_choice
from ..exceptions import InputError, InputTypeError
from ._batch_integrator import BatchIntegrator
from ._options import PRESET, _reject_with_object, as_integrator
from ._run_signals import as_run_signals
from ._setup import RunSetup, _gains, _initial_integrator, preset_defaults, resolve_common
from .antiwindup import BackCalculation, NoAntiWindup

#: The integrators simulate_many has by name (explicit methods: a batch advances every run together).
BATCH_METHODS = ("RK45", "RK23", "DOP853", "RK4")


@dataclass(frozen=True, eq=False)
class BatchSetup:
    """Everything a batch of N runs is, checked (see :func:`mimopi.simulate_many`).

    Per-run data have a leading axis N; ``KP``, ``KI`` are (N, m, n), (N, m, p) when every run has its
    own gains, else the shared gains' matrices; ``tracking_times`` is (N,) when the anti-windup's
    tracking time follows per-run gains, else None.
    """

    template: RunSetup  # run 0, with what every run shares
    gains: tuple  # PIGains per run (one entry when shared)
    KP: np.ndarray
    KI: np.ndarray
    e0: np.ndarray
    u_int0: np.ndarray
    u0: np.ndarray | None
    e_bound: np.ndarray
    signals: object  # RunSignals
    tracking_times: np.ndarray | None
    stop_outside: object  # Box or None

    @property
    def n_runs(self):
        return self.e0.shape[0]

    def run(self, i):
        """Run i as :func:`mimopi.simulate` would set it up (a :class:`RunSetup`)."""
        gains = self.gains[i if len(self.gains) > 1 else 0]
        aw = self.template.anti_windup
        if self.tracking_times is not None:
            aw = BackCalculation(float(self.tracking_times[i]))
        return replace(
            self.template,
            gains=gains,
            e0=self.e0[i],
            u_int0=self.u_int0[i],
            u0=None if self.u0 is None else self.u0[i],
            disturbance=self.signals.run(i),
            anti_windup=aw,
            e_bound=float(self.e_bound[i]),
            label=None if self.template.label is None else f"{self.template.label} [{i}]",
        )

    def take(self, rows):
        """The runs ``rows`` (a slice or an index array) as a batch of their own."""
        from ._run_signals import ChirpSignals, SignalList

        rows = np.arange(self.n_runs)[rows]
        sig = self.signals
        if isinstance(sig, ChirpSignals):
            sig = ChirpSignals(sig.batch.take(rows))
        elif isinstance(sig, SignalList):
            sig = SignalList([sig.signals[int(i)] for i in rows])
        per_run = len(self.gains) > 1
        return replace(
            self,
            gains=tuple(self.gains[int(i)] for i in rows) if per_run else self.gains,
            KP=self.KP[rows] if per_run else self.KP,
            KI=self.KI[rows] if per_run else self.KI,
            e0=self.e0[rows],
            u_int0=self.u_int0[rows],
            u0=None if self.u0 is None else self.u0[rows],
            e_bound=self.e_bound[rows],
            signals=sig,
            tracking_times=None if self.tracking_times is None else self.tracking_times[rows],
        )


def as_batch_integrator(method, rtol, atol, step, max_step, base):
    """The batched integrator of ``method``: a :class:`BatchIntegrator` as it is, or a name with the keywords."""
    from .batch_rk import BatchRK
    from .batch_rk4 import BatchRK4

    if isinstance(method, BatchIntegrator):
        _reject_with_object(method, {"rtol": rtol, "atol": atol, "step": step, "max_step": max_step}, "integrator")
        return method
    if method is not None and not isinstance(method, str):
        raise InputTypeError(
            f"method: expected a BatchIntegrator (BatchRK, BatchRK4) or one of {', '.join(map(repr, BATCH_METHODS))}, "
            f"got {type(method).__name__}"
        )
    name = base.method if method is None else method
    check_choice(name, "method", BATCH_METHODS)
    single = as_integrator(
        name, rtol=rtol, atol=atol, step=step, max_step=max_step, default_rtol=base.rtol, default_atol=base.atol
    )  # the same checks and defaults as simulate
    if name == "RK4":
        return BatchRK4(single.step)
    return BatchRK(name, single.rtol, single.atol, single.max_step)


def resolve_many(plant, K, e0s, t_end, disturbances, limits, method, preset, anti_windup, tracking_time, u_int0, u0,
                 dt, t_eval, rtol, atol, step, max_step, max_events, e_bound, stop_outside, progress, label):  # fmt: skip
    """The :class:`BatchSetup` of simulate_many's arguments (explicit ones override the preset's)."""
    base = preset_defaults(plant, preset)
    e0 = _initial_errors(plant, e0s)
    N = e0.shape[0]
    gains = _gain_stack(plant, K, N)
    common = resolve_common(
        plant,
        base,
        t_end,
        limits,
        method,
        anti_windup,
        tracking_time,
        dt,
        max_events,
        progress,
        label,
        lambda name, base: as_batch_integrator(name, rtol, atol, step, max_step, base),
    )
    signals = as_run_signals(disturbances, plant.l, plant)
    if signals.n_runs is not None and signals.n_runs != N:
        raise InputError(f"disturbances: {signals.n_runs} signals for {N} runs")
    times, integrator = common.output_grid(plant, t_eval)
    lim = common.limits
    aw, tracking = _anti_windup(common.anti_windup, gains, lim)
    template = RunSetup(
        plant=plant,
        gains=gains[0],
        e0=e0[0],
        t_end=common.t_end,
        preset=preset,
        limits_setting=common.limits_setting,
        limits=lim,
        disturbance=signals.run(0),
        integrator=integrator,
        anti_windup=aw,
        u_int0=np.zeros(plant.m),
        u0=None,
        times=times,
        max_events=common.max_events,
        e_bound=0.0,
        progress=common.progress,
        label=common.label,
    )
    shared = len(gains) == 1
    return BatchSetup(
        template=template,
        gains=gains,
        KP=gains[0].KP if shared else np.stack([g.KP for g in gains]),
        KI=gains[0].KI if shared else np.stack([g.KI for g in gains]),
        e0=e0,
        u_int0=_per_run(plant, base.u_int0 if u_int0 is PRESET else u_int0, N, "u_int0", _initial_integrator),
        u0=None if u0 is None else _per_run(plant, u0, N, "u0", lambda p, v: np.asarray(v, dtype=float)),
        e_bound=_e_bounds(e_bound, e0),
        signals=signals,
        tracking_times=tracking,
        stop_outside=_stop_box(plant, stop_outside),
    )


def _initial_errors(plant, e0s):
    if e0s is None:
        e0 = getattr(plant, "default_initial_error", None)
        if e0 is None:
            raise InputError(f"e0s: plant '{plant.name}' has no default initial error; pass e0s (N, n)")
        e0s = [e0]
    arr = as_float_array(e0s, "e0s")
    if arr.ndim == 1 and arr.size == plant.n:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != plant.n or arr.shape[0] == 0:
        raise InputError(f"e0s: expected shape (N, {plant.n}) (one initial error per run), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"e0s: run {int(np.nonzero(~np.isfinite(arr).all(axis=1))[0][0])} is not finite")
    return arr


def _gain_stack(plant, K, N):
    """The gains as a tuple: one PIGains shared by every run, or N of them."""
    if K is None or isinstance(K, PIGains):
        return (_gains(plant, K),)
    if isinstance(K, (list, tuple)) and K and all(isinstance(k, PIGains) for k in K):
        stack = tuple(as_gains(k, plant, name=f"K[{i}]") for i, k in enumerate(K))
    else:
        arr = as_float_array(K, "K")
        if arr.ndim == 2:
            return (as_gains(arr, plant),)
        if arr.ndim != 3:
            raise InputError(f"K: expected PIGains, (m, n + p) or (N, m, n + p), got shape {arr.shape}")
        stack = tuple(as_gains(k, plant, name=f"K[{i}]") for i, k in enumerate(arr))
    if len(stack) != N:
        raise InputError(f"K: {len(stack)} gains for {N} runs")
    return stack


def _anti_windup(aw, gains, lim):
    """(shared scheme, per-run tracking times or None): a scheme set from the gains is set per run."""
    if lim is None:
        return NoAntiWindup(), None
    per_run = [aw.for_gains(g) for g in gains]
    if len(per_run) == 1 or all(s is per_run[0] for s in per_run):
        return per_run[0], None
    if all(type(s) is BackCalculation for s in per_run):
        return per_run[0], np.array([s.tracking_time for s in per_run], dtype=float)
    raise InputError(
        "anti_windup: its settings depend on the gains, and the runs have different gains; give each run's "
        "settings explicitly (e.g. BackCalculation(tracking_time)) or simulate the runs with one gain each"
    )


def _per_run(plant, value, N, name, one):
    """An (N, m) array from one vector for every run or one per run (``one`` checks a single value)."""
    if value is None or isinstance(value, str):
        return np.broadcast_to(one(plant, value), (N, plant.m)).copy()
    arr = as_float_array(value, name)
    if arr.ndim == 1:
        return np.broadcast_to(one(plant, arr), (N, plant.m)).copy()
    if arr.shape != (N, plant.m):
        raise InputError(f"{name}: expected shape ({plant.m},) or ({N}, {plant.m}), got {arr.shape}")
    return np.array([one(plant, a) for a in arr])


def _e_bounds(e_bound, e0):
    if e_bound is None:
        return 100.0 * np.maximum(1.0, np.max(np.abs(e0), axis=1))
    return np.full(e0.shape[0], as_positive_float(e_bound, "e_bound"))


def _stop_box(plant, box):
    from .._region import Box

    if box is None:
        return None
    if not isinstance(box, Box):
        raise InputTypeError(f"stop_outside: expected a mimopi.Box, got {type(box).__name__}")
    if box.n != plant.n:
        raise InputError(f"stop_outside: a box of {box.n} errors for a plant with n = {plant.n}")
    return box
