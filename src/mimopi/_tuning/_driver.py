"""``tune()``: the gains with the smallest certified gamma (paper Section 3.2), by an injected method.

The driver validates the arguments, builds the method object from a string
alias and keyword options, lets it run, re-certifies its gains at every level
and assembles the :class:`TuneResult`. The methods are in their own modules;
docs/tuning.md explains them.
"""

from __future__ import annotations

import inspect
import time

from .._batch import check_executor
from .._certify import certify, resolve_region
from .._levels import LEVELS
from .._limits import resolve_limits
from .._validation import as_optional_bool, as_positive_float, as_positive_int, as_seed, check_choice
from .._weights import as_weights
from ..exceptions import InputError, InputTypeError
from ._method import TuningMethod, TuningProblem
from ._objectives import make_objective
from ._result import TuneResult
from .de import DESearch
from .grid import GridSearch
from .iterated_lmi import IteratedLMI
from .lmi_synthesis import LMISynthesis
from .multistart import MultiStart

#: The string aliases of ``method``: the default object of the class.
METHODS = {"search": DESearch, "lmi": LMISynthesis, "iterated-lmi": IteratedLMI}
#: ``method="search", strategy=...``: the search class (older spelling of the method objects).
STRATEGIES = {"de": DESearch, "multistart": MultiStart, "grid": GridSearch}
_ALL_METHODS = (DESearch, MultiStart, GridSearch, LMISynthesis, IteratedLMI)


def _method_class(method, options):
    """The class a string alias names (popping ``strategy`` from ``options``), or the object's class."""
    if isinstance(method, TuningMethod):
        return type(method)
    if not isinstance(method, str):
        raise InputTypeError(
            f"method: expected {', '.join(map(repr, METHODS))} or a TuningMethod object, got {type(method).__name__}"
        )
    check_choice(method, "method", METHODS)
    if method == "search" and "strategy" in options:
        return STRATEGIES[check_choice(options.pop("strategy"), "strategy", STRATEGIES)]
    return METHODS[method]


def _level_option_names(level):
    """The keyword options the level's constructors name (an option there is not misplaced)."""
    names = set()
    for cls in LEVELS[level].__mro__:
        if "__init__" in vars(cls):
            names.update(
                p.name
                for p in inspect.signature(cls.__init__).parameters.values()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
            )
    return names


def _check_misplaced(cls, options, level):
    """Raise for an option of another tuning method that neither ``cls`` nor the level takes."""
    own = set(cls.option_names())
    known = {"strategy"}.union(*(c.option_names() for c in _ALL_METHODS))
    for name in options:
        if name in known and name not in own and name not in _level_option_names(level):
            takers = [c.__name__ for c in _ALL_METHODS if name in c.option_names()]
            where = (
                f"; it is an option of {', '.join(takers)}" if takers else "; it selects the class of method='search'"
            )
            raise InputTypeError(f"{name}: not an option of {cls.__name__} (method {cls.name!r}){where}")


def make_method(method, options, level):
    """The method object and the options left for the certificate level.

    ``method`` is a :class:`TuningMethod` (then ``options`` may hold level
    options only) or a string alias whose class takes its own options from
    ``options`` (``strategy`` picks the class of ``"search"``).
    """
    options = dict(options)
    cls = _method_class(method, options)
    _check_misplaced(cls, options, level)
    own = {name: options.pop(name) for name in list(options) if name in cls.option_names()}
    if not isinstance(method, TuningMethod):
        return cls.from_options(own), options
    if own:
        name = next(iter(own))
        raise InputError(f"{name}: method is a {cls.__name__} object; give {name}= to its constructor, not to tune()")
    return method, options


def default_level(method, options):
    """The level ``tune(level=None)`` certifies at: the one the method optimises, else "paper"."""
    cls = _method_class(method, dict(options))
    return cls.optimised_level or "paper"


def _recertify(plant, K, region, level, convention, level_options, scope=None, weights=None):
    """The certificate at the requested level (with the options the method's candidates had) and at every level.

    The other levels get the options they name too (e.g. ``bounds``, ``u_samples``), so the table compares like
    with like; a level that cannot run on the region is noted, never fatal. All with the same ``weights``.
    """
    main = certify(plant, K, region, level=level, convention=convention, scope=scope, weights=weights, **level_options)
    certs, notes = {}, []
    keys = [(name, "theorem") for name, cls in LEVELS.items() if cls.compared or name == level]
    keys += [("paper", "paper-code")] if "paper" in LEVELS else []
    for name, conv in keys:
        key = name if conv == "theorem" else "paper-code"
        if name == level and conv == convention:
            certs[key] = main
            continue
        # paper-code is the published convention: its own defaults, nothing else.
        opts = {k: v for k, v in level_options.items() if k in _level_option_names(name)} if conv == "theorem" else {}
        try:
            certs[key] = certify(plant, K, region, level=name, convention=conv, weights=weights, **opts)
        except Exception as exc:  # a level that cannot run here must not lose the tuning result
            first = str(exc).splitlines()[0] if str(exc) else ""
            notes.append(f"level {key!r} could not certify the result: {type(exc).__name__}: {first}")
    return main, certs, notes


