"""What a tuner minimises: gamma, -R_K or I_K, as a log score with penalties for uncertified candidates."""

from __future__ import annotations

import numpy as np

from .._validation import as_positive_float
from ..exceptions import InputError, InputTypeError

#: Penalties of the search: any certified candidate < any uncertified Hurwitz one
#: < any candidate whose A_K(0) is not Hurwitz. Within each band the penalty
#: grows with how far the condition is from holding.
PENALTY_UNCERTIFIED = 1e3
PENALTY_UNSTABLE = 2e3
_PENALTY_SPAN = 100.0


class TuningObjective:
    """Base class of the tuning objectives: a certified index and its log score (smaller is better).

    Subclasses set ``name`` (the string alias), ``label`` (the plot's axis label)
    and ``sign`` (+1: minimise the index, -1: maximise it), and implement
    :meth:`of_batch` and :meth:`of_certificate`.

    Examples
    --------
    >>> import mimopi as mp
    >>> objective = mp.MaxRobustRate()
    >>> isinstance(objective, mp.TuningObjective), objective.from_score(objective.sign * 0.0)
    (True, 1.0)
    """

    name = "base"
    label = ""
    sign = 1.0
    #: What the candidates' certificates are about: "model" (the level's certificate) or "plant" (closed
    #: input and state boxes, :func:`~mimopi.certify` with ``scope="plant"``).
    scope = "model"
    #: None, or why the objective cannot be asked for with weights (``tune(..., weights=)``): weights change
    #: what gamma measures, so a gamma objective optimises the weighted gamma; an index of the storage's
    #: coordinates would change meaning with them.
    unweighted_only = None

    def certifier(self, problem, executor=None):
        """What certifies a search's candidates: ``certifier(K) -> batch`` (the batch :meth:`penalized` scores).

        Parameters
        ----------
        problem : TuningProblem
            The plant, region, level, convention and level options.
        executor : optional
            Where a batched level's chunks run.

        Returns
        -------
        BatchCertifier
        """
        from .._batch import BatchCertifier

        return BatchCertifier(
            problem.plant,
            problem.region,
            problem.level,
            problem.convention,
            executor=executor,
            chunk_size=problem.chunk_size,
            weights=problem.weights,
            **problem.level_options,
        )

    def check(self, region, convention):
        """Raise if the objective cannot be asked for on ``region`` (the model-scope ones always can).

        Parameters
        ----------
        region : Box
            The tuning region.
        convention : str
            The paper level's convention.
        """

    def bound(self):
        """The objective's constraint bound (:attr:`TuneResult.objective_bound`).

        Returns
        -------
        dict or None
            None: no constraint beyond the level's condition.
        """
        return None

    def penalized(self, batch):
        """The search's scalar per candidate (smaller is better): :func:`penalized_objective`.

        Parameters
        ----------
        batch : CertificateBatch
            From :meth:`certifier`.

        Returns
        -------
        ndarray (N,)
        """
        return penalized_objective(batch, self)

    def of_batch(self, batch):  # pragma: no cover - interface
        """The index (gamma, ``R_K``, ``I_K``, ...) of every candidate of a batch.

        Parameters
        ----------
        batch : CertificateBatch
            The candidates certified at the tuning's level.

        Returns
        -------
        ndarray (N,)
            One value per candidate (its meaning where the candidate is not certified does not matter:
            :func:`penalized_objective` replaces it by a penalty).
        """
        raise NotImplementedError

    def of_certificate(self, certificate, plant):  # pragma: no cover - interface
        """The index of the gains of one certificate (the same number :meth:`of_batch` gives).

        Parameters
        ----------
        certificate : Certificate
            A feasible certificate.
        plant : Plant
            Its plant (an index such as ``I_K`` is computed from the plant and ``certificate.K``).

        Returns
        -------
        float
        """
        raise NotImplementedError

    def score(self, batch):
        """The log score ``sign * log(index)`` of every candidate (smaller is better).

        Parameters
        ----------
        batch : CertificateBatch
            The candidates.

        Returns
        -------
        ndarray (N,)
            NaN or inf where the index is not positive.

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> batch = mp.certify_many(uav_guidance(), [K_STAR], REGIONS["Omega1"])
        >>> print(round(float(mp.MinGamma().score(batch)[0]), 4), round(float(batch.gamma[0]), 4))
        2.3567 10.5556
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.sign * np.log(self.of_batch(batch))

    def value(self, certificate, plant):
        """The index of the gains of ``certificate`` (:attr:`TuneResult.objective_value`).

        Parameters
        ----------
        certificate : Certificate
            The gains' certificate at the tuning's level.
        plant : Plant
            Its plant.

        Returns
        -------
        float
            NaN if the certificate is not feasible.
        """
        if not certificate.feasible:
            return float("nan")
        return float(self.of_certificate(certificate, plant))

    def from_score(self, score):
        """The index a score stands for: ``exp(sign * score)``, the inverse of :meth:`score`.

        Parameters
        ----------
        score : float or None
            A penalized objective value.

        Returns
        -------
        float or None
            None for a missing or infinite score and for a penalty (an uncertified candidate).
        """
        if score is None or not np.isfinite(score) or score >= PENALTY_UNCERTIFIED - 1.0:
            return None
        return float(np.exp(self.sign * score))

    def __repr__(self):
        return f"{type(self).__name__}()"


class MinGamma(TuningObjective):
    """Minimise the certified L2-gain bound gamma (``objective="gamma"``).

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.MinGamma().name
    'gamma'
    """

    name = "gamma"
    label = r"best certified $\gamma$"

    def of_batch(self, batch):
        return batch.gamma

    def of_certificate(self, certificate, plant):
        return certificate.gamma


class MaxRobustRate(TuningObjective):
    """Maximise the robust decay rate R_K (``objective="R"``), subject to the certificate.

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.MaxRobustRate().name
    'R'
    """

    name = "R"
    label = r"best $R_K$ [1/s]"
    sign = -1.0
    unweighted_only = "R_K = 1/lambda_max(P~) is a rate of the storage of s = [de/dt; C e], not of the weighted s~"

    def of_batch(self, batch):
        return batch.R

    def of_certificate(self, certificate, plant):
        return certificate.R


class MinAttractorIndex(TuningObjective):
    """Minimise the attractor-size index I_K (``objective="I"``), subject to the certificate.

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.MinAttractorIndex().name
    'I'
    """

    name = "I"
    label = r"best $I_K$"
    unweighted_only = "I_K is an index of the storage of s = [de/dt; C e] (its conditioning), not of the weighted s~"

    def of_batch(self, batch):
        return batch.I

    def of_certificate(self, certificate, plant):
        from .._indices import attractor_index

        return attractor_index(plant, certificate.K)


#: Width of a penalty band of the plant-scope objectives (a log ratio beyond it is capped).
_BAND = 30.0


class PlantScopeObjective(TuningObjective):
    """Base class of the objectives about the plant with its actuators (``region.u_box`` and ``w_box`` needed).

    Every candidate is certified as ``certify(plant, K, region, level, scope="plant")`` certifies it
    (:class:`~mimopi._tuning._plant_scope.PlantScopeCertifier`): the level's condition, then the closure that
    proves u and e stay in their boxes and the magnitude and rate limits hold on the validity region. A candidate
    that is not certified for the plant scores as infeasible (a penalty, never a gamma of a failed condition):
    best a certified one that misses the constraint (by how much, in log ratio), then one whose box does not
    close, then one the level does not certify (by ``L_K``), last one whose ``A_K(0)`` is not Hurwitz.
    Subclasses implement :meth:`shortfall`, :meth:`meets` and :meth:`needs_closure`.
    """

    scope = "plant"

    def check(self, region, convention):
        """Raise unless the region has ``u_box`` and ``w_box`` and the convention is the theorem's.

        Parameters
        ----------
        region : Box
            The tuning region.
        convention : str
            The paper level's convention.

        Raises
        ------
        InputError
            One line naming ``region`` or ``convention``.
        """
        from ._plant_scope import check_plant_problem

        check_plant_problem(region, convention)

    #: The name of the constructor's bound (an attribute): "gamma_max" or "budget".
    bound_name = None

    def bound(self):
        """The constraint's bound (:attr:`TuneResult.objective_bound`).

        Returns
        -------
        dict
            ``{"gamma_max": ...}`` or ``{"budget": ...}``.
        """
        return {self.bound_name: getattr(self, self.bound_name)}

    def certifier(self, problem, executor=None):
        """A :class:`~mimopi._tuning._plant_scope.PlantScopeCertifier` on the problem's region and level.

        Parameters
        ----------
        problem : TuningProblem
        executor : optional
            Where the level's batched kernel runs (the closures run in process).

        Returns
        -------
        PlantScopeCertifier
        """
        from ._plant_scope import PlantScopeCertifier

        return PlantScopeCertifier(
            problem.plant,
            problem.region,
            problem.level,
            problem.convention,
            needs_closure=self.needs_closure,
            executor=executor,
            chunk_size=problem.chunk_size,
            weights=problem.weights,
            **problem.level_options,
        )

    def needs_closure(self, level_gamma):  # pragma: no cover - interface
        """Which candidates the level certifies are worth closing for the plant (the closure is the cost).

        Parameters
        ----------
        level_gamma : ndarray (N,)
            The level's gamma (inf where it does not certify).

        Returns
        -------
        ndarray of bool (N,)
        """
        raise NotImplementedError

    def shortfall(self, batch):  # pragma: no cover - interface
        """How far each candidate misses the constraint.

        Parameters
        ----------
        batch : PlantScopeBatch

        Returns
        -------
        ndarray (N,)
            A log ratio: 0 where the constraint is met, > 0 where missed, NaN where it does not apply.
        """
        raise NotImplementedError

    def meets(self, certificate):  # pragma: no cover - interface
        """Whether a feasible plant-scope certificate meets the constraint.

        Parameters
        ----------
        certificate : Certificate

        Returns
        -------
        bool
        """
        raise NotImplementedError

    def penalized(self, batch):
        """The search's scalar per candidate: the log index where certified for the plant and the constraint is
        met, else a penalty (see the class).

        Parameters
        ----------
        batch : PlantScopeBatch

        Returns
        -------
        ndarray (N,)
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            miss = self.shortfall(batch)
            good = self.score(batch)
        level_fail = level_penalty(batch, PENALTY_UNCERTIFIED + 2 * _BAND, _BAND)
        out = np.where(batch.level_feasible, PENALTY_UNCERTIFIED + 1.5 * _BAND, level_fail)
        violated = np.isfinite(miss) & (miss > 0)
        out = np.where(violated, PENALTY_UNCERTIFIED + np.minimum(miss, _BAND), out)
        met = batch.feasible & (miss == 0) & np.isfinite(good)
        return np.where(met, good, out)

    def value(self, certificate, plant):
        """The index of a plant-scope certificate that meets the constraint; NaN for any other.

        Parameters
        ----------
        certificate : Certificate
        plant : Plant

        Returns
        -------
        float
        """
        if not certificate.feasible or certificate.scope != "plant" or not self.meets(certificate):
            return float("nan")
        return float(self.of_certificate(certificate, plant))


