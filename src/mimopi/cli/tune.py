"""``mimopi tune``: gains with the smallest certified γ (the paper's search, LMI synthesis, or iterated LMI).

The headline certificate is at the level the method optimises (``--level`` to
choose another). ``--scope plant`` tunes for the plant with its actuators: with
``--u-box`` and ``--w-box`` (the disturbance amplitude bound), ``--objective budget
--gamma-max G`` maximises the energy admitted from rest at gamma <= G, ``--objective
plant-gamma --budget E`` minimises gamma with at least E admitted; every candidate
is certified with ``certify --scope plant``. The JSON written by ``--out`` holds the gains under "K";
``mimopi certify --gains FILE`` reads it.
"""

from __future__ import annotations

import sys

from .._plots._base import save
from .._validation import as_positive_float, as_positive_int, check_choice
from ..exceptions import InputError
from ._common import (
    _renamed,
    add_plant_args,
    check_figure_path,
    check_output_path,
    integer,
    interrupted_exit_code,
    load_plant,
    number,
    parse_intervals,
)
from .certify import add_scope_args, add_weight_args


def register(sub):
    p = sub.add_parser(
        "tune", help="tune K for the smallest certified gamma (search or LMI synthesis)", description=__doc__
    )
    add_plant_args(p, gains=False)
    p.add_argument("--region", help='box "lo:hi,lo:hi,..." (one interval per state) [plant default]')
    p.add_argument("--samples", help="points per axis of the region sample, e.g. 40,20 [region default]")
    p.add_argument("--method", default="search", help="search | lmi | iterated-lmi [search]")
    p.add_argument(
        "--level", default=None, help="certificate level the search optimises and reports [the method's: paper, lmi]"
    )
    p.add_argument("--convention", default="theorem", help="theorem | paper-code (level paper) [theorem]")
    p.add_argument(
        "--objective",
        default=None,
        help="search: gamma | R | I; with --scope plant: budget | plant-gamma [gamma; budget with --scope plant]",
    )
    p.add_argument(
        "--u-box",
        dest="u_box",
        metavar="BOX",
        help='--scope plant: inputs J_u is bounded over, "lo:hi,lo:hi" (one per input) or "limits"',
    )
    add_scope_args(p)
    p.add_argument("--gamma-max", dest="gamma_max", type=number, default=None, help="--objective budget: gamma bound")
    p.add_argument(
        "--budget", type=number, default=None, help="--objective plant-gamma: energy from rest to admit, int||dw/dt||^2"
    )
    p.add_argument("--structure", default="full", help="search: full | diagonal | coupled [full]")
    p.add_argument("--strategy", default="de", help="search: de | multistart | grid [de]")
    p.add_argument("--bounds", help='search box per parameter "lo:hi,lo:hi,..." [around the reference gains]')
    p.add_argument("--seed", type=integer, default=None, help="random seed (deterministic search)")
    p.add_argument("--maxiter", type=integer, default=60, help="search: differential-evolution generations [60]")
    p.add_argument("--popsize", type=integer, default=15, help="search: population per parameter [15]")
    p.add_argument("--grid-points", type=integer, default=5, help="search, strategy grid: points per parameter [5]")
    p.add_argument("--no-local", action="store_true", help="search: skip the Nelder-Mead refinement")
    p.add_argument("--no-limits", action="store_true", help="ignore the plant's actuator limits")
    p.add_argument("--gain-bound", type=number, default=None, help="bound on ||K||_2 (every method)")
    add_weight_args(p)
    p.add_argument(
        "--start",
        default="search",
        help="iterated-lmi: start from the paper's 'search' or the 'lmi' synthesis [search]",
    )
    p.add_argument("--max-steps", type=integer, default=30, help="iterated-lmi: refinement steps at most [30]")
    p.add_argument("--max-seconds", type=number, default=None, help="time budget: return the best so far after it")
    p.add_argument("--executor", default=None, help="search: 'process' to spread certification over local cores")
    p.add_argument("--workers", type=integer, default=None, help="process pool size [all cores]")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", metavar="FILE", help="write the result JSON (gains under 'K') to FILE")
    p.add_argument("--plot", metavar="PNG", help="search: write the convergence plot")
    p.add_argument(
        "--no-progress", action="store_true", help="no progress on stderr (a bar, or a line every 5 s in a pipe)"
    )
    p.set_defaults(func=run)


