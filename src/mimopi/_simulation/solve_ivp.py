"""The ``scipy.integrate.solve_ivp`` methods as one integrator."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._validation import as_positive_float, check_choice
from ..exceptions import IntegrationError
from ._integrator import Integrator, SegmentSolution

_HUGE_ATOL = 1e30  # tolerance that takes a component out of the step-size control
_TINY = np.finfo(float).tiny
#: Relative time after a segment's start in which an event that starts on its surface is not taken.
START_WINDOW = 1e-9


def as_max_step(value):
    """solve_ivp's ``max_step``: inf (no bound) or a positive number."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and value == np.inf:
        return np.inf
    return as_positive_float(value, "max_step")


def error_control_tolerances(rtol, atol, controlled):
    """(rtol, atol per component) that make an RMS error norm over all components the norm of the ``controlled``
    ones alone: the others get a huge atol, the tolerances shrink by ``sqrt(share of controlled components)``."""
    scale = math.sqrt(controlled.sum() / controlled.size)
    return rtol * scale, np.where(controlled, atol * scale, _HUGE_ATOL)  # a scalar rtol: Radau needs one


#: The explicit methods: on a stiff plant their step collapses to the fastest mode's time scale.
_EXPLICIT = ("RK45", "RK23", "DOP853")

#: Right-hand-side evaluations an explicit integration may need for one segment before it is stopped.
MAX_RHS_CALLS = 2_000_000


class _StiffnessWatch:
    """The segment's right-hand side, counting its calls: when the pace so far projects more than
    :data:`MAX_RHS_CALLS` for the segment, the plant is stiff for an explicit method (its step has
    collapsed), and the run stops with a message naming an implicit method instead of running for minutes."""

    def __init__(self, segment, method):
        self.segment, self.method = segment, method
        self.calls, self.t_far = 0, segment.t0

    def __call__(self, t, x):
        self.calls += 1
        self.t_far = max(self.t_far, t)
        if self.calls % 5000 == 0:
            self._check()
        return self.segment.rhs(t, x)

    def _check(self):
        seg = self.segment
        done, span = self.t_far - seg.t0, seg.t1 - seg.t0
        projected = self.calls * span / done if done > 0 else float("inf")
        step = 6 * done / self.calls  # RK45 and DOP853 evaluate 6 and 12 times a step: the order of magnitude
        if looks_stiff(projected, step, span):
            raise IntegrationError(
                f"simulate: {stiffness_message(self.method, step, span, self.calls, done, projected)}; use an "
                "implicit one (method='Radau' or 'BDF', CLI --method Radau)"
            )


def looks_stiff(projected, step, span):
    """Whether an explicit integration's pace (``projected`` evaluations for the segment, steps of ``step`` s
    on a ``span`` s segment) says its step has collapsed on a stiff plant (elementwise for arrays)."""
    return (projected > MAX_RHS_CALLS) & (step < 1e-4 * span)


def stiffness_message(method, step, span, calls, done, projected):
    """What an explicit integration stopped by the stiffness watch says (the caller adds what to use instead)."""
    return (
        f"{method} is taking steps of about {step:.2g} s for a {span:.3g} s horizon ({calls} evaluations for "
        f"{done:.3g} s, about {projected:.2g} needed): the plant looks stiff for an explicit method"
    )


class SolveIVP(Integrator):
    """An adaptive ``scipy.integrate.solve_ivp`` method with event location.

    The six methods differ only inside scipy (the driver hands every one the same segment, events and
    tolerances), so they are one class with the method's name rather than six empty subclasses.

    Parameters
    ----------
    method : {"RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA"}
    rtol, atol : float
        Tolerances of the loop's states and quadratures (the actuator output is integrated exactly and
        left out of the error norm, whose RMS is rescaled to the other components).
    max_step : float
        Largest step (s); inf for no bound.

    See Also
    --------
    RK4, simulate

    Examples
    --------
    >>> import mimopi as mp
    >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=1.0, method=mp.SolveIVP("DOP853", rtol=1e-9))
    >>> tr.metadata["method"], tr.metadata["rtol"]
    ('DOP853', 1e-09)
    """

    METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

    def __init__(self, method="RK45", rtol=1e-6, atol=1e-9, max_step=np.inf):
        self.name = check_choice(method, "method", self.METHODS)
        self.rtol = as_positive_float(rtol, "rtol")
        self.atol = as_positive_float(atol, "atol")
        self.max_step = as_max_step(max_step)

    def settings(self):
        return {
            "method": self.name,
            "rtol": self.rtol,
            "atol": self.atol,
            "step": None,
            "max_step": None if self.max_step == np.inf else self.max_step,
        }

    def _events(self, seg):
        # A surface the segment starts on (y = r right after a catch, u_cmd = u_max right after crossing
        # it) is left with a positive value by construction of the new mode: the event is its *next* zero.
        # The value is rounding noise for a few ulps of t, and scipy's root search would "find" the start
        # again, event after event (a stalled run): within START_WINDOW of t0 such an event counts as
        # positive (it is located at most that late).
        t0 = seg.t0
        on_surface = seg.events(t0, seg.x0) == 0.0 if seg.n_events else np.zeros(0, dtype=bool)
        window = START_WINDOW * max(1.0, abs(t0))
        fns = []
        for i in range(seg.n_events):

            def g(t, x, i=i):
                v = seg.events(t, x)[i]
                return _TINY if (on_surface[i] and v <= 0.0 and t - t0 <= window) else v

            g.terminal = True
            g.direction = -1
            fns.append(g)
        return fns

    def integrate(self, segment):
        """Integrate one segment with ``solve_ivp``, its switching surfaces as terminal events.

        Parameters
        ----------
        segment : Segment
            The vector field, its switching surfaces, the start and the output times.

        Returns
        -------
        SegmentSolution
            The state at the output times up to the first event (located by scipy), or up to ``t1``.

        Raises
        ------
        IntegrationError
            scipy's integration failed (a step size underflow, for instance).
        """
        from scipy.integrate import solve_ivp

        rtol, atol = error_control_tolerances(self.rtol, self.atol, segment.controlled)
        fns = self._events(segment)
        rhs = segment.rhs if self.name not in _EXPLICIT else _StiffnessWatch(segment, self.name)
        sol = solve_ivp(
            rhs,
            (segment.t0, segment.t1),
            segment.x0,
            method=self.name,
            t_eval=segment.targets(),
            events=fns or None,
            rtol=rtol,
            atol=atol,
            max_step=self.max_step,
        )
        if sol.status == -1:
            where = sol.t[-1] if sol.t.size else segment.t0
            raise IntegrationError(
                f"simulate: the {self.name} integration failed near t = {where:.6g} s: {sol.message}"
            )
        t_sol = np.asarray(sol.t, dtype=float).reshape(-1)
        y_sol = (
            np.asarray(sol.y, dtype=float).reshape(segment.x0.size, t_sol.size).T
        )  # (0, nx) when no output was reached
        keep = np.isin(t_sol, segment.t_out)
        ts, xs = t_sol[keep], y_sol[keep]
        if sol.status == 1:
            t_e, i = min((float(te[0]), i) for i, te in enumerate(sol.t_events) if te.size)
            before = ts <= t_e
            return SegmentSolution(ts[before], xs[before], t_e, sol.y_events[i][0], i)
        return SegmentSolution(ts, xs, segment.t1, y_sol[-1])
