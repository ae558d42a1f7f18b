"""The disturbances of a batch of runs: one signal for all, a :class:`ChirpSumBatch` or one signal per run.

The batched loop evaluates them row by row: row ``i`` of a call is run ``rows[i]`` at its own time ``t[i]``.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..disturbances import ChirpKernel, ChirpSumBatch, Disturbance, as_disturbance
from ..exceptions import InputError, InputTypeError


class RunSignals:
    """The disturbances of N runs (see :func:`as_run_signals`)."""

    n_runs = None  # None: one signal for any number of runs

    def rows(self, rows):
        """What :class:`Loop` evaluates for the runs ``rows``: ``value(t)``, ``derivative(t)`` with one time per row."""
        raise NotImplementedError  # pragma: no cover - interface

    def run(self, i):
        """Run i's disturbance as a :class:`~mimopi.disturbances.Disturbance` (what its trajectory records)."""
        raise NotImplementedError  # pragma: no cover - interface

    def breakpoints(self, t_end, N):
        """(N, B) array: each run's breakpoints in (0, t_end), sorted, padded with inf."""
        raise NotImplementedError  # pragma: no cover - interface

    def on_grid(self, rows, times):
        """``(w, dw/dt)`` of the runs ``rows`` at the common ``times``, each (k, T, l)."""
        k, T = len(rows), len(times)
        sig = self.rows(np.repeat(rows, T))
        t = np.tile(times, k)
        return sig.value(t).reshape(k, T, -1), sig.derivative(t).reshape(k, T, -1)


class SharedSignal(RunSignals):
    """One disturbance for every run (evaluated at each row's time)."""

    def __init__(self, signal):
        self.signal = signal

    def rows(self, rows):
        return self.signal

    def run(self, i):
        return self.signal

    def breakpoints(self, t_end, N):
        b = np.array(sorted({float(x) for x in self.signal.breakpoints if 0.0 < x < t_end}), dtype=float)
        return np.broadcast_to(b, (N, b.size))


class _ChirpRows:
    """Signals ``rows`` of a :class:`ChirpSumBatch`, each evaluated at its own time (w and dw/dt together). The
    batch's kernel is sliced to the rows when they are first evaluated (a loop view whose disturbance is replaced
    by sampled values, as :meth:`TrajectoryBatch.signals` makes, never slices it)."""

    def __init__(self, kernel, rows):
        self._whole, self._rows, self._kernel = kernel, rows, None
        self._key, self._value = None, None

    @property
    def kernel(self):
        if self._kernel is None:
            self._kernel = self._whole.take(self._rows)
        return self._kernel

    def _both(self, t):
        key = t.tobytes()
        if self._key != key:
            w, wd = self.kernel(np.asarray(t, dtype=float)[:, None])
            self._key, self._value = key, (w[:, 0], wd[:, 0])
        return self._value

    def value(self, t):
        return self._both(np.atleast_1d(t))[0]

    def derivative(self, t):
        return self._both(np.atleast_1d(t))[1]


class ChirpSignals(RunSignals):
    """One :class:`~mimopi.disturbances.ChirpSum` per run, held as a :class:`ChirpSumBatch` (evaluated together)."""

    def __init__(self, batch):
        self.batch = batch
        self.n_runs = batch.N
        self._key, self._rows, self._kernel = None, None, None

    @property
    def kernel(self):
        """The batch's :class:`~mimopi.disturbances.ChirpKernel`, prepared once (rows are slices of it)."""
        if self._kernel is None:
            self._kernel = ChirpKernel(self.batch.params())
        return self._kernel

    def rows(self, rows):
        key = rows.tobytes()
        if self._key != key:  # the integrator asks for the same rows at every stage of a step
            self._key, self._rows = key, _ChirpRows(self.kernel, np.array(rows))  # a copy: sliced later
        return self._rows

    def on_grid(self, rows, times):
        w, wd = self.kernel.take(rows)(times)  # every run on the shared times: no row repeated
        return w, wd

    def run(self, i):
        return self.batch.chirp_sum(int(i))

    def breakpoints(self, t_end, N):
        b = self.batch.breakpoints()
        return np.where((b > 0.0) & (b < t_end), b, np.inf)


class _ListRows:
    """Signals ``rows`` of a list, each evaluated at its own time (one call per row)."""

    def __init__(self, signals):
        self.signals = signals

    def value(self, t):
        return np.array([s.value(float(ti)) for s, ti in zip(self.signals, np.atleast_1d(t))])

    def derivative(self, t):
        return np.array([s.derivative(float(ti)) for s, ti in zip(self.signals, np.atleast_1d(t))])


class SignalList(RunSignals):
    """Any disturbances, one per run (evaluated run by run: a :class:`ChirpSumBatch` is much faster)."""

    def __init__(self, signals):
        self.signals = list(signals)
        self.n_runs = len(self.signals)

    def rows(self, rows):
        return _ListRows([self.signals[int(i)] for i in rows])

    def run(self, i):
        return self.signals[int(i)]

    def breakpoints(self, t_end, N):
        per_run = [sorted({float(x) for x in s.breakpoints if 0.0 < x < t_end}) for s in self.signals]
        width = max((len(b) for b in per_run), default=0)
        out = np.full((len(per_run), width), np.inf)
        for i, b in enumerate(per_run):
            out[i, : len(b)] = b
        return out


def as_run_signals(value, l, plant, name="disturbances"):
    """The :class:`RunSignals` of ``simulate_many``'s ``disturbances``.

    One disturbance (anything :func:`~mimopi.simulate` accepts) is shared by every run; a
    :class:`ChirpSumBatch` or a sequence of disturbances gives one per run.
    """
    if isinstance(value, ChirpSumBatch):
        if value.amplitude.shape[2] != l:
            raise InputError(f"{name}: the batch has {value.amplitude.shape[2]} channels, the plant has {l}")
        return ChirpSignals(value)
    if isinstance(value, (list, tuple)):
        if not value:
            raise InputError(f"{name}: an empty sequence (give one disturbance per run)")
        return SignalList([as_disturbance(v, l, plant, name=f"{name}[{i}]") for i, v in enumerate(value)])
    if value is None or isinstance(value, (str, Disturbance, numbers.Number)) or callable(value):
        return SharedSignal(as_disturbance(value, l, plant, name=name))
    raise InputTypeError(
        f"{name}: expected a Disturbance, 'plant', None, a ChirpSumBatch or a sequence of disturbances, "
        f"got {type(value).__name__}"
    )
