"""What the search methods share: the search box, the candidate tracker, the run loop and its outcome."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .._gains import PIGains, as_gains
from .._validation import as_bool, as_float_array, as_positive_float, as_positive_int
from ..exceptions import InputError, InputTypeError
from ._method import Conclusion, MethodOutcome, TuningMethod
from ._objectives import PENALTY_UNCERTIFIED
from ._rates import _pointwise_storage, rate_limit_check
from ._space import DEFAULT_SPAN, SearchSpace, scipy_rng_kw
from ._structures import make_structure
from .nelder_mead import NelderMead, as_local

#: Factors of the ray test: is the objective still improving at c * theta for every c up to 1024?
RAY_FACTORS = 2.0 ** np.arange(1, 11)


def default_bounds(plant, structure, reference=None):
    """The default search box: each parameter in ``[theta0 - w, theta0 + w]``, ``w = max(|theta0|, 1)``.

    ``theta0`` are the structure parameters nearest the plant's reference gains
    (zero without reference gains), so a gain of the reference ranges from 0 to
    twice its value and a zero entry over [-1, 1].

    Returns
    -------
    bounds : ndarray (d, 2)
    theta0 : ndarray (d,)

    Examples
    --------
    >>> from mimopi.examples import uav_guidance
    >>> from mimopi._tuning import default_bounds, make_structure
    >>> uav = uav_guidance()
    >>> box, theta0 = default_bounds(uav, make_structure("diagonal", uav))
    >>> box[0].round(4).tolist()
    [0.0, 3.3936]
    """
    ref = reference if reference is not None else plant.reference_gains
    theta0 = np.zeros(structure.n_params) if ref is None else structure.from_K(as_gains(ref, plant))
    w = np.maximum(np.abs(theta0), 1.0)
    return np.stack([theta0 - w, theta0 + w], axis=1), theta0


def _check_box(bounds):
    """(lo, hi) pairs, one per parameter (k, 2), or one pair for all (2,): finite, lo < hi."""
    b = as_float_array(bounds, "bounds", allow_inf=True)
    if b.shape != (2,) and (b.ndim != 2 or b.shape[1] != 2):
        raise InputError(
            f"bounds: expected (lo, hi) pairs, one per parameter (or one pair for all), got shape {b.shape}"
        )
    if not np.isfinite(b).all():
        raise InputError("bounds: must be finite")
    pairs = b.reshape(-1, 2)
    if np.any(pairs[:, 0] >= pairs[:, 1]):
        raise InputError(f"bounds: lo >= hi for parameter {int(np.nonzero(pairs[:, 0] >= pairs[:, 1])[0][0])}")
    return b


def _fit_box(bounds, structure):
    """A checked box for ``structure``: one pair per parameter (a single pair repeated)."""
    d = structure.n_params
    if bounds.shape == (2,) and d != 2:
        bounds = np.tile(bounds, (d, 1))
    if bounds.shape != (d, 2):
        raise InputError(
            f"bounds: expected ({d}, 2) pairs (lo, hi), one per parameter of structure {structure.name!r}, got shape {bounds.shape}"
        )
    return bounds


def _check_start(start):
    """None, PIGains or a 2-D array of gains (its shape is checked against the plant when the search runs)."""
    if start is None or isinstance(start, PIGains):
        return start
    if isinstance(start, (type, TuningMethod)):
        raise InputTypeError("start: a search starts from gains (PIGains or an array [KP, KI]); run the method first")
    return as_float_array(start, "start", ndim=2)


def _start_theta(start, plant, structure):
    """The structure parameters of the start gains; an error if they do not have the structure."""
    K = as_gains(start, plant, "start").K
    if not structure.contains(K, tol=1e-9):
        raise InputError(f"start: the gains do not have structure {structure.name!r}; start from gains that do")
    return structure.from_K(K)


class _Stop(Exception):
    """The run must stop now (the callback asked, or the time budget is spent); ``args[0]`` says why."""


class Tracker:
    """Evaluates candidates (structure parameters), keeps the best one found and the history.

    The optimisers pass coordinates of the :class:`SearchSpace`; the tracker
    turns them into structure parameters (repaired into the gain bound) and
    keeps the best parameters. ``deadline`` (a ``time.perf_counter()`` value)
    stops the run after the batch that passes it.
    """

    def __init__(self, certifier, space, objective, bar, callback, t0, deadline=None):
        self.certifier = certifier
        self.space = space
        self.structure = space.structure
        self.objective = objective
        self.bar = bar
        self.callback = callback
        self.t0 = t0
        self.deadline = deadline
        self.round = 0
        self.best_value = np.inf
        self.best_theta = None
        self.n = 0
        self.batches = []
        self.history = []

    def _values(self, theta):
        batch = self.certifier(self.structure.to_K(theta))
        self.n += theta.shape[0]
        return batch, self.objective.penalized(batch)

    def __call__(self, x, record=False):
        """The penalized objective of each row of coordinates ``x``; ``record`` keeps the batch (``"feasible"``: its certified part)."""
        theta = self.space.theta(x)
        batch, values = self._values(theta)
        i = int(np.argmin(values))
        if values[i] < self.best_value:
            self.best_value = float(values[i])
            self.best_theta = theta[i].copy()
        if record == "feasible":
            batch = batch.select(batch.feasible)
        if record:
            self.batches.append(batch)
        self.bar.update(0)  # a line on a pipe every few seconds even inside a long stage
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _Stop("time")
        return values

    def probe(self, theta):
        """The penalized objective of structure parameters ``theta`` (k, d), counted but never the result (a diagnostic)."""
        return self._values(np.atleast_2d(theta))[1]

    def log(self, stage, iteration):
        """Append a history record; the callback may stop the run."""
        rec = {
            "stage": stage,
            "iteration": int(iteration),
            "round": int(self.round),
            "n_evaluations": int(self.n),
            "best_value": self.best_value if np.isfinite(self.best_value) else None,
            "best_objective": self.objective.from_score(self.best_value),
            "elapsed": time.perf_counter() - self.t0,
        }
        self.history.append(rec)
        best = rec["best_objective"]
        self.bar.set_postfix_str(
            f"{stage} best {self.objective.name} {best:.5g}" if best is not None else f"{stage}: none certified yet"
        )
        if self.callback is not None and self.callback(rec):
            raise _Stop("callback")

    def best_start(self):
        """The coordinates of the best candidate so far, as the one start of a local stage (none before any)."""
        return [] if self.best_theta is None else [self.space.coords(self.best_theta)]

    def evaluated(self):
        """One batch of every recorded candidate (one certifier's, so the metadata is the first batch's)."""
        if not self.batches:
            return None
        first = self.batches[0]
        return replace(
            first, **{name: np.concatenate([getattr(b, name) for b in self.batches]) for name in first.columns}
        )


def ray_test(tracker, theta):
    """Does the objective keep improving along ``c theta`` for every c in :data:`RAY_FACTORS`?

    Returns
    -------
    dict
        ``factors`` (1 first), ``objective`` (the index at each, None where not certified) and ``improving``:
        every point certified and each strictly better than the one before. The points are evaluated apart
        (:meth:`Tracker.probe`): they are never the result.
    """
    values = np.concatenate([[tracker.best_value], tracker.probe(RAY_FACTORS[:, None] * theta[None])])
    certified = values < PENALTY_UNCERTIFIED - 1.0
    improving = bool(certified.all() and np.all(np.diff(values) < 0))
    return {
        "factors": [1.0] + RAY_FACTORS.tolist(),
        "objective": [tracker.objective.from_score(v) for v in values],
        "improving": improving,
    }


@dataclass(frozen=True, eq=False, kw_only=True)
class SearchOutcome(MethodOutcome):
    """A search's best candidate and record; ``best_value`` is its penalized objective."""

    best_value: float

    def __post_init__(self):
        if self.theta is None or self.bounds is None or self.bounds.shape != (self.theta.shape[0], 2):
            raise InputError("search outcome: theta (d,) and bounds (d, 2) must match")

    def conclude(self, problem, certificates, notes):
        """Rate limits on the validity region of a pointwise-decreasing storage; say if nothing was certified."""
        storage_level, P = _pointwise_storage(certificates)
        main = certificates.get(problem.level if problem.convention == "theorem" else "paper-code")
        if main is not None and main.scope == "plant" and main.feasible and main.validity is not None:
            # the plant-scope certificate's own validity region (the closure's level), where it claims the rates
            rc = rate_limit_check(
                problem.plant,
                self.gains,
                problem.region,
                main.P,
                problem.limits,
                level_set=main.validity.rho,
                weights=problem.weights,
            )
            rc["storage"] = f"{problem.level} (the plant-scope validity region)"
        elif P is None:
            rc = {
                "available": False,
                "reason": "no level with a pointwise-decreasing storage (lyapunov, lmi) certifies K",
            }
        else:
            rc = rate_limit_check(problem.plant, self.gains, problem.region, P, problem.limits, weights=problem.weights)
            rc["storage"] = storage_level
        message = self.message
        if self.best_value >= PENALTY_UNCERTIFIED - 1.0:
            message = (
                message + "; " if message else ""
            ) + "no certified candidate found: K is the least infeasible one"
        return Conclusion(rate_check=rc, synthesis=None, message=message, notes=self.notes + tuple(notes))


