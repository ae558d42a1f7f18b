"""Regenerate the plant-scope tables of docs/levels.md: python docs/plant_scope_table.py > /tmp/tables.md

The UAV at K* (eq. (K2)) on Omega1..Omega4, certified for the plant itself: an input box U over which
J_u is bounded and a disturbance amplitude bound |d_i| <= a (the w_box). For every level the closure of
the plant equation proves that u stays in a box inside U and Table 1's limits; the table gives gamma,
the level rho at which it closes (and the validity level it started from), the energy admitted from
rest and the implied boxes. Then, per input box, region and level, the largest amplitude a that
certifies, and the input boxes that certify the paper's own disturbance amplitude 0.1.
Writes docs/plant_scope_results.json; progress on stderr. ``--print`` prints the tables from that file
without recomputing them.
"""

import json
import os
import sys
import time

import numpy as np

import mimopi
from mimopi.examples import K_STAR, REGIONS, TABLE1_LIMITS, uav_guidance

HERE = os.path.dirname(os.path.abspath(__file__))
DEG = np.pi / 180
U_BOXES = {
    "phi +-15 deg, n_z in [0.8, 1.2]": ([-15 * DEG, 0.8], [15 * DEG, 1.2]),
    "phi +-5 deg, n_z in [0.9, 1.03]": ([-5 * DEG, 0.9], [5 * DEG, 1.03]),
}
# wider boxes tried for the paper's disturbance amplitude 0.1
WIDE_U_BOXES = {
    "phi +-20 deg, n_z in [0.7, 1.3]": ([-20 * DEG, 0.7], [20 * DEG, 1.3]),
    "phi +-25 deg, n_z in [0.6, 1.4]": ([-25 * DEG, 0.6], [25 * DEG, 1.4]),
    "phi +-30 deg, n_z in [0.5, 1.5]": ([-30 * DEG, 0.5], [30 * DEG, 1.5]),
}
AMPLITUDES = (0.005, 0.01, 0.02, 0.05)
LEVELS = ("paper", "lyapunov", "lmi")
REGION_NAMES = ("Omega1", "Omega2", "Omega3", "Omega4")


def w_box(a):
    return ([-a, -a], [a, a])


def box_text(box, digits=3):
    return ", ".join(f"[{lo:.{digits}f}, {hi:.{digits}f}]" for lo, hi in zip(*box))


def solved_inputs(uav, P, rho, a, n=4000, seed=0):
    """The inputs the plant equation f(e, u) + Gamma w = de/dt gives on the boundary of {s^T P s = rho} with w at
    the corners of the w_box (Newton from trim, e = C e read off s): what any sound closure must contain."""
    rng = np.random.default_rng(seed)
    Z = rng.standard_normal((n, 4))
    Z /= np.linalg.norm(Z, axis=1)[:, None]
    S = np.linalg.solve(np.linalg.cholesky(P).T, Z.T).T * np.sqrt(rho)
    w = rng.choice([-a, a], size=(n, 2))
    ed, e = S[:, :2], S[:, 2:]
    u = np.broadcast_to(uav.u_trim, (n, 2)).copy()
    for _ in range(30):
        r = ed - (uav.f(e, u) + w @ uav.Gamma.T)
        u += np.linalg.solve(uav.jac_u(e, u), r[..., None])[..., 0]
    return u


def sampled_rho_bound(uav, P, rho_v, a, u_lo, u_hi, steps=20):
    """The largest level (bisection, up to the validity level) at which the sampled solutions stay in U: an upper
    bound on any closure's level (the closure must contain them)."""
    lo, hi = 0.0, rho_v
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        u = solved_inputs(uav, P, mid, a)
        lo, hi = (mid, hi) if np.all((u >= u_lo) & (u <= u_hi)) else (lo, mid)
    return lo


def plant_row(uav, region, level):
    t0 = time.perf_counter()
    c = mimopi.certify(uav, K_STAR, region, level=level)
    row = {"seconds": time.perf_counter() - t0, "certified": bool(c.feasible), "reason": c.reason}
    if c.feasible:
        u_lo = np.maximum(region.u_box[0], TABLE1_LIMITS.u_min)
        u_hi = np.minimum(region.u_box[1], TABLE1_LIMITS.u_max)
        row["rho_sampled_bound"] = sampled_rho_bound(uav, c.P, c.closure.rho_validity, region.w_box[1][0], u_lo, u_hi)
        row.update(
            gamma=c.gamma,
            rho=c.validity.rho,
            rho_validity=c.closure.rho_validity,
            energy=c.validity.max_energy,
            input_box=[b.tolist() for b in c.input_box],
            state_box=[b.tolist() for b in c.state_box],
            rate_extent=c.validity.rate_extent.tolist(),
            iterations=c.closure.iterations,
        )
    return row


def largest_amplitude(uav, model_cert, region, steps=12):
    """The largest a (to 2^-steps of 0.2) for which the model certificate's level set closes with |d_i| <= a."""
    lo, hi = 0.0, 0.2
    if mimopi.close_inputs(uav, K_STAR, region.with_w_box(w_box(hi)), model_cert.P, model_cert.validity).closed:
        return hi
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        cl = mimopi.close_inputs(uav, K_STAR, region.with_w_box(w_box(mid)), model_cert.P, model_cert.validity)
        lo, hi = (mid, hi) if cl.closed else (lo, mid)
    return lo


