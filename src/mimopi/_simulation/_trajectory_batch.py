"""The record of a batch of simulated runs (what :func:`mimopi.simulate_many` returns)."""

from __future__ import annotations

import copy

import numpy as np

from ..exceptions import InputError, InputTypeError

#: Runs whose signals are evaluated together by :meth:`TrajectoryBatch.signals` (bounds the memory).
_SIGNAL_BLOCK = 64


class TrajectoryBatch:
    """N simulated runs on common output times: the same fields as :class:`Trajectory`, with a leading run axis.

    ``batch[i]`` (or :meth:`trajectory`) is run i as the :class:`Trajectory` :func:`simulate` returns for
    it; ``batch[a:b]`` or ``batch[index_array]`` is a batch of some runs. A run that stopped early
    (diverged, left the stop box, failed) has NaN states after its end; its status says why.

    Parameters
    ----------
    setup : BatchSetup
        The runs' resolved settings (plant, gains, output times, ...), as :func:`simulate_many` made them.
    loop : BatchLoop
        The loop model that computes the signals from the states.
    states : ndarray (N, T, nx)
        The integrated states at the output times (NaN after a run's end).
    modes : ndarray (N, T, 2, m) of int8
        The actuator modes there.
    status : sequence of str
        Each run's status.
    t_stop : ndarray (N,)
        Where a run stopped at an event (NaN if it did not).
    x_stop : ndarray (N, nx)
        The state there.
    modes_stop : ndarray (N, 2, m)
        The actuator modes there.
    switches : sequence of list
        Each run's actuator switches.

    Attributes
    ----------
    t : ndarray (T,)
        The output times (s).
    states : ndarray (N, T, nx)
        The integrated state of each run at each output time (NaN after its end).
    modes : ndarray (N, T, 2, m) of int8
        The actuator modes there.
    status : tuple of str
        Per run: ``"completed"``, ``"diverged: ..."``, ``"stopped: ..."`` or ``"failed: ..."``.
    t_stop : ndarray (N,)
        Where a run stopped at an event (NaN for a completed or failed run).
    switches : tuple of list
        Each run's actuator switches (as ``Trajectory.metadata["rate_limiter_switches"]``).

    Examples
    --------
    >>> import mimopi as mp
    >>> runs = mp.simulate_many(mp.examples.uav_guidance(), e0s=[[0.1, 0.05], [0.2, -0.1], [0.0, 0.1]], t_end=2.0)
    >>> len(runs), runs.e.shape, runs.completed.tolist()
    (3, (3, 201, 2), [True, True, True])
    >>> tr = runs[1]
    >>> print(tr.metadata["method"], round(tr.final_error, 4))
    RK45 0.0996
    >>> runs.signals("u")["u"].shape
    (3, 201, 2)
    """

    def __init__(self, setup, loop, states, modes, status, t_stop, x_stop, modes_stop, switches):
        self.setup, self._loop = setup, loop
        self.t = setup.template.times
        self.states, self.modes = states, modes
        self.status = tuple(status)
        self.t_stop, self.x_stop, self.modes_stop = t_stop, x_stop, modes_stop
        self.switches = tuple(switches)
        N = setup.n_runs
        if states.shape[:2] != (N, self.t.size) or len(self.status) != N or t_stop.shape != (N,):
            raise InputError(
                f"trajectory batch: {N} runs on {self.t.size} times, got states {states.shape} and "
                f"{len(self.status)} statuses"
            )

    @classmethod
    def of_problem(cls, problem):
        """The batch a finished :class:`LoopProblem` holds.

        Parameters
        ----------
        problem : LoopProblem
            An integrated batch problem.

        Returns
        -------
        TrajectoryBatch
        """
        p = problem
        return cls(p.setup, p.loop, p.states, p.out_modes, p.status, p.t_stop, p.x_stop, p.modes_stop, p.switches)

    @classmethod
    def concatenate(cls, parts):
        """One batch of the runs of several (chunks of one :func:`simulate_many` call), in order.

        Parameters
        ----------
        parts : sequence of TrajectoryBatch

        Returns
        -------
        TrajectoryBatch
        """
        from ._batch_loop import BatchLoop

        if len(parts) == 1:
            return parts[0]
        setup = _concatenate_setups([p.setup for p in parts])
        cat = np.concatenate
        return cls(
            setup,
            BatchLoop(setup),
            cat([p.states for p in parts]),
            cat([p.modes for p in parts]),
            sum((p.status for p in parts), ()),
            cat([p.t_stop for p in parts]),
            cat([p.x_stop for p in parts]),
            cat([p.modes_stop for p in parts]),
            sum((p.switches for p in parts), ()),
        )

    # ------------------------------------------------------------ runs
    def __len__(self):
        return self.setup.n_runs

    def __iter__(self):
        return (self.trajectory(i) for i in range(len(self)))

    def __getitem__(self, index):
        if isinstance(index, (int, np.integer)):
            i = int(index)
            if not -len(self) <= i < len(self):
                raise IndexError(f"run {i} of a batch of {len(self)}")
            return self.trajectory(i % len(self))
        rows = np.arange(len(self))[index]
        from ._batch_loop import BatchLoop

        setup = self.setup.take(rows)
        return TrajectoryBatch(
            setup,
            BatchLoop(setup),
            self.states[rows],
            self.modes[rows],
            [self.status[i] for i in rows],
            self.t_stop[rows],
            self.x_stop[rows],
            self.modes_stop[rows],
            [self.switches[i] for i in rows],
        )

    @property
    def completed(self):
        """Runs that reached the horizon (N,)."""
        return np.array([s == "completed" for s in self.status])

    @property
    def failed(self):
        """Runs the integration could not finish (N,): the status says why."""
        return np.array([s.startswith("failed") for s in self.status])

    def n_rows(self, i):
        """Output times run i reached.

        Parameters
        ----------
        i : int
            The run.

        Returns
        -------
        int
        """
        reached = np.isfinite(self.states[i]).all(axis=1)
        return int(np.nonzero(reached)[0][-1]) + 1 if reached.any() else 0

    def trajectory(self, i):
        """Run i as a :class:`Trajectory` (what :func:`simulate` returns for it).

        Parameters
        ----------
        i : int

        Returns
        -------
        Trajectory
        """
        from ._driver import _Run, _trajectory
        from ._loop import Loop

        if not isinstance(i, (int, np.integer)):
            raise InputTypeError(f"i: expected a run index, got {type(i).__name__}")
        s = self.setup.run(int(i))
        loop = Loop(s.plant, s.gains, s.limits, s.disturbance, s.anti_windup, s.e_bound)
        k = self.n_rows(i)
        t, x, modes = self.t[:k], self.states[i, :k], self.modes[i, :k].astype(int)
        if np.isfinite(self.t_stop[i]):  # stopped at an event: its state there is the last row (as simulate)
            t = np.append(t, self.t_stop[i])
            x = np.vstack([x, self.x_stop[i]])
            modes = np.concatenate([modes, self.modes_stop[i][None].astype(int)])
        run = _Run(t, x, modes, list(self.switches[i]), self.status[i])
        return _trajectory(loop, s, x[0], run)

    # ------------------------------------------------------------ fields of every run
    def _state(self, name):
        return self.states[..., getattr(self._loop.base.layout, name)]

    @property
    def e(self):
        """Errors (N, T, n)."""
        return self._state("e")

    @property
    def u_int(self):
        """Integrator outputs (N, T, m)."""
        return self._state("u_int")

    @property
    def integral_e(self):
        """``int C e`` (N, T, p)."""
        return self._state("ie")

    @property
    def integrals(self):
        """The running integrals of :attr:`Trajectory.integrals`, per run (N, T, ...); NaN after a run's end.

        ``omega_dot_sq`` is not set to inf after jumps of w here (:meth:`trajectory` does that per run).
        """
        out = {}
        for name in ("norm_e", "abs_e", "abs_e_dot", "s_sq", "omega_dot_sq", "magnitude_excess", "rate_limited_time"):
            v = self._state(name)
            out[name] = v[..., 0] if name in ("norm_e", "s_sq", "omega_dot_sq") else v
        return out

    def signals(self, *names, rows=None):
        """Signals of the loop at every output time of the runs ``rows`` (all by default).

        Parameters
        ----------
        *names : str
            Fields of the loop's signals: ``e_dot``, ``u``, ``u_dot``, ``u_cmd``, ``w``, ``w_dot``, ``r``,
            ``ce``, ``u_int_dot``, ``r_dot``, ``slewing``, ``saturated`` (and ``e``, ``u_int``, ``y``).
        rows : array of int, optional
            Which runs.

        Returns
        -------
        dict of ndarray
            Each (k, T, ...), NaN (False for flags) after a run's end.
        """
        rows = np.arange(len(self)) if rows is None else np.asarray(rows, dtype=int)
        T = self.t.size
        out = {}
        for a in range(0, rows.size, _SIGNAL_BLOCK):
            blk = rows[a : a + _SIGNAL_BLOCK]
            X = self.states[blk].reshape(-1, self.states.shape[2])
            ok = np.isfinite(X).all(axis=1)
            rr = np.repeat(blk, T)[ok]
            modes = self.modes[blk].reshape(-1, 2, self.modes.shape[-1])[ok].astype(int)
            w, w_dot = self.setup.signals.on_grid(blk, self.t)
            view = copy.copy(self._loop.view(rr))
            view.dist = _Sampled(w.reshape(-1, w.shape[-1])[ok], w_dot.reshape(-1, w.shape[-1])[ok])
            sig = view.signals(np.tile(self.t, blk.size)[ok], X[ok], modes)
            for name in names:
                v = getattr(sig, name)
                fill = False if v.dtype == bool else np.nan
                if name not in out:
                    out[name] = np.full((rows.size, T) + v.shape[1:], fill, dtype=v.dtype)
                full = np.full((blk.size * T,) + v.shape[1:], fill, dtype=v.dtype)
                full[ok] = v
                out[name][a : a + blk.size] = full.reshape((blk.size, T) + v.shape[1:])
        return out

    def __repr__(self):
        done = int(self.completed.sum())
        return f"TrajectoryBatch(plant={self.setup.template.plant.name!r}, runs={len(self)}, completed={done}, T={self.t.size})"


