"""The interface of the batched integrators: N runs integrated together, each with its own steps and events.

A :class:`BatchIntegrator` solves a :class:`BatchProblem` (what :func:`mimopi.simulate_many` builds from the loop)
and is also an :class:`Integrator`: ``integrate(segment)`` solves one segment as a batch of one run, so the same
object serves :func:`mimopi.simulate`.
"""

from __future__ import annotations

import numpy as np

from ._integrator import Integrator, SegmentSolution

_EPS = np.finfo(float).eps


class BatchProblem:
    """N runs of ``dx/dt = F_i(t, x)`` with switching surfaces, as a batched integrator sees them.

    Every run starts at ``t0[i]``, ``x0[i]`` and is integrated to its next stop (``stop_times``: a
    breakpoint of its disturbance or the horizon); a surface whose value falls through zero is an
    event, handed to :meth:`crossed` (which switches the run's modes or ends it); a run that reaches
    its stop is handed to :meth:`reached`. Each restarts from what those return, as a new segment. A
    run whose vector field cannot be evaluated is ended by the problem itself (``done``).

    Attributes
    ----------
    n_runs, nx : int
    controlled : ndarray of bool (nx,)
        Components under the error control.
    t0 : ndarray (N,)
    x0 : ndarray (N, nx)
    times : ndarray (T,)
        Output times; :meth:`record` receives the state at each one a run passes (after ``t0``).
    done : ndarray of bool (N,)
        Runs that have ended (reached the horizon, ended by an event, or failed).
    """

    n_runs = 0
    nx = 0
    controlled = None
    t0 = None
    x0 = None
    times = None
    done = None

    def evaluate(self, t, X, rows, surfaces=False):
        """``(dx/dt, surface values or None)`` of runs ``rows`` at (t, X) (k rows each; inactive surfaces +inf).

        A row the problem cannot evaluate is ended (``done``) and returned as NaN.
        """
        raise NotImplementedError  # pragma: no cover - interface

    def surfaces(self, t, X, rows):
        """The surface values alone (k, E)."""
        return self.evaluate(t, X, rows, surfaces=True)[1]

    def stop_times(self, t, rows):
        """Where the segment of each run ``rows`` that starts at ``t`` ends (k,)."""
        raise NotImplementedError  # pragma: no cover - interface

    def record(self, rows, tidx, X):
        """The state ``X`` (k, nx) of runs ``rows`` at the output times ``times[tidx]``."""
        raise NotImplementedError  # pragma: no cover - interface

    def crossed(self, rows, t, X, cols):
        """Surface ``cols[i]`` of run ``rows[i]`` fell through zero at ``t[i]``, ``X[i]``.

        Returns the states to go on from (k, nx); the runs that end here are marked ``done``.
        """
        raise NotImplementedError  # pragma: no cover - interface

    def reached(self, rows, t, X):
        """Runs ``rows`` reached their stop; returns the states to go on from (the runs at the horizon are done)."""
        raise NotImplementedError  # pragma: no cover - interface

    def fail(self, rows, message):
        """End runs ``rows`` with ``message(i)`` (the integration cannot go on)."""
        raise NotImplementedError  # pragma: no cover - interface

    def progress(self, t, rows):
        """The integrator's time of runs ``rows`` after a step (default: nothing)."""


class BatchIntegrator(Integrator):
    """Base class of the batched integrators of :func:`mimopi.simulate_many` (strategy objects).

    A subclass implements :meth:`integrate_many` and sets ``name``. It is an :class:`Integrator` as well:
    :meth:`integrate` solves one segment as a batch of one run.

    See Also
    --------
    BatchRK, BatchRK4, simulate_many

    Examples
    --------
    >>> import mimopi as mp
    >>> isinstance(mp.BatchRK("DOP853"), mp.BatchIntegrator), mp.BatchRK4().name
    (True, 'RK4')
    """

    def integrate_many(self, problem):  # pragma: no cover - interface
        """Integrate every run of ``problem`` to its end.

        Parameters
        ----------
        problem : BatchProblem
            The runs, their vector field, switching surfaces, stops and output times.
        """
        raise NotImplementedError

    def integrate(self, segment):
        """Integrate one segment (a batch of one run) until ``t1`` or the first event.

        Parameters
        ----------
        segment : Segment
            The vector field, its switching surfaces, the start and the output times.

        Returns
        -------
        SegmentSolution
        """
        problem = _SegmentProblem(segment)
        self.integrate_many(problem)
        return problem.solution()


