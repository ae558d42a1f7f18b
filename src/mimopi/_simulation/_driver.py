"""simulate(): the closed loop integrated from one actuator event to the next, and the Trajectory it gives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import IntegrationError
from ._loop import Loop, unpacked_gram
from ._options import PRESET
from ._setup import ProgressReporter, resolve
from ._trajectory import Trajectory


def simulate(
    plant,
    K=None,
    e0=None,
    t_end=None,
    disturbance="plant",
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
    progress=False,
    label=None,
):
    """Simulate the MIMO-PI loop with actuator limits and a disturbance.

    The plant ``de/dt = f(e, u) + Gamma w(t)`` runs under ``u_cmd = K_P e + u_int``,
    ``d(u_int)/dt = K_I C e`` (plus the anti-windup term), with the integrator kept in input units so
    that ``u_int(0) = 0`` is the paper's "integrator starts at 0". The applied input is ``u_cmd``
    through the actuator: magnitude saturation and an exact rate limiter whose switches are located as
    events of the integration (docs/simulation.md describes the model, the presets and the accuracy).

    Parameters
    ----------
    plant : Plant
    K : PIGains or array (m, n + p), optional
        Default: the plant's ``reference_gains``.
    e0 : array_like (n,), optional
        Initial error. Default: the plant's ``default_initial_error`` (for the UAV the paper's
        ``e(0) = (-pi/3, -pi/6)``).
    t_end : float, optional
        Horizon (s); required unless a preset gives it (paper: 40 s).
    disturbance : Disturbance, callable w(t), "plant" or None
        ``"plant"`` (default): the plant's ``default_disturbance`` (the paper's sinusoids for the
        UAV, none for plants without one). None: no disturbance.
    limits : "plant", "magnitude", Limits or None
        ``"plant"`` (default): the plant's magnitude and rate limits; ``"magnitude"`` (preset paper):
        its magnitude limits only; a :class:`Limits`; None: no limits.
    method : Integrator or str, optional
        An integrator object (:class:`SolveIVP`, :class:`RK4`, ...) or the name of one:
        ``scipy.integrate.solve_ivp``'s RK45 (default), RK23, DOP853, Radau, BDF, LSODA, or
        ``"RK4"``. With a name, ``rtol``, ``atol``, ``max_step`` and ``step`` set it up; an object
        carries its own settings (giving them as well is an error).
    preset : {"paper"} or None
        The set-up behind the paper's figures: 40 s, magnitude limits only, no anti-windup, RK45 with
        ``rtol = 1e-3``, ``atol = 1e-6``. Explicit arguments override it.
    anti_windup : AntiWindup, "back-calculation" or None
        Default :class:`BackCalculation` (no effect without limits); None (preset paper) for none.
    tracking_time : float, optional
        Tracking time ``T_t`` (s) of ``"back-calculation"``; default ``||K_P||_2 / ||K_I||_2``.
    u_int0 : array (m,), "auto", "trim" or None
        Initial integrator output. ``"auto"`` (default): the plant's trim input when it has one
        (a bumpless start: at rest at the set-point the loop stays at rest), else zeros.
        ``"trim"``: the trim input (an error without one). None (preset paper, the paper's
        choice): zeros, so ``u(0) = sat(K_P e(0))``.
    u0 : array (m,), optional
        Initial actuator output of rate-limited channels; default the initial command
        ``sat(u_cmd(0))``.
    dt : float
        Spacing of the output times (s), used when ``t_eval`` is None.
    t_eval : array, optional
        Output times in [0, t_end], increasing; 0 and t_end are added.
    rtol, atol : float, optional
        Tolerances of a solve_ivp method given by name (default 1e-6, 1e-9; preset paper 1e-3, 1e-6).
    step : float, optional
        Step of ``"RK4"`` (s); default the output spacing. Output times are always hit exactly.
    max_step : float, optional
        ``max_step`` of a solve_ivp method given by name (default no bound).
    max_events : int
        Bound on actuator events (rate-limiter switches, magnitude-limit crossings of rate-limited
        channels); guards against chattering.
    e_bound : float, optional
        The run stops early (``metadata["status"]`` starts with ``"diverged"``) when some ``|e_i|``
        reaches this bound; default ``100 max(1, ||e(0)||_inf)``.
    progress : bool
        Report the simulated time on stderr (every 10 % of the horizon).
    label : str, optional
        Name used in plot legends.

    Returns
    -------
    Trajectory

    Raises
    ------
    InputError
        A bad argument, or the plant cannot be evaluated along the run (the message names the time).
    IntegrationError
        The integration failed, diverged to a non-finite state, or chattered past ``max_events``.

    See Also
    --------
    metrics, check_dissipation, Trajectory.plot

    Examples
    --------
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> tr = mp.simulate(uav, t_end=2.0)
    >>> print(tr.metadata["method"], tr.metadata["anti_windup"], tr.t.size)
    RK45 back-calculation 201
    >>> print(round(tr.final_error, 4), tr.metadata["u_int0"][1] == uav.u_trim[1])  # integrator at trim
    0.2992 True
    >>> fixed = mp.simulate(uav, t_end=1.0, preset="paper", method=mp.RK4(step=0.005))
    >>> print(fixed.metadata["method"], fixed.metadata["limits_setting"])
    RK4 magnitude
    """
    setup = resolve(plant, K, e0, t_end, disturbance, limits, method, preset, anti_windup, tracking_time, u_int0, u0,
                    dt, t_eval, rtol, atol, step, max_step, max_events, e_bound, progress, label)  # fmt: skip
    loop = Loop(
        setup.plant,
        setup.gains,
        setup.limits,
        setup.disturbance,
        setup.anti_windup,
        setup.e_bound,
        ProgressReporter(setup.t_end) if setup.progress else None,
        grams=True,
    )
    x0, modes = loop.initial_state(setup.e0, setup.u_int0, setup.u0)
    run = _integrate(loop, setup, x0, modes)
    return _trajectory(loop, setup, x0, run)


@dataclass(frozen=True, eq=False)
class _Run:
    """The integrated run: output times, states and modes, the logged switches and how it ended."""

    t: np.ndarray
    x: np.ndarray
    modes: np.ndarray
    switches: list
    status: str


def _integrate(loop, setup, x0, modes):
    """Integrate segment by segment: to the next breakpoint of w or the next actuator event."""
    integrator, t_end = setup.integrator, setup.t_end
    breaks = sorted({float(b) for b in setup.disturbance.breakpoints if 0.0 < b < t_end})
    # Output rows collected a segment at a time (modes are constant within a segment).
    out_t, out_x, out_modes = [np.zeros(1)], [x0[None].copy()], [modes[None].copy()]
    switches = []
    t, x = 0.0, x0
    pending = setup.times[1:]
    n_events = 0
    status = "completed"
    while t < t_end:
        t_stop = next((b for b in breaks if b > t), t_end)
        specs = loop.surfaces(modes)
        sol = integrator.integrate(
            loop.segment(modes, specs, t, t_stop, x, pending[(pending > t) & (pending <= t_stop)])
        )
        if sol.t.size:
            out_t.append(sol.t)
            out_x.append(sol.x)
            out_modes.append(np.repeat(modes[None], sol.t.size, axis=0))
            pending = pending[pending > sol.t[-1]]
        if sol.event is None:
            t, x = t_stop, np.array(sol.x_end)
            modes, x = loop.settle_modes(t, x, modes)
            continue
        j, surface = specs[sol.event]
        t_e = sol.t_end
        if surface.ends_run:
            status = surface.reason(t_e)
            out_t.append(np.array([t_e], dtype=float))
            out_x.append(np.array(sol.x_end, dtype=float)[None])
            out_modes.append(modes[None].copy())
            break
        n_events += 1
        if n_events > setup.max_events:
            raise IntegrationError(
                f"simulate: more than {setup.max_events} actuator events by t = {t_e:.6g} s "
                "(chattering); raise max_events or check the gains"
            )
        old = int(modes[0, j])
        modes, x = loop.switch(t_e, np.array(sol.x_end), modes, j, surface)
        if surface.logged or modes[0, j] != old:
            switches.append(
                {"t": float(t_e), "channel": int(j), "event": surface.name, "from": old, "to": int(modes[0, j])}
            )
        t = float(t_e)
    return _Run(np.concatenate(out_t), np.concatenate(out_x), np.concatenate(out_modes), switches, status)


def _trajectory(loop, setup, x0, run):
    plant, dist, lay = setup.plant, setup.disturbance, loop.layout
    T, X = run.t, run.x
    sig = loop.signals(T, X, run.modes)
    lim, limits = setup.limits, setup.limits_setting
    meta = {
        "plant": plant.name,
        "K": setup.gains.to_dict(),
        "preset": setup.preset,
        "status": run.status,
        "limits": None if lim is None else lim.to_dict(),
        "limits_setting": limits if isinstance(limits, str) or limits is None else "custom",
        **loop.anti_windup.settings(),
        **setup.integrator.settings(),
        "t_end": setup.t_end,
        "e0": setup.e0.tolist(),
        "u_int0": setup.u_int0.tolist(),
        "u0": x0[lay.y].tolist(),
        "disturbance": dist.to_dict(),
        "disturbance_jumps": [[float(tj), np.asarray(a).tolist()] for tj, a in dist.jumps if 0.0 <= tj <= setup.t_end],
        "rate_limiter_switches": run.switches,
        "label": setup.label,
        "state_names": list(plant.state_names),
        "input_names": list(plant.input_names),
        "state_units": list(plant.state_units),
        "input_units": list(plant.input_units),
        "integral_outputs": plant.integral_outputs.tolist(),
        "u_ref": plant.u_ref.tolist(),
    }
    integrals = {
        "norm_e": X[:, lay.norm_e][:, 0],
        "abs_e": X[:, lay.abs_e],
        "abs_e_dot": X[:, lay.abs_e_dot],
        "s_sq": X[:, lay.s_sq][:, 0],
        "omega_dot_sq": X[:, lay.omega_dot_sq][:, 0],
        "magnitude_excess": X[:, lay.magnitude_excess],
        "rate_limited_time": X[:, lay.rate_limited_time],
    }
    if lay.grams:  # a single run's: what a weighted certificate's check needs
        integrals["ce_gram"] = unpacked_gram(X[:, lay.ce_gram], plant.p)
        integrals["w_dot_gram"] = unpacked_gram(X[:, lay.w_dot_gram], plant.l)
    if meta["disturbance_jumps"]:
        # A jump of w puts a Dirac impulse into dw/dt: its energy is infinite from the jump on.
        t_jump = min(tj for tj, _ in meta["disturbance_jumps"])
        integrals["omega_dot_sq"] = np.where(T >= t_jump, np.inf, integrals["omega_dot_sq"])
    return Trajectory(
        t=T,
        e=sig.e,
        e_dot=sig.e_dot,
        u=sig.u,
        u_dot=sig.u_dot,
        u_cmd=sig.u_cmd,
        u_int=sig.u_int,
        integral_e=X[:, lay.ie],
        omega=sig.w,
        omega_dot=sig.w_dot,
        saturated=sig.saturated,
        rate_limited=sig.slewing,
        integrals=integrals,
        metadata=meta,
        gains=setup.gains,
        plant=plant,
    )
