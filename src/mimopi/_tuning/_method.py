"""The interface of the tuning methods: what :func:`~mimopi.tune` hands a method and what it gets back."""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from .._batch import CertificateBatch
from .._gains import PIGains
from .._region import Box
from ._objectives import TuningObjective


@dataclass(frozen=True, eq=False)
class TuningProblem:
    """The question every tuning method answers: :func:`~mimopi.tune`'s arguments, validated.

    ``structure`` is as given to ``tune`` (a name, a mask or a GainStructure);
    ``level_options`` are the keyword options for the certificate level; ``t0``
    is the run's start (``time.perf_counter()``), the origin of the history's
    times; ``max_seconds`` the time budget from ``t0`` (None: none); ``weights`` what every gamma measures
    (:class:`~mimopi.Weights` checked against the plant, None: unweighted).
    """

    plant: object
    region: Box
    level: str
    convention: str
    objective: TuningObjective
    structure: object
    limits: object
    seed: int | None
    executor: object
    max_workers: int | None
    chunk_size: int | None
    progress: bool | None
    callback: object
    level_options: dict
    t0: float
    max_seconds: float | None = None
    weights: object = None


@dataclass(frozen=True, eq=False)
class Conclusion:
    """A method's verdict on its gains once they are re-certified: the result fields that depend on the method."""

    rate_check: dict
    synthesis: dict | None
    message: str
    notes: tuple
    refinement: dict | None = None


@dataclass(frozen=True, eq=False, kw_only=True)
class MethodOutcome:
    """What a method returns: its gains and its record of the run (before the re-certification).

    ``on_bound`` names the parameters left on a face of a search box and
    ``ray_test`` is the search's test for a missing minimiser (:func:`ray_test`).
    Subclasses implement :meth:`conclude`.
    """

    gains: PIGains
    structure: str
    timings: dict
    history: tuple = ()
    n_evaluations: int = 0
    interrupted: bool = False
    theta: np.ndarray | None = None
    bounds: np.ndarray | None = None
    evaluated: CertificateBatch | None = None
    message: str = ""
    notes: tuple = ()
    on_bound: tuple = ()
    ray_test: dict | None = None

    def conclude(self, problem, certificates, notes):  # pragma: no cover - interface
        """The :class:`Conclusion` given the gains' ``certificates`` per level and the re-certification's ``notes``."""
        raise NotImplementedError


class TuningMethod:
    """Base class of the tuning methods (strategy objects passed as ``tune(..., method=...)``).

    A method validates its options in its constructor and implements
    :meth:`run`, which :func:`~mimopi.tune` calls once. ``name`` is what
    :attr:`TuneResult.method` reports ("search" or "lmi").

    Examples
    --------
    >>> import mimopi as mp
    >>> [isinstance(m, mp.TuningMethod) for m in (mp.DESearch(), mp.LMISynthesis())]
    [True, True]
    >>> mp.GridSearch.option_names()
    ('grid_points', 'bounds', 'local', 'gain_bound', 'span', 'start', 'local_maxfev')
    """

    name = "base"
    #: The level whose bound the method optimises whatever the problem's level (None: the problem's level);
    #: ``tune(level=None)`` headlines it.
    optimised_level = None
    #: tune() keyword options the method also reads (older spellings), besides its constructor's parameters.
    legacy_options = ()

    def run(self, problem):  # pragma: no cover - interface
        """Tune the gains: :func:`~mimopi.tune` calls it once, then re-certifies the gains at every level.

        Parameters
        ----------
        problem : TuningProblem
            ``tune``'s arguments, validated: plant, region, level, convention, objective, structure, limits,
            seed, executor, progress, callback and the level's options.

        Returns
        -------
        MethodOutcome
            The gains and the record of the run; its ``conclude`` gives the fields of :class:`TuneResult`
            that depend on the method.
        """
        raise NotImplementedError

    @classmethod
    def option_names(cls):
        """The keyword options of :func:`~mimopi.tune` this method takes.

        Returns
        -------
        tuple of str
            Its constructor's parameters, then ``legacy_options``.
        """
        params = list(inspect.signature(cls.__init__).parameters)[1:]
        return tuple(params) + tuple(cls.legacy_options)

    @classmethod
    def from_options(cls, options):
        """The method built from :func:`~mimopi.tune`'s keyword options (``tune(..., method="search", maxiter=5)``).

        Parameters
        ----------
        options : dict
            Only this method's options (names from :meth:`option_names`).

        Returns
        -------
        TuningMethod

        Examples
        --------
        >>> import mimopi as mp
        >>> mp.DESearch.from_options({"maxiter": 5, "local": False}).local is None
        True
        """
        return cls(**options)

    def __repr__(self):
        args = ", ".join(
            f"{k}={getattr(self, k)!r}" for k in inspect.signature(type(self).__init__).parameters if k != "self"
        )
        return f"{type(self).__name__}({args})"


__all__ = ["TuningMethod", "TuningProblem", "MethodOutcome", "Conclusion"]
