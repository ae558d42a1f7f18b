"""Presets and the short string forms of simulate's integrator and anti-windup arguments."""

from __future__ import annotations

from dataclasses import dataclass

from .._validation import as_positive_float, check_choice
from ..exceptions import InputError, InputTypeError
from ._integrator import Integrator
from .antiwindup import AntiWindup, BackCalculation, NoAntiWindup
from .rk4 import RK4
from .solve_ivp import SolveIVP, as_max_step

#: Integrators by name: the ``scipy.integrate.solve_ivp`` methods and a fixed-step classical RK4.
SOLVE_IVP_METHODS = SolveIVP.METHODS
METHODS = SOLVE_IVP_METHODS + ("RK4",)

#: Anti-windup schemes by name (None: none).
ANTI_WINDUP = ("back-calculation", None)


class _FromPreset:
    """Default of an argument that a preset sets (None has a meaning of its own there)."""

    def __repr__(self):
        return "<preset>"


PRESET = _FromPreset()


@dataclass(frozen=True)
class Preset:
    """What a preset sets; explicit arguments of :func:`mimopi.simulate` override it."""

    t_end: float | None
    limits: str
    anti_windup: str | None
    method: str
    rtol: float
    atol: float
    u_int0: object = "auto"  # "auto": the trim input when the plant has one (bumpless), else zeros; None: zeros


#: Settings of ``preset=None`` (the library's default: the plant's limits, with anti-windup, integrator at trim).
DEFAULTS = Preset(t_end=None, limits="plant", anti_windup="back-calculation", method="RK45", rtol=1e-6, atol=1e-9)

#: Simulation presets (see docs/simulation.md); the paper's integrator starts at 0.
PRESETS = {
    "paper": Preset(t_end=40.0, limits="magnitude", anti_windup=None, method="RK45", rtol=1e-3, atol=1e-6, u_int0=None),
}


def _reject_with_object(value, keywords, what):
    """One-line error when keywords are given beside an object that carries its own settings."""
    given = [name for name, v in keywords.items() if v is not None]
    if given:
        raise InputError(
            f"{given[0]}: {value!r} carries its own settings; give {given[0]} to the {what}, not to the call"
        )


def as_integrator(method, *, rtol=None, atol=None, step=None, max_step=None, default_rtol, default_atol, names=METHODS):
    """The integrator of ``method``: an :class:`Integrator` as it is, or a name with the keyword settings.

    The keywords (None: not given) apply to the string form only: rtol and atol to the solve_ivp methods
    (default ``default_rtol``, ``default_atol``), step to RK4 (default the output spacing), max_step to
    solve_ivp. Each is checked whichever method it applies to.
    """
    if isinstance(method, Integrator):
        _reject_with_object(method, {"rtol": rtol, "atol": atol, "step": step, "max_step": max_step}, "integrator")
        return method
    if not isinstance(method, str):
        raise InputTypeError(
            f"method: expected an Integrator or one of {', '.join(map(repr, names))}, got {type(method).__name__}"
        )
    check_choice(method, "method", names)
    rtol = as_positive_float(default_rtol if rtol is None else rtol, "rtol")
    atol = as_positive_float(default_atol if atol is None else atol, "atol")
    max_step = as_max_step(float("inf") if max_step is None else max_step)
    if step is not None:
        step = as_positive_float(step, "step")
    return RK4(step) if method == "RK4" else SolveIVP(method, rtol, atol, max_step)


def as_anti_windup(value, tracking_time=None):
    """The anti-windup scheme of ``value``: an :class:`AntiWindup` as it is, or a name (with the tracking time)."""
    if isinstance(value, AntiWindup):
        _reject_with_object(value, {"tracking_time": tracking_time}, "scheme")
        return value
    if tracking_time is not None:
        tracking_time = as_positive_float(tracking_time, "tracking_time")
    if value == "none":
        value = None
    if not (value is None or isinstance(value, str)):
        raise InputTypeError(
            f"anti_windup: expected an AntiWindup or one of {', '.join(map(repr, ANTI_WINDUP))}, "
            f"got {type(value).__name__}"
        )
    check_choice(value, "anti_windup", ANTI_WINDUP)
    return NoAntiWindup() if value is None else BackCalculation(tracking_time)
