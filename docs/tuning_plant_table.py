"""Regenerate the plant-scope front of docs/tuning.md: python docs/tuning_plant_table.py > /tmp/plant.md

The engineer's problem on the UAV (issue 15 part 3): gains certified for the plant with its actuators
(``certify(..., scope="plant")``) on Omega1 at the lmi level, with the input box of docs/levels.md
(phi +-15 deg, n_z in [0.8, 1.2], inside Table 1's magnitude limits) and a wind-like disturbance amplitude
|d_i| <= 0.02 rad/s (docs/levels.md's amplitude; the w_box). K*, the eps-perturbed gains of Table 3
(K* - eps [I, I]), the model-scope optima of docs/tuning.md and the gains tuned for the plant by DE (coupled
structure as K*, ||K||_2 <= 8, started from the model-scope paper-level optimum, so never worse than it) for
MaxDisturbanceBudget(gamma_max) at several gamma bounds and MinPlantGamma(budget) at K*'s budget, each
re-certified with plant_scope_front; the Pareto front gamma against the energy admitted from rest.
Writes docs/tuning_plant_results.json, docs/tuning_plant_front.png and the plant-scope rows of the report's
src/mimopi/_report/data/tuned_gains.json (the report re-certifies them); progress on stderr.
``--print`` prints the table from the JSON without recomputing.
"""

import json
import os
import sys
import time

import numpy as np

import mimopi
from mimopi._io import to_jsonable
from mimopi.examples import K_STAR, REGIONS, uav_guidance
from mimopi.examples.uav import PAPER_EPSILONS

HERE = os.path.dirname(os.path.abspath(__file__))
DEG = np.pi / 180
U_BOX = ([-15 * DEG, 0.8], [15 * DEG, 1.2])
AMPLITUDE = 0.02
LEVEL = "lmi"
GAIN_BOUND = 8.0
GAMMA_BOUNDS = (0.7, 1.0, 3.86)  # 3.86: K*'s plant-scope gamma at this level
REPORT_DATA = os.path.join(HERE, "..", "src", "mimopi", "_report", "data", "tuned_gains.json")
START = "search, coupled, ‖K‖₂ ≤ 8"  # the model-scope paper-level optimum (docs/tuning.md)
JSON = os.path.join(HERE, "tuning_plant_results.json")
PNG = os.path.join(HERE, "tuning_plant_front.png")


def log(*args):
    print(*args, file=sys.stderr, flush=True)


def region():
    return REGIONS["Omega1"].with_u_box(U_BOX).with_w_box(([-AMPLITUDE] * 2, [AMPLITUDE] * 2))


def report_gains():
    with open(REPORT_DATA, encoding="utf-8") as fh:
        return json.load(fh)


def model_gains():
    """The model-scope optima the report lists (label -> PIGains)."""
    rows = [r for r in report_gains()["gains"] if r["problem"].startswith("model scope")]
    return {r["label"]: mimopi.PIGains(r["KP"], r["KI"]) for r in rows}


def tuned(uav, omega, objective, start):
    method = mimopi.DESearch(maxiter=3, popsize=2, local=mimopi.NelderMead(maxfev=40), start=start,
                             gain_bound=GAIN_BOUND)  # fmt: skip
    t0 = time.perf_counter()
    r = mimopi.tune(uav, omega, method, level=LEVEL, objective=objective, structure="coupled", seed=0,
                    progress=False, max_seconds=240)  # fmt: skip
    log(f"  {objective!r}: {r.objective_value:.4g} gamma {r.gamma} ({time.perf_counter() - t0:.0f} s, "
        f"{r.n_evaluations} candidates, {r.elapsed / max(r.n_evaluations, 1):.2f} s each)")  # fmt: skip
    return r


