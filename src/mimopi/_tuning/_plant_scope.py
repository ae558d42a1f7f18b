"""Candidates certified for the plant with its actuators: the level's condition, then the closure of the input box.

A plant-scope tuning objective (:class:`~mimopi.MaxDisturbanceBudget`, :class:`~mimopi.MinPlantGamma`) scores
each candidate by its plant-scope certificate, the same one :func:`~mimopi.certify` gives with
``scope="plant"``: the level's certificate, then :func:`~mimopi.close_inputs` on its validity level set, which
proves that u and e stay in their boxes, the magnitude and rate limits hold, and gives the level ``rho`` (so the
energy admitted from rest, ``rho / gamma^2``). The closure costs about as much as an lmi certificate, so only the
candidates the objective can use are closed (a candidate above the gamma bound cannot be the answer however large
its region).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .._batch import BatchCertifier, CertificateBatch, as_gain_stack
from .._certify import _closure_bounds
from .._gains import PIGains
from .._levels import BatchColumns
from .._levels._batched import OriginJacobians
from .._scope import resolve_scope, scoped
from .._weights import loop_gain_stack
from ..exceptions import InputError

#: The per-candidate columns a plant-scope batch adds to a :class:`CertificateBatch`.
PLANT_FIELDS = ("level_feasible", "level_gamma", "closed", "rho", "energy")


@dataclass(frozen=True, eq=False, kw_only=True)
class PlantScopeBatch(CertificateBatch):
    """Plant-scope certificates of N candidate gains: ``feasible`` and ``gamma`` are the plant's.

    Attributes
    ----------
    level_feasible : ndarray of bool
        The level's (model) condition holds.
    level_gamma : ndarray
        The level's gamma where its condition holds (inf elsewhere); the plant-scope gamma is the same number
        where the closure closes (the closure lowers the level ``rho``, never changes gamma).
    closed : ndarray of bool
        The closure was run and proved the boxes (``feasible`` is the same array).
    rho, energy : ndarray
        The validity level ``rho`` of the plant-scope certificate and the energy it admits from rest,
        ``int ||dw/dt||^2 < rho / gamma^2`` (NaN where not certified for the plant).

    Examples
    --------
    >>> import numpy as np, mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> from mimopi._tuning._plant_scope import PlantScopeCertifier
    >>> region = REGIONS["Omega4"].with_u_box(([-0.26, 0.8], [0.26, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> batch = PlantScopeCertifier(uav_guidance(), region, "lyapunov")([K_STAR])
    >>> batch.feasible.tolist(), round(float(batch.energy[0]), 9)
    ([True], 7.0317e-05)
    """

    level_feasible: np.ndarray
    level_gamma: np.ndarray
    closed: np.ndarray
    rho: np.ndarray
    energy: np.ndarray

    def __post_init__(self):
        super().__post_init__()
        N = len(self)
        for name in PLANT_FIELDS:
            arr = np.array(getattr(self, name), dtype=bool if name in ("level_feasible", "closed") else float)
            if arr.shape != (N,):
                raise InputError(f"{name}: expected one entry per candidate ({N}), got shape {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.array_equal(self.closed, self.feasible) or (self.closed & ~self.level_feasible).any():
            raise InputError("closed: a plant-scope certificate needs the level's condition and a closed box")
        if np.isfinite(self.energy[~self.closed]).any():
            raise InputError("energy: only a plant-scope certificate admits an energy")

    columns = CertificateBatch.columns + PLANT_FIELDS

    def to_dict(self):
        """As :meth:`CertificateBatch.to_dict`, with the plant-scope columns and ``"scope": "plant"``."""
        from .._io import to_jsonable

        d = super().to_dict()
        d.update({name: to_jsonable(getattr(self, name)) for name in PLANT_FIELDS}, scope="plant")
        return d


def check_plant_problem(region, convention):
    """Raise unless a plant-scope certificate can be asked for on ``region`` with ``convention``.

    Raises
    ------
    InputError
        ``region`` has no ``u_box`` or no ``w_box``, or the convention is paper-code (one line naming it).
    """
    for name, what in (("u_box", "the inputs J_u is bounded over"), ("w_box", "the disturbance amplitude bound")):
        if getattr(region, name) is None:
            raise InputError(f"region: a plant-scope objective needs region.{name} ({what}); give both u_box and w_box")
    if convention != "theorem":
        raise InputError("convention: 'paper-code' reproduces the paper's frozen-J_u model; it has no plant scope")


class PlantScopeCertifier:
    """Certify candidate gains for the plant on one region (``region.u_box`` and ``region.w_box`` needed).

    The level's condition first (its batched kernel where it has one), then, for the candidates ``needs_closure``
    keeps (default all that the level certifies), the level's certificate closed exactly as
    ``certify(plant, K, region, level, scope="plant")`` closes it.

    Parameters
    ----------
    plant : Plant
    region : Box
        With ``u_box`` and ``w_box``.
    level : str
    convention : {"theorem"}
    needs_closure : callable, optional
        ``needs_closure(level_gamma) -> mask``: which certified candidates are worth closing.
    executor, chunk_size
        Where the level's batched kernel runs (the closures run in process).
    weights : Weights, optional
        As in :func:`~mimopi.certify`: the certificates are the weighted ones (made and closed on the same loop
        in the weighted coordinates).
    **options
        The level's options.

    Examples
    --------
    See :class:`PlantScopeBatch`.
    """

    def __init__(
        self,
        plant,
        region,
        level,
        convention="theorem",
        needs_closure=None,
        executor=None,
        chunk_size=None,
        weights=None,
        **options,
    ):
        check_plant_problem(region, convention)
        self.plant, self.region = plant, region
        self.model = BatchCertifier(
            plant, region, level, convention, executor=executor, chunk_size=chunk_size, weights=weights, **options
        )
        self.weights = self.model.weights
        # where the certificates are made and closed (the same loop object: its bounds are cached once)
        self.loop, self.loop_region = self.model.loop, self.model.loop_region
        self.level = self.model.level
        self.level_name, self.convention = self.model.level_name, self.model.convention
        # as certify(scope="plant") refuses them: sampled Jacobian ranges are no guarantee about the plant
        self.bounds = _closure_bounds(self.level)
        resolve_scope("plant", region, self.convention, self.bounds.sound and self.bounds.between_samples)
        self.batched = self.model.batched
        self.needs_closure = needs_closure

    def _loop_gains(self, K):
        K = np.asarray(K, dtype=float)[None]
        return PIGains.from_stacked(loop_gain_stack(self.weights, K, self.plant.n)[0], self.plant.n)

    def _certificate(self, K):
        """The level's certificate of one candidate (as :func:`certify` computes it, in the loop's coordinates)."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self.level.certify(self.loop, self._loop_gains(K), self.loop_region)

    def certify(self, gains):
        """A :class:`PlantScopeBatch` for ``gains`` (N, m, n + p), a PIGains or a list of PIGains."""
        K = as_gain_stack(gains, self.plant)
        certs = [None] * len(K)
        if self.batched:
            model = self.model.certify(K)
        else:  # the loop route: keep each certificate, its closure needs its P
            certs = [self._certificate(k) for k in K]
            K_loop = loop_gain_stack(self.weights, K, self.plant.n)
            # I_K does not depend on the level: the batched origin, as the level's loop kernel computes it
            cols = BatchColumns.from_certificates(certs, I=OriginJacobians.of(self.loop).at(K_loop).I)
            model = CertificateBatch(
                K=K, level=self.level_name, convention=self.convention, plant=self.plant.name, region=self.region,
                route="loop", chunk_size=1, weights=self.weights,
                **{f.name: getattr(cols, f.name) for f in fields(BatchColumns)},
            )  # fmt: skip
        level_gamma = np.asarray(model.gamma, dtype=float)
        todo = model.feasible.copy()
        if self.needs_closure is not None:
            todo &= np.asarray(self.needs_closure(level_gamma), dtype=bool)
        closed = np.zeros(len(K), dtype=bool)
        rho, energy = np.full(len(K), np.nan), np.full(len(K), np.nan)
        gamma = np.full(len(K), np.inf)
        for i in np.nonzero(todo)[0]:
            cert = self.close(K[i], certs[i])
            if cert.feasible:
                closed[i], gamma[i] = True, cert.gamma
                rho[i], energy[i] = cert.validity.rho, cert.validity.max_energy
        return PlantScopeBatch(
            **{name: getattr(model, name) for name in CertificateBatch.columns if name not in ("feasible", "gamma")},
            feasible=closed,
            gamma=gamma,
            level=model.level,
            convention=model.convention,
            plant=model.plant,
            region=model.region,
            n_points=model.n_points,
            n_distinct=model.n_distinct,
            route=model.route,
            chunk_size=model.chunk_size,
            executor=model.executor,
            weights=model.weights,
            notes=model.notes + ("plant scope: the level's certificate closed with close_inputs",),
            level_feasible=model.feasible,
            level_gamma=level_gamma,
            closed=closed,
            rho=rho,
            energy=energy,
        )

    __call__ = certify

    def close(self, K, certificate=None):
        """The plant-scope certificate of one candidate: ``certify(..., scope="plant")`` for the same gains.

        Parameters
        ----------
        K : array (m, n + p)
        certificate : Certificate, optional
            The level's certificate of ``K`` when it is already computed.

        Returns
        -------
        Certificate
        """
        cert = self._certificate(K) if certificate is None else certificate
        if cert.caveat:  # sound bounds that fell back to samples: as certify(scope="plant"), never about the plant
            raise InputError(f"bounds: a plant-scope certificate must be a guarantee; {cert.caveat}")
        closed = scoped(cert, self.loop, self._loop_gains(K), self.loop_region, "plant", self.bounds)
        if self.weights is None:
            return closed
        return replace(
            closed,
            K=PIGains.from_stacked(np.asarray(K, dtype=float), self.plant.n),
            region=self.region,
            weights=self.weights,
        )


def plant_front(gamma, energy, feasible):
    """The Pareto front of plant-scope certificates: smaller gamma and larger admitted energy are better.

    Parameters
    ----------
    gamma, energy : array_like (N,)
    feasible : array_like of bool (N,)

    Returns
    -------
    ndarray of bool (N,)
        Certified candidates no other certified one dominates (gamma at most as large and energy at least as
        large, one strictly).

    Examples
    --------
    >>> from mimopi._tuning._plant_scope import plant_front
    >>> plant_front([1.0, 2.0, 3.0, 2.5], [1.0, 3.0, 2.0, 4.0], [True, True, True, False]).tolist()
    [True, True, False, False]
    """
    g = np.asarray(gamma, dtype=float)
    e = np.asarray(energy, dtype=float)
    ok = np.asarray(feasible, dtype=bool) & np.isfinite(g) & np.isfinite(e)
    front = np.zeros(g.shape, dtype=bool)
    for i in np.nonzero(ok)[0]:
        dominated = ok & (g <= g[i]) & (e >= e[i]) & ((g < g[i]) | (e > e[i]))
        front[i] = not dominated.any()
    return front


@dataclass(frozen=True, eq=False)
class PlantFront:
    """Named gains certified for the plant: gamma against the energy admitted from rest, and their Pareto front.

    Attributes
    ----------
    labels : tuple of str
    K : ndarray (N, m, n + p)
    gamma, energy, rho : ndarray (N,)
        The plant-scope gamma, energy admitted from rest ``rho / gamma^2`` and level (inf / NaN where not
        certified for the plant).
    feasible : ndarray of bool
    reasons : tuple of str
        Why each is (not) certified, as the certificate says.
    front : ndarray of bool
        :func:`plant_front` of the certified ones.
    level : str
    region : Box
    plant : str

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> region = REGIONS["Omega4"].with_u_box(([-0.26, 0.8], [0.26, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> f = mp.plant_scope_front(uav_guidance(), region, {"K*": K_STAR, "eps=-1": K_STAR.perturbed(-1.0)}, "lyapunov")
    >>> f.feasible.tolist(), f.front.tolist()  # K* + [I, I] has the smaller gamma and admits more energy
    ([True, True], [False, True])
    """

    labels: tuple
    K: np.ndarray
    gamma: np.ndarray
    energy: np.ndarray
    rho: np.ndarray
    feasible: np.ndarray
    reasons: tuple
    front: np.ndarray
    level: str
    region: object
    plant: str

    def __post_init__(self):
        N = len(self.labels)
        if any(np.shape(getattr(self, f))[:1] != (N,) for f in ("K", "gamma", "energy", "feasible", "front")):
            raise InputError("labels: one label, gain, gamma, energy and front flag per candidate")
        if not np.array_equal(self.front, plant_front(self.gamma, self.energy, self.feasible)):
            raise InputError("front: must be the Pareto front of the certified candidates")

    def rows(self):
        """The candidates as JSON-ready rows.

        Returns
        -------
        list of dict
            One per candidate: label, certified, gamma, energy, rho, on the front, reason and K (None where not
            certified).
        """
        from .._io import to_jsonable

        return [
            to_jsonable(
                {
                    "label": lab,
                    "certified": bool(ok),
                    "gamma": g if ok else None,
                    "energy": e if ok else None,
                    "rho": r if ok else None,
                    "front": bool(f),
                    "reason": why,
                    "K": k,
                }
            )
            for lab, ok, g, e, r, f, why, k in zip(
                self.labels, self.feasible, self.gamma, self.energy, self.rho, self.front, self.reasons, self.K
            )
        ]

    def plot(self, ax=None, title=None):
        """gamma against the energy admitted from rest (log axes): one marker per candidate, the front in red.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw here; default a new figure (constrained layout, the legend beside the axes).
        title : str, optional

        Returns
        -------
        matplotlib Figure
        """
        from .._plots._base import pyplot

        plt = pyplot()
        if ax is None:
            _, ax = plt.subplots(figsize=(9.5, 4.8), layout="constrained")
        ok = self.feasible & np.isfinite(self.energy)
        markers = "osD^v<>phX*P8"
        for k, i in enumerate(np.nonzero(ok)[0]):
            ax.plot(self.energy[i], self.gamma[i], markers[k % len(markers)], color=f"C{k % 10}", ms=7, alpha=0.85,
                    label=f"{self.labels[i]} (γ {self.gamma[i]:.3g}, {self.energy[i]:.2g})")  # fmt: skip
        idx = np.nonzero(self.front)[0]
        idx = idx[np.argsort(self.energy[idx])]
        if idx.size:
            ax.plot(self.energy[idx], self.gamma[idx], "o-", mfc="none", mec="tab:red", color="tab:red", ms=14,
                    lw=1.2, label="Pareto front (not dominated)")  # fmt: skip
        if ok.any():
            ax.set_xscale("log")
            ax.set_yscale("log")
        ax.set_xlabel(r"energy admitted from rest $\rho/\gamma^2$ (bound on $\int\|\dot w\|^2$)")
        ax.set_ylabel(r"plant-scope $\gamma$")
        missing = [lab for lab, f in zip(self.labels, self.feasible) if not f]
        if missing:
            ax.text(0.01, 0.01, "not certified for the plant: " + ", ".join(missing), transform=ax.transAxes,
                    fontsize=7, va="bottom")  # fmt: skip
        w = self.region.w_box
        ax.set_title(title or f"{self.plant}, level {self.level}, w in [{w[0].min():g}, {w[1].max():g}]", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
        return ax.figure


def plant_scope_front(plant, region, gains, level="lmi", **options):
    """Certify named gains for the plant on ``region`` and mark their Pareto front (gamma against energy).

    Parameters
    ----------
    plant : Plant
    region : Box
        With ``u_box`` and ``w_box``.
    gains : dict
        ``{label: PIGains}``.
    level : str
    **options
        The level's options.

    Returns
    -------
    PlantFront

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> region = REGIONS["Omega4"].with_u_box(([-0.26, 0.8], [0.26, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2))
    >>> front = mp.plant_scope_front(uav_guidance(), region, {"K*": K_STAR}, level="lyapunov")
    >>> print(front.labels, round(float(front.gamma[0]), 2), front.front.tolist())
    ('K*',) 16.71 [True]
    """
    if not isinstance(gains, dict) or not gains:
        raise InputError("gains: expected a non-empty dict {label: PIGains}")
    certifier = PlantScopeCertifier(plant, region, level, **options)
    K = as_gain_stack(list(gains.values()), plant)
    certs = [certifier.close(k) for k in K]
    gamma = np.array([c.gamma if c.feasible else np.inf for c in certs])
    energy = np.array([c.validity.max_energy if c.feasible else np.nan for c in certs])
    rho = np.array([c.validity.rho if c.feasible else np.nan for c in certs])
    feasible = np.array([c.feasible for c in certs])
    return PlantFront(
        labels=tuple(str(k) for k in gains),
        K=K,
        gamma=gamma,
        energy=energy,
        rho=rho,
        feasible=feasible,
        reasons=tuple(c.reason for c in certs),
        front=plant_front(gamma, energy, feasible),
        level=certifier.level_name,
        region=region,
        plant=plant.name,
    )


__all__ = [
    "PlantScopeBatch",
    "PlantScopeCertifier",
    "PlantFront",
    "check_plant_problem",
    "plant_front",
    "plant_scope_front",
    "PLANT_FIELDS",
]
