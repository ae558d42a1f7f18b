"""The actuator of each input channel as a hybrid automaton: its modes and the surfaces that switch them.

A rate-limited channel *tracks* its command ``r = sat(u_cmd)`` (``u = r``) or *slews* at a rate limit until
its output meets the command again; while tracking it also records on which side of the magnitude limits
the command is. Every switch is an event: a surface whose value falls through zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Actuator modes of a channel (row 0 of the (2, m) mode array; row 1 is the side of the magnitude limits).
TRACKING, SLEW_UP, SLEW_DOWN = 0, 1, -1


@dataclass(frozen=True, eq=False)
class Actuator:
    """Magnitude and rate limits per channel (infinite where a channel has none)."""

    u_min: np.ndarray
    u_max: np.ndarray
    du_min: np.ndarray
    du_max: np.ndarray

    @classmethod
    def from_limits(cls, limits, m):
        """The actuator of a :class:`~mimopi.Limits`, or an unlimited one for None."""
        if limits is None:
            inf = np.full(m, np.inf)
            return cls(-inf, inf, -inf, inf)
        return cls(limits.u_min, limits.u_max, limits.du_min, limits.du_max)

    @property
    def rate_channels(self):
        """Channels with a rate limit (the only ones with a hybrid state)."""
        return np.isfinite(self.du_min) | np.isfinite(self.du_max)

    def side_of(self, u_cmd):
        """+1 above the magnitude limits, -1 below, 0 inside."""
        return np.where(u_cmd > self.u_max, 1, np.where(u_cmd < self.u_min, -1, 0))


@dataclass(frozen=True, eq=False)
class SurfacePoint:
    """What a switching surface is evaluated on: one point of the loop."""

    r: np.ndarray  # sat(u_cmd)
    r_dot: np.ndarray
    u_cmd: np.ndarray
    y: np.ndarray  # the rate limiter's output
    e: np.ndarray
    modes: np.ndarray


class Surface:
    """A kind of switching surface. ``value`` falls through zero where the event happens; ``switch``
    writes the new modes (and the actuator output ``y``) into the copies it is given."""

    name = ""
    #: A switch of the rate limiter itself (logged in the trajectory's metadata).
    logged = False
    #: The event ends the run (no switch); ``reason(t)`` is then the run's status.
    ends_run = False

    def value(self, actuator, j, point):  # pragma: no cover - interface
        raise NotImplementedError

    def switch(self, actuator, j, point, y, modes):  # pragma: no cover - interface
        raise NotImplementedError


class _RateReached(Surface):
    """Tracking: dr/dt reaches the upper (``hi``) or the lower (``lo``) rate limit; the channel slews."""

    logged = True

    def __init__(self, name, mode):
        self.name, self.mode = name, mode

    def value(self, actuator, j, point):
        if self.mode == SLEW_UP:
            return actuator.du_max[j] - point.r_dot[j]
        return point.r_dot[j] - actuator.du_min[j]

    def switch(self, actuator, j, point, y, modes):
        y[j] = point.r[j]  # the switching point: u = r
        modes[0, j], modes[1, j] = self.mode, 0


class _MagnitudeLeft(Surface):
    """Tracking inside the magnitude limits: the command crosses the upper or the lower one."""

    def __init__(self, name, side):
        self.name, self.side = name, side

    def value(self, actuator, j, point):
        if self.side > 0:
            return actuator.u_max[j] - point.u_cmd[j]
        return point.u_cmd[j] - actuator.u_min[j]

    def switch(self, actuator, j, point, y, modes):
        modes[1, j] = self.side


class _MagnitudeEntered(Surface):
    """Tracking outside the magnitude limits: the command comes back inside."""

    def __init__(self, name, side):
        self.name, self.side = name, side

    def value(self, actuator, j, point):
        if self.side > 0:
            return point.u_cmd[j] - actuator.u_max[j]
        return actuator.u_min[j] - point.u_cmd[j]

    def switch(self, actuator, j, point, y, modes):
        modes[1, j] = 0


class _CaughtUp(Surface):
    """Slewing: the output meets the command; the channel tracks (unless the command outruns the limit)."""

    name = "catch"
    logged = True

    def value(self, actuator, j, point):
        return point.modes[0, j] * (point.r[j] - point.y[j])

    def switch(self, actuator, j, point, y, modes):
        y[j] = point.r[j]
        modes[0, j] = TRACKING
        modes[1, j] = actuator.side_of(point.u_cmd)[j]


class Diverged(Surface):
    """``max |e_i|`` reaches the run's bound: the run stops."""

    name = "diverged"
    ends_run = True

    def __init__(self, bound):
        self.bound = bound

    def value(self, actuator, j, point):
        return self.bound - np.max(np.abs(point.e), axis=0)  # axis 0: a point's errors (n,) or (n, N)

    def reason(self, t):
        """The run's status when it ends here."""
        return f"diverged: |e| reached {self.bound:.4g} at t = {t:.6g} s"


RATE_UP, RATE_DOWN = _RateReached("hi", SLEW_UP), _RateReached("lo", SLEW_DOWN)
LEAVE_UP, LEAVE_DOWN = _MagnitudeLeft("leave_hi", 1), _MagnitudeLeft("leave_lo", -1)
ENTER_UP, ENTER_DOWN = _MagnitudeEntered("enter_hi", 1), _MagnitudeEntered("enter_lo", -1)
CAUGHT_UP = _CaughtUp()


def actuator_surfaces(actuator, modes):
    """The switching surfaces of the current modes, as (channel, Surface) pairs."""
    act, side = modes
    out = []
    for j in np.nonzero(actuator.rate_channels)[0]:
        j = int(j)
        if act[j] != TRACKING:
            out.append((j, CAUGHT_UP))
            continue
        if np.isfinite(actuator.du_max[j]):
            out.append((j, RATE_UP))
        if np.isfinite(actuator.du_min[j]):
            out.append((j, RATE_DOWN))
        if side[j] == 0:
            if np.isfinite(actuator.u_max[j]):
                out.append((j, LEAVE_UP))
            if np.isfinite(actuator.u_min[j]):
                out.append((j, LEAVE_DOWN))
        else:
            out.append((j, ENTER_UP if side[j] > 0 else ENTER_DOWN))
    return out
