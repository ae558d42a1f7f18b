"""``mimopi falsify``: certify K, then search for a simulated run that breaks the certificate.

The certificate's dissipation inequality is tested on runs from its validity region
with finite-energy disturbances (the linearisation's finite-horizon worst case,
worst-direction sinusoids, windowed multisines, pulses, chirps, initial states),
optimised by differential evolution; the best runs are re-simulated at tight
tolerances. A ratio above 1 is a violation. A K that is not certified has nothing to
falsify (exit 0; --strict: 1). --strict also exits 1 when a violation is found.
"""

from __future__ import annotations

import json

from .._io import atomic_write_text
from .._validation import as_positive_float, as_positive_int, check_choice
from ..exceptions import InputError
from ._common import (
    add_plant_args,
    check_figure_path,
    check_output_path,
    integer,
    load_plant,
    number,
    parse_gains,
    parse_ints,
)
from .certify import add_scope_args


def register(sub):
    p = sub.add_parser(
        "falsify", help="search for a run that breaks a certificate's dissipation inequality", description=__doc__
    )
    add_plant_args(p)
    p.add_argument("--region", help='box "lo:hi,lo:hi,..." (one interval per state) [plant default]')
    p.add_argument("--samples", help="points per axis of the region sample, e.g. 40,20 [region default]")
    p.add_argument("--level", default="paper", help="certificate level: paper | lyapunov | lmi [paper]")
    p.add_argument("--convention", default="theorem", help="theorem | paper-code (level paper) [theorem]")
    p.add_argument(
        "--u-box", dest="u_box", metavar="BOX", help='inputs covered by J_u: "lo:hi,lo:hi" or "limits" [J_u at u_ref]'
    )
    add_scope_args(p)
    p.add_argument("--partition", default="1", help="cells per axis of the (e, u) box (sound levels) [1]")
    p.add_argument("--budget", type=integer, default=None, help="number of simulations [200]")
    p.add_argument(
        "--seed", type=integer, default=0, help="seed of the search (results are deterministic given it) [0]"
    )
    p.add_argument(
        "--t-end",
        dest="t_end",
        type=number,
        default=None,
        help="horizon in s [max(10/|alpha(A_K(0))|, the H-infinity peak's period), within 5..2000]",
    )
    p.add_argument(
        "--max-level",
        dest="max_level",
        type=number,
        default=1.0,
        help="largest (s0'Ps0 + gamma^2 int||dw/dt||^2)/rho searched; 1 = the validity region [1]",
    )
    p.add_argument(
        "--model",
        default="auto",
        help="auto | plant | frozen: what is simulated for a certificate with J_u frozen at u_ref [auto]",
    )
    p.add_argument("--limits", default="plant", help="plant (runs that would hit a limit are excluded) | none [plant]")
    p.add_argument(
        "--gamma-scale",
        dest="gamma_scale",
        type=number,
        default=None,
        help="test the certificate with gamma multiplied by this factor (e.g. 0.5: NOT a guarantee; "
        "shows that the search can break a certificate)",
    )
    p.add_argument("--json", action="store_true", help="print the certificate and the result as JSON")
    p.add_argument("--out", metavar="FILE", help="also write the JSON to FILE")
    p.add_argument("--plot", metavar="FIG", help="save the search history and the worst run to FIG (png, pdf, svg)")
    p.add_argument("--strict", action="store_true", help="exit 1 when not certified or when a violation is found")
    p.set_defaults(func=run)


def run(args):
    from .._certify import certify
    from .._falsification import DEFAULT_BUDGET, MODELS, falsify
    from .certify import certificate_region, check_level, check_scope

    # Checked here although falsify() checks them too: it runs only after the certificate is computed.
    sound = check_level(args.level, args.convention)
    check_choice(args.model, "--model", MODELS)
    check_choice(args.limits, "--limits", ("plant", "none"))
    budget = as_positive_int(DEFAULT_BUDGET if args.budget is None else args.budget, "--budget")
    for value, name in ((args.t_end, "--t-end"), (args.max_level, "--max-level"), (args.gamma_scale, "--gamma-scale")):
        if value is not None:
            as_positive_float(value, name)
    partition = parse_ints(args.partition, "--partition", "cells per axis", minimum=1)
    scope = check_scope(args, sound)
    if not sound and (args.u_box or partition != 1):
        raise InputError("--convention: paper-code takes no --u-box/--partition")
    out = check_output_path(args.out, "--out")
    fig_path = check_figure_path(args.plot, "--plot")
    plant = load_plant(args.plant)
    gains = parse_gains(args, plant)
    region = certificate_region(args, plant)
    options = {"partition": partition} if sound else {}
    cert = certify(plant, gains, region, level=args.level, convention=args.convention, scope=scope, **options)
    if not cert.feasible:
        message = f"not certified: nothing to falsify ({cert.reason})"
        text = json.dumps(
            {"certified": False, "message": message, "certificate": cert.to_dict(), "falsification": None}, indent=2
        )
        if out:
            atomic_write_text(out, text + "\n")
        print(text if args.json else message)
        return 1 if args.strict else 0
    tested = cert
    if args.gamma_scale is not None:
        tested = cert.with_gamma(cert.gamma * args.gamma_scale)
    result = falsify(
        plant,
        gains,
        tested,
        budget=budget,
        seed=args.seed,
        t_end=args.t_end,
        max_level=args.max_level,
        model=args.model,
        limits=None if args.limits == "none" else "plant",
        progress=None,
    )
    payload = {
        "certified": True,
        "certificate": cert.to_dict(),
        "gamma_scale": args.gamma_scale,
        "falsification": result.to_dict(),
    }
    text = json.dumps(payload, indent=2)
    if out:
        atomic_write_text(out, text + "\n")
    if args.plot:
        from .._plots._base import save

        axes = result.plot()
        save(axes[0].figure, fig_path)
    if args.json:
        print(text)
    else:
        head = f"certified: gamma = {cert.gamma:.6g} ({cert.level}, scope {cert.scope}, {cert.reason})"
        if args.gamma_scale is not None:
            head += f"\ntesting gamma x {args.gamma_scale:g} = {tested.gamma:.6g} (NOT a certified value)"
        print(head)
        print(result.summary())
        if out:
            print(f"result written to {out}")
        if args.plot:
            print(f"figure written to {args.plot}")
    return 1 if args.strict and result.violated else 0