#: Why a run stopped early (:class:`_Stop`), as the result's message.
_STOP_MESSAGES = {
    "callback": "stopped by the callback: the best candidate found so far",
    "time": "time budget max_seconds={:g} s spent: the best candidate found so far",
}


class SearchMethod(TuningMethod):
    """Base class of the searches over a gain structure: a global stage, then local refinement of its starts.

    Subclasses set ``strategy`` and implement :meth:`_explore` (the global stage)
    and :meth:`_progress_total`. Every candidate is certified at the problem's
    level by one :class:`~mimopi.BatchCertifier` (so level options reach it).

    The default search box is wide: each parameter ranges over ``theta0 +- span
    w`` (``theta0``, ``w`` as in :func:`default_bounds`) in the coordinate
    ``x = asinh((theta - theta0) / w)``, fine near the reference gains and
    logarithmic beyond, with half of every initial sample within ``theta0 +- w``.
    A parameter left on (within 0.1 % of) a face of the box is named in
    :attr:`TuneResult.on_bound`. In the default box the ray test
    (:func:`ray_test`) then says whether the objective keeps improving as the
    gains grow: if so the problem has no minimiser without a bound on the
    gains, and the result says so.

    Parameters
    ----------
    bounds : array (d, 2) or (2,), optional
        Search box of the structure's parameters, linear (one (lo, hi) pair for
        all when (2,)); default the wide box above, or with ``gain_bound`` the
        box ``|K_ij| <= gain_bound``.
    local : NelderMead, bool or None
        Local refinement of the global stage's start(s); True: ``NelderMead()``,
        False or None: none.
    gain_bound : float, optional
        Constraint ``||K||_2 <= gain_bound``: a candidate outside it is scaled
        back onto it before it is certified.
    span : float
        Reach of the default box, in units of ``w`` (> 1).
    start : PIGains or array (m, n + p), optional
        Gains of the structure certified before the global stage (and its
        first candidate in place of the reference gains when they lie in the
        box): the result is never worse than the start at the search's level.
        A search at a tight level started from the paper level's optimum is
        never worse than that optimum certified there.
    """

    name = "search"
    strategy = "base"
    legacy_options = ("local_maxfev",)

    def __init__(self, bounds=None, local=True, gain_bound=None, span=DEFAULT_SPAN, start=None):
        self.bounds = None if bounds is None else _check_box(bounds)
        self.start = _check_start(start)
        self.local = as_local(local)
        self.gain_bound = None if gain_bound is None else as_positive_float(gain_bound, "gain_bound")
        self.span = as_positive_float(span, "span")
        if not self.span > 1.0:
            raise InputError(f"span: must be > 1 (the default box reaches span times the reference scale), got {span}")

    @classmethod
    def from_options(cls, options):
        """As the constructor; ``local_maxfev`` (tune()'s older option) is the budget of ``local=True``."""
        options = dict(options)
        if "local_maxfev" in options:
            maxfev = options.pop("local_maxfev")
            if maxfev is not None:
                maxfev = as_positive_int(maxfev, "local_maxfev")
            local = options.get("local", True)
            if isinstance(local, NelderMead):
                raise InputError("local_maxfev: give the budget to the NelderMead object (NelderMead(maxfev=...))")
            if local is not None and as_bool(local, "local"):
                options["local"] = NelderMead(maxfev)
        return cls(**options)

    def _progress_total(self):  # pragma: no cover - interface
        """Steps of the progress bar (None: unknown)."""
        raise NotImplementedError

    def _explore(self, tracker, space, x0, seed, bar):  # pragma: no cover - interface
        """The global stage: evaluate coordinates of ``space`` through ``tracker``; return (local starts, notes)."""
        raise NotImplementedError

    def space(self, plant, structure):
        """The :class:`SearchSpace` of this search for ``structure``, and the coordinates of the reference (or None).

        Parameters
        ----------
        plant : Plant
            Its reference gains centre the default box and start the search when they lie in the box.
        structure : GainStructure
            The parameters searched.

        Returns
        -------
        space : SearchSpace
        x0 : ndarray (d,) or None
        """
        core, theta0 = default_bounds(plant, structure)
        if self.bounds is not None:
            space = SearchSpace.linear(structure, _fit_box(self.bounds, structure), self.gain_bound)
        elif self.gain_bound is not None:
            space = SearchSpace.for_gain_bound(structure, self.gain_bound)
        else:
            space = SearchSpace.around(structure, theta0, core[:, 1] - theta0, self.span)
        given = self.start is not None
        x0 = space.coords(_start_theta(self.start, plant, structure) if given else theta0)
        inside = np.all((x0 >= space.box[:, 0]) & (x0 <= space.box[:, 1]))
        return space, x0 if (given or plant.reference_gains is not None) and inside else None

    def run(self, problem):
        """The best candidate of the global stage and its local refinement, in the box of the problem's structure."""
        plant = problem.plant
        structure = make_structure(problem.structure, plant)
        space, x0 = self.space(plant, structure)
        executor, own_pool = problem.executor, None
        if executor == "process":
            # One pool for the whole run: a pool per generation would pay its start-up every time.
            from concurrent.futures import ProcessPoolExecutor

            own_pool = executor = ProcessPoolExecutor(max_workers=problem.max_workers)
        try:
            return self._search(problem, space, x0, executor)
        finally:
            if own_pool is not None:
                own_pool.shutdown(wait=False, cancel_futures=True)

    def _certifier(self, problem, executor):
        return problem.objective.certifier(problem, executor)

    def _search(self, problem, space, x0, executor):
        from .._progress import progress_bar

        certifier = self._certifier(problem, executor)
        notes = []
        if not certifier.batched:
            notes.append(
                f"level {certifier.level_name!r} has no batched kernel: the search certifies one candidate at a time"
            )
        timings, interrupted, message = {}, False, ""
        bar = progress_bar(self._progress_total(), f"tune ({self.strategy})", problem.progress, piped_interval=5.0)
        deadline = None if problem.max_seconds is None else problem.t0 + problem.max_seconds
        tracker = Tracker(certifier, space, problem.objective, bar, problem.callback, problem.t0, deadline)
        ray = None
        try:
            t = time.perf_counter()
            if self.start is not None:  # certified first: nothing the search returns is worse
                tracker(space.coords(_start_theta(self.start, problem.plant, space.structure))[None], record=True)
            starts, explore_notes = self._explore(tracker, space, x0, problem.seed, bar)
            notes += explore_notes
            timings["global"] = time.perf_counter() - t
            t = time.perf_counter()
            if self.local is not None:
                for x in starts:
                    self.local.refine(tracker, x, space.box)
                    bar.update(1)
            timings["local"] = time.perf_counter() - t
            if space.kind == "default":
                ray = ray_test(tracker, tracker.best_theta)
        except KeyboardInterrupt:
            interrupted, message = True, "interrupted (Ctrl-C): the best candidate found so far"
        except _Stop as stop:
            interrupted, message = True, _STOP_MESSAGES[stop.args[0]].format(problem.max_seconds or 0)
        finally:
            bar.close()
        if tracker.best_theta is None:
            raise InputError("tune: interrupted before any candidate was evaluated")
        faces = space.faces(tracker.best_theta)
        notes += _position_notes(space, tracker.best_theta, faces, ray, tracker.objective.name)
        return SearchOutcome(
            gains=space.structure.to_gains(tracker.best_theta),
            structure=space.structure.name,
            timings=timings,
            history=tuple(tracker.history),
            n_evaluations=tracker.n,
            interrupted=interrupted,
            theta=tracker.best_theta,
            bounds=space.bounds_as_gains(),
            evaluated=tracker.evaluated(),
            message=message,
            notes=tuple(notes),
            on_bound=space.face_names(faces),
            ray_test=ray,
            best_value=tracker.best_value,
        )


def _position_notes(space, theta, faces, ray, name):
    """What the result's position says about the problem: on the box, on the gain bound, no minimiser."""
    out = []
    if ray is not None and ray["improving"]:
        obj = ray["objective"]
        out.append(
            f"no minimiser: {name} keeps improving along the ray c K of the best candidate ({obj[0]:.4g} at c = 1, "
            f"{obj[5]:.4g} at c = 32, {obj[-1]:.4g} at c = 1024), so without a bound on the gains the optimum is "
            "not attained (the model rejects the disturbance ever better as the gains grow); K is the best "
            "candidate in the search box -- bound the gains (gain_bound=...) for a question with an answer"
        )
    if faces:
        out.append(f"on the search box: {', '.join(space.face_names(faces))}")
    if space.gain_bound_active(theta):
        out.append(
            f"the gain bound ||K||_2 <= {space.gain_bound:g} is active: the optimum lies on it ({name} would "
            "improve with larger gains)"
        )
    return out


__all__ = ["SearchMethod", "SearchOutcome", "SearchSpace", "Tracker", "default_bounds", "ray_test", "scipy_rng_kw"]