def run(args):
    import numpy as np

    from .._tuning._driver import METHODS, STRATEGIES, default_level, tune
    from .._tuning._objectives import OBJECTIVES
    from .._tuning._structures import STRUCTURES
    from .certify import certificate_region, check_level, parse_weights

    check_choice(args.method, "--method", METHODS)
    # The headline level: --level, else the one the method optimises (its convention is checked either way).
    check_level(args.level if args.level is not None else default_level(args.method, {}), args.convention)
    check_choice(args.start, "--start", ("search", "lmi"))
    objective = _objective(args, OBJECTIVES)
    check_choice(args.structure, "--structure", tuple(STRUCTURES))
    check_choice(args.strategy, "--strategy", STRATEGIES)
    if args.executor not in (None, "process"):
        raise InputError(f"--executor: must be 'process' (or absent for in-process); got {args.executor!r}")
    for value, name, minimum in (
        (args.seed, "--seed", 0),
        (args.maxiter, "--maxiter", 1),
        (args.popsize, "--popsize", 1),
        (args.grid_points, "--grid-points", 2),
        (args.workers, "--workers", 1),
        (args.max_steps, "--max-steps", 1),
    ):
        if value is not None:
            as_positive_int(value, name, minimum)
    for value, name in ((args.gain_bound, "--gain-bound"), (args.max_seconds, "--max-seconds")):
        if value is not None:
            as_positive_float(value, name)
    if args.method == "lmi":
        for flag, given in (
            ("--structure", args.structure != "full"),
            ("--bounds", args.bounds is not None),
            ("--objective", objective != "gamma"),
        ):
            if given:
                raise InputError(f"{flag}: not used by --method lmi (it synthesises a full K minimising gamma)")
    out = check_output_path(args.out, "--out")
    png = check_figure_path(args.plot, "--plot")
    plant = load_plant(args.plant)
    region = certificate_region(args, plant)
    weights = parse_weights(args, plant)
    bounds = None
    if args.bounds is not None:
        lo, hi = parse_intervals(args.bounds, "--bounds")
        bounds = np.stack([lo, hi], axis=1)
    try:
        result = tune(
            plant,
            region,
            method=_method(args, bounds),
            level=args.level,
            objective=objective,
            structure=args.structure,
            limits=None if args.no_limits else "plant",
            seed=args.seed,
            convention=args.convention,
            executor=args.executor,
            max_workers=args.workers,
            progress=False if args.no_progress else None,
            max_seconds=args.max_seconds,
            weights=weights,
        )
    except ValueError as exc:
        if str(exc).startswith("limits: the LMI synthesis needs"):
            raise InputError("--no-limits: the LMI synthesis needs the plant's rate limits or --gain-bound") from None
        raise InputError(_renamed(exc, {"bounds": "--bounds"})) from None
    try:
        text = result.to_json(out)  # writes FILE too when --out is given
    except InputError as exc:  # the disk or device said no
        raise InputError(_renamed(exc, {"output": "--out"})) from None
    if png:  # the result's own figure (two panels for a plant-scope objective: the convergence and the front)
        save(result.plot(), png)
    print(text if args.json else result.summary(), file=sys.stderr if args.out == "-" else sys.stdout)
    if result.interrupted:  # the best gains so far are written, but the run did not finish: as for every command
        print("mimopi: interrupted", file=sys.stderr)
        return interrupted_exit_code()
    return 0


def _objective(args, model_objectives):
    """The objective of ``--objective``/``--scope``/``--gamma-max``/``--budget`` (checked before any work)."""
    from .._tuning._objectives import PLANT_OBJECTIVES, MaxDisturbanceBudget, MinPlantGamma
    from .certify import check_scope

    plant_scope = args.scope == "plant" or args.objective in PLANT_OBJECTIVES
    name = args.objective or ("budget" if plant_scope else "gamma")
    check_choice(name, "--objective", (*model_objectives, *PLANT_OBJECTIVES))
    for flag, value, wanted in (("--gamma-max", args.gamma_max, "budget"), ("--budget", args.budget, "plant-gamma")):
        if value is not None and name != wanted:
            raise InputError(f"{flag}: only for --objective {wanted} (with --scope plant)")
        if value is not None:
            as_positive_float(value, flag)
    if not plant_scope:
        if args.w_box is not None or args.scope is not None:
            raise InputError(
                f"{'--scope' if args.scope else '--w-box'}: tune for the plant with --scope plant and --objective "
                "budget | plant-gamma (the model-scope objectives gamma | R | I take no --w-box)"
            )
        return name
    if name not in PLANT_OBJECTIVES:
        raise InputError(f"--objective: --scope plant tunes budget or plant-gamma, got {name!r}")
    if args.scope is None:
        args.scope = "plant"
    check_scope(args, sound=args.convention == "theorem")
    if name == "budget":
        if args.gamma_max is None:
            raise InputError("--gamma-max: --objective budget needs the gamma bound (e.g. --gamma-max 4)")
        return MaxDisturbanceBudget(args.gamma_max)
    if args.budget is None:
        raise InputError("--budget: --objective plant-gamma needs the energy to admit (e.g. --budget 1e-4)")
    return MinPlantGamma(args.budget)


def _method(args, bounds):
    """The method object of the flags (a flag another method does not use is ignored, as --help says)."""
    from .._tuning import IteratedLMI, LMISynthesis

    if args.method == "lmi":
        return LMISynthesis(gain_bound=args.gain_bound)
    if args.method == "iterated-lmi":
        start = _search(args, bounds) if args.start == "search" else LMISynthesis(gain_bound=args.gain_bound)
        return IteratedLMI(start=start, gain_bound=args.gain_bound, max_steps=args.max_steps)
    return _search(args, bounds)


def _search(args, bounds):
    """The search of the flags (strategy, budget, box, gain bound)."""
    from .._tuning import DESearch, GridSearch, MultiStart

    common = dict(bounds=bounds, gain_bound=args.gain_bound)
    if args.strategy == "multistart":
        return MultiStart(popsize=args.popsize, **common)  # it always refines locally
    local = not args.no_local
    if args.strategy == "grid":
        return GridSearch(grid_points=args.grid_points, local=local, **common)
    return DESearch(maxiter=args.maxiter, popsize=args.popsize, local=local, **common)
