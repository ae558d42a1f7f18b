"""``mimopi simulate``: run the closed loop with actuator limits and a disturbance.

With no options it runs the paper's UAV case: K*, e(0) = (-pi/3, -pi/6), the
paper's sinusoidal disturbance, 40 s, with the plant's magnitude and rate limits
and back-calculation anti-windup. ``--preset paper`` gives the set-up behind the
paper's figures (magnitude saturation only, no anti-windup, RK45 rtol 1e-3).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from ..exceptions import InputError
from ._common import (
    _renamed,
    add_plant_args,
    check_figure_path,
    check_output_path,
    load_plant,
    number,
    parse_gains,
    parse_vector,
    read_certificate,
    save_plot,
)

DISTURBANCE_HELP = (
    "plant (the plant's own; the paper's sinusoids for uav) | none | sin:A:W[:PHASE] | step:A:T0[:RISE] | "
    "pulse:A:START:WIDTH | noise:STD:BANDWIDTH[:SEED]; A, W, PHASE may be comma lists (one per channel) [plant]"
)


def parse_disturbance(text, name="--disturbance"):
    """A disturbance from its command-line spec (see ``DISTURBANCE_HELP``)."""
    from ..disturbances import BandLimitedNoise, Pulse, Sinusoid, Step

    text = str(text).strip()
    if text in ("plant", ""):
        return "plant"
    if text == "none":
        return None
    kind, _, rest = text.partition(":")
    fields = rest.split(":") if rest else []
    shapes = {"sin": (2, 3), "step": (2, 3), "pulse": (3, 3), "noise": (2, 3)}
    if kind not in shapes:
        raise InputError(f"{name}: unknown disturbance {kind!r}; use plant, none, sin, step, pulse or noise")
    lo, hi = shapes[kind]
    if not lo <= len(fields) <= hi:
        raise InputError(
            f"{name}: {kind!r} takes {lo}{'' if lo == hi else f' to {hi}'} ':'-separated values, got {len(fields)} in {text!r}"
        )

    def vec(i):
        return parse_vector(fields[i], name)

    def num(i):
        v = parse_vector(fields[i], name)
        if v.size != 1:
            raise InputError(f"{name}: expected one number in field {i + 1} of {text!r}, got {fields[i]!r}")
        return float(v[0])

    try:
        if kind == "sin":
            return Sinusoid(vec(0), vec(1), phase=vec(2) if len(fields) > 2 else 0.0)
        if kind == "step":
            return Step(vec(0), time=num(1), rise_time=num(2) if len(fields) > 2 else 0.0)
        if kind == "pulse":
            return Pulse(vec(0), start=num(1), width=num(2))
        seed = num(2) if len(fields) > 2 else 0.0
        if seed != int(seed):
            raise InputError(f"{name}: the noise seed must be an integer, got {fields[2]!r}")
        return BandLimitedNoise(vec(0), bandwidth=num(1), seed=int(seed))
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        raise InputError(msg if msg.startswith(name) else f"{name}: {msg}") from None


def register(sub):
    p = sub.add_parser("simulate", help="simulate the loop with actuator limits and a disturbance", description=__doc__)
    add_plant_args(p)
    p.add_argument("--e0", help='initial error "a,b,..." [plant default; uav: -pi/3,-pi/6]')
    p.add_argument("--t-end", type=number, default=None, help="horizon in s [40, or the preset's]")
    p.add_argument("--preset", choices=["paper"], help="paper: the set-up behind the paper's figures")
    p.add_argument(
        "--limits",
        choices=["plant", "magnitude", "none"],
        default=None,
        help="actuator limits applied [plant; preset paper: magnitude]",
    )
    p.add_argument("--no-limits", action="store_true", help="same as --limits none")
    p.add_argument(
        "--anti-windup",
        choices=["back-calculation", "none"],
        default=None,
        help="anti-windup scheme [back-calculation; preset paper: none]",
    )
    p.add_argument(
        "--tracking-time", type=number, default=None, help="back-calculation tracking time T_t in s [||K_P||/||K_I||]"
    )
    p.add_argument(
        "--u-int0",
        default=None,
        help='initial integrator output: zero | trim | "a,b,..." [trim when the plant has one, else zero; preset paper: zero]',
    )
    p.add_argument(
        "--u0", default=None, help='initial actuator output of rate-limited channels "a,b,..." [the command]'
    )
    p.add_argument("--disturbance", default="plant", help=DISTURBANCE_HELP)
    p.add_argument("--method", default=None, help="RK45 | RK23 | DOP853 | Radau | BDF | LSODA | RK4 [RK45]")
    p.add_argument("--rtol", type=number, default=None, help="relative tolerance [1e-6; preset paper: 1e-3]")
    p.add_argument("--atol", type=number, default=None, help="absolute tolerance [1e-9; preset paper: 1e-6]")
    p.add_argument("--dt", type=number, default=0.01, help="output spacing in s [0.01]")
    p.add_argument("--step", type=number, default=None, help="RK4 step in s [--dt]")
    p.add_argument(
        "--certificate",
        metavar="FILE",
        help="check this certificate's dissipation inequality along the run (JSON from mimopi certify)",
    )
    p.add_argument("--label", help="name of the run in plots")
    p.add_argument("--json", action="store_true", help="print metadata, metrics (and the check) as JSON")
    p.add_argument(
        "--out", metavar="FILE", help="write the trajectory: CSV, or JSON with all arrays if FILE ends in .json"
    )
    p.add_argument("--plot", metavar="PNG", help="write a figure of the run")
    p.add_argument(
        "--plot-kind",
        choices=["overview", "time", "phase"],
        default="overview",
        help="overview (e, u, du/dt with limits) | time (|e|, |de/dt|) | phase (e over L_K(e)) [overview]",
    )
    p.add_argument("--strict", action="store_true", help="exit 1 when the run diverges or the dissipation check fails")
    p.set_defaults(func=run)


def _run_options(args, plant):
    kw = {}
    if args.preset:
        kw["preset"] = args.preset
    if args.no_limits:
        if args.limits not in (None, "none"):
            raise InputError(f"--no-limits: contradicts --limits {args.limits}")
        kw["limits"] = None
    elif args.limits is not None:
        kw["limits"] = None if args.limits == "none" else args.limits
    if args.anti_windup is not None:
        kw["anti_windup"] = None if args.anti_windup == "none" else args.anti_windup
    if args.t_end is not None:
        kw["t_end"] = args.t_end
    elif not args.preset:
        kw["t_end"] = 40.0
    # method, tolerances and steps are checked by simulate(); run() renames its errors to the options
    for opt in ("method", "rtol", "atol", "tracking_time", "step"):
        if getattr(args, opt) is not None:
            kw[opt] = getattr(args, opt)
    kw["dt"] = args.dt
    if args.e0 is not None:
        kw["e0"] = parse_vector(args.e0, "--e0", plant.n)
    if args.u_int0 is not None:
        if args.u_int0 in ("zero", "0"):
            kw["u_int0"] = None
        elif args.u_int0 == "trim":
            kw["u_int0"] = "trim"
        else:
            kw["u_int0"] = parse_vector(args.u_int0, "--u-int0", plant.m)
    if args.u0 is not None:
        kw["u0"] = parse_vector(args.u0, "--u0", plant.m)
    kw["disturbance"] = parse_disturbance(args.disturbance)
    if args.label:
        kw["label"] = args.label
    return kw


def run(args):
    from .._simulation import check_dissipation, simulate

    out = check_output_path(args.out, "--out")
    png = check_figure_path(args.plot, "--plot")
    plant = load_plant(args.plant)
    cert = read_certificate(args.certificate, plant=plant) if args.certificate else None
    gains_given = args.kp is not None or args.ki is not None or getattr(args, "gains", None) is not None
    if cert is not None and cert.K is not None and not gains_given:
        gains = cert.K.check_fits(plant, "--certificate")
    else:
        gains = parse_gains(args, plant)
    kw = _run_options(args, plant)
    if kw.get("e0") is None and getattr(plant, "default_initial_error", None) is None:
        raise InputError(f"--e0: plant '{plant.name}' has no default initial error; give --e0")
    mapping = {
        "e0": "--e0",
        "t_end": "--t-end",
        "u_int0": "--u-int0",
        "u0": "--u0",
        "disturbance": "--disturbance",
        "rtol": "--rtol",
        "atol": "--atol",
        "dt": "--dt",
        "step": "--step",
        "tracking_time": "--tracking-time",
        "method": "--method",
        "limits": "--limits",
    }
    mapping.update({k: f"--disturbance: {k}" for k in ("amplitude", "frequency", "phase", "offset", "std")})
    try:
        traj = simulate(plant, gains, progress=sys.stderr.isatty(), **kw)
    except (ValueError, TypeError) as exc:
        raise InputError(_renamed(exc, mapping)) from None
    check = check_dissipation(traj, cert) if cert is not None else None
    if out:
        if out.lower().endswith(".json"):
            traj.to_json(out)
        else:
            traj.to_csv(out)
    if png:
        from .._plots._base import save

        if args.plot_kind == "overview":
            save(traj.plot("overview")[0, 0].figure, png)
        elif args.plot_kind == "time":
            save(traj.plot("time")[0].figure, png)
        else:
            if plant.n < 2:
                raise InputError("--plot-kind: a phase portrait needs at least two error components")
            regions = [cert.region] if cert is not None and cert.region is not None else []
            save_plot(png, lambda ax: traj.plot("phase", ax=ax, regions=regions), (8, 5.6))
    meta = traj.metadata
    if args.json:
        payload = traj.to_dict(arrays=False)  # metadata, final_error, limit_active, metrics
        payload.update({"check": None if check is None else check.to_dict(), "out": out, "plot": png})
        print(json.dumps(payload, indent=2))
    else:
        rows = [
            ("plant", plant.name),
            ("gains", f"KP={np.round(gains.KP, 6).tolist()}, KI={np.round(gains.KI, 6).tolist()}"),
            (
                "set-up",
                f"preset {meta['preset'] or 'default'}, limits {meta['limits_setting']}, "
                f"anti-windup {meta['anti_windup'] or 'none'}, {meta['method']}"
                + (f" rtol {meta['rtol']:g}" if meta.get("rtol") else "")
                + (f" step {meta['step']:g}" if meta.get("step") else ""),
            ),
            ("e(0)", str(np.round(traj.e[0], 6).tolist())),
            ("horizon", f"{traj.t_end:g} s ({meta['status']})"),
            ("rate-limiter switches", str(len(meta["rate_limiter_switches"]))),
        ]
        w = max(len(k) for k, _ in rows)
        print("\n".join(f"{k.ljust(w)}  {v}" for k, v in rows))
        print(traj.metrics().summary(list(plant.state_names)))
        if check is not None:
            print(check.summary())
        for label, path in (("trajectory", out), ("figure", png)):
            if path:
                print(f"{label} written to {path}")
    failed = meta["status"] != "completed" or (check is not None and check.applies and not check.holds)
    return 1 if args.strict and failed else 0