def _problem(
    plant,
    region,
    level,
    convention,
    objective,
    structure,
    limits,
    seed,
    executor,
    max_workers,
    chunk_size,
    progress,
    callback,
    level_options,
    t0,
    max_seconds,
    weights=None,
):
    """The validated :class:`TuningProblem` (the method's options are checked by its constructor)."""
    if max_seconds is not None:
        max_seconds = as_positive_float(max_seconds, "max_seconds")
    if callback is not None and not callable(callback):
        raise InputTypeError(f"callback: expected a callable, got {type(callback).__name__}")
    resolve_limits(plant, limits)
    if max_workers is not None:
        max_workers = as_positive_int(max_workers, "max_workers")
    if chunk_size is not None:
        chunk_size = as_positive_int(chunk_size, "chunk_size")
    check_executor(executor)  # before a search starts a pool or sets up the region
    objective.check(region, convention)
    weights = as_weights(weights, plant)
    if weights is not None and objective.unweighted_only:
        raise InputError(f"objective: {objective.name!r} takes no weights: {objective.unweighted_only}")
    return TuningProblem(
        plant=plant,
        region=region,
        level=level,
        convention=convention,
        objective=objective,
        structure=structure,
        limits=limits,
        seed=as_seed(seed),
        executor=executor,
        max_workers=max_workers,
        chunk_size=chunk_size,
        progress=as_optional_bool(progress, "progress"),
        callback=callback,
        level_options=level_options,
        t0=t0,
        max_seconds=max_seconds,
        weights=weights,
    )


