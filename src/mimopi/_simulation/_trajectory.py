"""The record of a simulated run (what :func:`mimopi.simulate` returns) and its metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._gains import PIGains
from .._validation import check_choice
from ..exceptions import InputError, InputTypeError
from ._metrics import run_metrics


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run (the output of :func:`simulate`).

    Attributes
    ----------
    t : ndarray (N,)
        Output times (s).
    e, e_dot : ndarray (N, n)
        Error and its derivative.
    u, u_dot : ndarray (N, m)
        Applied input (after saturation and rate limiter) and its derivative.
    u_cmd : ndarray (N, m)
        Controller command ``K_P e + u_int`` before the actuator.
    u_int : ndarray (N, m)
        Integrator output (input units).
    integral_e : ndarray (N, p)
        ``int_0^t C e dt`` (the integral the controller acts on, without anti-windup).
    omega, omega_dot : ndarray (N, l)
        Disturbance and its derivative.
    saturated : ndarray (N, m) of bool
        Magnitude limit active (command outside ``[u_min, u_max]``).
    rate_limited : ndarray (N, m) of bool
        Rate limiter slewing (applied input lagging the command at the rate limit).
    integrals : dict of ndarray
        Running integrals from 0 to each output time: ``norm_e`` (int ||e||),
        ``abs_e``, ``abs_e_dot`` (``int |e_i|``, ``int |de_i/dt|``), ``s_sq`` (int ||s||^2),
        ``omega_dot_sq`` (int ||dw/dt||^2; inf after a jump of w), ``ce_gram`` and ``w_dot_gram``
        (``int (C e)(C e)^T`` (T, p, p) and ``int (dw/dt)(dw/dt)^T`` (T, l, l) without the jumps' impulses: a
        weighted certificate's two sides; runs of :func:`simulate` only),
        ``magnitude_excess`` (``int |u_cmd - sat(u_cmd)|`` per channel) and
        ``rate_limited_time`` (time spent slewing per channel).
    metadata : dict
        Plant, gains, preset, limits, anti-windup, integrator and its settings, e0, status
        (``"completed"`` or why the run stopped), the rate limiter's switches, ...
    gains : PIGains
    plant : Plant or None
        The simulated plant (None for a trajectory read from JSON).

    See Also
    --------
    simulate, metrics, check_dissipation

    Examples
    --------
    >>> import mimopi as mp
    >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=1.0, dt=0.1)
    >>> tr.t.shape, tr.e.shape, tr.u.shape
    ((11,), (11, 2), (11, 2))
    >>> print(tr.metadata["status"], tr.limit_active)
    completed True
    >>> back = mp.Trajectory.from_dict(tr.to_dict())
    >>> bool((back.e == tr.e).all())
    True
    """

    t: np.ndarray
    e: np.ndarray
    e_dot: np.ndarray
    u: np.ndarray
    u_dot: np.ndarray
    u_cmd: np.ndarray
    u_int: np.ndarray
    integral_e: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    saturated: np.ndarray
    rate_limited: np.ndarray
    integrals: dict
    metadata: dict = field(default_factory=dict)
    gains: PIGains | None = None
    plant: object = field(default=None, repr=False)

    ARRAYS = (
        "t",
        "e",
        "e_dot",
        "u",
        "u_dot",
        "u_cmd",
        "u_int",
        "integral_e",
        "omega",
        "omega_dot",
        "saturated",
        "rate_limited",
    )

    def __post_init__(self):
        N = np.shape(self.t)[:1]
        for name in self.ARRAYS:
            if np.shape(getattr(self, name))[:1] != N:
                raise InputError(
                    f"trajectory: {name}: expected {N[0] if N else 0} rows (one per output time), "
                    f"got shape {np.shape(getattr(self, name))}"
                )

    @property
    def n(self):
        """Number of errors."""
        return self.e.shape[1]

    @property
    def m(self):
        """Number of inputs."""
        return self.u.shape[1]

    @property
    def t_end(self):
        """The last output time (s): the horizon, or where the run stopped."""
        return float(self.t[-1])

    @property
    def s(self):
        """Velocity-form state ``s = [de/dt; C e]``, shape (N, n + p)."""
        C = np.asarray(self.metadata.get("integral_outputs", np.eye(self.n)), dtype=float)
        return np.hstack([self.e_dot, self.e @ C.T])

    @property
    def final_error(self):
        """``||e(t_end)||_2``."""
        return float(np.linalg.norm(self.e[-1]))

    @property
    def label(self):
        """The run's label (``simulate(..., label=...)``; the plots' legends), empty if none."""
        return self.metadata.get("label") or ""

    @property
    def limit_active(self):
        """True if a magnitude or rate limit was active at any time of the run.

        Uses the integrated limit activity (exact between output times) as well as
        the flags at the output times.
        """
        return bool(
            self.saturated.any()
            or self.rate_limited.any()
            or np.any(self.integrals["magnitude_excess"][-1] > 0)
            or np.any(self.integrals["rate_limited_time"][-1] > 0)
        )

    def metrics(self, last_fraction=0.25, settle_band=None, settle_fraction=0.02):
        """The performance metrics of this run: :func:`~mimopi.metrics` ``(self, ...)``.

        Parameters
        ----------
        last_fraction : float
            Fraction of the horizon, at its end, over which the standard deviations are taken (in (0, 1]).
        settle_band : float, optional
            ``||e||`` band of the settling time; default ``settle_fraction * ||e(0)||``.
        settle_fraction : float
            The default band as a fraction of ``||e(0)||``.

        Returns
        -------
        Metrics
        """
        return run_metrics(self, last_fraction, settle_band, settle_fraction)

    def plot(self, kind="overview", ax=None, **kwargs):
        """Plot the run.

        Parameters
        ----------
        kind : {"overview", "time", "phase"}
            ``"overview"``: error, applied input with its limits, input rate with its limits
            (:func:`~mimopi.plots.plot_trajectory`); ``"time"``: ``|e(t)|`` and ``|de/dt(t)|``, the paper's
            Fig. 4 (:func:`~mimopi.plots.plot_time_response`); ``"phase"``: the error over the ``L_K(e)``
            heatmap, Fig. 2 (:func:`~mimopi.plots.plot_phase_portrait`).
        ax : matplotlib Axes or array of Axes, optional
            Where to draw (the ``axes`` of the first two, the ``ax`` of the phase portrait); default a new
            figure.
        **kwargs
            The other options of that plot function.

        Returns
        -------
        matplotlib Axes or ndarray of Axes
            What the plot function returns.

        Raises
        ------
        InputError
            An unknown ``kind``.

        Examples
        --------
        >>> import mimopi as mp
        >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=1.0, dt=0.1)
        >>> tr.plot().shape, len(tr.plot("time", log=True))
        ((3, 2), 2)
        """
        from .._plots import trajectory as plots

        check_choice(kind, "kind", ("overview", "time", "phase"))
        if kind == "overview":
            return plots.plot_trajectory(self, axes=ax, **kwargs)
        if kind == "time":
            return plots.plot_time_response([self], axes=ax, **kwargs)
        return plots.plot_phase_portrait([self], ax=ax, **kwargs)

    def to_dict(self, arrays=True):
        """The run as a JSON-ready dict; :meth:`from_dict` reads it back (with its arrays).

        Parameters
        ----------
        arrays : bool
            Include every signal and running integral (False: the metadata, final error, limit activity
            and metrics only).

        Returns
        -------
        dict
            ``metadata``, ``final_error``, ``limit_active``, ``metrics`` and, with ``arrays``, ``arrays`` and
            ``integrals`` (non-finite values as None).
        """
        from .._io import to_jsonable

        d = {
            "metadata": to_jsonable(self.metadata),
            "final_error": self.final_error,
            "limit_active": self.limit_active,
            "metrics": self.metrics().to_dict(),
        }
        if arrays:
            d["arrays"] = {name: to_jsonable(getattr(self, name)) for name in self.ARRAYS}
            d["integrals"] = to_jsonable(self.integrals)
        return d

    def columns(self):
        """Every scalar signal as a column, in the order :meth:`to_csv` writes them.

        Returns
        -------
        names : list of str
            ``t``, the errors and their rates, the inputs, their rates, commands and integrator outputs, the
            integrals of ``C e``, the disturbance and its rate, the limit flags, ``int_s_sq`` and
            ``int_omega_dot_sq``.
        matrix : ndarray (N, len(names))
            One row per output time (flags as 0/1).

        Examples
        --------
        >>> import mimopi as mp
        >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=1.0, dt=0.1)
        >>> names, data = tr.columns()
        >>> names[:3], data.shape
        (['t', 'e_chi', 'e_gamma'], (11, 25))
        """
        meta = self.metadata
        sn = meta.get("state_names") or [f"e{i + 1}" for i in range(self.n)]
        un = meta.get("input_names") or [f"u{i + 1}" for i in range(self.m)]
        l = self.omega.shape[1]
        p = self.integral_e.shape[1]
        names = ["t"]
        cols = [self.t[:, None]]
        names += list(sn)
        cols.append(self.e)
        names += [f"d{s}_dt" for s in sn]
        cols.append(self.e_dot)
        names += list(un)
        cols.append(self.u)
        names += [f"d{u}_dt" for u in un]
        cols.append(self.u_dot)
        names += [f"{u}_cmd" for u in un]
        cols.append(self.u_cmd)
        names += [f"{u}_int" for u in un]
        cols.append(self.u_int)
        names += [f"int_e{i + 1}" for i in range(p)]
        cols.append(self.integral_e)
        names += [f"w{i + 1}" for i in range(l)]
        cols.append(self.omega)
        names += [f"dw{i + 1}_dt" for i in range(l)]
        cols.append(self.omega_dot)
        names += [f"{u}_saturated" for u in un]
        cols.append(self.saturated.astype(float))
        names += [f"{u}_rate_limited" for u in un]
        cols.append(self.rate_limited.astype(float))
        names += ["int_s_sq", "int_omega_dot_sq"]
        cols.append(np.column_stack([self.integrals["s_sq"], self.integrals["omega_dot_sq"]]))
        return names, np.hstack(cols)

    def to_csv(self, path):
        """Write the run as CSV: a header of :meth:`columns`' names, one row per output time (flags as 0/1).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (replaced atomically).
        """
        from .._io import atomic_write_text

        names, data = self.columns()
        # one %-format per row, not one f-string per value (5x faster); %g writes inf as "inf"
        row = ",".join(["%.12g"] * len(names))
        atomic_write_text(path, "\n".join([",".join(names)] + [row % tuple(r) for r in data.tolist()]) + "\n")

    @classmethod
    def from_dict(cls, d):
        """Rebuild a trajectory from the output of :meth:`to_dict` (written with its arrays).

        The plant itself is not stored (``plant`` is None): metrics, the
        dissipation check and the time plots work; the phase portrait needs a
        ``field``.

        Parameters
        ----------
        d : dict
            The output of ``to_dict(arrays=True)``.

        Returns
        -------
        Trajectory

        Raises
        ------
        InputError
            The dict has no arrays, misses one, or holds a non-numeric one.
        InputTypeError
            ``d`` is not a mapping.
        """
        if not isinstance(d, dict):
            raise InputTypeError(f"trajectory: expected a mapping, got {type(d).__name__}")
        if "arrays" not in d or "integrals" not in d:
            raise InputError("trajectory: the JSON has no arrays (written with arrays=False?)")
        arrays, integrals, meta = d["arrays"], d["integrals"], d.get("metadata") or {}
        if not isinstance(arrays, dict) or not isinstance(integrals, dict) or not isinstance(meta, dict):
            raise InputError("trajectory: arrays, integrals and metadata must be mappings")
        missing = [k for k in cls.ARRAYS if k not in arrays]
        if missing:
            raise InputError(f"trajectory: missing array(s) {', '.join(missing)}")

        def arr(name, x, inf_for_null=False):
            try:
                a = np.array(x, dtype=float)  # nulls (non-finite values in to_dict) read back as NaN
            except (TypeError, ValueError):
                raise InputError(f"trajectory: {name}: expected a numeric array") from None
            if inf_for_null:  # the only non-finite values a run stores: int ||dw/dt||^2 after a jump
                a[np.isnan(a)] = np.inf
            return a

        out = {name: arr(name, arrays[name]) for name in cls.ARRAYS}
        for name in ("saturated", "rate_limited"):
            out[name] = out[name].astype(bool)
        ints = {k: arr(f"integrals.{k}", v, inf_for_null=(k == "omega_dot_sq")) for k, v in integrals.items()}
        gains = PIGains.from_dict(meta["K"], name="trajectory: K") if isinstance(meta.get("K"), dict) else None
        return cls(**out, integrals=ints, metadata=dict(meta), gains=gains, plant=None)

    @classmethod
    def from_json(cls, path):
        """Read a trajectory written by :meth:`to_json` (``mimopi simulate --out run.json``).

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file.

        Returns
        -------
        Trajectory
            Without its plant (see :meth:`from_dict`).
        """
        from .._io import read_json

        return cls.from_dict(read_json(path, "trajectory"))

    def to_json(self, path=None, arrays=True):
        """The run as JSON text (:meth:`to_dict`, indented), written to ``path`` if given.

        Parameters
        ----------
        path : str or os.PathLike, optional
            The file to write (replaced atomically); None: only return the text.
        arrays : bool
            Include every signal (needed to read the run back).

        Returns
        -------
        str
            The JSON text.

        Examples
        --------
        >>> import mimopi as mp
        >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=1.0, dt=0.1)
        >>> text = tr.to_json("run.json")
        >>> back = mp.Trajectory.from_json("run.json")
        >>> bool((back.u == tr.u).all()), back.plant is None
        (True, True)
        """
        import json

        text = json.dumps(self.to_dict(arrays=arrays), indent=2, allow_nan=False)
        if path is not None:
            from .._io import atomic_write_text

            atomic_write_text(path, text + "\n")
        return text

    def _repr_html_(self):
        from .._html import html_block

        rows = [
            ("plant", self.metadata.get("plant")),
            ("preset", self.metadata.get("preset")),
            ("t_end", self.t_end),
            ("samples", self.t.size),
            ("final |e|", self.final_error),
            ("limit active", self.limit_active),
        ]
        return html_block("Trajectory", rows)

    def __repr__(self):
        return (
            f"Trajectory(plant={self.metadata.get('plant')!r}, preset={self.metadata.get('preset')!r}, "
            f"t_end={self.t_end:g}, N={self.t.size}, final |e|={self.final_error:.4g}, "
            f"limit_active={self.limit_active})"
        )


def metrics(trajectory, last_fraction=0.25, settle_band=None, settle_fraction=0.02):
    """Performance metrics of a simulated run.

    The integrals come from the simulation's quadrature states (exact to the integration tolerance,
    not sums over the output samples); the definitions are in docs/simulation.md.

    Parameters
    ----------
    trajectory : Trajectory
    last_fraction : float
        Fraction of the horizon, at its end, over which the standard deviations are taken (in (0, 1]).
    settle_band : float, optional
        ``||e||`` band of the settling time; default ``settle_fraction * ||e(0)||``.
    settle_fraction : float

    Returns
    -------
    Metrics

    See Also
    --------
    simulate, Trajectory.metrics

    Examples
    --------
    >>> import mimopi as mp
    >>> tr = mp.simulate(mp.examples.uav_guidance(), t_end=2.0)
    >>> m = mp.metrics(tr)
    >>> print(round(m.itae, 4), m.limit_active)
    0.7379 True
    """
    if not isinstance(trajectory, Trajectory):
        raise InputTypeError(f"trajectory: expected a Trajectory from simulate, got {type(trajectory).__name__}")
    return trajectory.metrics(last_fraction, settle_band, settle_fraction)
