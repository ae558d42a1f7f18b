"""The loop of a batch of runs: :class:`Loop` evaluated row by row with each run's own data, and the
:class:`BatchProblem` the batched integrators solve (modes, switches, stops and outputs per run)."""

from __future__ import annotations

import copy

import numpy as np

from ..exceptions import InputError, IntegrationError, PlantCodeError
from ._actuator import (
    CAUGHT_UP,
    ENTER_DOWN,
    ENTER_UP,
    LEAVE_DOWN,
    LEAVE_UP,
    RATE_DOWN,
    RATE_UP,
    Diverged,
    Surface,
    SurfacePoint,
    actuator_surfaces,
)
from ._batch_integrator import BatchProblem
from ._loop import Loop
from .antiwindup import BackCalculation

#: The surfaces of a rate-limited channel, in the order the single-run loop lists them.
CHANNEL_SURFACES = (RATE_UP, RATE_DOWN, LEAVE_UP, LEAVE_DOWN, ENTER_UP, ENTER_DOWN, CAUGHT_UP)


class LeftBox(Surface):
    """The error (or the command, for a box with an input box) reaches the faces of a box: the run stops."""

    name = "left the box"
    ends_run = True

    def __init__(self, box):
        self.lo, self.hi = box.lo[:, None], box.hi[:, None]
        self.u_box = None if box.u_box is None else (box.u_box[0][:, None], box.u_box[1][:, None])

    def value(self, actuator, j, point):
        v = np.min(np.minimum(self.hi - point.e, point.e - self.lo), axis=0)
        if self.u_box is not None:
            v = np.minimum(v, np.min(np.minimum(self.u_box[1] - point.u_cmd, point.u_cmd - self.u_box[0]), axis=0))
        return v

    def reason(self, t):
        """The run's status when it stops here."""
        return f"stopped: left the stop box at t = {t:.6g} s"


class _TrackingTimes(BackCalculation):
    """Back-calculation with one tracking time per row (runs with their own gains)."""

    def __init__(self, tracking_times):
        self.tracking_time = np.asarray(tracking_times, dtype=float)[:, None]


class BatchLoop:
    """The loop of every run of a :class:`BatchSetup`, viewed for any rows (one row per evaluated state)."""

    def __init__(self, setup):
        s = setup.template
        self.setup = setup
        self.base = Loop(s.plant, s.gains, s.limits, s.disturbance, s.anti_windup, np.inf)
        self.per_run_gains = setup.KP.ndim == 3
        self.stop_box = None if setup.stop_outside is None else LeftBox(setup.stop_outside)
        self._key, self._view = None, None

    def view(self, rows):
        """A :class:`Loop` whose row i is run ``rows[i]`` (its gains, disturbance, tracking time, bound)."""
        key = rows.tobytes()
        if self._key == key:
            return self._view
        s, v = self.setup, copy.copy(self.base)
        if self.per_run_gains:
            v.KP, v.KI = s.KP[rows], s.KI[rows]
        if s.tracking_times is not None:
            v.anti_windup = _TrackingTimes(s.tracking_times[rows])
        v.dist = s.signals.rows(rows)
        v.diverged = Diverged(s.e_bound[rows])
        self._key, self._view = key, v
        return v

    def columns(self):
        """The fixed list of surfaces of a batch, as (channel, Surface): every surface of each rate-limited
        channel, then divergence and the stop box (a run's active ones depend on its modes)."""
        cols = [(int(j), s) for j in np.nonzero(self.base.rate_channels)[0] for s in CHANNEL_SURFACES]
        cols.append((-1, "diverged"))
        if self.stop_box is not None:
            cols.append((-1, self.stop_box))
        return cols


