"""The classical fixed-step RK4 for a batch of runs, landing on every output time, with bracketed events."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_float
from ._batch_integrator import BatchIntegrator, bracketed_roots
from .rk4 import _rk4_step


class BatchRK4(BatchIntegrator):
    """Classical RK4 with a fixed step over a batch of runs: :class:`RK4`, run by run, vectorised.

    Every run steps at most ``step``, shortened to land exactly on each output time and on its own
    breakpoints; an event is bracketed by the sign of its surface at the two ends of a step and located
    on the length of a partial RK4 step (Chandrupatla's method; :class:`RK4` uses brentq).

    Parameters
    ----------
    step : float, optional
        Step (s); default the run's output spacing.

    See Also
    --------
    BatchRK, simulate_many, RK4

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> runs = mp.simulate_many(uav, e0s=[[0.1, 0.05], [-0.1, 0.02]], t_end=1.0, method=mp.BatchRK4(0.005))
    >>> one = mp.simulate(uav, e0=[-0.1, 0.02], t_end=1.0, method=mp.RK4(0.005))
    >>> bool(np.abs(runs[1].u - one.u).max() < 1e-9)
    True
    """

    name = "RK4"

    def __init__(self, step=None):
        self.step = None if step is None else as_positive_float(step, "step")

    def for_output_spacing(self, spacing):
        return self if self.step is not None else BatchRK4(spacing)

    def settings(self):
        return {"method": self.name, "rtol": None, "atol": None, "step": self.step, "max_step": None}

    def integrate_many(self, problem):
        """Integrate every run of ``problem`` to its end with fixed RK4 steps (see :class:`BatchProblem`).

        Parameters
        ----------
        problem : BatchProblem
            The runs, their vector field, switching surfaces, stops and output times.
        """
        _FixedStepper(self.step, problem).run()


class _FixedStepper:
    def __init__(self, step, problem):
        self.h, self.pb = step, problem

    def run(self):
        pb = self.pb
        N = pb.n_runs
        rows = np.arange(N)
        self.t = np.asarray(pb.t0, dtype=float).copy()
        self.x = np.asarray(pb.x0, dtype=float).copy()
        self.k_next = np.searchsorted(pb.times, self.t, side="right")
        self.g = pb.surfaces(self.t, self.x, rows)
        self.stop = pb.stop_times(self.t, rows)
        self.left = np.zeros(N, dtype=int)  # substeps left to the current target
        self.sub = np.zeros(N)
        self.target = np.zeros(N)
        while True:
            A = np.nonzero(~pb.done)[0]
            if not A.size:
                break
            self._plan(A[self.left[A] == 0])
            self._step(A)

    def _plan(self, rows):
        """The next target (output time or stop) of ``rows`` and the substeps to it, as :class:`RK4` plans them."""
        if not rows.size:
            return
        times = self.pb.times
        nxt = np.where(self.k_next[rows] < times.size, times[np.minimum(self.k_next[rows], times.size - 1)], np.inf)
        target = np.minimum(nxt, self.stop[rows])
        span = target - self.t[rows]
        nsub = np.maximum(1, np.ceil(span / self.h - 1e-9)).astype(int)
        self.target[rows], self.left[rows], self.sub[rows] = target, nsub, span / nsub

    def _rhs(self, rows):
        return lambda t, X: self.pb.evaluate(t[:, 0], X, rows)[0]

    def _step(self, A):
        pb = self.pb
        t, x = self.t[A], self.x[A]
        t_new = np.where(self.left[A] == 1, self.target[A], t + self.sub[A])
        dt = t_new - t
        x_new = _rk4_step(self._rhs(A), t[:, None], x, dt[:, None])
        g_new = pb.surfaces(t_new, x_new, A)
        alive = ~pb.done[A]
        g_prev = self.g[A]
        fired = ((g_prev >= 0) & (g_new < 0)) | ((g_prev > 0) & (g_new == 0))
        event = fired.any(axis=1) & alive
        if event.any():
            self._events(A, event, fired, t, x, dt, g_prev, g_new)
        go = np.nonzero(alive & ~event)[0]
        rows = A[go]
        self.t[rows], self.x[rows], self.g[rows] = t_new[go], x_new[go], g_new[go]
        self.left[rows] -= 1
        landed = rows[self.left[rows] == 0]
        if landed.size:
            self._landed(landed)
        pb.progress(self.t[A], A)

    def _landed(self, rows):
        """Runs on their target: an output time is recorded, a stop is handed to the problem."""
        pb, times = self.pb, self.pb.times
        k = self.k_next[rows]
        out = (k < times.size) & (times[np.minimum(k, times.size - 1)] == self.t[rows])
        if out.any():
            pb.record(rows[out], k[out], self.x[rows[out]])
            self.k_next[rows[out]] += 1
        stopped = rows[self.t[rows] >= self.stop[rows]]
        if stopped.size:
            self.x[stopped] = pb.reached(stopped, self.t[stopped], self.x[stopped])
            self._restart(stopped)

    def _restart(self, rows):
        rows = rows[~self.pb.done[rows]]
        if rows.size:
            self.g[rows] = self.pb.surfaces(self.t[rows], self.x[rows], rows)
            self.stop[rows] = self.pb.stop_times(self.t[rows], rows)
            self.left[rows] = 0

    def _events(self, A, event, fired, t, x, dt, g_prev, g_new):
        """Locate the first crossing in the step of each run with an event, as fractions of the step."""
        pos, col = np.nonzero(fired & event[:, None])
        rows = A[pos]

        def along(theta, sub):
            p = pos[sub]
            th = np.asarray(theta, dtype=float)
            xt = _rk4_step(self._rhs(A[p]), t[p][:, None], x[p], (th * dt[p])[:, None])
            xt = np.where((th > 0)[:, None], xt, x[p])
            return self.pb.surfaces(t[p] + th * dt[p], xt, A[p])[np.arange(sub.size), col[sub]]

        lo = np.zeros(pos.size)
        f_lo = g_prev[pos, col].astype(float)
        theta = np.full(pos.size, np.nan)
        start_on = f_lo == 0
        if start_on.any():  # starting on the surface: the event is the next zero, after the value has been positive
            lo, f_lo, theta = _leave_surface(along, start_on, lo, f_lo, theta)
        todo = np.isnan(theta)
        if todo.any():
            idx = np.nonzero(todo)[0]
            theta[idx] = bracketed_roots(
                lambda th, sub: along(th, idx[sub]),
                lo[idx],
                np.ones(idx.size),
                f_lo[idx],
                g_new[pos[idx], col[idx]],
                xtol=1e-15,
            )
        order = np.lexsort((col, theta, pos))
        first = order[np.r_[True, pos[order][1:] != pos[order][:-1]]]
        p, th = pos[first], theta[first]
        x_e = np.where((th > 0)[:, None], _rk4_step(self._rhs(A[p]), t[p][:, None], x[p], (th * dt[p])[:, None]), x[p])
        t_e = t[p] + th * dt[p]
        self.t[rows[first]] = t_e
        self.x[rows[first]] = self.pb.crossed(rows[first], t_e, x_e, col[first])
        self._restart(rows[first])


def _leave_surface(along, start_on, lo, f_lo, theta):
    """For pairs that start on their surface: the first ``0.5^k`` (k = 1..40) where the value is positive; the
    event is at once (theta = 0) when there is none."""
    idx = np.nonzero(start_on)[0]
    found = np.zeros(idx.size, dtype=bool)
    for th in 0.5 ** np.arange(1, 41):
        left = np.nonzero(~found)[0]
        if not left.size:
            break
        v = along(np.full(left.size, th), idx[left])
        pos = v > 0
        lo[idx[left[pos]]], f_lo[idx[left[pos]]] = th, v[pos]
        found[left[pos]] = True
    theta[idx[~found]] = 0.0
    return lo, f_lo, theta
