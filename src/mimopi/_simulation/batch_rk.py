"""Embedded Runge-Kutta pairs for a batch of runs: per-run error control, dense output and event location."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_float, check_choice
from ._batch_integrator import BatchIntegrator, bracketed_roots
from .solve_ivp import _TINY, START_WINDOW, as_max_step, error_control_tolerances, looks_stiff, stiffness_message

# The step-size control of scipy.integrate's explicit Runge-Kutta methods (same constants, same formulas).
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0

#: Attempted steps between two looks of the stiffness watch, and the evaluations of a segment from which its pace is
#: judged (fewer than simulate's 5000: a batch pays every attempt for all its runs; after 1000 evaluations a run that
#: projects 2 million has covered less than 1/2000 of its segment).
WATCH_EVERY, WATCH_MIN_CALLS = 16, 1000


def _tableau(method):
    """The Butcher tableau, error estimator and dense-output coefficients of scipy's class of ``method``."""
    from scipy.integrate import _ivp
    from scipy.integrate._ivp import dop853_coefficients as d8

    cls = getattr(_ivp.rk, method)
    tab = {
        "A": np.asarray(cls.A, dtype=float),
        "B": np.asarray(cls.B, dtype=float),
        "C": np.asarray(cls.C, dtype=float),
        "n_stages": int(cls.n_stages),
        "error_order": int(cls.error_estimator_order),
    }
    if method == "DOP853":
        tab.update(E3=d8.E3, E5=d8.E5, D=d8.D, A_extra=d8.A[cls.n_stages + 1 :], C_extra=d8.C[cls.n_stages + 1 :])
        tab["n_extended"] = d8.N_STAGES_EXTENDED
    else:
        tab.update(E=np.asarray(cls.E, dtype=float), P=np.asarray(cls.P, dtype=float))
        tab["n_extended"] = cls.n_stages + 1
    return tab


def _combine(weights, K):
    """``sum_s weights[s] K[s]`` over the stages (one matrix product: much faster than einsum here)."""
    k = len(weights)
    return (np.asarray(weights) @ K[:k].reshape(k, -1)).reshape(K.shape[1:])


def _rms(v):
    return np.sqrt(np.einsum("ij,ij->i", v, v) / v.shape[1])


class BatchRK(BatchIntegrator):
    """An embedded Runge-Kutta pair over a batch of runs, each with its own step size and events.

    The methods and their step-size control are those of ``scipy.integrate.solve_ivp`` (Dormand-Prince
    5(4) ``"RK45"``, Bogacki-Shampine 3(2) ``"RK23"``, Hairer's ``"DOP853"``; the same tableaus, error
    norms, initial step and step factors), vectorised over the runs: each run accepts or rejects its
    own steps, stops at its own breakpoints, and its switching surfaces are located on its own dense
    output (Chandrupatla's method to ``4 eps``), so a run agrees with :class:`SolveIVP` of the same method
    to the integration tolerance. A run that has ended drops out of the batch. As in :class:`SolveIVP`,
    the actuator output is left out of the error control.

    Parameters
    ----------
    method : {"RK45", "RK23", "DOP853"}
    rtol, atol : float
        Tolerances of the loop's states and quadratures.
    max_step : float
        Largest step (s); inf for no bound.

    See Also
    --------
    BatchRK4, simulate_many, SolveIVP

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> uav = mp.examples.uav_guidance()
    >>> runs = mp.simulate_many(uav, e0s=[[0.1, 0.05], [-0.1, 0.02]], t_end=2.0, method=mp.BatchRK("DOP853", rtol=1e-9))
    >>> one = mp.simulate(uav, e0=[0.1, 0.05], t_end=2.0, method=mp.SolveIVP("DOP853", rtol=1e-9))
    >>> bool(np.abs(runs[0].e - one.e).max() < 1e-7)
    True
    """

    METHODS = ("RK45", "RK23", "DOP853")

    def __init__(self, method="RK45", rtol=1e-6, atol=1e-9, max_step=np.inf):
        self.name = check_choice(method, "method", self.METHODS)
        self.rtol = as_positive_float(rtol, "rtol")
        self.atol = as_positive_float(atol, "atol")
        self.max_step = as_max_step(max_step)
        self._tab = _tableau(self.name)

    def settings(self):
        return {
            "method": self.name,
            "rtol": self.rtol,
            "atol": self.atol,
            "step": None,
            "max_step": None if self.max_step == np.inf else self.max_step,
        }

    def __reduce__(self):  # the tableau is rebuilt in a worker
        return (type(self), (self.name, self.rtol, self.atol, self.max_step))

    def integrate_many(self, problem):
        """Integrate every run of ``problem`` to its end (see :class:`BatchProblem`).

        Parameters
        ----------
        problem : BatchProblem
            The runs, their vector field, switching surfaces, stops and output times.
        """
        _Stepper(self, problem).run()


