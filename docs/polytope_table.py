"""Regenerate the benchmark tables of docs/levels.md (parameterised polytopes): python docs/polytope_table.py

The quadruple-tank process (Johansson 2000) under its published decentralised PI and the two-link arm
under its LQR-designed PI, on boxes ``scale x`` the plant's default box: every level's gamma (default
polytope), the lmi level with the per-entry box polytope, and two lower bounds that no quadratic
storage can beat -- the H-infinity norm of the loop linearised at the origin and the best quadratic
storage over A_K(e, u) at the box's corners, 200 random points and the origin (an LMI over real
matrices of the plant). Then the largest certified scale (bisection) for both polytopes.
Writes docs/polytope_results.json; prints the markdown tables. Progress on stderr.
"""

import argparse
import itertools
import json
import os
import sys
import time

import numpy as np

import mimopi as mp
from mimopi._closedloop import closed_loop_at_origin, compose, disturbance_matrix
from mimopi._sdp import min_gain_storage

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
from _hinf import hinf_lower_bound  # noqa: E402

CASES = {
    "quadruple-tank": dict(
        scales=(0.25, 1.0, 2.0, 3.0, 3.5),
        box_scales=(0.25, 1.0, 2.0, 3.0),
        partition_scales={},
        refined_scales=(),
        bisect=(2.0, 3.52),
        box_bisect=(1.0, 3.0),
    ),
    "two-link-arm": dict(
        scales=(0.1, 0.2, 0.3, 0.5, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0),
        box_scales=(0.1, 0.2, 0.3),
        partition_scales={2: (1.5, 2.0, 2.5, 3.0), 3: (2.0, 2.5, 3.0)},
        refined_scales=(1.0, 1.5, 2.0, 2.5, 3.0),
        bisect=(3.0, 4.0),
        box_bisect=(0.2, 0.5),
    ),
}
PARTITIONS = (2, 3)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def box_of(plant, scale):
    hw = np.asarray(plant.default_region.hi, float) * scale
    return mp.Box(-hw, hw, samples=5)


def sample_points(plant, region, n_random=200, seed=0):
    """The box's corners, ``n_random`` uniform points and the origin (N, n)."""
    lo, hi = np.asarray(region.lo, float), np.asarray(region.hi, float)
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    rand = lo + (hi - lo) * np.random.default_rng(seed).random((n_random, plant.n))
    return np.concatenate([corners, rand, np.zeros((1, plant.n))])


def sampled_lmi(plant, K, region, n_random=200, seed=0):
    e = sample_points(plant, region, n_random, seed)
    Je, Ju = plant.jacobians(e, np.tile(plant.u_ref, (e.shape[0], 1)))
    res = min_gain_storage(compose(Je, Ju, plant.integral_outputs, K), disturbance_matrix(plant), 0.0)
    return res.gamma if res.ok else None


def run(plant, K, region, level, polytope=None, partition=1):
    t = time.perf_counter()
    lv = {"paper": mp.PaperLevel, "lyapunov": mp.LyapunovLevel, "lmi": mp.LMILevel}[level]
    if level == "paper":
        c = mp.certify(plant, K, region, level="paper")
    elif partition == "refined":
        c = mp.RefinedPartition(lv(polytope=polytope), progress=False).certify(plant, K, region)
    else:
        c = lv(polytope=polytope, partition=partition).certify(plant, K, region)
    poly = c.details.get("polytope", {}) if isinstance(c.details, dict) else {}
    return {
        "level": level,
        "polytope": "default" if polytope is None else type(polytope).__name__,
        "partition": c.details["refinement"]["partition"] if partition == "refined" else partition,
        "refined": partition == "refined",
        "coordinates": (poly.get("parameters") or {}).get("coordinates"),
        "feasible": bool(c.feasible),
        "gamma": c.gamma,
        "n_vertices": poly.get("n_vertices"),
        "parameters": (poly.get("parameters") or {}).get("source"),
        "r": (poly.get("parameters") or {}).get("r"),
        "seconds": time.perf_counter() - t,
        "reason": c.reason,
    }


