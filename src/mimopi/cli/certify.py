"""``mimopi certify``: is the loop γ-dissipative on a region, and with what γ?

Levels: ``paper`` (Theorem 1; sound S_K bound), ``lyapunov`` (P~ tested on the
polytope of A_K), ``lmi`` (the best quadratic storage, an SDP). ``--u-box``
covers J_u over a box of inputs instead of freezing it at u_ref; with ``--w-box``
(a bound on the disturbance amplitude) as well, the certificate is about the plant:
it proves that the inputs and errors stay in a box and no actuator limit is active.
"""

from __future__ import annotations

import sys

import numpy as np

from .._bounds._jacobian import BOUND_METHODS
from .._certify import certify
from .._indices import CONVENTIONS
from .._levels import LEVELS, RefinedPartition, make_level
from .._validation import as_positive_int, check_choice
from .._weights import Weights, as_weights
from ..exceptions import InputError
from ._common import (
    _renamed,
    add_plant_args,
    check_output_path,
    integer,
    load_plant,
    parse_gains,
    parse_intervals,
    parse_ints,
    parse_matrix,
    parse_region,
    parse_samples,
)


def register(sub):
    p = sub.add_parser("certify", help="certify gamma-dissipativity of K on a region", description=__doc__)
    add_plant_args(p)
    p.add_argument("--region", help='box "lo:hi,lo:hi,..." (one interval per state) [plant default]')
    p.add_argument("--samples", help="points per axis of the region sample, e.g. 40,20 [region default]")
    p.add_argument("--level", default="paper", help="paper | lyapunov | lmi [paper]")
    p.add_argument("--convention", default="theorem", help="theorem | paper-code (level paper) [theorem]")
    p.add_argument(
        "--u-box",
        dest="u_box",
        metavar="BOX",
        help='inputs covered by J_u: "lo:hi,lo:hi" (one per input) or "limits" (the plant\'s magnitude limits) '
        "[J_u at u_ref]",
    )
    add_scope_args(p)
    p.add_argument("--bounds", default="auto", help="auto | interval | sampled | grid (grid is NOT a bound) [auto]")
    p.add_argument(
        "--partition",
        default="1",
        help="cells per axis of the (e, u) box, an int, one per axis, or auto (a greedy search) [1]",
    )
    p.add_argument(
        "--max-vertices",
        dest="max_vertices",
        type=integer,
        default=None,
        help="cap on the default polytope's vertices [1024; parameters 2^17]",
    )
    p.add_argument("--solver", help="cvxpy solver of level lmi [CLARABEL]")
    add_weight_args(p)
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.add_argument("--out", metavar="FILE", help="also write the certificate JSON to FILE")
    p.add_argument("--strict", action="store_true", help="exit 1 when not certified")
    p.set_defaults(func=run)


def add_weight_args(p):
    """``--weight-s`` and ``--weight-w`` (certify and tune; :func:`parse_weights` reads them)."""
    p.add_argument(
        "--weight-s",
        dest="weight_s",
        metavar="W",
        help='weight W_z on the integrated part C e of s: diagonal "a,b" or a matrix "a,b;c,d" [identity]',
    )
    p.add_argument(
        "--weight-w",
        dest="weight_w",
        metavar="W",
        help='weight W_w on dw/dt: diagonal "a,b" or a matrix "a,b;c,d"; gamma then bounds the gain from '
        "W_w dw/dt to diag(I, W_z) s [identity]",
    )


def add_scope_args(p):
    """``--w-box`` and ``--scope`` (certify and falsify)."""
    p.add_argument(
        "--w-box",
        dest="w_box",
        metavar="BOX",
        help='disturbance amplitude bound "lo:hi,lo:hi" (one per disturbance channel); with --u-box the '
        "certificate is about the plant (scope plant) [none]",
    )
    p.add_argument(
        "--scope",
        default=None,
        help="plant | model: what the certificate is about [plant with --w-box, else model]",
    )


def parse_u_box(text, plant, name="--u-box"):
    """``"lo:hi,..."`` or ``"limits"`` -> (u_lo, u_hi), or None."""
    if text is None:
        return None
    if text.strip() == "limits":
        lim = plant.limits
        if lim is None or not (np.all(np.isfinite(lim.u_min)) and np.all(np.isfinite(lim.u_max))):
            raise InputError(f"{name}: plant '{plant.name}' has no finite magnitude limits; give the box as lo:hi,...")
        return np.asarray(lim.u_min, dtype=float), np.asarray(lim.u_max, dtype=float)
    return _parse_box(text, plant.m, "inputs", plant, name)


def parse_w_box(text, plant, name="--w-box"):
    """``"lo:hi,..."`` (one interval per disturbance channel) -> (w_lo, w_hi), or None."""
    return None if text is None else _parse_box(text, plant.l, "disturbance channels", plant, name)


def _parse_box(text, size, what, plant, name):
    lo, hi = parse_intervals(text, name)
    if lo.size != size:
        raise InputError(f"{name}: has {lo.size} intervals, plant '{plant.name}' has {size} {what}")
    if np.any(lo > hi):
        i = int(np.nonzero(lo > hi)[0][0])
        raise InputError(f"{name}: interval {i} is inverted ({lo[i]:g} > {hi[i]:g})")
    return lo, hi