class MaxDisturbanceBudget(PlantScopeObjective):
    """Maximise the certified disturbance budget for the plant at a gamma bound (``gamma <= gamma_max``).

    The budget is the energy the plant-scope certificate admits from rest, ``int ||dw/dt||^2 < rho / gamma^2``
    (``rho`` the validity level the closure leaves), with ``w(t)`` in ``region.w_box``: the certificate then proves
    that the inputs and errors stay in their boxes, no actuator limit is active and the L2 gain is at most
    ``gamma``.

    Parameters
    ----------
    gamma_max : float
        The gamma bound (> 0).

    Examples
    --------
    >>> import mimopi as mp
    >>> objective = mp.MaxDisturbanceBudget(gamma_max=5.0)
    >>> objective.name, objective.scope, objective
    ('budget', 'plant', MaxDisturbanceBudget(gamma_max=5))
    """

    name = "budget"
    label = r"certified energy from rest $\rho/\gamma^2$"
    sign = -1.0
    bound_name = "gamma_max"

    def __init__(self, gamma_max):

        self.gamma_max = as_positive_float(gamma_max, "gamma_max")

    def needs_closure(self, level_gamma):
        return np.asarray(level_gamma) <= self.gamma_max

    def shortfall(self, batch):
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.maximum(np.log(batch.level_gamma / self.gamma_max), 0.0)
        return np.where(batch.level_feasible, ratio, np.nan)

    def meets(self, certificate):
        return certificate.gamma <= self.gamma_max

    def of_batch(self, batch):
        return batch.energy

    def of_certificate(self, certificate, plant):
        return certificate.validity.max_energy

    def __repr__(self):
        return f"MaxDisturbanceBudget(gamma_max={self.gamma_max:g})"


