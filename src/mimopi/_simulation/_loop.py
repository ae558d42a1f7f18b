"""The closed loop as an ODE with hybrid actuator modes: plant, MIMO-PI controller, actuator, quadratures."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .._validation import as_vector
from ..exceptions import InputError, IntegrationError
from ._actuator import SLEW_DOWN, SLEW_UP, TRACKING, Actuator, Diverged, SurfacePoint, actuator_surfaces
from ._integrator import Segment


@dataclass(frozen=True)
class StateLayout:
    """Where each part of the state vector ``x`` is.

    ``x = [e (n), u_int (m), int C e (p), y (m), quadratures]``: ``y`` is the rate limiter's output, the
    quadratures are the running integrals the metrics and the dissipation check need.
    """

    e: slice
    u_int: slice
    ie: slice
    y: slice
    norm_e: slice
    abs_e: slice
    abs_e_dot: slice
    s_sq: slice
    omega_dot_sq: slice
    magnitude_excess: slice
    rate_limited_time: slice
    ce_gram: slice
    w_dot_gram: slice
    size: int

    @classmethod
    def of(cls, n, m, p, l=0, grams=False):
        """The layout; ``grams``: with the packed upper triangles of ``int (C e)(C e)'`` and ``int w' w''``
        (what a weighted certificate's inequality needs, :func:`mimopi.check_dissipation`)."""
        sizes = (
            ("e", n),
            ("u_int", m),
            ("ie", p),
            ("y", m),
            ("norm_e", 1),
            ("abs_e", n),
            ("abs_e_dot", n),
            ("s_sq", 1),
            ("omega_dot_sq", 1),
            ("magnitude_excess", m),
            ("rate_limited_time", m),
            ("ce_gram", p * (p + 1) // 2 if grams else 0),
            ("w_dot_gram", l * (l + 1) // 2 if grams else 0),
        )
        parts, start = {}, 0
        for name, k in sizes:
            parts[name] = slice(start, start + k)
            start += k
        return cls(**parts, size=start)

    @property
    def grams(self):
        """Whether the state holds the Gram quadratures (:meth:`of` with ``grams=True``)."""
        return self.w_dot_gram.stop > self.ce_gram.start


@functools.lru_cache(maxsize=16)
def _upper_triangle(k):
    """``np.triu_indices(k)``, computed once per size (packed_gram runs in every right-hand side evaluation)."""
    i, j = np.triu_indices(k)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def packed_gram(v):
    """The upper triangles of ``v v'`` per row (N, k(k+1)/2), row-major (``np.triu_indices``)."""
    i, j = _upper_triangle(v.shape[1])
    return v[:, i] * v[:, j]


def unpacked_gram(x, k):
    """The symmetric (N, k, k) matrices of packed upper triangles ``x`` (N, k(k+1)/2)."""
    i, j = _upper_triangle(k)
    G = np.zeros((x.shape[0], k, k))
    G[:, i, j] = x
    G[:, j, i] = x
    return G


@dataclass(frozen=True, eq=False)
class Signals:
    """Every quantity of the loop at N (time, state) pairs (arrays with a leading axis N)."""

    t: np.ndarray
    e: np.ndarray
    u_int: np.ndarray
    y: np.ndarray
    w: np.ndarray
    w_dot: np.ndarray
    u_cmd: np.ndarray
    r: np.ndarray  # sat(u_cmd)
    u: np.ndarray  # applied input
    e_dot: np.ndarray
    ce: np.ndarray  # C e
    u_int_dot: np.ndarray
    r_dot: np.ndarray
    u_dot: np.ndarray
    slewing: np.ndarray
    saturated: np.ndarray


def _times(M, x):
    """``x @ M.T`` row by row: one matrix M (m, k) for every row, or a stack M (N, m, k), one per row of x."""
    return x @ M.T if M.ndim == 2 else np.matmul(M, x[..., None])[..., 0]


def _fmt_time(t):
    t = np.atleast_1d(t)
    return f"{float(t[0]):.6g}" if t.size == 1 else f"{float(t[0]):.6g}..{float(t[-1]):.6g}"


class Loop:
    """Plant ``de/dt = f(e, u) + Gamma w(t)`` under the PI law ``u_cmd = K_P e + u_int`` with its actuator.

    ``modes`` is a (2, m) integer array (or (N, 2, m), one per row): row 0 the actuator mode of each
    channel (TRACKING, SLEW_UP, SLEW_DOWN), row 1 the side of the magnitude limits a rate-limited
    tracking channel's command is on (0 inside, +1 above, -1 below).
    """

    def __init__(self, plant, gains, limits, disturbance, anti_windup, e_bound, progress=None, grams=False):
        self.plant = plant
        self.n, self.m, self.p = plant.n, plant.m, plant.p
        self.KP, self.KI = gains.KP, gains.KI
        self.C = plant.integral_outputs
        self.Gamma = plant.Gamma
        self.dist = disturbance
        self.anti_windup = anti_windup
        self.actuator = Actuator.from_limits(limits, self.m)
        self.rate_channels = self.actuator.rate_channels
        self.layout = StateLayout.of(self.n, self.m, self.p, plant.l, grams)
        self.nx = self.layout.size
        self.diverged = Diverged(e_bound)
        self.progress = progress
        self._cache_key, self._cache_val = None, None

    @property
    def controlled(self):
        """Components under the integrator's error control: all but the actuator output ``y``, which
        only matters while slewing, where its rate is constant (integrated exactly)."""
        mask = np.ones(self.nx, dtype=bool)
        mask[self.layout.y] = False
        # the Gram quadratures feed nothing back and repeat s_sq, omega_dot_sq entry by entry: the step is
        # chosen as without them (up to the rounding of the tolerances rescaled for the larger state)
        mask[self.layout.ce_gram] = mask[self.layout.w_dot_gram] = False
        return mask

    # ------------------------------------------------------------ the vector field
    def signals(self, t, X, modes):
        """:class:`Signals` at N (time, state) pairs."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.atleast_2d(X)
        modes = np.broadcast_to(modes, (X.shape[0], 2, self.m))
        act, side = modes[:, 0], modes[:, 1]
        lay, acr = self.layout, self.actuator
        e, u_int, y = X[:, lay.e], X[:, lay.u_int], X[:, lay.y]
        if not np.isfinite(X).all():
            bad = int(np.nonzero(~np.isfinite(X).all(axis=1))[0][0])
            raise IntegrationError(
                f"simulate: the state is not finite at t = {_fmt_time(t[bad : bad + 1])} s "
                f"(e = {X[bad, lay.e].tolist()}): the integration diverged"
            )
        w = self.dist.value(t)
        w_dot = self.dist.derivative(t)
        u_cmd = _times(self.KP, e) + u_int
        r = np.clip(u_cmd, acr.u_min, acr.u_max)
        slewing = act != TRACKING
        u = np.where(slewing, np.clip(y, acr.u_min, acr.u_max), r)
        try:
            e_dot = self.plant.f(e, u) + w @ self.Gamma.T
        except ValueError as exc:  # the plant's own message names the point; add the time
            raise InputError(f"simulate: at t = {_fmt_time(t)} s: {str(exc).splitlines()[0]}") from exc
        ce = e @ self.C.T
        u_int_dot = self.anti_windup.integrator_rate(_times(self.KI, ce), u, u_cmd)
        u_cmd_dot = _times(self.KP, e_dot) + u_int_dot
        # d/dt sat(u_cmd). On rate-limited channels the side of the limits is part of the
        # hybrid state, switched by events, so dr/dt has no jump inside a segment (a jump
        # between two step ends could hide a rate-limit crossing from the event detection).
        inside = np.where(self.rate_channels, side == 0, (u_cmd > acr.u_min) & (u_cmd < acr.u_max))
        r_dot = np.where(inside, u_cmd_dot, 0.0)
        slew_rate = np.where(act > 0, acr.du_max, acr.du_min)
        u_dot = np.where(slewing, slew_rate, r_dot)
        return Signals(
            t=t,
            e=e,
            u_int=u_int,
            y=y,
            w=w,
            w_dot=w_dot,
            u_cmd=u_cmd,
            r=r,
            u=u,
            e_dot=e_dot,
            ce=ce,
            u_int_dot=u_int_dot,
            r_dot=r_dot,
            u_dot=u_dot,
            slewing=slewing,
            saturated=(u_cmd > acr.u_max) | (u_cmd < acr.u_min),
        )

    def signals_at(self, t, x, modes):
        """:meth:`signals` at one point, cached: the integrator evaluates the right-hand side and every
        switching surface at the same (t, x)."""
        key = (float(t), x.tobytes(), modes.tobytes())
        if self._cache_key != key:
            self._cache_key = None
            self._cache_val = self.signals(t, x[None, :], modes)
            self._cache_key = key
        return self._cache_val

    def derivative(self, sig):
        """dx/dt from :class:`Signals` (N rows)."""
        out = np.empty((sig.e.shape[0], self.nx))
        lay = self.layout
        out[:, lay.e] = sig.e_dot
        out[:, lay.u_int] = sig.u_int_dot
        out[:, lay.ie] = sig.ce
        out[:, lay.y] = sig.u_dot
        out[:, lay.norm_e] = np.linalg.norm(sig.e, axis=1, keepdims=True)
        out[:, lay.abs_e] = np.abs(sig.e)
        out[:, lay.abs_e_dot] = np.abs(sig.e_dot)
        out[:, lay.s_sq] = (np.sum(sig.e_dot**2, axis=1) + np.sum(sig.ce**2, axis=1))[:, None]
        out[:, lay.omega_dot_sq] = np.sum(sig.w_dot**2, axis=1)[:, None]
        out[:, lay.magnitude_excess] = np.abs(sig.u_cmd - sig.r)
        out[:, lay.rate_limited_time] = sig.slewing.astype(float)
        if lay.grams:
            out[:, lay.ce_gram] = packed_gram(sig.ce)
            out[:, lay.w_dot_gram] = packed_gram(sig.w_dot)
        return out

    def rhs(self, t, x, modes):
        if self.progress is not None:
            self.progress(t)
        return self.derivative(self.signals_at(t, x, modes))[0]

    # ------------------------------------------------------------ actuator modes
    def surfaces(self, modes):
        """The switching surfaces of ``modes``: (channel, Surface) pairs; channel -1 for divergence."""
        out = actuator_surfaces(self.actuator, modes)
        if np.isfinite(self.diverged.bound):
            out.append((-1, self.diverged))
        return out

    def _point(self, sig, x, modes):
        return SurfacePoint(
            r=sig.r[0], r_dot=sig.r_dot[0], u_cmd=sig.u_cmd[0], y=x[self.layout.y], e=x[self.layout.e], modes=modes
        )

    def surface_values(self, t, x, modes, specs):
        point = self._point(self.signals_at(t, x, modes), x, modes)
        vals = np.empty(len(specs))
        for i, (j, surface) in enumerate(specs):
            vals[i] = surface.value(self.actuator, j, point)
        return vals

    def segment(self, modes, specs, t0, t1, x0, t_out):
        """The loop in the fixed ``modes`` from t0 to t1, ended by the surfaces ``specs``: the
        :class:`Segment` an integrator solves."""
        return Segment(
            rhs=lambda t, x: self.rhs(t, x, modes),
            events=lambda t, x: self.surface_values(t, x, modes, specs),
            n_events=len(specs),
            controlled=self.controlled,
            t0=t0,
            t1=t1,
            x0=x0,
            t_out=t_out,
        )

    def settle_modes(self, t, x, modes):
        """Make tracking channels consistent: slew where dr/dt is outside the rate limits.

        Returns (modes, x) with ``y = r`` on channels that start slewing.
        """
        modes = modes.copy()
        x = x.copy()
        acr = self.actuator
        for _ in range(self.m + 1):  # a switch can push another channel out of range
            sig = self.signals(t, x[None, :], modes)
            r, r_dot = sig.r[0], sig.r_dot[0]
            changed = False
            for j in np.nonzero(self.rate_channels & (modes[0] == TRACKING))[0]:
                if r_dot[j] > acr.du_max[j] or r_dot[j] < acr.du_min[j]:
                    modes[0, j] = SLEW_UP if r_dot[j] > acr.du_max[j] else SLEW_DOWN
                    modes[1, j] = 0
                    x[self.layout.y.start + j] = r[j]
                    changed = True
            if not changed:
                break
        return modes, x

    def switch(self, t, x, modes, j, surface):
        """New (modes, x) after the event of ``surface`` on channel j."""
        modes = modes.copy()
        x = x.copy()
        point = self._point(self.signals(t, x[None, :], modes), x, modes)
        surface.switch(self.actuator, j, point, x[self.layout.y], modes)
        return self.settle_modes(t, x, modes)

    def initial_state(self, e0, u_int0, u0):
        """(x0, modes) at t = 0: the actuator output ``u0`` (default the initial command ``sat(u_cmd(0))``)
        on rate-limited channels, which slew from there when it differs from the command."""
        lay = self.layout
        x0 = np.zeros(self.nx)
        x0[lay.e] = e0
        x0[lay.u_int] = u_int0
        modes = np.zeros((2, self.m), dtype=int)
        sig0 = self.signals(0.0, x0[None], modes)
        r0 = sig0.r[0]
        modes[1] = np.where(self.rate_channels, self.actuator.side_of(sig0.u_cmd[0]), 0)
        if u0 is None:
            y0 = r0
        else:
            if not self.rate_channels.any():
                raise InputError(
                    "u0: the initial actuator output needs rate limits (the actuator is otherwise memoryless)"
                )
            y0 = np.where(self.rate_channels, as_vector(u0, "u0", self.m), r0)
            if np.any(y0 < self.actuator.u_min) or np.any(y0 > self.actuator.u_max):
                raise InputError(f"u0: {y0.tolist()} is outside the magnitude limits")
        x0[lay.y] = y0
        for j in np.nonzero(self.rate_channels)[0]:
            if y0[j] != r0[j]:
                modes[0, j] = SLEW_UP if r0[j] > y0[j] else SLEW_DOWN
                modes[1, j] = 0
        modes, x0 = self.settle_modes(0.0, x0, modes)
        return x0, modes