def tune(
    plant,
    region=None,
    method="search",
    level=None,
    objective="gamma",
    structure="full",
    *,
    limits="plant",
    seed=None,
    convention="theorem",
    executor=None,
    max_workers=None,
    chunk_size=None,
    progress=None,
    callback=None,
    max_seconds=None,
    weights=None,
    **options,
):
    """Tune MIMO-PI gains for the smallest certified gamma on a region.

    The method finds the gains; they are then certified at ``level`` (the
    result's headline certificate) and at every registered level, and the
    actuator rate limits are checked on the validity region of a storage that
    decreases pointwise (:func:`rate_limit_check`).

    Parameters
    ----------
    plant : Plant
    region : Box, optional
        Default the plant's ``default_region``.
    method : {"search", "lmi"} or TuningMethod
        A method object (:class:`DESearch`, :class:`MultiStart`,
        :class:`GridSearch`, :class:`LMISynthesis`), or a string for the default
        object of a class: ``"search"`` is ``DESearch()`` (the paper's search),
        ``"lmi"`` is ``LMISynthesis()`` (convex synthesis).
    level : str, optional
        Certificate level of the headline certificate, and the level a search
        certifies its candidates at ("paper", "lyapunov", "lmi"). Default: the
        level the method optimises -- "lmi" for :class:`LMISynthesis` and
        :class:`IteratedLMI`, "paper" for the searches.
    objective : {"gamma", "R", "I"} or TuningObjective
        Minimise gamma, maximise R_K or minimise I_K (:class:`MinGamma`,
        :class:`MaxRobustRate`, :class:`MinAttractorIndex`), each subject to the
        level's condition. The LMI synthesis minimises gamma only.
    structure : {"full", "diagonal", "coupled"}, boolean mask (m, n + p) or GainStructure
        Which gain entries a search may move (the LMI synthesis gives a full K).
        For a plant with measured outputs ``y = C_y e`` (``outputs=``) the search
        moves ``K_P`` (m, r) on ``y`` and the structure is for (m, r + p); the
        result's ``K.KP`` is the full-state ``K_P C_y`` the loop applies (as in a
        certificate). The LMI synthesis refuses such a plant.
    limits : "plant", None or Limits
        Actuator limits: the LMI synthesis imposes the rate limits on its
        invariant ellipsoid; every result reports whether they hold on the
        validity region. Magnitude limits are not imposed.
    seed : int, optional
        Makes a search deterministic.
    convention : {"theorem", "paper-code"}
        Convention of the paper level.
    executor, max_workers, chunk_size
        How a search certifies its candidates (:class:`~mimopi.BatchCertifier`;
        ``"process"`` starts one pool for the whole run).
    progress : bool or None
        Progress on stderr: a bar on a terminal, else a line every few seconds
        (None: both; False: nothing).
    callback : callable, optional
        Called with each history record; returning True stops the run (the
        best so far is returned, ``interrupted=True``), as Ctrl-C does.
    max_seconds : float, optional
        Time budget: the run stops after the evaluation that spends it and
        returns the best so far (``interrupted=True``, as with Ctrl-C).
    weights : Weights, optional
        What gamma measures, as in :func:`certify`: every method minimises the
        weighted gamma (the gain from ``W_w dw/dt`` to ``diag(I, W_z) s``) and
        the result's certificates carry the weights. The searches move the
        physical gains; the LMI methods put the weighted gain's output and
        input maps (``diag(I, W_z)``, ``G W_w^-1``) in their LMIs on the
        physical gains. The objectives "R" and
        "I" (indices of the unweighted storage) refuse weights.
    **options
        With a string ``method``: the options of its class (e.g. ``maxiter``,
        ``popsize``, ``gain_bound``), ``strategy="de" | "multistart" | "grid"``
        to pick the search class, ``local_maxfev`` for the local budget. Any
        other option goes to the certificate level (e.g. ``m_method``).

    Returns
    -------
    TuneResult

    Raises
    ------
    InputError, InputTypeError
        A bad argument, or an option the method does not take (one line naming it).
    SolverError
        The LMI synthesis SDP was not solved.

    See Also
    --------
    DESearch, MultiStart, GridSearch, LMISynthesis, TuneResult, certify_many

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> uav, omega1 = uav_guidance(), REGIONS["Omega1"]
    >>> r = mp.tune(uav, omega1, structure="coupled", seed=0, maxiter=3, popsize=4, local_maxfev=30, progress=False)
    >>> r.certificate.feasible, r.gamma < mp.certify(uav, K_STAR, omega1).gamma
    (True, True)

    The same search as an object:

    >>> method = mp.DESearch(maxiter=3, popsize=4, local=mp.NelderMead(maxfev=30))
    >>> mp.tune(uav, omega1, method, structure="coupled", seed=0, progress=False).K == r.K
    True
    """
    from .._plant import Plant

    t0 = time.perf_counter()
    if not isinstance(plant, Plant):
        raise InputTypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    region = resolve_region(plant, region)
    if level is None:
        level = default_level(method, options)
    if not isinstance(level, str) or level not in LEVELS:
        raise InputError(f"level: must be one of {', '.join(map(repr, LEVELS))}; got {level!r}")
    objective = make_objective(objective)
    method, level_options = make_method(method, options, level)
    problem = _problem(
        plant,
        region,
        level,
        convention,
        objective,
        structure,
        limits,
        seed,
        executor,
        max_workers,
        chunk_size,
        progress,
        callback,
        level_options,
        t0,
        max_seconds,
        weights,
    )
    outcome = method.run(problem)
    t = time.perf_counter()
    scope = "plant" if objective.scope == "plant" else None  # a plant-scope objective: the plant's certificate
    main, certs, notes = _recertify(
        plant, outcome.gains, region, level, convention, level_options, scope, problem.weights
    )
    if method.optimised_level not in (None, level):
        notes.append(
            f"method {method.name!r} optimises the {method.optimised_level} level's bound "
            f"(gamma_{method.optimised_level} {_gamma_text(certs.get(method.optimised_level))}); the headline "
            f"certificate is at level {level!r} as asked"
        )
    timings = {**outcome.timings, "certify": time.perf_counter() - t}
    end = outcome.conclude(problem, certs, notes)
    return TuneResult(
        K=outcome.gains,
        certificate=main,
        certificates=certs,
        method=method.name,
        objective=objective.name,
        objective_value=objective.value(main, plant),
        objective_bound=objective.bound(),
        level=level,
        convention=convention,
        structure=outcome.structure,
        elapsed=time.perf_counter() - t0,
        timings=timings,
        n_evaluations=outcome.n_evaluations,
        history=outcome.history,
        interrupted=outcome.interrupted,
        seed=problem.seed,
        theta=outcome.theta,
        bounds=outcome.bounds,
        synthesis=end.synthesis,
        rate_check=end.rate_check,
        plant=plant.name,
        region=region,
        message=end.message,
        notes=end.notes,
        on_bound=outcome.on_bound,
        ray_test=outcome.ray_test,
        refinement=end.refinement,
        evaluated=outcome.evaluated,
    )


def _gamma_text(certificate):
    return "n/a" if certificate is None else (f"{certificate.gamma:.6g}" if certificate.feasible else "not certified")


__all__ = ["tune", "make_method", "default_level", "TuneResult", "METHODS", "STRATEGIES"]