class _Stepper:
    """The per-run state of one batched integration and its steps."""

    def __init__(self, method, problem):
        self.m, self.pb, self.tab = method, problem, method._tab
        self.rtol, self.atol = error_control_tolerances(method.rtol, method.atol, problem.controlled)
        self.expo = -1.0 / (self.tab["error_order"] + 1)

    # ------------------------------------------------------------ segments
    def run(self):
        pb = self.pb
        N = pb.n_runs
        rows = np.arange(N)
        self.t = np.asarray(pb.t0, dtype=float).copy()
        self.x = np.asarray(pb.x0, dtype=float).copy()
        self.k_next = np.searchsorted(pb.times, self.t, side="right")
        self.f, self.g = pb.evaluate(self.t, self.x, rows, surfaces=True)
        self.h = np.zeros(N)
        self.rejected = np.zeros(N, dtype=bool)
        self.seg_t0 = self.t.copy()
        self.on_surface = np.zeros_like(self.g, dtype=bool)
        self.stop = np.zeros(N)
        self.calls = np.zeros(N)  # evaluations in the current segment (the stiffness watch)
        self._start(rows)
        attempts = 0
        while True:
            A = np.nonzero(~pb.done)[0]
            if not A.size:
                break
            self._attempt(A)
            attempts += 1
            if attempts % WATCH_EVERY == 0:
                self._watch(A[~pb.done[A]])

    def _watch(self, rows):
        """End the runs whose pace projects more evaluations for their segment than an explicit method should
        need, with steps far below its length (their step has collapsed on a stiff plant), as :class:`SolveIVP`
        stops such a run in :func:`mimopi.simulate`."""
        calls = self.calls[rows]
        done, span = self.t[rows] - self.seg_t0[rows], self.stop[rows] - self.seg_t0[rows]
        with np.errstate(divide="ignore", invalid="ignore"):
            projected = np.where(done > 0, calls * span / done, np.inf)
            step = 6 * done / calls  # as SolveIVP's watch estimates it
        stiff = (calls >= WATCH_MIN_CALLS) & looks_stiff(projected, step, span)
        if stiff.any():
            info = {
                int(i): (s, sp, int(c), d, p) for i, s, sp, c, d, p in zip(rows, step, span, calls, done, projected)
            }
            self.pb.fail(
                rows[stiff],
                lambda i: (
                    f"{stiffness_message(self.m.name, *info[i])}; use simulate with an implicit one "
                    "(method='Radau' or 'BDF')"
                ),
            )

    def _restart(self, rows):
        """New segments from the current (t, x) of ``rows`` (after an event or a stop)."""
        rows = rows[~self.pb.done[rows]]
        if rows.size:
            self.f[rows], self.g[rows] = self.pb.evaluate(self.t[rows], self.x[rows], rows, surfaces=True)
            self._start(rows)

    def _start(self, rows):
        rows = rows[~self.pb.done[rows]]
        if not rows.size:
            return
        self.seg_t0[rows] = self.t[rows]
        self.calls[rows] = 0
        # a surface the segment starts on is left with a positive value by construction (see SolveIVP)
        self.on_surface[rows] = self.g[rows] == 0.0
        self.stop[rows] = self.pb.stop_times(self.t[rows], rows)
        self.rejected[rows] = False
        self.h[rows] = self._initial_step(rows)

    def _initial_step(self, rows):
        """scipy's ``select_initial_step`` (Hairer, Norsett and Wanner, II.4), per run."""
        t0, y0, f0 = self.t[rows], self.x[rows], self.f[rows]
        length = self.stop[rows] - t0
        scale = self.atol + np.abs(y0) * self.rtol
        d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
        with np.errstate(divide="ignore", invalid="ignore"):
            h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
        h0 = np.minimum(h0, length)
        f1 = self.pb.evaluate(t0 + h0, y0 + h0[:, None] * f0, rows)[0]
        d2 = _rms((f1 - f0) / scale) / h0
        with np.errstate(divide="ignore", invalid="ignore"):
            h1 = np.where(
                (d1 <= 1e-15) & (d2 <= 1e-15),
                np.maximum(1e-6, h0 * 1e-3),
                (0.01 / np.maximum(d1, d2)) ** (1.0 / (self.tab["error_order"] + 1)),
            )
        return np.minimum.reduce([100 * h0, h1, length, np.full(rows.size, self.m.max_step)])

    # ------------------------------------------------------------ one step of every active run
    def _attempt(self, A):
        pb, tab = self.pb, self.tab
        t, h_abs, rejected = self.t[A], self.h[A], self.rejected[A]
        min_step = 10 * np.abs(np.nextafter(t, np.inf) - t)
        small = rejected & (h_abs < min_step)
        if small.any():
            pb.fail(
                A[small],
                lambda i: f"the step size fell below {10 * np.spacing(self.t[i]):.3g} s at t = {self.t[i]:.6g} s",
            )
            keep = ~small
            A, t, h_abs, rejected, min_step = A[keep], t[keep], h_abs[keep], rejected[keep], min_step[keep]
            if not A.size:
                return
        h_abs = np.where(rejected, h_abs, np.clip(h_abs, min_step, self.m.max_step))
        t_new = np.minimum(t + h_abs, self.stop[A])
        h = t_new - t
        self.calls[A] += tab["n_stages"]
        x, f = self.x[A], self.f[A]
        K = np.empty((tab["n_extended"], A.size, x.shape[1]))
        K[0] = f
        S = tab["n_stages"]
        for s in range(1, S):
            dy = _combine(tab["A"][s, :s], K[:s]) * h[:, None]
            K[s] = pb.evaluate(t + tab["C"][s] * h, x + dy, A)[0]
        y_new = x + h[:, None] * _combine(tab["B"], K[:S])
        f_new, g_new = pb.evaluate(t_new, y_new, A, surfaces=True)
        K[S] = f_new
        alive = ~pb.done[A]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            err = self._error_norm(K[: S + 1], h, self.atol + np.maximum(np.abs(x), np.abs(y_new)) * self.rtol)
            ok = alive & (err < 1.0)
            factor = np.where(err == 0.0, MAX_FACTOR, np.minimum(MAX_FACTOR, SAFETY * err**self.expo))
        bad = alive & ~ok
        self.h[A[bad]] = h[bad] * np.maximum(MIN_FACTOR, SAFETY * err[bad] ** self.expo)
        self.rejected[A[bad]] = True
        if not ok.any():
            return
        factor = np.where(rejected, np.minimum(1.0, factor), factor)
        self.h[A[ok]] = h[ok] * factor[ok]
        self.rejected[A[ok]] = False
        step = _Step(A[ok], t[ok], t_new[ok], h[ok], x[ok], y_new[ok], f_new[ok], g_new[ok], K[:, ok])
        self._accepted(step)

    def _error_norm(self, K, h, scale):
        tab = self.tab
        if "E" in tab:
            return _rms(_combine(tab["E"], K) * h[:, None] / scale)
        err5 = _combine(tab["E5"], K) / scale
        err3 = _combine(tab["E3"], K) / scale
        e5, e3 = np.einsum("ij,ij->i", err5, err5), np.einsum("ij,ij->i", err3, err3)
        denom = e5 + 0.01 * e3
        return np.where(
            (e5 == 0) & (e3 == 0), 0.0, np.abs(h) * e5 / np.sqrt(np.where(denom > 0, denom, 1.0) * scale.shape[1])
        )

    # ------------------------------------------------------------ after an accepted step
    def _accepted(self, st):
        pb, R = self.pb, st.rows
        g_old = self.g[R]
        g_new = self._windowed(st.g_new, R, st.t_new)
        fired = (g_old >= 0.0) & (g_new <= 0.0)
        event = fired.any(axis=1)
        times = pb.times
        nxt = np.minimum(self.k_next[R], times.size - 1)
        wants_output = (self.k_next[R] < times.size) & (times[nxt] <= st.t_new)
        dense = _Dense(self, st, event | wants_output)
        t_hi, col = st.t_new.copy(), np.full(R.size, -1)
        if event.any():
            t_hi[event], col[event] = self._locate(st, dense, fired, g_old, g_new, event)
        self._outputs(R, dense, t_hi)
        ev = np.nonzero(event)[0]
        reached = np.nonzero(~event & (st.t_new >= self.stop[R]))[0]
        plain = np.nonzero(~event & (st.t_new < self.stop[R]))[0]
        self.t[R[plain]] = st.t_new[plain]
        self.x[R[plain]] = st.y_new[plain]
        self.f[R[plain]] = st.f_new[plain]
        self.g[R[plain]] = g_new[plain]
        if ev.size:
            rows = R[ev]
            x_e = dense.at(ev, t_hi[ev])
            self.t[rows] = t_hi[ev]
            self.x[rows] = pb.crossed(rows, t_hi[ev], x_e, col[ev])
            self._restart(rows)
        if reached.size:
            rows = R[reached]
            self.t[rows] = st.t_new[reached]
            self.x[rows] = pb.reached(rows, st.t_new[reached], st.y_new[reached])
            self._restart(rows)
        pb.progress(self.t[R], R)

    def _windowed(self, g, rows, t):
        """Surface values with the start-of-segment rule: a surface the segment started on counts as positive
        for ``START_WINDOW`` after the start (it is left by construction; the value is rounding noise)."""
        if not g.size:
            return g
        t0 = self.seg_t0[rows]
        near = (t - t0) <= START_WINDOW * np.maximum(1.0, np.abs(t0))
        return np.where(self.on_surface[rows] & (g <= 0.0) & near[:, None], _TINY, g)

    def _locate(self, st, dense, fired, g_old, g_new, event):
        """(time, surface) of the first crossing in the step of each run with an event."""
        pos, col = np.nonzero(fired)
        R = st.rows

        def value(tau, sub):
            p, c = pos[sub], col[sub]
            X = dense.at(p, tau)
            g = self.pb.surfaces(tau, X, R[p])[np.arange(sub.size), c][:, None]
            onsurf = self.on_surface[R[p], c][:, None]
            return self._windowed_pairs(g, onsurf, R[p], tau)[:, 0]

        roots = bracketed_roots(value, st.t[pos], st.t_new[pos], g_old[pos, col], g_new[pos, col])
        # the earliest root of each run (ties: the first surface, as solve_ivp orders them)
        order = np.lexsort((col, roots, pos))
        first = order[np.r_[True, pos[order][1:] != pos[order][:-1]]]
        return roots[first], col[first]

    def _windowed_pairs(self, g, onsurf, rows, t):
        t0 = self.seg_t0[rows]
        near = (t - t0) <= START_WINDOW * np.maximum(1.0, np.abs(t0))
        return np.where(onsurf & (g <= 0.0) & near[:, None], _TINY, g)

    def _outputs(self, R, dense, t_hi):
        """Record the output times each run passed in its step (up to its event, if any)."""
        times = self.pb.times
        k0 = self.k_next[R]
        k1 = np.searchsorted(times, t_hi, side="right")
        counts = np.maximum(k1 - k0, 0)
        if counts.any():
            pos = np.repeat(np.arange(R.size), counts)
            tidx = np.repeat(k0, counts) + (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts))
            self.pb.record(R[pos], tidx, dense.at(pos, times[tidx]))
        self.k_next[R] = np.maximum(k1, k0)


