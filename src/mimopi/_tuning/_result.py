"""The outcome of :func:`~mimopi.tune`: gains, their certificates at every level, and the run's record."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .._batch import CertificateBatch
from .._certificate import Certificate
from .._gains import PIGains
from .._region import Box
from ..exceptions import InputError, InputTypeError


@dataclass(frozen=True, eq=False)
class TuneResult:
    """The outcome of :func:`~mimopi.tune`: the gains, their certificates and the record of the run.

    Attributes
    ----------
    K : PIGains
        The tuned gains.
    certificate : Certificate
        ``K`` certified at the requested ``level`` and ``convention``.
    certificates : dict
        ``K`` re-certified at every registered level (the paper level with both
        conventions, keys ``"paper"`` and ``"paper-code"``).
    method : {"search", "lmi"}
        The method's ``name``.
    objective, level, convention, structure : str
    objective_value : float
        gamma, R_K or I_K of ``K`` at ``level`` (NaN if not certified there); for a plant-scope objective the
        energy admitted from rest or the plant-scope gamma (NaN unless ``certificate`` is plant-scope and meets
        the objective's bound).
    objective_bound : dict or None
        A plant-scope objective's bound: ``{"gamma_max": ...}`` (:class:`~mimopi.MaxDisturbanceBudget`) or
        ``{"budget": ...}`` (:class:`~mimopi.MinPlantGamma`).
    elapsed : float
        Wall time of the whole run (seconds).
    timings : dict
        Seconds per stage ("global", "local" or "synthesis", and "certify").
    n_evaluations : int
        Candidates certified (a search; 0 for the synthesis).
    history : tuple of dict
        One record per iteration: stage, iteration, n_evaluations, best_value
        (penalized), best_objective, elapsed.
    interrupted : bool
        True if the run was stopped (Ctrl-C, a callback or the time budget):
        ``K`` is the best found so far (``message`` says which).
    seed : int or None
    theta, bounds : ndarray or None
        Structure parameters of ``K`` (d,) and the search box (d, 2).
    synthesis : dict or None
        LMI synthesis: gamma bound (solver and re-verified), X, Y, P, status,
        vertices, the constraints imposed, ``bound_respected`` by the lmi level,
        gamma at every level and the rate check on the invariant ellipsoid.
    rate_check : dict or None
        Whether the rate limits hold on the validity region
        (:func:`~mimopi._tuning.rate_limit_check`).
    plant, message : str
    region : Box
    notes : tuple of str
    on_bound : tuple of str
        The structure parameters of ``K`` on a face of the final search box
        (e.g. ``"KP[0,0] (upper bound 3.39)"``); empty when none is.
    ray_test : dict or None
        A search whose best candidate touched its default box: the objective at
        ``c K`` for ``factors`` c = 1, 2, ..., 1024 and ``improving`` (it gets
        better all along: the problem has no minimiser without a gain bound).
    refinement : dict or None
        The iterated-LMI refinement: the start, the bound after each step, the
        steps taken and why it stopped.
    evaluated : CertificateBatch or None
        Every candidate of a search's global stage (a grid: the certified ones
        only); written by :meth:`to_dict` only when asked.

    See Also
    --------
    tune, Certificate

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import REGIONS, uav_guidance
    >>> r = mp.tune(uav_guidance(), REGIONS["Omega1"], method="lmi")
    >>> print(r.method, round(r.synthesis["gamma_bound"], 3), sorted(r.timings))
    lmi 3.827 ['certify', 'synthesis']
    >>> back = mp.TuneResult.from_dict(r.to_dict())
    >>> back.K == r.K, back.gamma == r.gamma
    (True, True)
    """

    K: PIGains
    certificate: Certificate
    certificates: dict
    method: str
    objective: str
    objective_value: float
    level: str
    convention: str
    structure: str
    elapsed: float
    timings: dict
    n_evaluations: int
    history: tuple
    interrupted: bool = False
    seed: int | None = None
    theta: np.ndarray | None = None
    bounds: np.ndarray | None = None
    synthesis: dict | None = None
    rate_check: dict | None = None
    plant: str = ""
    region: Box | None = None
    message: str = ""
    notes: tuple = ()
    on_bound: tuple = ()
    ray_test: dict | None = None
    refinement: dict | None = None
    evaluated: CertificateBatch | None = field(default=None, repr=False)
    objective_bound: dict | None = None

    def __post_init__(self):
        if self.objective_bound is not None and self.certificate.feasible and self.certificate.scope != "plant":
            raise InputError("certificate: a plant-scope objective's result must hold a plant-scope certificate")

    @property
    def no_minimiser(self):
        """True if the search found the objective improving without bound as the gains grow (:attr:`ray_test`)."""
        return bool(self.ray_test and self.ray_test.get("improving"))

    @property
    def gamma(self):
        """Certified gamma at ``level`` (None if not certified)."""
        return self.certificate.gamma

    def to_dict(self, include_evaluated=False):
        """The result as a JSON-ready dict; :meth:`from_dict` reads it back.

        Parameters
        ----------
        include_evaluated : bool
            Also write :attr:`evaluated` (every candidate of the global stage: large).

        Returns
        -------
        dict
            ``"K"`` holds the gains, so :meth:`PIGains.from_dict` reads them from it too; the certificates as
            :meth:`Certificate.to_dict` writes them; NaN and inf as None (null).
        """
        from .._io import to_jsonable

        d = {
            "K": self.K.to_dict(),
            "method": self.method,
            "objective": self.objective,
            "objective_value": to_jsonable(self.objective_value),
            "objective_bound": to_jsonable(self.objective_bound),
            "level": self.level,
            "convention": self.convention,
            "structure": self.structure,
            "gamma": to_jsonable(self.certificate.gamma),
            "certified": bool(self.certificate.feasible),
            "certificate": self.certificate.to_dict(),
            "certificates": {k: c.to_dict() for k, c in self.certificates.items()},
            "elapsed": to_jsonable(self.elapsed),  # NaN after from_dict without it: null, not a bare NaN
            "timings": to_jsonable(self.timings),
            "n_evaluations": int(self.n_evaluations),
            "history": to_jsonable(list(self.history)),
            "interrupted": bool(self.interrupted),
            "seed": self.seed,
            "theta": to_jsonable(self.theta),
            "bounds": to_jsonable(self.bounds),
            "synthesis": to_jsonable(self.synthesis),
            "rate_check": to_jsonable(self.rate_check),
            "plant": self.plant,
            "region": None if self.region is None else self.region.to_dict(),
            "message": self.message,
            "notes": list(self.notes),
            "on_bound": list(self.on_bound),
            "ray_test": to_jsonable(self.ray_test),
            "refinement": to_jsonable(self.refinement),
        }
        if include_evaluated and self.evaluated is not None:
            d["evaluated"] = self.evaluated.to_dict()
        return d

    def to_json(self, path=None, include_evaluated=False):
        """The result as JSON text (:meth:`to_dict`, indented), written to ``path`` if given.

        Parameters
        ----------
        path : str or os.PathLike, optional
            The file to write (replaced atomically); None: only return the text.
        include_evaluated : bool
            Also write :attr:`evaluated`.

        Returns
        -------
        str
            The JSON text.
        """
        text = json.dumps(self.to_dict(include_evaluated), indent=2, allow_nan=False)
        if path is not None:
            from .._io import atomic_write_text

            atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_dict(cls, d):
        """Rebuild a result from the output of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            At least ``K``, ``certificate``, ``method`` and ``objective``; the others default as the attributes
            do (:attr:`evaluated` is not read back).

        Returns
        -------
        TuneResult

        Raises
        ------
        InputError
            A required key is missing or a value is malformed.
        InputTypeError
            ``d`` is not a mapping.
        """
        if not isinstance(d, dict):
            raise InputTypeError(f"tune result: expected a mapping, got {type(d).__name__}")
        missing = [k for k in ("K", "certificate", "method", "objective") if k not in d]
        if missing:
            raise InputError(f"tune result: missing key(s) {', '.join(missing)}")

        def arr(x):
            return None if x is None else np.asarray(x, dtype=float)

        def num(x):
            return float("nan") if x is None else float(x)

        return cls(
            K=PIGains.from_dict(d["K"]),
            certificate=Certificate.from_dict(d["certificate"]),
            certificates={k: Certificate.from_dict(v) for k, v in (d.get("certificates") or {}).items()},
            method=d["method"],
            objective=d["objective"],
            objective_value=num(d.get("objective_value")),
            objective_bound=d.get("objective_bound"),
            level=d.get("level", "paper"),
            convention=d.get("convention", "theorem"),
            structure=d.get("structure", ""),
            elapsed=num(d.get("elapsed")),
            timings=d.get("timings") or {},
            n_evaluations=int(d.get("n_evaluations", 0)),
            history=tuple(d.get("history") or ()),
            interrupted=bool(d.get("interrupted", False)),
            seed=d.get("seed"),
            theta=arr(d.get("theta")),
            bounds=arr(d.get("bounds")),
            synthesis=d.get("synthesis"),
            rate_check=d.get("rate_check"),
            plant=d.get("plant", ""),
            region=None if d.get("region") is None else Box.from_dict(d["region"]),
            message=d.get("message", ""),
            notes=tuple(d.get("notes") or ()),
            on_bound=tuple(d.get("on_bound") or ()),
            ray_test=d.get("ray_test"),
            refinement=d.get("refinement"),
        )

    @classmethod
    def from_json(cls, path):
        """Read a result written by :meth:`to_json` (or ``mimopi tune --out``).

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file.

        Returns
        -------
        TuneResult

        Raises
        ------
        InputError
            The file cannot be read, is not JSON or is not a tuning result.
        """
        from .._io import read_json

        return cls.from_dict(read_json(path, "tune result"))

    def summary(self):
        """A readable multi-line summary (what the CLI prints, and ``str(result)``).

        Returns
        -------
        str
            One aligned ``name  value`` row each: method, level, gamma, the gains, ``R_K``, gamma at every
            level, the synthesis bound and rate check when there are some, evaluations and time; then the notes.
        """

        def g(c):
            return f"{c.gamma:.6g}" if c.feasible else "not certified"

        rows = [
            ("plant", self.plant),
            ("scope", self.certificate.scope_note or self.certificate.scope),
            ("method", f"{self.method} (objective {self.objective}, structure {self.structure})"),
            ("level", f"{self.level} (convention {self.convention})"),
            ("gamma", g(self.certificate)),
        ]
        if self.certificate.weights is not None:  # what every gamma below measures
            rows.insert(4, ("weights", self.certificate.weights.describe().removeprefix("weights: ")))
        if self.objective_bound is not None:
            rows.append(("objective", self._plant_objective_text()))
        if self.no_minimiser:
            rows.append(("minimiser", f"none: {self.objective} keeps improving as the gains grow (see the notes)"))
        if self.on_bound:
            rows.append(("on bound", ", ".join(self.on_bound)))
        rows += [
            ("K_P", np.array2string(self.K.KP, precision=5, separator=", ").replace("\n", "")),
            ("K_I", np.array2string(self.K.KI, precision=5, separator=", ").replace("\n", "")),
            ("R_K", f"{self.certificate.R:.6g}"),
        ]
        for name, c in self.certificates.items():
            rows.append((f"gamma [{name}]", g(c)))
        if self.synthesis:
            s = self.synthesis
            rows.append(("synthesis bound", f"{s['gamma_bound']:.6g} (solver {s['gamma_solver']:.6g}, {s['status']})"))
        if self.refinement:
            ref = self.refinement
            if ref.get("gamma") is None:
                rows.append(("refinement", f"none ({ref['stopped']})"))
            else:
                rows.append(
                    (
                        "refinement",
                        f"{ref['start_gamma']:.6g} -> {ref['gamma']:.6g} in {ref['steps']} step(s) ({ref['stopped']})",
                    )
                )
        if self.rate_check is not None:
            rc = self.rate_check
            if rc.get("available"):
                rows.append(
                    (
                        "rate limits",
                        f"{'hold' if rc['holds'] else 'VIOLATED'} on the validity region "
                        f"(max |du/dt| {np.round(rc['max_rate'], 4).tolist()} vs {np.round(rc['rate_limit'], 4).tolist()})",
                    )
                )
            else:
                rows.append(("rate limits", f"not checked: {rc.get('reason', '')}"))
        rows += [
            ("evaluations", str(self.n_evaluations)),
            ("time", f"{self.elapsed:.3g} s"),
        ]
        if self.interrupted:
            rows.append(("interrupted", "yes: best found so far"))
        if self.message:
            rows.append(("message", self.message))
        w = max(len(k) for k, _ in rows)
        lines = [f"{k.ljust(w)}  {v}" for k, v in rows]
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def _plant_objective_text(self):
        """The plant-scope objective's value and bound, or why the gains do not meet it."""
        bound = ", ".join(f"{k} {v:.6g}" for k, v in self.objective_bound.items())
        if np.isfinite(self.objective_value):
            what = "energy admitted from rest" if self.objective == "budget" else "plant-scope gamma"
            return f"{self.objective} = {self.objective_value:.6g} ({what}; {bound})"
        if not self.certificate.feasible:
            return f"not certified for the plant ({bound}): {self.certificate.reason}"
        return f"certified for the plant but the bound is not met ({bound})"

    def _repr_html_(self):
        from .._html import html_block

        rows = [
            ("method", self.method),
            ("objective", f"{self.objective} = {self.objective_value:.6g}"),
            ("certified", self.certificate.feasible),
            ("gamma", self.gamma),
            ("K_P", np.round(self.K.KP, 4).tolist()),
            ("K_I", np.round(self.K.KI, 4).tolist()),
        ]
        return html_block(f"TuneResult at level {self.level}", rows, self.summary())

    def __str__(self):
        return self.summary()

    def plot(self, ax=None):
        """Convergence of a search: the best objective value against the candidates certified, per stage.

        With a plant-scope objective and the search's candidates at hand (:attr:`evaluated`), a second panel
        shows every candidate certified for the plant, gamma against the energy admitted from rest, their
        Pareto front, the objective's bound and the result.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw the convergence here; default a new figure (two panels for a plant-scope objective).

        Returns
        -------
        matplotlib Figure
            The figure of the axes drawn on.
        """
        from .._plots._base import pyplot

        plt = pyplot()
        front = self.objective_bound is not None and getattr(self.evaluated, "energy", None) is not None
        if ax is None:
            if front:
                _, (ax, ax_front) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
                self._plot_front(ax_front)
            else:
                _, ax = plt.subplots(figsize=(6, 3.6), layout="constrained")
        recs = [h for h in self.history if h.get("best_objective") is not None]
        for stage, style in (("global", "o-"), ("local", ".-")):
            pts = [(h["n_evaluations"], h["best_objective"]) for h in recs if h["stage"] == stage]
            if pts:
                x, y = zip(*pts)
                ax.plot(x, y, style, ms=3, label=f"{stage} stage")
        ax.set_xlabel("candidates certified")
        ax.set_ylabel(objective_label(self.objective))
        if self.objective == "budget":
            ax.set_yscale("log")
        ax.set_title(f"{self.method} on {self.plant} ({self.level}, {self.structure})", fontsize=10)
        if recs:
            ax.legend()
        ax.grid(alpha=0.3)
        return ax.figure

    def _plot_front(self, ax):
        """The plant-scope candidates of the search: gamma against energy from rest, the front, bound and result."""
        from ._plant_scope import plant_front

        b = self.evaluated
        ok = b.feasible & np.isfinite(b.energy)
        ax.plot(b.energy[ok], b.gamma[ok], ".", color="0.6", ms=4, label="candidates certified for the plant")
        on = plant_front(b.gamma, b.energy, ok)
        idx = np.nonzero(on)[0][np.argsort(b.energy[on])]
        ax.plot(b.energy[idx], b.gamma[idx], "-", color="tab:red", lw=1.2, label="their Pareto front")
        bound = self.objective_bound
        if "gamma_max" in bound:
            ax.axhline(bound["gamma_max"], color="k", ls="--", lw=0.8, label=f"gamma bound {bound['gamma_max']:g}")
        if "budget" in bound:
            ax.axvline(bound["budget"], color="k", ls="--", lw=0.8, label=f"budget {bound['budget']:g}")
        c = self.certificate
        if c.feasible and c.validity is not None:
            ax.plot(c.validity.max_energy, c.gamma, "*", color="tab:blue", ms=12, label="result")
        if ok.any():
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(r"energy admitted from rest $\rho/\gamma^2$")
        ax.set_ylabel(r"plant-scope $\gamma$")
        w = self.region.w_box if self.region is not None else None
        amp = "" if w is None else f", w in [{np.min(w[0]):g}, {np.max(w[1]):g}]"
        ax.set_title(f"certified for the plant ({self.level}{amp})", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")


def objective_label(name):
    """The axis label of an objective by name (model- or plant-scope)."""
    from ._objectives import OBJECTIVES, PLANT_OBJECTIVES

    cls = OBJECTIVES.get(name) or PLANT_OBJECTIVES.get(name)
    return cls.label if cls is not None else name


__all__ = ["TuneResult"]