class MinPlantGamma(PlantScopeObjective):
    """Minimise the plant-scope gamma for a disturbance budget (energy admitted from rest ``>= budget``).

    Parameters
    ----------
    budget : float
        The energy ``int ||dw/dt||^2`` the certificate must admit from rest (> 0), with ``w(t)`` in
        ``region.w_box``.

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.MinPlantGamma(budget=1e-4).name
    'plant-gamma'
    """

    name = "plant-gamma"
    label = r"plant-scope $\gamma$"
    bound_name = "budget"

    def __init__(self, budget):

        self.budget = as_positive_float(budget, "budget")

    def needs_closure(self, level_gamma):
        return np.ones(np.shape(level_gamma), dtype=bool)

    def shortfall(self, batch):
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.maximum(np.log(self.budget / batch.energy), 0.0)
        return np.where(batch.feasible, ratio, np.nan)

    def meets(self, certificate):
        return certificate.validity.max_energy >= self.budget

    def of_batch(self, batch):
        return batch.gamma

    def of_certificate(self, certificate, plant):
        return certificate.gamma

    def __repr__(self):
        return f"MinPlantGamma(budget={self.budget:g})"


OBJECTIVES = {"gamma": MinGamma, "R": MaxRobustRate, "I": MinAttractorIndex}
#: The plant-scope objectives by name (each needs its bound: ``MaxDisturbanceBudget(gamma_max)``,
#: ``MinPlantGamma(budget)``).
PLANT_OBJECTIVES = {"budget": MaxDisturbanceBudget, "plant-gamma": MinPlantGamma}


