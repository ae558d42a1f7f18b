"""Disturbance signals ``w(t)`` for simulation, with their derivatives ``dw/dt``.

The plant is ``de/dt = f(e, u) + Gamma w(t)`` and a certificate's dissipation inequality is written in
``dw/dt``, so every signal gives both; docs/simulation.md describes channels, breakpoints and jumps.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, fields

import numpy as np

from ._validation import as_float_array, as_positive_float, as_positive_int
from .exceptions import InputError, InputTypeError


def _times(t):
    """(t as a 1-d float array, whether the input was a scalar)."""
    arr = np.asarray(t, dtype=float)
    return np.atleast_1d(arr), arr.ndim == 0


def _channels(value, name, l=None):
    """A vector of per-channel parameters, broadcast to ``l`` channels when given."""
    arr = np.atleast_1d(as_float_array(value, name))
    if arr.ndim != 1:
        raise InputError(f"{name}: expected a number or a vector, got shape {arr.shape}")
    if l is not None:
        if arr.size == 1:
            arr = np.full(l, float(arr[0]))
        elif arr.size != l:
            raise InputError(f"{name}: expected 1 or {l} entries (one per disturbance channel), got {arr.size}")
    return arr.copy()


def _common_size(name, *arrays):
    sizes = {a.size for a in arrays if a.size != 1}
    if len(sizes) > 1:
        raise InputError(f"{name}: parameters have different numbers of channels {sorted(sizes)}")
    return sizes.pop() if sizes else None


class Disturbance:
    """Base class: a signal ``w(t)`` with derivative ``dw/dt``.

    Subclasses implement ``_value(t)`` and ``_derivative(t)`` for a 1-d array of times (returning
    (N, l)), set ``l`` (None while the number of channels is open: :meth:`bind` fixes it), and may set
    ``breakpoints`` (times where w or dw/dt is not smooth: the integrator stops there) and ``jumps``
    (discontinuities of w itself: Dirac impulses in dw/dt). Every signal evaluates on a scalar time
    (shape (l,)) or on an array of times (shape (N, l)); ``+`` adds signals.

    See Also
    --------
    Sinusoid, Step, Pulse, BandLimitedNoise, FromCallable, ChirpSum, mimopi.simulate

    Examples
    --------
    >>> import numpy as np
    >>> from mimopi.disturbances import Disturbance
    >>> class Ramp(Disturbance):
    ...     l = 1
    ...     def _value(self, t):
    ...         return 0.1 * t[:, None]
    ...     def _derivative(self, t):
    ...         return np.full((t.size, 1), 0.1)
    >>> Ramp().value([0.0, 2.0]).tolist(), Ramp().derivative(1.0).tolist()
    ([[0.0], [0.2]], [0.1])
    """

    #: Number of channels (None: taken from the plant on :meth:`bind`).
    l = None
    #: Times where w or dw/dt is not smooth (the integrator stops there).
    breakpoints = ()
    #: ``(time, jump vector)`` of discontinuities of w itself (Dirac impulses in dw/dt).
    jumps = ()
    #: True when ``dw/dt`` is exact (closed form), False when estimated numerically.
    analytic_derivative = True

    def value(self, t):
        """The signal ``w(t)`` (also ``disturbance(t)``).

        Parameters
        ----------
        t : float or array_like (N,)
            Time(s) (s).

        Returns
        -------
        ndarray (l,) for a scalar ``t``, (N, l) for N times
        """
        tt, scalar = _times(t)
        out = self._value(tt)
        return out[0] if scalar else out

    def derivative(self, t):
        """The derivative ``dw/dt(t)``: its regular part (the impulses at ``jumps`` are not included).

        Parameters
        ----------
        t : float or array_like (N,)
            Time(s) (s).

        Returns
        -------
        ndarray (l,) for a scalar ``t``, (N, l) for N times
        """
        tt, scalar = _times(t)
        out = self._derivative(tt)
        return out[0] if scalar else out

    __call__ = value

    def bind(self, l):
        """This disturbance with exactly ``l`` channels (:func:`mimopi.simulate` binds it to the plant's ``l``).

        A parameter given as one number applies to every channel.

        Parameters
        ----------
        l : int
            Number of channels, the plant's disturbance inputs.

        Returns
        -------
        Disturbance
            ``self`` when it already has ``l`` channels, else a new bound one.

        Raises
        ------
        InputError
            The disturbance has another number of channels.

        Examples
        --------
        >>> from mimopi.disturbances import Step
        >>> Step(0.1, time=1.0).bind(2).value(2.0).tolist()
        [0.1, 0.1]
        """
        if self.l is not None and self.l != l:
            raise InputError(f"disturbance: has {self.l} channels, the plant has {l} disturbance inputs")
        return self

    def to_dict(self):
        """The signal's kind and parameters (JSON-ready; what a trajectory's metadata records).

        Returns
        -------
        dict
            ``"kind"`` and one key per parameter.
        """
        return {"kind": type(self).__name__}

    def __add__(self, other):
        if not isinstance(other, Disturbance):
            return NotImplemented
        return Sum(self, other)

    def __repr__(self):
        params = ", ".join(f"{k}={v}" for k, v in self.to_dict().items() if k != "kind")
        return f"{type(self).__name__}({params})"


class Zero(Disturbance):
    """No disturbance.

    Parameters
    ----------
    l : int, optional
        Number of channels (default: the plant's, on :meth:`bind`).

    Examples
    --------
    >>> from mimopi.disturbances import Zero
    >>> Zero(2).value([0.0, 1.0]).tolist()
    [[0.0, 0.0], [0.0, 0.0]]
    """

    def __init__(self, l=None):
        if l is not None and (isinstance(l, bool) or not isinstance(l, numbers.Integral) or l < 1):
            raise InputError(f"l: expected a positive number of channels, got {l!r}")
        self.l = None if l is None else int(l)

    def bind(self, l):
        return Zero(l)

    def _value(self, t):
        return np.zeros((t.size, self.l or 1))

    _derivative = _value


class Sinusoid(Disturbance):
    """``w_i(t) = offset_i + amplitude_i sin(frequency_i t + phase_i)``.

    Parameters
    ----------
    amplitude : float or array (l,)
    frequency : float or array (l,)
        Angular frequency (rad/s).
    phase : float or array (l,), optional
        Phase (rad); ``pi/2`` turns a sine into a cosine.
    offset : float or array (l,), optional

    Examples
    --------
    >>> from mimopi.disturbances import Sinusoid
    >>> w = Sinusoid.paper()  # 0.1 sin(0.15 t), 0.1 cos(0.15 t)
    >>> w.value(0.0).tolist(), w.derivative(0.0).round(4).tolist()
    ([0.0, 0.1], [0.015, 0.0])
    """

    def __init__(self, amplitude, frequency, phase=0.0, offset=0.0):
        self.amplitude = _channels(amplitude, "amplitude")
        self.frequency = _channels(frequency, "frequency")
        self.phase = _channels(phase, "phase")
        self.offset = _channels(offset, "offset")
        self.l = _common_size("disturbance", self.amplitude, self.frequency, self.phase, self.offset)

    @classmethod
    def paper(cls):
        """The paper's disturbance: ``d_chi = 0.1 sin(0.15 t)``, ``d_gamma = 0.1 cos(0.15 t)``.

        For the UAV (``Gamma = -I``) ``w = d``.

        Returns
        -------
        Sinusoid
            Two channels.
        """
        return cls(amplitude=[0.1, 0.1], frequency=[0.15, 0.15], phase=[0.0, np.pi / 2])

    def bind(self, l):
        out = Sinusoid.__new__(Sinusoid)
        out.amplitude = _channels(self.amplitude, "amplitude", l)
        out.frequency = _channels(self.frequency, "frequency", l)
        out.phase = _channels(self.phase, "phase", l)
        out.offset = _channels(self.offset, "offset", l)
        out.l = l
        return out

    def _value(self, t):
        return self.offset + self.amplitude * np.sin(np.outer(t, self.frequency) + self.phase)

    def _derivative(self, t):
        return self.amplitude * self.frequency * np.cos(np.outer(t, self.frequency) + self.phase)

    def to_dict(self):
        return {
            "kind": "sinusoid",
            "amplitude": self.amplitude.tolist(),
            "frequency": self.frequency.tolist(),
            "phase": self.phase.tolist(),
            "offset": self.offset.tolist(),
        }


class Step(Disturbance):
    """A step of height ``amplitude`` at ``time``, optionally with a linear rise.

    With ``rise_time = 0`` (a true step) ``dw/dt`` is a Dirac impulse: the
    ``int ||dw/dt||^2`` of the dissipation inequality is infinite and the
    inequality says nothing; give ``rise_time > 0`` for a finite-energy ramp.

    Parameters
    ----------
    amplitude : float or array (l,)
    time : float
        Start of the step (s), >= 0.
    rise_time : float
        Duration of the linear ramp from 0 to ``amplitude`` (s), >= 0.

    Examples
    --------
    >>> from mimopi.disturbances import Step
    >>> Step(0.1, time=2.0).value([1.0, 3.0]).tolist()
    [[0.0], [0.1]]
    >>> ramp = Step(0.1, time=2.0, rise_time=1.0)
    >>> ramp.value(2.5).tolist(), ramp.derivative(2.5).tolist(), ramp.jumps
    ([0.05], [0.1], ())
    """

    def __init__(self, amplitude, time=0.0, rise_time=0.0):
        self.amplitude = _channels(amplitude, "amplitude")
        self.time = as_positive_float(time, "time", strict=False)
        self.rise_time = as_positive_float(rise_time, "rise_time", strict=False)
        self.l = None if self.amplitude.size == 1 else self.amplitude.size
        self._set_events()

    def _set_events(self):
        if self.rise_time > 0:
            self.breakpoints = (self.time, self.time + self.rise_time)
            self.jumps = ()
        else:
            self.breakpoints = (self.time,)
            self.jumps = ((self.time, self.amplitude.copy()),)

    def bind(self, l):
        out = Step.__new__(Step)
        out.amplitude = _channels(self.amplitude, "amplitude", l)
        out.time, out.rise_time, out.l = self.time, self.rise_time, l
        out._set_events()
        return out

    def _ramp(self, t):
        if self.rise_time > 0:
            return np.clip((t - self.time) / self.rise_time, 0.0, 1.0)
        return (t >= self.time).astype(float)

    def _value(self, t):
        return np.outer(self._ramp(t), self.amplitude)

    def _derivative(self, t):
        if self.rise_time == 0:
            return np.zeros((t.size, self.amplitude.size))
        rising = ((t >= self.time) & (t < self.time + self.rise_time)).astype(float)
        return np.outer(rising / self.rise_time, self.amplitude)

    def to_dict(self):
        return {"kind": "step", "amplitude": self.amplitude.tolist(), "time": self.time, "rise_time": self.rise_time}


class Pulse(Disturbance):
    """A finite-energy raised-cosine pulse of peak ``amplitude`` on ``[start, start + width]``.

    ``w(t) = amplitude (1 - cos(2 pi (t - start) / width)) / 2`` inside the
    window, 0 outside; w and dw/dt are continuous, ``w(0) = 0`` when
    ``start >= 0``, and ``int ||dw/dt||^2 = ||amplitude||^2 pi^2 / (2 width)``.

    Parameters
    ----------
    amplitude : float or array (l,)
    start : float
        Start of the window (s), >= 0.
    width : float
        Length of the window (s), > 0.

    Examples
    --------
    >>> from mimopi.disturbances import Pulse
    >>> p = Pulse([0.05, 0.03], start=1.0, width=2.0)
    >>> p.value(2.0).tolist(), round(p.derivative_energy, 6), p.breakpoints
    ([0.05, 0.03], 0.008389, (1.0, 3.0))
    """

    def __init__(self, amplitude, start=0.0, width=1.0):
        self.amplitude = _channels(amplitude, "amplitude")
        self.start = as_positive_float(start, "start", strict=False)
        self.width = as_positive_float(width, "width")
        self.l = None if self.amplitude.size == 1 else self.amplitude.size
        self.breakpoints = (self.start, self.start + self.width)

    def bind(self, l):
        out = Pulse.__new__(Pulse)
        out.amplitude = _channels(self.amplitude, "amplitude", l)
        out.start, out.width, out.l, out.breakpoints = self.start, self.width, l, self.breakpoints
        return out

    def _phase(self, t):
        x = (t - self.start) / self.width
        inside = (x >= 0) & (x <= 1)
        return 2 * np.pi * np.clip(x, 0.0, 1.0), inside

    def _value(self, t):
        ph, inside = self._phase(t)
        return np.outer(np.where(inside, 0.5 * (1 - np.cos(ph)), 0.0), self.amplitude)

    def _derivative(self, t):
        ph, inside = self._phase(t)
        return np.outer(np.where(inside, np.pi / self.width * np.sin(ph), 0.0), self.amplitude)

    @property
    def derivative_energy(self):
        """``int ||dw/dt||^2 dt`` over the whole pulse (closed form)."""
        return float(np.sum(self.amplitude**2) * np.pi**2 / (2 * self.width))

    def to_dict(self):
        return {"kind": "pulse", "amplitude": self.amplitude.tolist(), "start": self.start, "width": self.width}


class BandLimitedNoise(Disturbance):
    """Reproducible band-limited random signal: a sum of random-phase sinusoids.

    Each channel is ``sum_k a sin(omega_k t + phi_k)`` with ``n_components``
    frequencies drawn uniformly in ``(0, bandwidth]`` and phases uniform in
    ``[0, 2 pi)``, all from ``numpy.random.default_rng(seed)``; ``a`` makes the
    channel's RMS equal to ``std``. The spectrum is exactly zero above
    ``bandwidth``, the signal is smooth, and ``dw/dt`` is analytic. The same
    seed gives the same signal.

    Parameters
    ----------
    std : float or array (l,)
        RMS value per channel.
    bandwidth : float
        Highest angular frequency (rad/s).
    seed : int
    channels : int, optional
        Number of channels; default the plant's ``l`` (bound on simulation).
    n_components : int
        Sinusoids per channel.

    Examples
    --------
    >>> import numpy as np
    >>> from mimopi.disturbances import BandLimitedNoise
    >>> noise = BandLimitedNoise(0.1, bandwidth=2.0, seed=3, channels=2)
    >>> noise.value(0.0).round(4).tolist()
    [0.0711, -0.1786]
    >>> bool(np.all(noise.value(1.0) == BandLimitedNoise(0.1, 2.0, seed=3, channels=2).value(1.0)))
    True
    """

    def __init__(self, std, bandwidth, seed=0, channels=None, n_components=64):
        self.std = _channels(std, "std")
        if np.any(self.std < 0):
            raise InputError("std: must be >= 0")
        self.bandwidth = as_positive_float(bandwidth, "bandwidth")
        self.seed = as_positive_int(seed, "seed", minimum=0)
        self.n_components = as_positive_int(n_components, "n_components")
        if channels is None:
            self.l = None if self.std.size == 1 else self.std.size
        else:
            self.l = as_positive_int(channels, "channels")
            self.std = _channels(self.std, "std", self.l)
        if self.l is not None:
            self._draw()

    def _draw(self):
        rng = np.random.default_rng(self.seed)
        k = self.n_components
        self._freq = rng.uniform(0.0, self.bandwidth, size=(self.l, k))
        self._freq = np.where(self._freq == 0.0, self.bandwidth, self._freq)  # (0, bandwidth]
        self._phase = rng.uniform(0.0, 2 * np.pi, size=(self.l, k))
        self._amp = self.std[:, None] * np.sqrt(2.0 / k) * np.ones((1, k))

    def bind(self, l):
        if self.l is not None:
            return super().bind(l)
        return BandLimitedNoise(self.std, self.bandwidth, self.seed, channels=l, n_components=self.n_components)

    def _check_bound(self):
        if self.l is None:
            raise InputError("disturbance: BandLimitedNoise needs its number of channels; pass channels= or bind(l)")

    def _value(self, t):
        self._check_bound()
        arg = t[:, None, None] * self._freq[None] + self._phase[None]
        return np.sum(self._amp[None] * np.sin(arg), axis=-1)

    def _derivative(self, t):
        self._check_bound()
        arg = t[:, None, None] * self._freq[None] + self._phase[None]
        return np.sum((self._amp * self._freq)[None] * np.cos(arg), axis=-1)

    def to_dict(self):
        return {
            "kind": "band-limited-noise",
            "std": self.std.tolist(),
            "bandwidth": self.bandwidth,
            "seed": self.seed,
            "channels": self.l,
            "n_components": self.n_components,
        }


class FromCallable(Disturbance):
    """Any function ``w(t) -> array (l,)`` of a scalar time.

    Parameters
    ----------
    fun : callable
        ``fun(t)`` for a float ``t``; returns l numbers (a scalar for l = 1).
    derivative : callable, optional
        ``dw/dt``; when absent it is estimated by central differences
        (step ``cbrt(eps) max(1, |t|)``, relative accuracy about 1e-10 for smooth
        signals; ``analytic_derivative`` is then False).
    breakpoints : sequence of float, optional
        Times where ``fun`` is not smooth.
    name : str, optional

    Examples
    --------
    >>> import numpy as np
    >>> from mimopi.disturbances import FromCallable
    >>> w = FromCallable(lambda t: np.array([np.sin(t), 0.0])).bind(2)
    >>> w.derivative(0.0).round(6).tolist(), w.analytic_derivative
    ([1.0, 0.0], False)
    """

    def __init__(self, fun, derivative=None, breakpoints=(), name=None):
        if not callable(fun):
            raise InputTypeError(f"disturbance: expected a callable w(t), got {type(fun).__name__}")
        if derivative is not None and not callable(derivative):
            raise InputTypeError(f"derivative: expected a callable dw/dt(t), got {type(derivative).__name__}")
        self.fun, self._deriv = fun, derivative
        self.analytic_derivative = derivative is not None
        if not isinstance(breakpoints, (str, bytes, np.ndarray)):
            try:
                breakpoints = list(breakpoints)
            except TypeError:
                raise InputTypeError(
                    f"breakpoints: expected a sequence of times, got {type(breakpoints).__name__}"
                ) from None
        bp = np.atleast_1d(as_float_array(breakpoints, "breakpoints")).astype(float)
        if bp.ndim != 1:
            raise InputError(f"breakpoints: expected a sequence of times, got shape {bp.shape}")
        self.breakpoints = tuple(float(b) for b in bp)
        self.name = name or getattr(fun, "__name__", "callable")
        self.l = None

    def _call(self, fn, t, label):
        try:
            out = np.asarray(fn(float(t)), dtype=float)
        except Exception as exc:
            msg = str(exc).splitlines()[0] if str(exc) else ""
            raise InputError(f"disturbance: {label}({t:g}) raised {type(exc).__name__}: {msg}") from exc
        out = np.atleast_1d(out)
        if out.ndim != 1:
            raise InputError(f"disturbance: {label}(t) must return a vector, got shape {out.shape}")
        if self.l is not None and out.size != self.l:
            raise InputError(f"disturbance: {label}(t) returned {out.size} values, expected {self.l}")
        if not np.isfinite(out).all():
            raise InputError(f"disturbance: {label}({t:g}) returned NaN or inf")
        return out

    def bind(self, l):
        out = FromCallable(self.fun, self._deriv, self.breakpoints, self.name)
        probe = out._call(self.fun, 0.0, "w")
        if probe.size != l:
            raise InputError(f"disturbance: w(t) returns {probe.size} values, the plant has {l} disturbance inputs")
        out.l = l
        return out

    def _value(self, t):
        return np.array([self._call(self.fun, ti, "w") for ti in t])

    def _derivative(self, t):
        if self._deriv is not None:
            return np.array([self._call(self._deriv, ti, "dw/dt") for ti in t])
        h = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(t))
        return np.array(
            [
                (self._call(self.fun, ti + hi, "w") - self._call(self.fun, ti - hi, "w")) / (2 * hi)
                for ti, hi in zip(t, h)
            ]
        )

    def to_dict(self):
        return {"kind": "callable", "name": self.name, "analytic_derivative": self.analytic_derivative}


class Sum(Disturbance):
    """The sum of disturbances (what ``d1 + d2`` gives); breakpoints and jumps are the parts'.

    Parameters
    ----------
    *parts : Disturbance
        The terms (a Sum among them is flattened into its parts); those with a fixed number of channels
        must agree on it.

    Examples
    --------
    >>> from mimopi.disturbances import Sinusoid, Step
    >>> w = (Sinusoid(0.1, 1.0) + Step(0.2, time=1.0)).bind(2)
    >>> type(w).__name__, w.value(2.0).round(4).tolist(), w.breakpoints
    ('Sum', [0.2909, 0.2909], (1.0,))
    """

    def __init__(self, *parts):
        flat = []
        for p in parts:
            if not isinstance(p, Disturbance):
                raise InputTypeError(f"disturbance: expected Disturbance objects, got {type(p).__name__}")
            flat.extend(p.parts if isinstance(p, Sum) else [p])
        self.parts = tuple(flat)
        sizes = {p.l for p in self.parts if p.l is not None}
        if len(sizes) > 1:
            raise InputError(f"disturbance: parts have different numbers of channels {sorted(sizes)}")
        self.l = sizes.pop() if sizes else None
        self.breakpoints = tuple(sorted({b for p in self.parts for b in p.breakpoints}))
        self.jumps = tuple(j for p in self.parts for j in p.jumps)
        self.analytic_derivative = all(p.analytic_derivative for p in self.parts)

    def bind(self, l):
        return Sum(*(p.bind(l) for p in self.parts))

    def _value(self, t):
        return sum(p._value(t) for p in self.parts)

    def _derivative(self, t):
        return sum(p._derivative(t) for p in self.parts)

    def to_dict(self):
        return {"kind": "sum", "parts": [p.to_dict() for p in self.parts]}


class ChirpSum(Disturbance):
    """A sum of windowed chirps: sinusoids, chirps and raised-cosine pulses in one family.

    ``w(t) = offset + sum_k a_k h_k(t) sin(omega_k t + beta_k t^2 / 2 + phi_k)``

    with per-channel amplitudes ``a_k`` and phases ``phi_k`` (vectors of l
    entries), angular frequency ``omega_k`` sweeping at ``beta_k`` (rad/s^2; 0 for
    a plain sinusoid) and envelope ``h_k``: 1 (no window: ``width = inf``) or a
    raised cosine ``(1 - cos(2 pi (t - start) / width)) / 2`` on
    ``[start, start + width]`` and 0 outside (w and dw/dt continuous). A pulse is
    an atom with ``omega = 0`` and ``phase = pi/2``. ``dw/dt`` is analytic.
    This is the family :func:`mimopi.falsify` searches over.

    Parameters
    ----------
    amplitude : array (K, l)
    frequency : array (K,)
    phase : array (K, l), optional
    sweep : array (K,), optional
    start : array (K,), optional
    width : array (K,), optional
        Window length (s); ``inf`` (default) for no window.
    offset : array (l,), optional

    Examples
    --------
    >>> from mimopi.disturbances import ChirpSum
    >>> w = ChirpSum([[0.1, 0.2]], [1.0], sweep=[0.5], width=[4.0])  # a windowed chirp on two channels
    >>> w.breakpoints, w.value(1.0).round(6).tolist()
    ((0.0, 4.0), [0.047449, 0.094898])
    >>> ChirpSum.from_dict(w.to_dict()).to_dict() == w.to_dict()
    True
    """

    def __init__(self, amplitude, frequency, phase=0.0, sweep=0.0, start=0.0, width=np.inf, offset=0.0):
        amp = np.atleast_2d(as_float_array(amplitude, "amplitude"))
        if amp.ndim != 2:
            raise InputError(f"amplitude: expected shape (K, l), got {amp.shape}")
        K, l = amp.shape
        self.amplitude = amp.copy()
        self.frequency = _atoms(frequency, "frequency", K)
        self.sweep = _atoms(sweep, "sweep", K)
        self.start = _atoms(start, "start", K)
        width = np.broadcast_to(np.asarray(width, dtype=float), (K,)).copy() if np.ndim(width) <= 1 else None
        if width is None or np.isnan(width).any() or np.any(width <= 0):
            raise InputError("width: expected K positive window lengths (inf for no window)")
        self.width = width
        ph = np.asarray(as_float_array(phase, "phase"))
        try:
            self.phase = np.broadcast_to(ph if ph.ndim != 1 or ph.size != K else ph[:, None], (K, l)).copy()
        except ValueError:
            raise InputError(f"phase: expected a number or shape (K, l) = ({K}, {l}), got {ph.shape}") from None
        self.offset = _channels(offset, "offset", l)
        self.l = l
        self._params = self.params()
        windowed = np.isfinite(self.width)
        self.breakpoints = tuple(
            sorted({float(b) for b in np.concatenate([self.start[windowed], (self.start + self.width)[windowed]])})
        )

    def params(self):
        """The parameters as :func:`chirp_sum_eval` takes them: arrays with a leading batch axis of 1.

        Returns
        -------
        dict of ndarray
            ``amplitude``, ``phase`` (1, K, l); ``frequency``, ``sweep``, ``start``, ``width`` (1, K);
            ``offset`` (1, l).
        """
        return {
            "amplitude": self.amplitude[None],
            "phase": self.phase[None],
            "frequency": self.frequency[None],
            "sweep": self.sweep[None],
            "start": self.start[None],
            "width": self.width[None],
            "offset": self.offset[None],
        }

    def _both(self, t):
        # The simulator asks for w and dw/dt at the same times: evaluate once.
        key = t.tobytes()
        if getattr(self, "_cache_key", None) != key:
            w, wd = chirp_sum_eval(t, self._params)
            self._cache_key, self._cache = key, (w[0], wd[0])
        return self._cache

    def _value(self, t):
        return self._both(t)[0]

    def _derivative(self, t):
        return self._both(t)[1]

    def to_dict(self):
        return {
            "kind": "chirp-sum",
            "amplitude": self.amplitude.tolist(),
            "frequency": self.frequency.tolist(),
            "phase": self.phase.tolist(),
            "sweep": self.sweep.tolist(),
            "start": self.start.tolist(),
            "width": [None if not np.isfinite(x) else float(x) for x in self.width],
            "offset": self.offset.tolist(),
        }

    @classmethod
    def from_dict(cls, d):
        """Rebuild a signal from the output of :meth:`to_dict` (a null width is no window).

        Parameters
        ----------
        d : dict
            ``amplitude`` and ``frequency``, and optionally ``phase``, ``sweep``, ``start``, ``width``,
            ``offset``.

        Returns
        -------
        ChirpSum
        """
        width = [np.inf if x is None else float(x) for x in d.get("width", [None] * len(d["frequency"]))]
        return cls(
            d["amplitude"],
            d["frequency"],
            phase=d.get("phase", 0.0),
            sweep=d.get("sweep", 0.0),
            start=d.get("start", 0.0),
            width=width,
            offset=d.get("offset", 0.0),
        )


def chirp_sum_eval(t, params):
    """``(w, dw/dt)`` of a batch of :class:`ChirpSum` signals at the times ``t``.

    Each signal is ``w(t) = offset + sum_k a_k h_k(t) sin(omega_k t + beta_k t^2 / 2 + phi_k)`` (see
    :class:`ChirpSum`); ``dw/dt`` is its exact derivative.

    Parameters
    ----------
    t : float, array_like (T,) or (N, T)
        Times (s): the same for every signal, or one row of times per signal.
    params : dict of ndarray
        Arrays with a leading batch axis N: ``amplitude`` and ``phase`` (N, K, l), ``frequency``,
        ``sweep``, ``start``, ``width`` (N, K; ``inf`` for no window), ``offset`` (N, l).

    Returns
    -------
    w, w_dot : ndarray (N, T, l)

    Examples
    --------
    >>> from mimopi.disturbances import ChirpSum, chirp_sum_eval
    >>> w, w_dot = chirp_sum_eval([0.0, 1.0], ChirpSum([[0.1, 0.2]], [1.0]).params())
    >>> w.shape, w[0, 1].round(6).tolist()
    ((1, 2, 2), [0.084147, 0.168294])
    """
    return ChirpKernel(params)(t)


#: Fewest atoms for which harmonic frequencies are evaluated from the powers of one phasor.
_HARMONIC_MIN_ATOMS = 4


class ChirpKernel:
    """:func:`chirp_sum_eval` with what does not depend on the time prepared once (a signal evaluated often).

    Parameters
    ----------
    params : dict of ndarray
        As :func:`chirp_sum_eval` takes them.

    Examples
    --------
    >>> import numpy as np
    >>> from mimopi.disturbances import ChirpKernel, ChirpSum, chirp_sum_eval
    >>> params = ChirpSum([[0.1, 0.2]], [1.0], width=[3.0]).params()
    >>> bool(np.array_equal(ChirpKernel(params)([0.5, 1.0])[0], chirp_sum_eval([0.5, 1.0], params)[0]))
    True
    """

    def __init__(self, params):
        self.freq, self.sweep = params["frequency"][:, None, :], params["sweep"][:, None, :]  # (N, 1, K)
        self.swept = bool(np.any(self.sweep != 0.0))
        amp, phase = params["amplitude"], params["phase"]  # (N, K, l)
        # a_k sin(theta + phi) = sin(theta) a_k cos(phi) + cos(theta) a_k sin(phi): the transcendental work is
        # per atom, not per atom and channel
        self.a_cos, self.a_sin = amp * np.cos(phase), amp * np.sin(phase)
        self.offset = params["offset"][:, None, :]
        width = params["width"]
        self.windowed = not np.all(np.isinf(width))
        if self.windowed:
            self.start, self.flat = params["start"][:, None, :], ~np.isfinite(width)[:, None, :]
            self.safe = np.where(self.flat, 1.0, width[:, None, :])
            self.rate = np.pi / self.safe
        # harmonic atoms (omega_k = k omega_1, no sweep, no window: a Fourier basis, as falsify's linear worst case
        # uses): sin and cos of k omega_1 t from the powers of exp(j omega_1 t), one transcendental pair per time
        K = self.freq.shape[2]
        self.harmonic = (
            K >= _HARMONIC_MIN_ATOMS
            and not self.swept
            and not self.windowed
            and bool(np.all(np.abs(self.freq - self.freq[:, :, :1] * np.arange(1, K + 1)) <= 1e-13 * self.freq))
        )

    def take(self, rows):
        """The kernel of the signals ``rows`` (an index array or a slice): the prepared arrays sliced, nothing
        recomputed (a batched integration asks for changing subsets of its runs).

        Parameters
        ----------
        rows : slice or array_like of int
            Which signals.

        Returns
        -------
        ChirpKernel
        """
        out = object.__new__(ChirpKernel)
        for name, value in self.__dict__.items():
            out.__dict__[name] = value[rows] if isinstance(value, np.ndarray) else value
        return out

    def _sum(self, c_cos, c_sin):
        """``sum_k c_cos a_k cos(phi_k) + c_sin a_k sin(phi_k)`` per channel: (N, T, l)."""
        return c_cos @ self.a_cos + c_sin @ self.a_sin  # batched matmul: much faster than einsum here

    def __call__(self, t):
        """``(w, dw/dt)`` at the times ``t`` (float, (T,) or (N, T)); each (N, T, l)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        tt = tt[:, :, None] if tt.ndim == 2 else tt[None, :, None]  # (N or 1, T, 1)
        freq, sweep = self.freq, self.sweep
        if self.harmonic:  # to ~1e-14 of the direct sin and cos
            z1 = np.exp(1j * (freq[:, :, :1] * tt))  # (N, T, 1)
            z = np.cumprod(np.broadcast_to(z1, z1.shape[:2] + freq.shape[2:]), axis=2)
            st, ct = z.imag, z.real
        else:
            theta = freq * tt + 0.5 * sweep * tt * tt if self.swept else freq * tt  # (N, T, K)
            st, ct = np.sin(theta), np.cos(theta)
        inst = freq + sweep * tt if self.swept else freq
        if not self.windowed:  # the common case, kept cheap
            return self.offset + self._sum(st, ct), self._sum(inst * ct, -inst * st)
        x = np.where(self.flat, 0.0, (tt - self.start) / self.safe)
        outside = ~self.flat & ((x < 0.0) | (x > 1.0))
        ang = 2.0 * np.pi * x
        env = np.where(self.flat, 1.0, np.where(outside, 0.0, 0.5 * (1.0 - np.cos(ang))))  # (N, T, K)
        env_dot = np.where(self.flat | outside, 0.0, self.rate * np.sin(ang))
        e_inst = env * inst
        w = self.offset + self._sum(env * st, env * ct)
        return w, self._sum(env_dot * st + e_inst * ct, env_dot * ct - e_inst * st)


@dataclass(frozen=True, eq=False)
class ChirpSumBatch:
    """The parameters of N :class:`ChirpSum` signals with K atoms each, evaluated together.

    Signals with fewer atoms are padded with zero-amplitude atoms. :func:`mimopi.falsify` searches over
    such batches (one per family and generation).

    Attributes
    ----------
    amplitude, phase : ndarray (N, K, l)
        Per-channel amplitude ``a_k`` and phase ``phi_k`` (rad) of every atom.
    frequency, sweep : ndarray (N, K)
        Angular frequency ``omega_k`` (rad/s) and its sweep rate ``beta_k`` (rad/s^2).
    start, width : ndarray (N, K)
        The raised-cosine window of every atom (s); ``width = inf`` for no window.
    offset : ndarray (N, l)
        The constant added to each signal.

    Examples
    --------
    >>> import numpy as np
    >>> from mimopi.disturbances import ChirpSumBatch
    >>> batch = ChirpSumBatch.zeros(2, 1, 1)
    >>> batch.amplitude[:, 0, 0] = [1.0, 2.0]
    >>> batch.frequency[:, 0] = 0.5
    >>> w, w_dot = batch.evaluate([0.0, np.pi])
    >>> w.shape, np.round(w[:, 1, 0], 4).tolist()
    ((2, 2, 1), [1.0, 2.0])
    >>> batch.chirp_sum(1)
    ChirpSum(amplitude=[[2.0]], frequency=[0.5], phase=[[0.0]], sweep=[0.0], start=[0.0], width=[None], offset=[0.0])
    """

    amplitude: np.ndarray
    phase: np.ndarray
    frequency: np.ndarray
    sweep: np.ndarray
    start: np.ndarray
    width: np.ndarray
    offset: np.ndarray

    @classmethod
    def zeros(cls, N, K, l):
        """N zero signals of K atoms (zero amplitudes, no windows), to be filled in.

        Parameters
        ----------
        N : int
            Number of signals.
        K : int
            Atoms per signal.
        l : int
            Channels.

        Returns
        -------
        ChirpSumBatch
            Writable arrays.
        """
        return cls(
            amplitude=np.zeros((N, K, l)),
            phase=np.zeros((N, K, l)),
            frequency=np.zeros((N, K)),
            sweep=np.zeros((N, K)),
            start=np.zeros((N, K)),
            width=np.full((N, K), np.inf),
            offset=np.zeros((N, l)),
        )

    @property
    def N(self):
        """Number of signals."""
        return self.amplitude.shape[0]

    @property
    def K(self):
        """Atoms per signal."""
        return self.amplitude.shape[1]

    def params(self):
        """The parameters as :func:`~mimopi.disturbances.chirp_sum_eval` takes them.

        Returns
        -------
        dict of ndarray
            One entry per attribute.
        """
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def evaluate(self, t):
        """``(w, dw/dt)`` of every signal at the times ``t``.

        Parameters
        ----------
        t : float, array_like (T,) or (N, T)
            Times (s): the same for every signal, or one row per signal.

        Returns
        -------
        w, w_dot : ndarray (N, T, l)
        """
        return chirp_sum_eval(t, self.params())

    def breakpoints(self):
        """The window edges of every signal: where w or dw/dt is not smooth (what :class:`ChirpSum` lists).

        Returns
        -------
        ndarray (N, 2K)
            Each signal's edges, sorted, padded with ``inf``; only atoms :meth:`chirp_sum` keeps count.
        """
        keep = self.amplitude.any(axis=2)
        keep[~keep.any(axis=1), 0] = True
        windowed = keep & np.isfinite(self.width)
        edges = np.concatenate(
            [np.where(windowed, self.start, np.inf), np.where(windowed, self.start + self.width, np.inf)], 1
        )
        return np.sort(edges, axis=1)

    def chunks(self, t):
        """:meth:`evaluate` chunk by chunk of signals, to bound the memory on a fine time grid.

        Parameters
        ----------
        t : ndarray (T,)
            Times (s).

        Yields
        ------
        rows : slice
            The chunk's signals.
        values : (ndarray, ndarray)
            Their ``(w, dw/dt)``, each (chunk size, T, l).
        """
        N, K, l = self.amplitude.shape
        chunk = max(1, int(_CHUNK_SAMPLES // max(1, t.size * K * l)))
        for a in range(0, N, chunk):
            sl = slice(a, a + chunk)
            yield sl, self.take(sl).evaluate(t)

    def take(self, rows):
        """Some of the signals.

        Parameters
        ----------
        rows : slice or array_like of int or bool
            Which signals.

        Returns
        -------
        ChirpSumBatch
        """
        return ChirpSumBatch(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})

    def padded(self, K):
        """The same signals with K atoms: zero-amplitude atoms without window appended.

        Parameters
        ----------
        K : int
            Atoms per signal wanted.

        Returns
        -------
        ChirpSumBatch
            ``self`` when it already has at least K atoms.
        """
        if self.K >= K:
            return self
        out = {}
        for f in fields(self):
            a = getattr(self, f.name)
            if f.name != "offset":
                pad = [(0, 0), (0, K - a.shape[1])] + [(0, 0)] * (a.ndim - 2)
                a = np.pad(a, pad, constant_values=np.inf if f.name == "width" else 0.0)
            out[f.name] = a
        return ChirpSumBatch(**out)

    @staticmethod
    def concatenate(parts):
        """One batch of the signals of several, in order (padded to their largest number of atoms).

        Parameters
        ----------
        parts : sequence of ChirpSumBatch
            At least one; the same number of channels.

        Returns
        -------
        ChirpSumBatch
        """
        K = max(p.K for p in parts)
        padded = [p.padded(K) for p in parts]
        return ChirpSumBatch(
            **{f.name: np.concatenate([getattr(p, f.name) for p in padded]) for f in fields(ChirpSumBatch)}
        )

    def chirp_sum(self, i):
        """Signal ``i`` as a :class:`ChirpSum` (what a falsification run records as its disturbance).

        Parameters
        ----------
        i : int
            Index of the signal.

        Returns
        -------
        ChirpSum
            Without the padding and the zero-amplitude atoms (one atom kept at least).
        """
        keep = self.amplitude[i].any(axis=1)
        if not keep.any():
            keep[0] = True
        return ChirpSum(
            self.amplitude[i][keep],
            self.frequency[i][keep],
            self.phase[i][keep],
            self.sweep[i][keep],
            self.start[i][keep],
            self.width[i][keep],
            self.offset[i],
        )


#: Atom samples evaluated at once when a batch of signals is evaluated on a fine grid.
_CHUNK_SAMPLES = 4e6


def _atoms(value, name, K):
    arr = np.atleast_1d(as_float_array(value, name))
    if arr.ndim != 1 or arr.size not in (1, K):
        raise InputError(f"{name}: expected a number or {K} entries (one per atom), got shape {arr.shape}")
    return np.broadcast_to(arr, (K,)).astype(float).copy()


def as_disturbance(value, l, plant=None, name="disturbance"):
    """Normalise what :func:`mimopi.simulate` accepts into a bound :class:`Disturbance`.

    Parameters
    ----------
    value : Disturbance, callable, "plant", None or 0
        ``"plant"`` takes the plant's ``default_disturbance`` (the paper's sinusoids for the UAV; none for
        plants without one); ``None`` or ``0`` means no disturbance; a plain callable ``w(t)`` is wrapped
        in :class:`FromCallable`.
    l : int
        Number of channels (the plant's disturbance inputs).
    plant : Plant, optional
        Where ``"plant"`` looks (without one, ``"plant"`` means no disturbance).
    name : str
        The argument's name in error messages.

    Returns
    -------
    Disturbance
        Bound to ``l`` channels.

    Raises
    ------
    InputError
        Another string, or a disturbance with another number of channels.
    InputTypeError
        Anything else.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.disturbances import as_disturbance
    >>> as_disturbance("plant", 2, mp.examples.uav_guidance())
    Sinusoid(amplitude=[0.1, 0.1], frequency=[0.15, 0.15], phase=[0.0, 1.5707963267948966], offset=[0.0, 0.0])
    >>> as_disturbance(None, 2)
    Zero()
    """
    if isinstance(value, str):
        if value != "plant":
            raise InputError(f"{name}: expected 'plant', None, a Disturbance or a callable w(t), got {value!r}")
        value = getattr(plant, "default_disturbance", None) if plant is not None else None
    if value is None or (isinstance(value, numbers.Number) and not isinstance(value, bool) and value == 0):
        return Zero(l)
    if isinstance(value, Disturbance):
        return value.bind(l)
    if callable(value):
        return FromCallable(value).bind(l)
    raise InputTypeError(
        f"{name}: expected a Disturbance, a callable w(t), 'plant' or None, got {type(value).__name__}"
    )


__all__ = [
    "Disturbance",
    "Zero",
    "Sinusoid",
    "Step",
    "Pulse",
    "BandLimitedNoise",
    "FromCallable",
    "Sum",
    "as_disturbance",
    "ChirpSum",
    "ChirpSumBatch",
    "chirp_sum_eval",
    "ChirpKernel",
]
