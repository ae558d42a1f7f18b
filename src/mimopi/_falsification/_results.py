"""What :func:`mimopi.falsify` returns: the runs it simulated and its verdict."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..disturbances import ChirpSum
from ..exceptions import InputError


@dataclass(frozen=True, eq=False)
class FalsificationRun:
    """One simulated run of :func:`falsify`.

    Attributes
    ----------
    index : int
        Position in the history (0-based).
    family, phase : str
        The name of the run's family and the search phase (``"start"``, ``"screen"``, ``"optimise"``,
        ``"verify"``).
    valid : bool
        The certificate speaks about this run (docs/falsify.md: which runs count).
    ratio : float or None
        ``max_t lhs(t) / rhs(t)`` of the dissipation inequality; None when excluded.
    ratio_time : float or None
        Where the maximum is attained (s).
    reason : str
        Why the run is excluded ("" when valid).
    disturbance : ChirpSum
        The disturbance ``w(t)`` (with the offset that sets ``w(0)``).
    e0, u0, u_int0 : ndarray
        Initial error, input and integrator output (``u0 = K_P e0 + u_int0``).
    s0 : ndarray
        The run's initial velocity-form state ``[de/dt(0); C e(0)]``.
    s0_target : ndarray
        The state the search asked for (differs from ``s0`` only when unreachable).
    level0 : float
        ``s0^T P s0 / rho``.
    energy : float
        ``int_0^T ||dw/dt||^2``.
    params : dict
        The family's parameters (unit-box coordinates ``x``, the level and decoded values).
    trajectory : Trajectory or None
        Kept for the worst run only.
    check : DissipationCheck or None
        Verified runs only.

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant, lqr_gains
    >>> plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], np.eye(2))
    >>> K = lqr_gains(plant)
    >>> cert = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    >>> res = mp.falsify(plant, K, cert, budget=3, t_end=3.0, n_out=60, verify=1, families=["initial-state"])
    >>> w = res.worst
    >>> print(w.family, w.phase, w.valid, round(w.ratio, 3), w.check.holds)
    initial-state verify True 0.5 True
    """

    index: int
    family: str
    phase: str
    valid: bool
    ratio: float | None
    ratio_time: float | None
    reason: str
    disturbance: ChirpSum
    e0: np.ndarray
    u0: np.ndarray
    u_int0: np.ndarray
    s0: np.ndarray
    s0_target: np.ndarray
    level0: float
    energy: float
    params: dict = field(default_factory=dict)
    trajectory: object = field(default=None, repr=False)
    check: object = field(default=None, repr=False)

    def __post_init__(self):
        if (self.ratio is None) == self.valid:
            raise InputError("run: a valid run has a ratio, an excluded one has none")

    def to_dict(self):
        """The run as a JSON-ready dict (non-finite numbers as None).

        Returns
        -------
        dict
            Its attributes without the trajectory; the disturbance as :meth:`ChirpSum.to_dict` writes it
            and the check as :meth:`DissipationCheck.to_dict` does (verified runs only).
        """
        from .._io import to_jsonable

        d = {
            k: getattr(self, k)
            for k in (
                "index",
                "family",
                "phase",
                "valid",
                "ratio",
                "ratio_time",
                "reason",
                "e0",
                "u0",
                "u_int0",
                "s0",
                "s0_target",
                "level0",
                "energy",
                "params",
            )
        }
        d["disturbance"] = self.disturbance.to_dict()
        if self.check is not None:
            d["check"] = self.check.to_dict()
        return to_jsonable(d)


@dataclass(frozen=True, eq=False)
class FalsificationResult:
    """Outcome of :func:`falsify`.

    Attributes
    ----------
    violated : bool
        A verified valid run broke the certificate (``worst_ratio > 1``).
    worst_ratio : float or None
        Largest running ratio ``lhs / rhs`` over the verified valid runs (None if none was valid); for a
        plant-scope certificate the larger of that and the box ratio (the largest fraction of the way from
        the expansion point to a face of its input or state box, or to a rate limit).
    worst : FalsificationRun or None
        That run, with its :class:`~mimopi.Trajectory` and :class:`~mimopi.DissipationCheck`.
    n_evaluated, n_valid, n_excluded : int
        Simulations run (screening and verification), valid and excluded ones.
    excluded : tuple of FalsificationRun
        The excluded runs, each with its reason.
    history : tuple of FalsificationRun
        Every run in order (without trajectories).
    seed, budget : int
    seconds : float
        Wall-clock time.
    gamma, rho : float
        The certificate's gamma and validity level.
    model : str
        ``"plant"`` or ``"frozen"``: what was simulated (see :func:`falsify`).
    settings : dict
        Horizon, tolerances, limits, max_level, frequency range, ...
    predictions : dict
        Linearised references: H-infinity norm and peak frequency of the loop at
        ``A_K(0)``, ``(hinf / gamma)^2``, and the linearised finite-horizon worst ratio.
    notes : tuple of str
    breach : str
        How the worst run breaks a plant-scope certificate's boxes ("" when it does not).

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.examples import linear_plant, lqr_gains
    >>> plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], np.eye(2))
    >>> K = lqr_gains(plant)
    >>> cert = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    >>> res = mp.falsify(plant, K, cert, budget=3, t_end=3.0, n_out=60, verify=1, families=["initial-state"])
    >>> print(res.violated, res.n_evaluated, res.n_valid + res.n_excluded)
    False 3 3
    >>> print(res.summary())  # doctest: +ELLIPSIS
    falsification of gamma = ... (lyapunov, region ..., model plant)
    runs           3 of budget 3: 3 valid, 0 excluded (... s, seed 0)
    ...
    verdict        no violation found
    """

    violated: bool
    worst_ratio: float | None
    worst: FalsificationRun | None
    n_evaluated: int
    n_valid: int
    n_excluded: int
    excluded: tuple
    history: tuple
    seed: int
    budget: int
    seconds: float
    gamma: float
    rho: float
    model: str
    settings: dict = field(default_factory=dict)
    predictions: dict = field(default_factory=dict)
    notes: tuple = ()
    breach: str = ""

    def __post_init__(self):
        if not (
            self.n_evaluated == len(self.history) == self.n_valid + self.n_excluded
            and self.n_excluded == len(self.excluded)
        ):
            raise InputError("result: the run counts do not match the history")
        if self.violated != (self.worst_ratio is not None and self.worst_ratio > 1.0):
            raise InputError("result: violated means a worst ratio above 1")

    @property
    def worst_parts(self):
        """Plant scope: the largest dissipation ratio and box ratio over the verified valid runs (None otherwise)."""
        runs = [r for r in self.history if r.phase == "verify" and r.valid and "box_ratio" in r.params]
        if not runs:
            return None
        d = max(runs, key=lambda r: r.params["dissipation_ratio"])
        b = max(runs, key=lambda r: r.params["box_ratio"])
        return {
            "dissipation_ratio": d.params["dissipation_ratio"],
            "box_ratio": b.params["box_ratio"],
            "box_ratio_of": b.params["box_ratio_of"],
        }

    @property
    def ratios(self):
        """Ratio of every run in order (NaN for excluded runs)."""
        return np.array([np.nan if r.ratio is None else r.ratio for r in self.history])

    @property
    def screen_worst_ratio(self):
        """Largest ratio of any valid run, screening included (None if none was valid)."""
        r = self.ratios
        return float(np.nanmax(r)) if np.isfinite(r).any() else None

    def to_dict(self, trajectory=False):
        """The result as a JSON-ready dict (non-finite numbers as None).

        Parameters
        ----------
        trajectory : bool
            Add the worst run's trajectory with its arrays (large).

        Returns
        -------
        dict
            The verdict and counts, ``screen_worst_ratio``, the worst run (:meth:`FalsificationRun.to_dict`),
            the exclusions (index, family, phase, reason) and the history (ratio, level and energy per run).
        """
        from .._io import to_jsonable

        d = {
            k: getattr(self, k)
            for k in (
                "violated",
                "worst_ratio",
                "n_evaluated",
                "n_valid",
                "n_excluded",
                "seed",
                "budget",
                "seconds",
                "gamma",
                "rho",
                "model",
                "settings",
                "predictions",
                "notes",
                "breach",
            )
        }
        d["screen_worst_ratio"] = self.screen_worst_ratio
        d["worst_parts"] = self.worst_parts
        d["worst"] = None if self.worst is None else self.worst.to_dict()
        if trajectory and self.worst is not None and self.worst.trajectory is not None:
            d["worst"]["trajectory"] = self.worst.trajectory.to_dict(arrays=True)
        d["excluded"] = [
            {"index": r.index, "family": r.family, "phase": r.phase, "reason": r.reason} for r in self.excluded
        ]
        d["history"] = [
            {
                "index": r.index,
                "family": r.family,
                "phase": r.phase,
                "valid": r.valid,
                "ratio": r.ratio,
                "level0": r.level0,
                "energy": r.energy,
            }
            for r in self.history
        ]
        return to_jsonable(d)

    def to_json(self, path=None, trajectory=False):
        """The result as JSON text (:meth:`to_dict`, indented), written to ``path`` if given.

        Parameters
        ----------
        path : str or os.PathLike, optional
            The file to write (replaced atomically); None: only return the text.
        trajectory : bool
            Add the worst run's trajectory.

        Returns
        -------
        str
            The JSON text.
        """
        import json

        text = json.dumps(self.to_dict(trajectory=trajectory), indent=2)
        if path is not None:
            from .._io import atomic_write_text

            atomic_write_text(path, text + "\n")
        return text

    def summary(self):
        """The verdict, the worst run, the linearised references and the exclusions (what the CLI prints).

        Returns
        -------
        str
            One aligned line each; the excluded runs counted by reason.
        """
        s = self.settings
        lines = [
            f"falsification of gamma = {self.gamma:.6g} ({s.get('level')}, region {s.get('region')}, model {self.model})",
            f"runs           {self.n_evaluated} of budget {self.budget}: {self.n_valid} valid, {self.n_excluded} excluded "
            f"({self.seconds:.1f} s, seed {self.seed})",
        ]
        if self.worst is None:
            lines.append("worst ratio    - (no valid run)")
        else:
            w = self.worst
            at = "-" if w.ratio_time is None else f"{w.ratio_time:.4g} s"
            lines.append(
                f"worst ratio    {self.worst_ratio:.6g} ({w.family}, s0'Ps0 = {w.level0:.3g} rho, "
                f"int||dw/dt||^2 = {w.energy:.4g}, at t = {at})"
            )
            parts = self.worst_parts
            if parts:
                lines.append(
                    f"plant scope    worst dissipation ratio {parts['dissipation_ratio']:.6g}, worst box ratio "
                    f"{parts['box_ratio']:.6g} ({parts['box_ratio_of']}) over the verified runs"
                )
        p = self.predictions
        if p:
            lines.append(
                f"linearised     ||T||_inf = {p['hinf_norm']:.6g} at {p['hinf_frequency']:.4g} rad/s, "
                f"(||T||_inf/gamma)^2 = {p['hinf_ratio']:.4g}, finite-horizon worst {p['linear_worst_ratio']:.4g}"
            )
        reasons = {}
        for r in self.excluded:
            key = r.reason.split(" at t")[0].split(" (")[0]
            reasons[key] = reasons.get(key, 0) + 1
        for k, v in sorted(reasons.items(), key=lambda kv: -kv[1]):
            lines.append(f"excluded       {v} x {k}")
        lines.append(
            "verdict        "
            + (
                f"VIOLATED: {self.breach}"
                if self.breach
                else "VIOLATED: a run breaks the dissipation inequality"
                if self.violated
                else "no violation found"
                if self.worst is not None
                else "nothing tested"
            )
        )
        lines.extend(f"note           {n}" for n in self.notes)
        return "\n".join(lines)

    def _repr_html_(self):
        from .._html import html_block

        rows = [
            ("violated", self.violated),
            ("worst ratio", self.worst_ratio),
            ("valid runs", self.n_valid),
            ("excluded runs", self.n_excluded),
        ]
        return html_block("FalsificationResult", rows, self.summary())

    def __str__(self):
        return self.summary()

    def plot(self, axes=None):
        """The search history, the worst run's running inequality, its error and its disturbance rate.

        :func:`mimopi.plots.plot_falsification` of this result.

        Parameters
        ----------
        axes : array of 4 matplotlib Axes, optional
            Draw here; default a new 2 x 2 figure.

        Returns
        -------
        ndarray of 4 Axes
        """
        from .._plots.falsification import plot_falsification

        return plot_falsification(self, axes=axes)