class _Step:
    """An accepted step of some runs (positions within the batch's active rows)."""

    def __init__(self, rows, t, t_new, h, y_old, y_new, f_new, g_new, K):
        self.rows, self.t, self.t_new, self.h = rows, t, t_new, h
        self.y_old, self.y_new, self.f_new, self.g_new, self.K = y_old, y_new, f_new, g_new, K


class _Dense:
    """The dense output of an accepted step, for the runs that need it (scipy's interpolants)."""

    def __init__(self, stepper, st, need):
        self.st, self.tab = st, stepper.tab
        self.idx = np.full(st.rows.size, -1)
        sel = np.nonzero(need)[0]
        self.idx[sel] = np.arange(sel.size)
        if not sel.size:
            return
        K, h = st.K[:, sel], st.h[sel]
        if "P" in self.tab:
            self.Q = np.tensordot(K[: self.tab["n_stages"] + 1], self.tab["P"], axes=(0, 0))  # (k, n, p)
            return
        tab, S = self.tab, self.tab["n_stages"]
        t0, y0 = st.t[sel], st.y_old[sel]
        rows = st.rows[sel]
        for s, (a, c) in enumerate(zip(tab["A_extra"], tab["C_extra"]), start=S + 1):
            dy = _combine(a[:s], K[:s]) * h[:, None]
            K[s] = stepper.pb.evaluate(t0 + c * h, y0 + dy, rows)[0]
        dy = st.y_new[sel] - y0
        f_old, f_new = K[0], st.f_new[sel]
        F = np.empty((7,) + dy.shape)
        F[0] = dy
        F[1] = h[:, None] * f_old - dy
        F[2] = 2 * dy - h[:, None] * (f_new + f_old)
        F[3:] = h[None, :, None] * np.einsum("ds,skn->dkn", tab["D"], K)
        self.F = F

    def at(self, pos, tau):
        """The states of the step's runs ``pos`` (positions) at the times ``tau``."""
        st = self.st
        j = self.idx[pos]
        t0, h, y0 = st.t[pos], st.h[pos], st.y_old[pos]
        x = ((tau - t0) / h)[:, None]
        if "P" in self.tab:
            Q = self.Q[j]
            powers = np.cumprod(np.repeat(x, Q.shape[2], axis=1), axis=1)
            return y0 + h[:, None] * np.matmul(Q, powers[:, :, None])[:, :, 0]
        y = np.zeros_like(y0)
        for i, f in enumerate(self.F[::-1]):
            y += f[j]
            y *= x if i % 2 == 0 else 1 - x
        return y + y0