class _Sampled:
    """A disturbance already evaluated at the rows' times (what :meth:`Loop.signals` reads from it)."""

    def __init__(self, w, w_dot):
        self.w, self.w_dot = w, w_dot

    def value(self, t):
        return self.w

    def derivative(self, t):
        return self.w_dot


def _concatenate_setups(setups):
    """The setup of the runs of several setups of one batch, in order."""
    from dataclasses import replace

    from ._run_signals import ChirpSignals, SignalList

    first = setups[0]
    cat = np.concatenate
    sig = first.signals
    if isinstance(sig, ChirpSignals):
        from ..disturbances import ChirpSumBatch

        sig = ChirpSignals(ChirpSumBatch.concatenate([s.signals.batch for s in setups]))
    elif isinstance(sig, SignalList):
        sig = SignalList([d for s in setups for d in s.signals.signals])
    per_run = len(first.gains) > 1 or first.KP.ndim == 3
    return replace(
        first,
        gains=sum((s.gains for s in setups), ()) if per_run else first.gains,
        KP=cat([s.KP for s in setups]) if per_run else first.KP,
        KI=cat([s.KI for s in setups]) if per_run else first.KI,
        e0=cat([s.e0 for s in setups]),
        u_int0=cat([s.u_int0 for s in setups]),
        u0=None if first.u0 is None else cat([s.u0 for s in setups]),
        e_bound=cat([s.e_bound for s in setups]),
        signals=sig,
        tracking_times=None if first.tracking_times is None else cat([s.tracking_times for s in setups]),
    )