class LoopProblem(BatchProblem):
    """The runs of a :class:`BatchSetup` as a :class:`BatchProblem`: what :func:`mimopi.simulate_many` integrates.

    It keeps each run's actuator modes, switches them with :meth:`Loop.switch` at its events and
    :meth:`Loop.settle_modes` at its breakpoints (as :func:`mimopi.simulate` does), and stores the
    states and modes at the output times.
    """

    def __init__(self, setup, bar=None):
        self.setup, self.loop = setup, BatchLoop(setup)
        base = self.loop.base
        N, T = setup.n_runs, setup.template.times.size
        self.n_runs, self.nx, self.m = N, base.nx, base.m
        self.controlled = base.controlled
        self.times = setup.template.times
        self.t_end = setup.template.t_end
        self.max_events = setup.template.max_events
        self.cols = self.loop.columns()
        self.done = np.zeros(N, dtype=bool)
        self.status = ["completed"] * N
        self.n_events = np.zeros(N, dtype=int)
        self.switches = [[] for _ in range(N)]
        self.breaks = setup.signals.breakpoints(self.t_end, N)
        self.t_stop = np.full(N, np.nan)
        self.x_stop = np.full((N, self.nx), np.nan)
        self.modes_stop = np.zeros((N, 2, self.m), dtype=np.int8)
        self.x0, self.modes = self._initial_states()
        self.t0 = np.zeros(N)
        self.states = np.full((N, T, self.nx), np.nan)
        self.out_modes = np.zeros((N, T, 2, self.m), dtype=np.int8)
        self.states[:, 0], self.out_modes[:, 0] = self.x0, self.modes
        self.active = self._active_columns(np.arange(N))
        self.bar, self._progress_t, self._reported = bar, np.zeros(N), 0

    def _initial_states(self):
        s, N = self.setup, self.setup.n_runs
        if s.u0 is None and not self.loop.base.rate_channels.any():
            try:
                return self._memoryless_initial_states()
            except (InputError, PlantCodeError, IntegrationError):
                pass  # run by run below: the failing run raises with its own message
        x0, modes = np.empty((N, self.nx)), np.empty((N, 2, self.m), dtype=int)
        for i in range(N):
            v = self.loop.view(np.array([i]))
            x0[i], modes[i] = v.initial_state(s.e0[i], s.u_int0[i], None if s.u0 is None else s.u0[i])
        return x0, modes

    def _memoryless_initial_states(self):
        """:meth:`Loop.initial_state` of every run at once for an actuator without rate limits (no modes to settle):
        ``y(0) = sat(u_cmd(0))``, every channel tracking."""
        s, N, lay = self.setup, self.setup.n_runs, self.loop.base.layout
        x0 = np.zeros((N, self.nx))
        x0[:, lay.e], x0[:, lay.u_int] = s.e0, s.u_int0
        modes = np.zeros((N, 2, self.m), dtype=int)
        x0[:, lay.y] = self.loop.view(np.arange(N)).signals(np.zeros(N), x0, modes).r
        return x0, modes

    def _active_columns(self, rows):
        """Which columns are surfaces of the rows' current modes (:func:`actuator_surfaces`, per distinct modes)."""
        out = np.zeros((rows.size, len(self.cols)), dtype=bool)
        base = self.loop.base
        index = {(j, id(s)): c for c, (j, s) in enumerate(self.cols)}
        flat = self.modes[rows].reshape(rows.size, -1)
        patterns, inverse = np.unique(flat, axis=0, return_inverse=True)
        for k, pat in enumerate(patterns):
            on = [index[(j, id(s))] for j, s in actuator_surfaces(base.actuator, pat.reshape(2, self.m))]
            out[np.nonzero(inverse.reshape(-1) == k)[0][:, None], on] = True
        bound = np.isfinite(self.setup.e_bound[rows])
        for c, (_, s) in enumerate(self.cols):
            if s == "diverged":
                out[:, c] = bound
            elif isinstance(s, LeftBox):
                out[:, c] = True
        return out

    # ------------------------------------------------------------ the vector field, guarded per run
    def evaluate(self, t, X, rows, surfaces=False):
        finite = np.isfinite(X).all(axis=1)
        good = finite & ~self.done[rows]
        if good.all():  # the usual case: every row evaluates
            sig, ok = self._signals(t, X, rows, np.arange(rows.size))
            if ok.size == rows.size:
                view = self.loop.view(rows)
                return view.derivative(sig), (self._surface_values(view, sig, X, rows) if surfaces else None)
        else:
            bad = np.nonzero(~finite)[0]
            self._fail_rows(rows[bad], [_not_finite(t[i], X[i], self.loop.base.layout) for i in bad])
            ok = np.nonzero(good)[0]
            sig, ok = self._signals(t[ok], X[ok], rows[ok], ok) if ok.size else (None, ok)
        dX = np.full((rows.size, self.nx), np.nan)
        G = np.full((rows.size, len(self.cols)), np.inf) if surfaces else None
        if ok.size:  # the rows that evaluated, among the given ones
            view = self.loop.view(rows[ok])
            dX[ok] = view.derivative(sig)
            if surfaces:
                G[ok] = self._surface_values(view, sig, X[ok], rows[ok])
        return dX, G

    def _signals(self, t, X, rows, idx):
        """Signals of the rows that can be evaluated; a row where the plant fails is ended with the message."""
        try:
            return self.loop.view(rows).signals(t, X, self.modes[rows]), idx
        except (InputError, PlantCodeError, IntegrationError) as exc:
            if rows.size == 1:
                self._fail_rows(rows, [str(exc).splitlines()[0].removeprefix("simulate: ")])
                return None, idx[:0]
        half = rows.size // 2
        parts = [self._signals(t[s], X[s], rows[s], idx[s]) for s in (slice(0, half), slice(half, None))]
        parts = [(sg, ix) for sg, ix in parts if ix.size]
        if not parts:
            return None, idx[:0]
        keep = np.concatenate([ix for _, ix in parts])
        sub = np.isin(idx, keep)
        return self.loop.view(rows[sub]).signals(t[sub], X[sub], self.modes[rows[sub]]), idx[sub]

    def _surface_values(self, view, sig, X, rows):
        lay = view.layout
        point = SurfacePoint(
            r=sig.r.T,
            r_dot=sig.r_dot.T,
            u_cmd=sig.u_cmd.T,
            y=X[:, lay.y].T,
            e=X[:, lay.e].T,
            modes=np.moveaxis(self.modes[rows], 0, -1),
        )
        act = self.active[rows]
        G = np.full(act.shape, np.inf)
        for c, (j, s) in enumerate(self.cols):
            on = act[:, c]
            if on.any():
                surface = view.diverged if s == "diverged" else s
                G[:, c] = np.where(on, surface.value(view.actuator, j, point), np.inf)
        return G

    # ------------------------------------------------------------ segments, events, outputs
    def stop_times(self, t, rows):
        b = self.breaks[rows]
        nxt = np.where(b > t[:, None], b, np.inf).min(axis=1, initial=np.inf)
        return np.minimum(nxt, self.t_end)

    def record(self, rows, tidx, X):
        self.states[rows, tidx] = X
        self.out_modes[rows, tidx] = self.modes[rows]

    def crossed(self, rows, t, X, cols):
        X = X.copy()
        switched = []
        for k, (i, c) in enumerate(zip(rows, cols)):
            j, s = self.cols[int(c)]
            if s == "diverged" or getattr(s, "ends_run", False):
                why = Diverged(float(self.setup.e_bound[i])).reason(t[k]) if s == "diverged" else s.reason(t[k])
                self._end(i, t[k], X[k], why)
                continue
            self.n_events[i] += 1
            if self.n_events[i] > self.max_events:
                self._fail_rows([i], [f"more than {self.max_events} actuator events by t = {t[k]:.6g} s (chattering)"])
                continue
            old = int(self.modes[i, 0, j])
            modes, X[k] = self.loop.view(np.array([i])).switch(t[k], X[k], self.modes[i], j, s)
            self.modes[i] = modes
            if s.logged or modes[0, j] != old:
                self.switches[i].append(
                    {"t": float(t[k]), "channel": int(j), "event": s.name, "from": old, "to": int(modes[0, j])}
                )
            switched.append(i)
        if switched:  # the surfaces of the new modes, for all switched rows at once (per-row calls cost 10 %)
            switched = np.asarray(switched, dtype=int)
            self.active[switched] = self._active_columns(switched)
        return X

    def reached(self, rows, t, X):
        X = X.copy()
        end = t >= self.t_end
        self.done[rows[end]] = True
        self._progress(rows[end], self.t_end)
        if self.loop.base.rate_channels.any():  # the modes may change where w is not smooth
            going = np.nonzero(~end)[0]
            for k in going:
                i = rows[k]
                self.modes[i], X[k] = self.loop.view(np.array([i])).settle_modes(t[k], X[k], self.modes[i])
            if going.size:
                self.active[rows[going]] = self._active_columns(rows[going])
        return X

    def _end(self, i, t, x, reason):
        self.status[i] = reason
        self.t_stop[i], self.x_stop[i], self.modes_stop[i] = t, x, self.modes[i]
        self.done[i] = True
        self._progress([i], self.t_end)

    def fail(self, rows, message):
        self._fail_rows(rows, [message(int(i)) for i in rows])

    def _fail_rows(self, rows, messages):
        for i, msg in zip(rows, messages):
            if not self.done[i]:
                self.status[i] = f"failed: {msg}"
                self.done[i] = True
                self._progress([i], self.t_end)

    def progress(self, t, rows):
        self._progress_t[rows] = t
        self._report()

    def _progress(self, rows, t):
        self._progress_t[np.asarray(rows, dtype=int)] = t
        self._report()

    def _report(self):
        if self.bar is None:
            return
        done = int(self._progress_t.sum() / self.t_end)  # runs' worth of simulated time
        if done > self._reported:
            self.bar.update(done - self._reported)
            self._reported = done


def _not_finite(t, x, layout):
    return f"the state is not finite at t = {float(t):.6g} s (e = {x[layout.e].tolist()}): the integration diverged"
