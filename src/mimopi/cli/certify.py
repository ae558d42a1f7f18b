"""``mimopi certify``: is the loop γ-dissipative on a region, and with what γ?"""

from __future__ import annotations

import sys

from ._common import add_plant_args, check_output_path, load_plant, parse_gains, parse_region, parse_samples


def register(sub):
    p = sub.add_parser("certify", help="certify gamma-dissipativity of K on a region", description=__doc__)
    add_plant_args(p)
    p.add_argument("--region", help='box "lo:hi,lo:hi,..." (one interval per state) [plant default]')
    p.add_argument("--samples", help="points per axis of the region sample, e.g. 40,20 [region default]")
    p.add_argument("--level", default="paper", help="paper | lyapunov [paper]")
    p.add_argument("--convention", default="theorem", help="theorem | paper-code (level paper) [theorem]")
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.add_argument("--out", metavar="FILE", help="also write the certificate JSON to FILE")
    p.add_argument("--strict", action="store_true", help="exit 1 when not certified")
    p.set_defaults(func=run)


def run(args):
    from ..certify import certify, LEVELS
    from ..indices import CONVENTIONS

    if args.level not in LEVELS:
        raise ValueError(f"--level: must be one of {', '.join(LEVELS)}; got {args.level!r}")
    if args.convention not in CONVENTIONS:
        raise ValueError(f"--convention: must be one of {', '.join(CONVENTIONS)}; got {args.convention!r}")
    out = check_output_path(args.out, "--out")
    plant = load_plant(args.plant)
    gains = parse_gains(args, plant)
    region = parse_region(args.region, plant, parse_samples(args.samples))
    cert = certify(plant, gains, region, level=args.level, convention=args.convention)
    text = cert.to_json()
    if out:
        cert.to_json(out)
    print(text if args.json else cert.summary(), file=sys.stdout)
    return 1 if args.strict and not cert.feasible else 0
