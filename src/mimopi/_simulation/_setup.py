"""simulate's arguments resolved and checked: one record of what a run is."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._gains import PIGains, as_gains
from .._limits import resolve_limits
from .._validation import as_bool, as_float_array, as_positive_float, as_positive_int, as_vector, check_choice
from ..disturbances import Disturbance, as_disturbance
from ..exceptions import InputError, InputTypeError
from ._integrator import Integrator
from ._options import DEFAULTS, PRESET, PRESETS, as_anti_windup, as_integrator
from .antiwindup import AntiWindup, NoAntiWindup


@dataclass(frozen=True, eq=False)
class RunSetup:
    """Everything a run is, checked (see :func:`mimopi.simulate` for the meaning of each)."""

    plant: object
    gains: PIGains
    e0: np.ndarray
    t_end: float
    preset: str | None
    limits_setting: object  # the ``limits`` argument (after the preset)
    limits: object  # Limits or None
    disturbance: Disturbance
    integrator: Integrator
    anti_windup: AntiWindup  # NoAntiWindup without limits (u = u_cmd: nothing to act on)
    u_int0: np.ndarray
    u0: object
    times: np.ndarray
    max_events: int
    e_bound: float
    progress: bool
    label: str | None


@dataclass(frozen=True, eq=False)
class Common:
    """What :func:`mimopi.simulate` and :func:`mimopi.simulate_many` resolve alike: the horizon, the integrator, the
    anti-windup scheme (before it is set from the gains), the actuator limits and the run options."""

    t_end: float
    integrator: Integrator  # not yet set for the output spacing (:meth:`output_grid`)
    anti_windup: AntiWindup
    dt: float
    max_events: int
    progress: bool
    label: str | None
    limits_setting: object  # the ``limits`` argument (after the preset)
    limits: object  # Limits or None

    def output_grid(self, plant, t_eval):
        """(output times, the integrator set for their spacing); a grid too large for memory is refused first."""
        if t_eval is None:
            check_output_size(self.t_end / self.dt, plant)
        times = output_times(t_eval, self.t_end, self.dt)
        spacing = min(self.dt, float(np.min(np.diff(times)))) if times.size > 1 else self.dt
        return times, self.integrator.for_output_spacing(spacing)


def preset_defaults(plant, preset):
    """The defaults of ``preset`` (the plain defaults for None), after checking the plant and the preset's name."""
    from .._plant import Plant

    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    if preset is not None:
        check_choice(preset, "preset", tuple(PRESETS))
    return PRESETS[preset] if preset is not None else DEFAULTS


def resolve_common(plant, base, t_end, limits, method, anti_windup, tracking_time, dt, max_events, progress, label,
                   integrator_of):  # fmt: skip
    """The :class:`Common` settings (explicit arguments override the preset's ``base``); ``integrator_of(method,
    base)`` resolves ``method`` (with the tolerances its caller was given)."""
    t_end = base.t_end if t_end is None else t_end
    if t_end is None:
        raise InputError("t_end: give the simulation horizon (s)")
    t_end = as_positive_float(t_end, "t_end")
    integrator = integrator_of(method, base)
    anti_windup = as_anti_windup(base.anti_windup if anti_windup is PRESET else anti_windup, tracking_time)
    dt = as_positive_float(dt, "dt")
    max_events = as_positive_int(max_events, "max_events")
    progress = as_bool(progress, "progress")
    if label is not None and not isinstance(label, str):
        raise InputTypeError(f"label: expected a string, got {type(label).__name__}")
    limits = base.limits if limits is PRESET else limits
    return Common(
        t_end, integrator, anti_windup, dt, max_events, progress, label, limits, resolve_limits(plant, limits)
    )


def resolve(plant, K, e0, t_end, disturbance, limits, method, preset, anti_windup, tracking_time, u_int0, u0, dt,
            t_eval, rtol, atol, step, max_step, max_events, e_bound, progress, label):  # fmt: skip
    """The :class:`RunSetup` of simulate's arguments (explicit ones override the preset's)."""
    base = preset_defaults(plant, preset)
    gains = _gains(plant, K)
    e0 = _initial_error(plant, e0)

    def integrator_of(name, base):
        return as_integrator(
            base.method if name is None else name,
            rtol=rtol,
            atol=atol,
            step=step,
            max_step=max_step,
            default_rtol=base.rtol,
            default_atol=base.atol,
        )

    common = resolve_common(
        plant, base, t_end, limits, method, anti_windup, tracking_time, dt, max_events, progress, label, integrator_of
    )
    dist = as_disturbance(disturbance, plant.l, plant)
    times, integrator = common.output_grid(plant, t_eval)
    lim = common.limits
    return RunSetup(
        plant=plant,
        gains=gains,
        e0=e0,
        t_end=common.t_end,
        preset=preset,
        limits_setting=common.limits_setting,
        limits=lim,
        disturbance=dist,
        integrator=integrator,
        anti_windup=common.anti_windup.for_gains(gains) if lim is not None else NoAntiWindup(),
        u_int0=_initial_integrator(plant, base.u_int0 if u_int0 is PRESET else u_int0),
        u0=u0,
        times=times,
        max_events=common.max_events,
        e_bound=_e_bound(e_bound, e0),
        progress=common.progress,
        label=common.label,
    )