def main():
    uav = uav_guidance()
    out = {"limits": {"u": [TABLE1_LIMITS.u_min.tolist(), TABLE1_LIMITS.u_max.tolist()]}, "rows": [], "largest": []}
    for ub_name, ub in U_BOXES.items():
        for reg in REGION_NAMES:
            for level in LEVELS:
                base = REGIONS[reg].with_u_box(ub)
                model = mimopi.certify(uav, K_STAR, base, level=level, scope="model")
                for a in AMPLITUDES:
                    row = {"u_box": ub_name, "region": reg, "level": level, "amplitude": a}
                    row.update(
                        plant_row(uav, base.with_w_box(w_box(a)), level)
                        if model.feasible
                        else {"certified": False, "reason": model.reason}
                    )
                    out["rows"].append(row)
                    print(f"{ub_name} {reg} {level} a={a}: {row.get('gamma')} rho={row.get('rho')}", file=sys.stderr)
                a_max = largest_amplitude(uav, model, base) if model.feasible else None
                out["largest"].append(
                    {"u_box": ub_name, "region": reg, "level": level, "model_gamma": model.gamma, "a_max": a_max}
                )
    out["paper_amplitude"] = []
    for ub_name, ub in WIDE_U_BOXES.items():
        for reg in REGION_NAMES:
            row = {"u_box": ub_name, "region": reg, "level": "lmi", "amplitude": 0.1}
            row.update(plant_row(uav, REGIONS[reg].with_u_box(ub).with_w_box(w_box(0.1)), "lmi"))
            out["paper_amplitude"].append(row)
            print(f"{ub_name} {reg} lmi a=0.1: {row.get('gamma')} rho={row.get('rho')}", file=sys.stderr)
    with open(os.path.join(HERE, "plant_scope_results.json"), "w", encoding="utf-8") as fh:
        json.dump(out, fh, indent=1)
    print_tables(out)


def _why(reason):
    return "w_box alone leaves U" if "w_box alone" in reason else reason.split(":")[0][:60]


def _level_cell(r):
    """rho (its ratio to the sampled upper bound) / the energy admitted from rest, or why not certified."""
    if not r["certified"]:
        return f"not certified ({_why(r['reason'])})"
    return f"{r['rho']:.3g} ({r['rho'] / r['rho_sampled_bound']:.2f}) / {r['energy']:.2g}"


def print_tables(out):
    lo, hi = out["limits"]["u"]
    print(
        f"Table 1's magnitude limits: phi in [{lo[0]:.3f}, {hi[0]:.3f}], n_z in [{lo[1]:g}, {hi[1]:g}]. "
        "Cells: rho (rho / sampled upper bound) / energy from rest.\n"
    )
    amps = sorted({r["amplitude"] for r in out["rows"]})
    print(
        "| input box U | region | level | gamma | validity level | "
        + " | ".join(f"\\|d\\| <= {a:g}" for a in amps)
        + f" | implied input box at \\|d\\| <= {amps[1]:g} (phi; n_z) |"
    )
    print("|---|---|---|---|---|" + "---|" * len(amps) + "---|")
    groups = {}
    for r in out["rows"]:
        groups.setdefault((r["u_box"], r["region"], r["level"]), {})[r["amplitude"]] = r
    for (ub, reg, level), cells in groups.items():
        head = f"| {ub} | {reg} | {level} |"
        certified = [r for r in cells.values() if r["certified"]]
        if not certified:
            print(f"{head} not certified ({_why(cells[amps[0]]['reason'])}) |" + " |" * (len(amps) + 2))
            continue
        c = certified[0]
        ref = cells[amps[1]]
        box = box_text(ref["input_box"]) if ref["certified"] else ""
        print(
            f"{head} **{c['gamma']:.4g}** | {c['rho_validity']:.3g} | "
            + " | ".join(_level_cell(cells[a]) for a in amps)
            + f" | {box} |"
        )
    print()
    print("| input box U | region | paper | lyapunov | lmi |")
    print("|---|---|---|---|---|")
    table = {}
    for r in out["largest"]:
        table.setdefault((r["u_box"], r["region"]), {})[r["level"]] = r
    for (ub, reg), cells in table.items():
        txt = []
        for level in LEVELS:
            r = cells[level]
            txt.append("not certified" if r["a_max"] is None else f"{r['a_max']:.4f} (gamma {r['model_gamma']:.4g})")
        print(f"| {ub} | {reg} | " + " | ".join(txt) + " |")
    print()
    print("| input box U | region | gamma | rho | rho / sampled bound | energy from rest | input box (phi; n_z) |")
    print("|---|---|---|---|---|---|---|")
    for r in out["paper_amplitude"]:
        if r["certified"]:
            print(
                f"| {r['u_box']} | {r['region']} | **{r['gamma']:.4g}** | {r['rho']:.3g} | "
                f"{r['rho'] / r['rho_sampled_bound']:.2f} | {r['energy']:.3g} | {box_text(r['input_box'])} |"
            )
        else:
            print(f"| {r['u_box']} | {r['region']} | not certified ({_why(r['reason'])}) | | | | |")


if __name__ == "__main__":
    if "--print" in sys.argv[1:]:
        with open(os.path.join(HERE, "plant_scope_results.json"), encoding="utf-8") as fh:
            print_tables(json.load(fh))
    else:
        main()
