"""``mimopi field``: the pointwise index L_K(e) on a grid, as CSV and a heatmap."""

from __future__ import annotations

import json

import numpy as np

from .._indices import CONVENTIONS, dissipativity_width, pointwise_index
from .._region import MAX_GRID_POINTS
from .._validation import check_choice
from ..exceptions import InputError
from ._common import (
    add_plant_args,
    check_figure_path,
    check_output_path,
    integer,
    load_plant,
    number,
    parse_gains,
    save_plot,
)


def parse_axes(text, plant):
    """``"lo:hi:num,..."`` per axis; a single number fixes that coordinate."""
    specs = []
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != plant.n:
        raise InputError(f"--axes: expected {plant.n} entries (one per state), got {len(parts)} in {text!r}")
    for part in parts:
        bits = part.split(":")
        try:
            if len(bits) == 1:
                spec = (number(bits[0].strip()),)
                ok = np.isfinite(spec[0])
            elif len(bits) == 3:
                spec = (number(bits[0].strip()), number(bits[1].strip()), integer(bits[2].strip()))
                ok = np.isfinite(spec[0]) and np.isfinite(spec[1]) and spec[0] < spec[1] and spec[2] >= 2
            else:
                ok = False
        except ValueError:
            ok = False
        if not ok:
            raise InputError(
                f"--axes: malformed entry {part!r}: expected lo:hi:num (lo < hi, num >= 2) or a finite number"
            )
        specs.append(spec)
    total = float(np.prod([float(s[2]) if len(s) == 3 else 1.0 for s in specs]))
    if total > MAX_GRID_POINTS:
        raise InputError(f"--axes: the grid would have {total:.3g} points (more than {MAX_GRID_POINTS:,})")
    return [np.linspace(*s) if len(s) == 3 else np.array([s[0]]) for s in specs]


def default_axes(plant):
    axes = getattr(plant, "heatmap_axes", None)
    if axes is not None:
        return list(axes)
    if plant.default_region is None:
        raise InputError(f"--axes: plant '{plant.name}' has no default region; give --axes")
    box = plant.default_region
    return [np.linspace(a, b, 41) if i < 2 else np.array([0.0]) for i, (a, b) in enumerate(zip(box.lo, box.hi))]


def register(sub):
    p = sub.add_parser("field", help="pointwise index L_K(e) on a grid (CSV, heatmap)", description=__doc__)
    add_plant_args(p)
    p.add_argument("--axes", help='grid "lo:hi:num,..." per state; a number fixes a coordinate [plant default]')
    p.add_argument("--convention", default="theorem", help="theorem | paper-code [theorem]")
    p.add_argument(
        "--width-axis", type=integer, default=None, help="axis along which W_K is measured [last varying axis]"
    )
    p.add_argument("--out", metavar="CSV", help="write the field as CSV")
    p.add_argument("--plot", metavar="PNG", help="write the heatmap with its zero line")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def run(args):
    check_choice(args.convention, "--convention", CONVENTIONS)
    out = check_output_path(args.out, "--out")
    png = check_figure_path(args.plot, "--plot")
    plant = load_plant(args.plant)
    gains = parse_gains(args, plant)
    axes = parse_axes(args.axes, plant) if args.axes else default_axes(plant)
    varying = [i for i, a in enumerate(axes) if a.size > 1]
    if png and not varying:
        raise InputError("--axes: --plot draws the field over a grid, but every coordinate is fixed; give lo:hi:num")
    waxis = args.width_axis if args.width_axis is not None else (varying[-1] if varying else 0)
    if not 0 <= waxis < plant.n:
        raise InputError(f"--width-axis: must be in 0..{plant.n - 1}, got {waxis}")
    field = pointwise_index(plant, gains, axes, convention=args.convention)
    width = dissipativity_width(field, waxis)
    if out:
        field.to_csv(out)
    if png:
        save_plot(png, field.plot, (7.5, 4.8))
    summary = {
        "plant": plant.name,
        "convention": args.convention,
        "grid": [int(a.size) for a in axes],
        "M": field.M,
        "M_method": field.M_method,
        "alpha0": field.alpha0,
        "L_min": float(np.nanmin(field.values)),
        "L_max": float(np.nanmax(field.values)),
        "fraction_negative": float(np.mean(field.values < 0)),
        "width_axis": plant.state_names[waxis],
        "W_K": width,
        "csv": out,
        "plot": png,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        w = max(len(k) for k in summary)
        for k, v in summary.items():
            if v is not None:
                print(f"{k.ljust(w)}  {v:.6g}" if isinstance(v, float) else f"{k.ljust(w)}  {v}")
    return 0