def compute():
    uav, omega = uav_guidance(), region()
    k_star = mimopi.certify(uav, K_STAR, omega, level=LEVEL, scope="plant")
    gains = {"K*": K_STAR}
    gains.update({f"eps={e:g}": K_STAR.perturbed(e) for e in PAPER_EPSILONS if e != 0.0})
    gains.update(model_gains())
    start = gains[START]
    runs = {}
    for g in GAMMA_BOUNDS:
        runs[f"plant: max budget, γ ≤ {g:g}"] = tuned(uav, omega, mimopi.MaxDisturbanceBudget(g), start)
    budget = k_star.validity.max_energy
    runs[f"plant: min γ, budget ≥ {budget:.3g} (K*'s)"] = tuned(uav, omega, mimopi.MinPlantGamma(budget), start)
    gains.update({name: r.K for name, r in runs.items()})
    write_report_rows(runs)
    t0 = time.perf_counter()
    front = mimopi.plant_scope_front(uav, omega, gains, level=LEVEL)
    log(f"front of {len(gains)} gains re-certified in {time.perf_counter() - t0:.1f} s")
    out = {
        "region": omega.to_dict(),
        "level": LEVEL,
        "gain_bound": GAIN_BOUND,
        "rows": front.rows(),
        "runs": {
            name: {
                "objective_value": r.objective_value,
                "seconds": r.elapsed,
                "n_evaluations": r.n_evaluations,
                "rate_check": r.rate_check,
                "notes": list(r.notes),
                "input_box": [b.tolist() for b in r.certificate.input_box] if r.certificate.feasible else None,
            }  # fmt: skip
            for name, r in runs.items()
        },
    }
    with open(JSON, "w") as fh:
        json.dump(to_jsonable(out), fh, indent=1)
    return out


def write_report_rows(runs):
    """The plant-scope tuned gains of the tightest gamma bound and of the budget into the report's data file (its
    model-scope rows kept; the report re-certifies and simulates each, so it lists two)."""
    data = report_gains()
    rows = [r for r in data["gains"] if r["problem"].startswith("model scope")]
    report_runs = [f"plant: max budget, γ ≤ {min(GAMMA_BOUNDS):g}"] + [n for n in runs if "min γ" in n]
    for name, r in ((n, runs[n]) for n in report_runs):
        bound = ", ".join(f"{k} {v:g}" for k, v in r.objective_bound.items())
        what = "largest energy admitted from rest" if r.objective == "budget" else "smallest plant-scope gamma"
        rows.append({"label": name, "problem": f"plant scope, lmi level: {what} ({bound}), disturbance amplitude {AMPLITUDE:g}",
                     "KP": r.K.KP.tolist(), "KI": r.K.KI.tolist()})  # fmt: skip
    data["gains"] = rows
    with open(REPORT_DATA, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, ensure_ascii=False)
        fh.write("\n")


def table(out):
    lines = [
        "| gains | certified for the plant | gamma | energy from rest | rho | on the front | K_P ; K_I |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in out["rows"]:
        K = np.asarray(row["K"])
        gains = f"{np.round(K[:, :2], 3).tolist()} ; {np.round(K[:, 2:], 3).tolist()}"
        if row["certified"]:
            cells = (
                f"yes | {row['gamma']:.4g} | {row['energy']:.3g} | {row['rho']:.3g} | {'yes' if row['front'] else ''}"
            )
        else:
            cells = f"no: {row['reason'].split(';')[-1].strip()[:90]} | | | | "
        lines.append(f"| {row['label']} | {cells} | {gains} |")
    return "\n".join(lines)


def figure(out):
    """The front's figure from the JSON (the numbers as computed)."""
    rows = out["rows"]

    def col(name, missing):
        return np.array([missing if r[name] is None else r[name] for r in rows], dtype=float)

    gamma, energy, feasible = col("gamma", np.inf), col("energy", np.nan), np.array([r["certified"] for r in rows])
    front = mimopi.PlantFront(
        labels=tuple(r["label"] for r in rows), K=np.array([r["K"] for r in rows]), gamma=gamma, energy=energy,
        rho=col("rho", np.nan), feasible=feasible, reasons=tuple(r["reason"] for r in rows),
        front=np.array([r["front"] for r in rows]), level=out["level"], region=mimopi.Box.from_dict(out["region"]),
        plant="uav",
    )  # fmt: skip
    fig = front.plot(title="UAV, Omega1, lmi level, |d| <= 0.02, phi +-15 deg, n_z in [0.8, 1.2]")
    fig.savefig(PNG, dpi=110)


def main():
    out = json.load(open(JSON)) if "--print" in sys.argv else compute()
    figure(out)
    print(table(out))
    for name, run in out["runs"].items():
        print(
            f"\n- {name}: {run['n_evaluations']} candidates in {run['seconds']:.0f} s; notes: {'; '.join(run['notes'])}"
        )


if __name__ == "__main__":
    main()
