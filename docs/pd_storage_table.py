"""Regenerate the parameter-dependent storage table of docs/levels.md: python docs/pd_storage_table.py

Level lmi-pd (P(theta) = P_0 + sum theta_k P_k) against level lmi on the same parameterised polytope, on the
quadruple-tank process and the two-link arm (boxes ``scale x`` the default box), with the two lower bounds of
docs/polytope_table.py: the H-infinity norm of the loop linearised at the origin (a lower bound for any
storage) and the sampled-LMI bound (the best quadratic storage over real A_K(e, u): a lower bound for
quadratic storages only, not for P(theta)) -- and, for any storage over the same parameter embedding
(which contains every frozen A_K(e, u)), the largest H-infinity norm of A_K frozen at the box's corners,
40 random points and the origin. Writes docs/pd_storage_results.json; prints the markdown table.
Progress on stderr.
"""

import json
import os
import sys
import time

import numpy as np

import mimopi as mp
from mimopi._closedloop import closed_loop_at_origin, compose, disturbance_matrix

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from polytope_table import box_of, hinf_lower_bound, log, sample_points, sampled_lmi  # noqa: E402

CASES = {"quadruple-tank": (0.25, 1.0, 3.0, 3.5), "two-link-arm": (0.1, 0.2, 0.3, 0.38)}


def frozen_hinf(plant, K, region, n_random=40, seed=0):
    """The largest H-infinity norm of A_K(e, u_ref) frozen at the corners, random points and the origin."""
    e = sample_points(plant, region, n_random, seed)
    Je, Ju = plant.jacobians(e, np.tile(plant.u_ref, (e.shape[0], 1)))
    A = compose(Je, Ju, plant.integral_outputs, K)
    G = disturbance_matrix(plant)
    return max(hinf_lower_bound(a, G, n_grid=600) for a in A)


def run(level, plant, K, region):
    t = time.perf_counter()
    c = level.certify(plant, K, region)
    return {
        "feasible": bool(c.feasible),
        "gamma": c.gamma,
        "seconds": time.perf_counter() - t,
        "reason": c.reason,
        "rho": None if c.validity is None else float(c.validity.rho),
    }


def main():
    out = {}
    for name, scales in CASES.items():
        plant = mp.examples.BUILTIN_PLANTS[name]()
        K = plant.reference_gains.K
        hinf = hinf_lower_bound(closed_loop_at_origin(plant, K), disturbance_matrix(plant))
        rows = []
        for s in scales:
            region = box_of(plant, s)
            row = {"scale": s, "hinf": hinf, "sampled_lmi": sampled_lmi(plant, K, region)}
            row["frozen_hinf"] = frozen_hinf(plant, K, region)
            row["lmi"] = run(mp.LMILevel(polytope=mp.ParameterPolytope()), plant, K, region)
            row["lmi_pd"] = run(mp.LMIPDLevel(), plant, K, region)
            row["lmi_pd_slow"] = run(mp.LMIPDLevel(rate_fraction=0.1), plant, K, region)
            log(
                f"{name} scale {s}: lmi {row['lmi']['gamma']} lmi-pd {row['lmi_pd']['gamma']} "
                f"({row['lmi_pd']['seconds']:.1f} s) slow {row['lmi_pd_slow']['gamma']} sampled {row['sampled_lmi']}"
            )
            rows.append(row)
        out[name] = {"hinf": hinf, "rows": rows}
    path = os.path.join(HERE, "pd_storage_results.json")
    with open(path + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1, default=float)
    os.replace(path + ".tmp", path)
    print(markdown(out))


def fmt(r):
    return "not certified" if not r["feasible"] else f"**{r['gamma']:.4g}** (rho {r['rho']:.3g}, {r['seconds']:.2g} s)"


def markdown(results):
    lines = []
    for name, res in results.items():
        lines += [
            f"\n{name} (H-infinity norm of the linearisation {res['hinf']:.4g}):\n",
            "| scale | frozen H-inf (any storage on the embedding) | sampled-LMI bound (quadratic only) | lmi (parameters) "
            "| lmi-pd | lmi-pd, rate_fraction=0.1 |",
            "|---|---|---|---|---|---|",
        ]
        for row in res["rows"]:
            lb = row["sampled_lmi"]
            lines.append(
                f"| {row['scale']:g} | {row['frozen_hinf']:.4g} | {'-' if lb is None else f'{lb:.4g}'} | {fmt(row['lmi'])} "
                f"| {fmt(row['lmi_pd'])} "
                f"| {fmt(row['lmi_pd_slow'])} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