def check_scope(args, sound):
    """``--scope`` against ``--w-box``/``--u-box`` and the convention (before any work): the scope to pass."""
    if args.scope is not None:
        check_choice(args.scope, "--scope", ("plant", "model"))
    if args.w_box is not None:  # its syntax first (its length is checked against the plant later)
        lo, hi = parse_intervals(args.w_box, "--w-box")
        if np.any(lo > hi):
            i = int(np.nonzero(lo > hi)[0][0])
            raise InputError(f"--w-box: interval {i} is inverted ({lo[i]:g} > {hi[i]:g})")
    sampled = getattr(args, "bounds", "auto") in ("sampled", "grid")  # not a guarantee: never about the plant
    wants_plant = args.scope == "plant" or (args.scope is None and args.w_box is not None and sound and not sampled)
    if not wants_plant:
        return args.scope
    if not sound:
        raise InputError("--scope: convention paper-code is the paper's frozen-J_u model; it has no plant scope")
    if sampled:
        raise InputError(
            f"--bounds: {args.bounds} ranges are not a guarantee, and a plant-scope certificate must be one; "
            "use --bounds auto or interval, or --scope model"
        )
    if args.w_box is None:
        raise InputError("--scope: 'plant' needs --w-box (a bound on the disturbance amplitude)")
    if args.u_box is None:
        raise InputError(
            f"{'--scope' if args.scope else '--w-box'}: a plant-scope certificate needs --u-box too (the inputs J_u "
            "is bounded over); or --scope model"
        )
    return "plant"


def check_level(level, convention):
    """``--level`` and ``--convention`` (checked before any work); True when the level is a sound one."""
    check_choice(level, "--level", tuple(LEVELS))
    check_choice(convention, "--convention", CONVENTIONS)
    if level != "paper" and convention != "theorem":
        raise InputError(f"--convention: level {level!r} has only the 'theorem' convention, got {convention!r}")
    return level != "paper" or convention == "theorem"


def certificate_region(args, plant):
    """The region of ``--region``/``--samples``, with the input box of ``--u-box`` and the disturbance box of
    ``--w-box`` when given."""
    region = parse_region(args.region, plant, parse_samples(args.samples))
    u_box = parse_u_box(args.u_box, plant)
    w_box = parse_w_box(getattr(args, "w_box", None), plant)
    region = region if u_box is None else region.with_u_box(u_box)
    return region if w_box is None else region.with_w_box(w_box)


def parse_weights(args, plant):
    """``--weight-s`` / ``--weight-w`` as :class:`Weights` checked against the plant (None when neither is given)."""
    given = {key: getattr(args, f"weight_{key}", None) for key in ("s", "w")}
    if all(v is None for v in given.values()):
        return None
    mats = {}
    for key, text in given.items():
        if text is not None:
            M = parse_matrix(text, f"--weight-{key}")
            mats[key] = M[0] if M.shape[0] == 1 else M  # one row: the diagonal
    try:
        return as_weights(Weights(**mats), plant)
    except InputError as exc:
        msg = str(exc)
        for key in ("s", "w"):
            msg = msg.replace(f"weights: {key} ", f"--weight-{key}: ", 1)
        raise InputError(msg) from None


def run(args):
    sound_opts = check_level(args.level, args.convention)
    check_choice(args.bounds, "--bounds", BOUND_METHODS)
    if args.max_vertices is not None:
        as_positive_int(args.max_vertices, "--max-vertices")
    refine = args.partition.strip() == "auto"
    partition = 1 if refine else parse_ints(args.partition, "--partition", "cells per axis", minimum=1)
    if not sound_opts and (args.u_box or args.bounds != "auto" or partition != 1 or refine or args.max_vertices):
        raise InputError(
            "--convention: paper-code reproduces the paper's grid sup with J_u at u_ref; it takes no "
            "--u-box/--bounds/--partition/--max-vertices"
        )
    scope = check_scope(args, sound_opts)
    if args.solver is not None and args.level != "lmi":
        raise InputError(f"--solver: only level lmi solves an SDP (got --level {args.level})")
    out = check_output_path(args.out, "--out")
    plant = load_plant(args.plant)
    gains = parse_gains(args, plant)
    region = certificate_region(args, plant)
    weights = parse_weights(args, plant)
    options = {}
    if sound_opts:
        options = {"bounds": args.bounds, "partition": partition}
        if args.max_vertices:
            options["max_vertices"] = args.max_vertices
    if args.solver:
        import cvxpy as cp  # here: importing cvxpy takes longer than the rest of the start-up

        if args.solver.upper() not in cp.installed_solvers():
            raise InputError(
                f"--solver: {args.solver!r} is not installed; available: {', '.join(cp.installed_solvers())}"
            )
        options["solver"] = args.solver.upper()
    level = args.level
    if refine:  # the partition a greedy search picks, around the level with the other options
        level, options = RefinedPartition(make_level(level, args.convention, **options)), {}
    cert = certify(
        plant, gains, region, level=level, convention=args.convention, scope=scope, weights=weights, **options
    )
    try:
        text = cert.to_json(out)  # writes FILE too when --out is given
    except InputError as exc:  # the disk or device said no
        raise InputError(_renamed(exc, {"output": "--out"})) from None
    # With --out - the JSON is standard output; the summary then goes to standard error.
    print(text if args.json else cert.summary(), file=sys.stderr if out == "-" else sys.stdout)
    return 1 if args.strict and not cert.feasible else 0
