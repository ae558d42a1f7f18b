"""Falsify the UAV's plant-scope certificates on the plant itself: python docs/plant_scope_falsify.py [--budget N]

Every plant-scope certificate of K* (eq. (K2)) on Omega1..Omega4 at the three levels (where the level
certifies: phi +-15 deg, n_z in [0.8, 1.2] with |d_i| <= 0.02 for lyapunov and lmi, phi +-5 deg,
n_z in [0.9, 1.03] with |d_i| <= 0.01 for all three on Omega4, where the paper level certifies) is
searched with ``budget`` simulations of the plant with its actuator limits, w(t) inside the w_box (constant
offsets included) and initial states in the validity region. A run breaks a certificate when its
dissipation ratio or its box ratio (how far toward a face of the input or state box, or a rate limit,
it goes) exceeds 1. The teeth: the same search against the certificate with gamma halved, with its
input and state boxes halved, and with its w_box doubled (none of them a guarantee).
``--budget 1000`` gives 11 000 runs of the certificates themselves. Writes docs/plant_scope_falsify.json after
every certificate (``--resume`` continues a stopped run with the same settings); progress on stderr.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

import mimopi
from mimopi._certify import with_box_scale, with_w_box
from mimopi.examples import K_STAR, REGIONS, uav_guidance

HERE = os.path.dirname(os.path.abspath(__file__))
TEETH = ("gamma halved", "boxes halved", "w_box doubled")
DEG = np.pi / 180
U15 = ([-15 * DEG, 0.8], [15 * DEG, 1.2])
U5 = ([-5 * DEG, 0.9], [5 * DEG, 1.03])


def cases():
    """The plant-scope certificates, ordered so that a run stopped early has covered every region and level."""
    wide = ("phi +-15 deg, n_z in [0.8, 1.2]", U15, 0.02)
    narrow = ("phi +-5 deg, n_z in [0.9, 1.03]", U5, 0.01)
    order = [("Omega4", "paper", narrow)]
    order += [(f"Omega{i}", ("lmi", "lyapunov")[i % 2 == 0], wide) for i in (1, 2, 3, 4)]
    order += [(f"Omega{i}", ("lyapunov", "lmi")[i % 2 == 0], wide) for i in (1, 2, 3, 4)]
    order += [("Omega4", "lyapunov", narrow), ("Omega4", "lmi", narrow)]
    return [(reg, level, name, ub, a) for reg, level, (name, ub, a) in order]


def search(uav, cert, budget, seed):
    t0 = time.perf_counter()
    res = mimopi.falsify(uav, K_STAR, cert, budget=budget, seed=seed)
    return {
        "violated": res.violated,
        "worst_ratio": res.worst_ratio,
        "breach": res.breach,
        "screen_worst_ratio": res.screen_worst_ratio,
        "worst_parts": res.worst_parts,
        "n_evaluated": res.n_evaluated,
        "n_valid": res.n_valid,
        "n_excluded": res.n_excluded,
        "family": None if res.worst is None else res.worst.family,
        "seconds": time.perf_counter() - t0,
    }


def _key(row):
    return (row["region"], row["level"], row["u_box"], row["amplitude"])


def _save(path, args, rows):
    """The results so far (written after every certificate, so a stopped run keeps what it has done)."""
    done = [r for r in rows if r["certified"]]
    summary = {
        "runs": sum(r["certificate"]["n_evaluated"] for r in done),
        "certificates": len(done),
        "broken": sum(bool(r["certificate"]["violated"]) for r in done),
        "teeth_runs": sum(r[tag]["n_evaluated"] for r in done for tag in TEETH),
    }
    settings = {k: v for k, v in vars(args).items() if k != "resume"}
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump({"settings": settings, "summary": summary, "rows": rows}, fh, indent=1)
    os.replace(tmp, path)
    return summary


def _previous(path, args):
    """With --resume, the rows of an earlier run with the same settings."""
    if not (args.resume and os.path.exists(path)):
        return {}
    with open(path, encoding="utf-8") as fh:
        old = json.load(fh)
    same = all(old["settings"].get(k) == v for k, v in vars(args).items() if k != "resume")
    return {_key(r): r for r in old["rows"]} if same else {}


def falsify_row(uav, reg, level, ub_name, ub, a, args):
    region = REGIONS[reg].with_u_box(ub).with_w_box(([-a, -a], [a, a]))
    cert = mimopi.certify(uav, K_STAR, region, level=level)
    row = {"region": reg, "level": level, "u_box": ub_name, "amplitude": a, "certified": cert.feasible}
    if not cert.feasible:
        print(f"{reg} {level} {ub_name} a={a}: not certified ({cert.reason})", file=sys.stderr)
        return row
    row.update(gamma=cert.gamma, rho=cert.validity.rho)
    tests = [
        ("certificate", cert, args.budget),
        ("gamma halved", cert.with_gamma(cert.gamma / 2), args.teeth_budget),
        ("boxes halved", with_box_scale(cert, 0.5), args.teeth_budget),
        ("w_box doubled", with_w_box(cert, 2.0), args.teeth_budget),
    ]
    for tag, c, budget in tests:
        row[tag] = r = search(uav, c, budget, args.seed)
        print(
            f"{reg} {level} {ub_name} a={a} {tag}: worst {r['worst_ratio']} violated={r['violated']} "
            f"({r['n_valid']} valid, {r['n_excluded']} excluded, {r['seconds']:.0f} s)",
            file=sys.stderr,
        )
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=int, default=200, help="simulations per certificate [200]")
    ap.add_argument("--teeth-budget", type=int, default=60, help="simulations per teeth search [60]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", action="store_true", help="keep the rows of an earlier run with the same settings")
    args = ap.parse_args()
    path = os.path.join(HERE, "plant_scope_falsify.json")
    previous = _previous(path, args)
    uav = uav_guidance()
    rows = []
    for case in cases():
        key = (case[0], case[1], case[2], case[4])
        rows.append(previous[key] if key in previous else falsify_row(uav, *case, args))
        summary = _save(path, args, rows)
    print_table(rows, summary)


def _cell(r):
    """Worst dissipation ratio / worst box ratio over the verified runs (bold: above 1, a violation)."""
    parts = r.get("worst_parts")
    if not parts:
        return "-"
    return " / ".join(
        f"**{x:.3g}**" if x > 1.0 else f"{x:.3g}" for x in (parts["dissipation_ratio"], parts["box_ratio"])
    )


def print_table(rows, summary):
    print(
        f"{summary['runs']} simulated runs of {summary['certificates']} plant-scope certificates, "
        f"{summary['broken']} broken; {summary['teeth_runs']} runs against their weakened copies.\n"
    )
    print(
        "| input box U, w_box | region | level | gamma | rho | dissipation / box ratio (runs, excluded) "
        "| gamma halved | boxes halved | w_box doubled |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        head = f"| {r['u_box']}, \\|d\\| <= {r['amplitude']:g} | {r['region']} | {r['level']} |"
        if not r["certified"]:
            print(f"{head} not certified | | | | | |")
            continue
        c = r["certificate"]
        print(
            f"{head} {r['gamma']:.4g} | {r['rho']:.3g} | {_cell(c)} ({c['n_evaluated']}, {c['n_excluded']}) | "
            f"{_cell(r['gamma halved'])} | {_cell(r['boxes halved'])} | {_cell(r['w_box doubled'])} |"
        )


if __name__ == "__main__":
    main()