class _SegmentProblem(BatchProblem):
    """One :class:`Segment` as a batch of one run: the first event or ``t1`` ends it."""

    def __init__(self, segment):
        self.segment = segment
        self.n_runs, self.nx = 1, segment.x0.size
        self.controlled = segment.controlled
        self.t0 = np.array([segment.t0])
        self.x0 = segment.x0[None].astype(float)
        self.times = segment.t_out
        self.done = np.zeros(1, dtype=bool)
        self._out_t, self._out_x = [], []
        self._end = None

    def evaluate(self, t, X, rows, surfaces=False):
        seg = self.segment
        dX = np.array([seg.rhs(float(ti), xi) for ti, xi in zip(t, X)])
        if not surfaces:
            return dX, None
        if seg.n_events == 0:
            return dX, np.full((len(rows), 0), np.inf)
        return dX, np.array([seg.events(float(ti), xi) for ti, xi in zip(t, X)])

    def stop_times(self, t, rows):
        return np.full(len(rows), self.segment.t1)

    def record(self, rows, tidx, X):
        self._out_t.extend(self.times[tidx].tolist())
        self._out_x.extend(X)

    def crossed(self, rows, t, X, cols):
        self._end = (float(t[0]), X[0].copy(), int(cols[0]))
        self.done[:] = True
        return X

    def reached(self, rows, t, X):
        self._end = (float(t[0]), X[0].copy(), None)
        self.done[:] = True
        return X

    def fail(self, rows, message):
        from ..exceptions import IntegrationError

        raise IntegrationError(f"simulate: {message(int(rows[0]))}")

    def solution(self):
        t_end, x_end, event = self._end
        x = np.array(self._out_x, dtype=float).reshape(len(self._out_t), self.nx)
        return SegmentSolution(np.array(self._out_t, dtype=float), x, t_end, x_end, event)


def bracketed_roots(fun, a, b, fa, fb, xtol=4 * _EPS, rtol=4 * _EPS, maxiter=200):
    """Roots of k scalar functions, each bracketed: ``fun(x, which) -> (k',)`` with ``fa >= 0 >= fb`` (vectorised).

    Chandrupatla's method (Chandrupatla 1997; Scherer, *Computational Physics*, 2010): inverse quadratic
    interpolation through the last three points where it is safe (the points' values are monotone enough
    for the interpolant to stay inside the bracket), bisection otherwise, a secant step first; a point is
    never closer to an end than the tolerance, so the bracket closes once the estimate is accurate. It
    stops when a bracket is narrower than ``xtol + rtol |x|``. ``which`` are the indices of the functions
    still evaluated (a NaN counts as above zero). Returns the end on the side where the value has fallen to
    zero or below (k,). On the smooth switching functions of an actuator it needs about half the
    evaluations of Illinois' regula falsi safeguarded by bisection.
    """
    x1, x2, f1, f2 = (np.array(v, dtype=float) for v in (b, a, fb, fa))  # x1 the newest point, x2 the other end
    x3, f3 = x2.copy(), f2.copy()  # the point dropped last from the bracket
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(f1 / (f1 - f2), 0.0, 1.0)  # the secant step from x1 towards x2
    t = np.where(np.isfinite(t), t, 0.5)
    at_a = f2 == 0.0  # a root at a: a is the answer (as at b, which is x1)
    todo = np.nonzero((f1 != 0.0) & ~at_a)[0]
    for _ in range(maxiter):
        lo, hi = np.minimum(x1[todo], x2[todo]), np.maximum(x1[todo], x2[todo])
        wide = hi - lo > xtol + rtol * np.abs(hi)
        todo, lo, hi = todo[wide], lo[wide], hi[wide]
        if todo.size == 0:
            break
        X1, X2, F1, F2 = x1[todo], x2[todo], f1[todo], f2[todo]
        x = X1 + t[todo] * (X2 - X1)
        tol = 0.5 * (xtol + rtol * np.abs(x))
        x = np.clip(x, lo + tol, hi - tol)
        fx = np.asarray(fun(x, todo), dtype=float)
        same = (fx <= 0.0) == (F1 <= 0.0)  # x replaces x1's end of the bracket, else x2's
        x3[todo], f3[todo] = np.where(same, X1, X2), np.where(same, F1, F2)
        x2[todo], f2[todo] = np.where(same, X2, X1), np.where(same, F2, F1)
        x1[todo], f1[todo] = x, fx
        t[todo] = _next_step(x1[todo], x2[todo], x3[todo], f1[todo], f2[todo], f3[todo])
        todo = todo[fx != 0.0]
    return np.where(at_a, a, np.where(f1 <= 0.0, x1, x2))


def _next_step(x1, x2, x3, f1, f2, f3):
    """Chandrupatla's step (a fraction of the way from x1 to x2): inverse quadratic interpolation where safe, else 1/2."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        xi = (x1 - x2) / (x3 - x2)
        phi = (f1 - f2) / (f3 - f2)
        safe = (1.0 - np.sqrt(1.0 - xi) < phi) & (phi < np.sqrt(xi))
        t = f1 / (f2 - f1) * f3 / (f2 - f3) + (x3 - x1) / (x2 - x1) * f1 / (f3 - f1) * f2 / (f3 - f2)
    return np.where(safe & np.isfinite(t), np.clip(t, 0.0, 1.0), 0.5)