def _gains(plant, K):
    if K is None:
        if plant.reference_gains is None:
            raise InputError(f"K: plant '{plant.name}' has no reference gains; pass PIGains")
        K = plant.reference_gains
    return as_gains(K, plant)


def _initial_error(plant, e0):
    if e0 is None:
        e0 = getattr(plant, "default_initial_error", None)
        if e0 is None:
            raise InputError(f"e0: plant '{plant.name}' has no default initial error; pass e0")
    return as_vector(e0, "e0", plant.n)


def _initial_integrator(plant, u_int0):
    if isinstance(u_int0, str):
        if u_int0 not in ("trim", "auto"):
            raise InputError(f"u_int0: expected an array, 'trim', 'auto' or None, got {u_int0!r}")
        if plant.u_trim is None:
            if u_int0 == "auto":
                return np.zeros(plant.m)
            raise InputError(f"u_int0: plant '{plant.name}' has no trim input")
        return np.array(plant.u_trim, dtype=float)
    if u_int0 is None:
        return np.zeros(plant.m)
    return as_vector(u_int0, "u_int0", plant.m)


def _e_bound(e_bound, e0):
    if e_bound is None:
        return 100.0 * max(1.0, float(np.max(np.abs(e0))))
    return as_positive_float(e_bound, "e_bound")


#: Memory a simulation's output may take (bytes); a run that would need more is refused before it starts.
MAX_OUTPUT_BYTES = 2 * 2**30


def check_output_size(n_times, plant):
    """Refuse (naming ``dt``) a run whose ``n_times`` output samples would take more than :data:`MAX_OUTPUT_BYTES`.

    Per output time the trajectory keeps t, e, de/dt, u, du/dt, u_cmd, u_int, the integral of Ce, w and
    dw/dt, the flags and the running integrals, and the integrator holds its own copy of the state: about
    three times ``8 (1 + 2n + 4m + p + 2l + 8)`` bytes.
    """
    per_time = 3 * 8 * (1 + 2 * plant.n + 4 * plant.m + plant.p + 2 * plant.l + 8)
    need = float(n_times) * per_time
    if need > MAX_OUTPUT_BYTES:
        most = int(MAX_OUTPUT_BYTES // per_time)
        raise InputError(
            f"dt: {n_times:.3g} output times would need about {need / 2**30:.3g} GiB (at most {most} fit in "
            f"{MAX_OUTPUT_BYTES / 2**30:g} GiB); use a larger dt or give t_eval"
        )


def output_times(t_eval, t_end, dt):
    """The output times: ``t_eval`` within (0, t_end) with 0 and t_end added, else a grid of spacing dt."""
    if t_eval is None:
        k = max(1, int(round(t_end / dt)))
        if abs(k * dt - t_end) <= 1e-9 * t_end:
            return np.linspace(0.0, t_end, k + 1)
        return np.append(np.arange(0.0, t_end, dt), t_end)
    te = np.atleast_1d(as_float_array(t_eval, "t_eval"))
    if te.ndim != 1:
        raise InputError(f"t_eval: expected a 1-d array of times, got shape {te.shape}")
    if np.any(np.diff(te) <= 0):
        raise InputError("t_eval: times must be strictly increasing")
    if te.size and (te[0] < 0 or te[-1] > t_end):
        raise InputError(f"t_eval: times must lie in [0, t_end = {t_end:g}]")
    te = te[(te > 0) & (te < t_end)]
    return np.concatenate([[0.0], te, [t_end]])


class ProgressReporter:
    """Prints the simulated time on stderr every 10 % of the horizon."""

    def __init__(self, t_end):
        self.t_end, self.next = t_end, 0.1

    def __call__(self, t):
        import sys

        if t >= self.next * self.t_end:
            print(f"simulate: t = {t:.4g} / {self.t_end:g} s", file=sys.stderr, flush=True)
            while self.next * self.t_end <= t:
                self.next += 0.1
