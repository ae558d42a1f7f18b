"""Regenerate the tables and figures of docs/falsify.md: python docs/falsify_table.py [--budget N] > /tmp/tables.md

The UAV at K* on Omega1..Omega4: every level's certificate (J_u at u_ref, tested on the
model it is about), the lmi certificate over an input box (tested on the plant), each
also with gamma halved, and the J_u-at-u_ref certificates tested on the plant itself.
Writes docs/falsify_results.json and docs/falsify_*.png.
"""

import argparse
import json
import os
import sys
import time

import mimopi
from mimopi.examples import K_STAR, REGIONS, uav_guidance
from mimopi.plots import save

HERE = os.path.dirname(os.path.abspath(__file__))
U_BOX = ([-0.2618, 0.8], [0.2618, 1.2])  # phi +-15 deg, n_z in [0.8, 1.2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figures-only", action="store_true", help="only the Omega4 lmi searches behind the figures")
    args = ap.parse_args()
    uav = uav_guidance()
    cases = []
    for reg in ("Omega1", "Omega2", "Omega3", "Omega4"):
        for level in ("paper", "lyapunov", "lmi"):
            cases.append((reg, level, None, "auto"))
        cases.append((reg, "lmi", U_BOX, "auto"))
        for level in ("paper", "lyapunov", "lmi"):
            cases.append((reg, level, None, "plant"))
    if args.figures_only:
        cases = [c for c in cases if c[0] == "Omega4" and c[1] == "lmi" and c[2] is None]
    rows = []
    for reg, level, u_box, model in cases:
        region = REGIONS[reg] if u_box is None else REGIONS[reg].with_u_box(u_box)
        cert = mimopi.certify(uav, K_STAR, region, level=level)
        row = {
            "region": reg,
            "level": level,
            "u_box": u_box is not None,
            "model": model,
            "gamma": cert.gamma,
            "rho": None if cert.validity is None else cert.validity.rho,
        }
        tests = [("certified", cert)] + ([("half", cert.with_gamma(cert.gamma / 2))] if model == "auto" else [])
        for tag, c in tests:
            t0 = time.perf_counter()
            res = mimopi.falsify(uav, K_STAR, c, budget=args.budget, seed=args.seed, model=model)
            row[tag] = {
                "worst_ratio": res.worst_ratio,
                "violated": res.violated,
                "n_valid": res.n_valid,
                "n_excluded": res.n_excluded,
                "seconds": time.perf_counter() - t0,
                "family": None if res.worst is None else res.worst.family,
                "operating_point": None if res.worst is None else res.worst.params.get("operating_point"),
                "predictions": res.predictions,
                "t_end": res.settings["t_end"],
                "sim_model": res.model,
            }
            print(
                f"{reg} {level} u_box={u_box is not None} model={model} {tag}: {res.worst_ratio:.4g} "
                f"({res.n_valid} valid, {res.n_excluded} excluded, {row[tag]['seconds']:.1f} s)",
                file=sys.stderr,
            )
            if reg == "Omega4" and level == "lmi" and u_box is None:
                name = {
                    ("auto", "certified"): "falsify_omega4_lmi.png",
                    ("auto", "half"): "falsify_omega4_lmi_half.png",
                    ("plant", "certified"): "falsify_omega4_lmi_plant.png",
                }[(model, tag)]
                axes = res.plot()
                axes[0].figure.suptitle(
                    f"UAV at K* on Omega4, level lmi (gamma = {c.gamma:.4g}"
                    f"{', halved' if tag == 'half' else ''}), simulated on the "
                    f"{'frozen-J_u model' if res.model == 'frozen' else 'plant'}",
                    fontsize=11,
                )
                save(axes[0].figure, os.path.join(HERE, name), dpi=100)
        rows.append(row)
    if args.figures_only:
        return
    with open(os.path.join(HERE, "falsify_results.json"), "w", encoding="utf-8") as fh:
        json.dump({"budget": args.budget, "seed": args.seed, "rows": rows}, fh, indent=1)
    print_tables(rows, args.budget)


def fmt(x, nd=4):
    return "-" if x is None else f"{x:.{nd}g}"


def violation(x):
    """A ratio in bold only when it is a violation (above 1)."""
    return f"**{fmt(x)}**" if x is not None and x > 1 else fmt(x)


def print_tables(rows, budget):
    print(
        "| region | level | gamma | worst ratio (certified) | time | worst ratio (gamma/2) | time | "
        "(||T||_inf/gamma)^2 | linearised worst |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r["model"] != "auto":
            continue
        c, h = r["certified"], r["half"]
        lvl = r["level"] + (" (input box)" if r["u_box"] else "")
        print(
            f"| {r['region']} | {lvl} | {fmt(r['gamma'])} | {fmt(c['worst_ratio'])} | {c['seconds']:.0f} s | "
            f"{violation(h['worst_ratio'])} | {h['seconds']:.0f} s | {fmt(c['predictions']['hinf_ratio'])} | "
            f"{fmt(c['predictions']['linear_worst_ratio'])} |"
        )
    print()
    print("| region | level | gamma | worst ratio on the plant | at phi, n_z | time |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        if r["model"] != "plant":
            continue
        c = r["certified"]
        op = c["operating_point"]
        where = "-" if op is None else f"{op[0]:.3f}, {op[1]:.3f}"
        print(
            f"| {r['region']} | {r['level']} | {fmt(r['gamma'])} | {violation(c['worst_ratio'])} | {where} | "
            f"{c['seconds']:.0f} s |"
        )
    print(f"\nbudget {budget} simulations per search")


if __name__ == "__main__":
    main()