def make_objective(objective):
    """A :class:`TuningObjective` from its name ("gamma", "R", "I") or passed through."""
    if isinstance(objective, TuningObjective):
        return objective
    if not isinstance(objective, str):
        raise InputTypeError(f"objective: expected a name or a TuningObjective, got {type(objective).__name__}")
    if objective in PLANT_OBJECTIVES:
        cls = PLANT_OBJECTIVES[objective]
        raise InputError(f"objective: {objective!r} needs its bound; pass {cls.__name__}({cls.bound_name}=...)")
    if objective not in OBJECTIVES:
        raise InputError(f"objective: must be one of {', '.join(map(repr, OBJECTIVES))}; got {objective!r}")
    return OBJECTIVES[objective]()


def penalized_objective(batch, objective="gamma"):
    """The search's scalar per candidate (smaller is better).

    Certified: ``log gamma``, ``-log R_K`` or ``log I_K``. Not certified but
    ``A_K(0)`` Hurwitz: ``PENALTY_UNCERTIFIED + log(1 + max(L, 0))`` (capped), so
    lowering ``L_K(Omega)`` towards 0 is rewarded. ``A_K(0)`` not Hurwitz:
    ``PENALTY_UNSTABLE + log(1 + alpha(A_K(0)))`` (capped).

    Parameters
    ----------
    batch : CertificateBatch
    objective : {"gamma", "R", "I"} or TuningObjective

    Returns
    -------
    ndarray (N,)

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> from mimopi._tuning import penalized_objective
    >>> batch = mp.certify_many(uav_guidance(), [K_STAR, mp.PIGains(-K_STAR.KP, -K_STAR.KI)], REGIONS["Omega1"])
    >>> v = penalized_objective(batch)
    >>> print(round(float(v[0]), 4), bool(v[1] >= 2000))
    2.3567 True
    """
    good = make_objective(objective).score(batch)
    good = np.where(np.isfinite(good), good, PENALTY_UNCERTIFIED - 1.0)
    return np.where(batch.feasible, good, level_penalty(batch, PENALTY_UNCERTIFIED, _PENALTY_SPAN))


def level_penalty(batch, base, span):
    """The penalty of a candidate the level does not certify: ``base + log(1 + max(L, 0))`` (capped at ``span``)
    where ``A_K(0)`` is Hurwitz, else ``PENALTY_UNSTABLE + log(1 + alpha(A_K(0)))`` (capped)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.where(np.isfinite(batch.L), np.maximum(batch.L, 0.0), np.inf)
        uncert = base + np.minimum(np.log1p(L), span)
        unstable = PENALTY_UNSTABLE + np.minimum(np.log1p(np.maximum(batch.alpha0, 0.0)), _PENALTY_SPAN)
    return np.where(batch.alpha0 < 0, uncert, unstable)


__all__ = [
    "TuningObjective",
    "MinGamma",
    "MaxRobustRate",
    "MinAttractorIndex",
    "PlantScopeObjective",
    "MaxDisturbanceBudget",
    "MinPlantGamma",
    "OBJECTIVES",
    "PLANT_OBJECTIVES",
    "make_objective",
    "penalized_objective",
    "PENALTY_UNCERTIFIED",
    "PENALTY_UNSTABLE",
]