def largest(plant, K, polytope, lo, hi, steps=4):
    """Bisection on the scale: ``lo`` certifies (checked), the result is the largest certified scale found."""
    if not run(plant, K, box_of(plant, lo), "lmi", polytope)["feasible"]:
        return None
    if run(plant, K, box_of(plant, hi), "lmi", polytope)["feasible"]:
        return hi
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        ok = run(plant, K, box_of(plant, mid), "lmi", polytope)["feasible"]
        log(f"    bisection {type(polytope).__name__ if polytope else 'default'}: {mid:.4g} {'ok' if ok else 'fails'}")
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    args = ap.parse_args()
    out = {}
    for name, spec in CASES.items():
        if args.only and name != args.only:
            continue
        plant = mp.examples.BUILTIN_PLANTS[name]()
        K = plant.reference_gains.K
        hinf = hinf_lower_bound(closed_loop_at_origin(plant, K), disturbance_matrix(plant))
        rows = []
        for s in spec["scales"]:
            region = box_of(plant, s)
            row = {"scale": s, "half_widths": np.asarray(region.hi).tolist(), "hinf": hinf}
            row["sampled_lmi"] = sampled_lmi(plant, K, region)
            row["runs"] = [run(plant, K, region, lv) for lv in ("paper", "lyapunov", "lmi")]
            if s in spec["box_scales"]:
                row["runs"].append(run(plant, K, region, "lmi", mp.BoxPolytope()))
            for p, scales in spec["partition_scales"].items():
                if s in scales:
                    row["runs"].append(run(plant, K, region, "lmi", partition=p))
            if s in spec["refined_scales"]:
                row["runs"].append(run(plant, K, region, "lmi", partition="refined"))
            log(f"{name} scale {s}: " + ", ".join(f"{r['level']}/{r['polytope']} {r['gamma']}" for r in row["runs"]))
            rows.append(row)
        big = {
            "ParameterPolytope": largest(plant, K, mp.ParameterPolytope(), *spec["bisect"]),
            "BoxPolytope": largest(plant, K, mp.BoxPolytope(), *spec["box_bisect"], steps=3),
        }
        log(f"{name} largest certified scale: {big}")
        out[name] = {"hinf": hinf, "rows": rows, "largest_scale": big}
    path = os.path.join(HERE, "polytope_results.json")
    old = json.load(open(path)) if os.path.exists(path) and args.only else {}
    with open(path + ".tmp", "w") as fh:
        json.dump({**old, **out}, fh, indent=1, default=float)
    os.replace(path + ".tmp", path)
    print(markdown({**old, **out}))


def _key(r):
    return (r["level"], r["polytope"], "refined" if r.get("refined") else r.get("partition", 1))


def fmt(r, lower=None):
    if r is None:
        return "(not run)"
    if not r["feasible"]:
        return "not certified"
    gap = f", {r['gamma'] / lower - 1:+.1%}" if lower else ""
    cells = f", {tuple(r['partition'])}" if r.get("refined") else ""
    return f"**{r['gamma']:.4g}** ({r['n_vertices']} v, {r['seconds']:.2g} s{gap}{cells})"


def markdown(results):
    lines = []
    for name, res in results.items():
        lines.append(f"\n{name}: H-infinity norm of the linearised loop {res['hinf']:.4g}\n")
        parts = [p for p in PARTITIONS if any(_key(r)[2] == p for row in res["rows"] for r in row["runs"])]
        refined = any(r.get("refined") for row in res["rows"] for r in row["runs"])
        parts += ["refined"] if refined else []
        lines.append(
            "| scale | sampled-LMI lower bound | paper | lyapunov | lmi (default polytope) | lmi (per-entry box) |"
            + "".join(f" lmi, partition={p} |" if p != "refined" else " lmi, RefinedPartition |" for p in parts)
        )
        lines.append("|---|---|---|---|---|---|" + "---|" * len(parts))
        for row in res["rows"]:
            runs = {_key(r): r for r in row["runs"]}
            lb = row["sampled_lmi"]
            lines.append(
                f"| {row['scale']:g} | {lb:.4g} | {fmt(runs[('paper', 'default', 1)])} | "
                f"{fmt(runs[('lyapunov', 'default', 1)])} | {fmt(runs[('lmi', 'default', 1)], lb)} | "
                f"{fmt(runs.get(('lmi', 'BoxPolytope', 1)), lb)} |"
                + "".join(f" {fmt(runs.get(('lmi', 'default', p)), lb)} |" for p in parts)
            )
        big = res["largest_scale"]
        lines.append(
            f"\nlargest certified scale: parameterised {big['ParameterPolytope']}, per-entry box {big['BoxPolytope']}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
