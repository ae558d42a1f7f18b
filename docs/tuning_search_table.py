"""Regenerate the search-robustness tables of docs/tuning.md: python docs/tuning_search_table.py > /tmp/search.md

The paper's problem on the UAV (coupled structure, as K*), solved with each
search strategy over 5 seeds at the paper and lyapunov levels under the gain
bound ||K||_2 <= GAIN_BOUND, and the lmi level's bound refined in (P, K)
jointly (IteratedLMI) from the paper-level optimum and from the LMI synthesis.
Also: the wide default box without a gain bound (the ray test), and the search
in two different boxes (the answer must not depend on the box).
"""

import sys
import time

import numpy as np

import mimopi
from mimopi.examples import K_STAR, REGIONS, uav_guidance

#: About 2 ||K*||_2 (= 8.10): the old default box reached twice the reference gains.
GAIN_BOUND = 8.0
SEEDS = range(5)
STRATEGIES = {
    "de": lambda: mimopi.DESearch(gain_bound=GAIN_BOUND),
    "multistart": lambda: mimopi.MultiStart(gain_bound=GAIN_BOUND),
    "grid": lambda: mimopi.GridSearch(gain_bound=GAIN_BOUND),
}


def log(*args):
    print(*args, file=sys.stderr, flush=True)


def runs(plant, region, level, strategies):
    out = []
    for name in strategies:
        for seed in SEEDS if name != "grid" else [0]:  # the grid is deterministic
            r = mimopi.tune(
                plant, region, STRATEGIES[name](), level=level, structure="coupled", seed=seed, progress=False
            )
            log(f"  {level} {name} seed {seed}: {r.gamma} ({r.elapsed:.1f} s) {r.on_bound}")
            out.append((name, seed, r))
    return out


def row(region_name, level, results):
    g = np.array([r.gamma if r.certificate.feasible else np.inf for _, _, r in results])
    best = g.min()
    de = [r.gamma for n, _, r in results if n == "de"]
    spread = 100 * (max(de) - min(de)) / best
    worst = 100 * (g.max() - best) / best
    on_box = sum(bool(r.on_bound) for _, _, r in results)
    active = sum(any("gain bound" in n for n in r.notes) for _, _, r in results)
    times = [r.elapsed for _, _, r in results]
    strategies = sorted({n for n, _, _ in results})
    return (
        f"| {region_name} | {level} | {', '.join(strategies)} | {len(results)} | {best:.5g} | {min(de):.5g} .. "
        f"{max(de):.5g} ({spread:.2f} %) | {worst:.2f} % | {on_box} | {active} | {np.median(times):.1f} |"
    ), results[int(np.argmin(g))][2]


def main():
    t0 = time.perf_counter()
    plant = uav_guidance()
    print(f"Gain bound ||K||_2 <= {GAIN_BOUND:g}; structure coupled (as K*); seeds {list(SEEDS)}.\n")
    print(
        "| region | level | strategies | runs | best gamma | DE over 5 seeds (spread) | worst run vs best | "
        "runs on a box face | runs on the gain bound | median time [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    best_paper, lines, every = {}, [], None
    for rn, region in REGIONS.items():
        strategies = list(STRATEGIES) if rn == "Omega1" else ["de"]
        for level in ("paper", "lyapunov"):
            log(f"{rn} {level}")
            results = runs(plant, region, level, strategies)
            text, best = row(rn, level, results)
            print(text)
            if (rn, level) == ("Omega1", "paper"):
                every = results
            if level == "paper":
                best_paper[rn] = best
            else:
                lines.append((rn, best_paper[rn], best))

    print("\n### Omega1, paper level: every run\n")
    print("| strategy | seed | gamma | above the best | on the gain bound | time [s] |")
    print("|---|---|---|---|---|---|")
    best = min(r.gamma for _, _, r in every)
    for name, seed, r in every:
        on = any("gain bound" in n for n in r.notes)
        print(
            f"| {name} | {seed} | {r.gamma:.5g} | {100 * (r.gamma - best) / best:.2f} % | {'yes' if on else 'no'} | "
            f"{r.elapsed:.1f} |"
        )

    print("\n### The tight levels: the paper-level optimum certified there, and optimised there\n")
    print(
        "| region | paper optimum: gamma_lyapunov | lyapunov search | paper optimum: gamma_lmi | iterated LMI from it "
        "(steps, s) | iterated LMI from the synthesis (steps, s) | K (iterated LMI from the paper optimum) |"
    )
    print("|---|---|---|---|---|---|---|")
    for rn, paper_best, lyap_best in lines:
        region = REGIONS[rn]
        it = mimopi.tune(plant, region, mimopi.IteratedLMI(start=paper_best.K, gain_bound=GAIN_BOUND), progress=False)
        syn = mimopi.tune(
            plant,
            region,
            mimopi.IteratedLMI(start=mimopi.LMISynthesis(gain_bound=GAIN_BOUND), gain_bound=GAIN_BOUND),
            limits=None,
            progress=False,
        )
        K = np.array2string(it.K.K, precision=3, separator=", ").replace("\n", "")
        print(
            f"| {rn} | {paper_best.certificates['lyapunov'].gamma:.5g} | {lyap_best.gamma:.5g} | "
            f"{it.refinement['start_gamma']:.5g} | {it.gamma:.5g} ({it.refinement['steps']}, {it.elapsed:.1f}) | "
            f"{syn.gamma:.5g} from {syn.refinement['start_gamma']:.4g} ({syn.refinement['steps']}, {syn.elapsed:.1f}) "
            f"| `{K}` |"
        )

    print("\n### The answer does not depend on the box (Omega1, paper level, DE seed 0)\n")
    print("| search space | gamma | on a box face | notes |")
    print("|---|---|---|---|")
    o1 = REGIONS["Omega1"]
    for name, method in (
        ("default: wide log-scaled box, no gain bound", mimopi.DESearch()),
        (f"gain bound {GAIN_BOUND:g}, its own box", mimopi.DESearch(gain_bound=GAIN_BOUND)),
        (f"gain bound {GAIN_BOUND:g}, box [-40, 40]", mimopi.DESearch(gain_bound=GAIN_BOUND, bounds=(-40.0, 40.0))),
        (f"gain bound {GAIN_BOUND:g}, box [-8.5, 8.5]", mimopi.DESearch(gain_bound=GAIN_BOUND, bounds=(-8.5, 8.5))),
    ):
        r = mimopi.tune(plant, o1, method, structure="coupled", seed=0, progress=False)
        notes = "; ".join(n.split(" (")[0] if n.startswith("no minimiser") else n for n in r.notes) or "-"
        notes = notes.replace("||K||_2", "‖K‖₂")  # no pipes in a table cell
        print(f"| {name} | {r.gamma:.5g} | {', '.join(r.on_bound) or 'none'} | {notes} |")
        if r.ray_test is not None and r.no_minimiser:
            obj = r.ray_test["objective"]
            print(f"|   ray test c K, c = 1, 32, 1024 | {obj[0]:.4g}, {obj[5]:.4g}, {obj[-1]:.4g} | | |")
    star = mimopi.certify(plant, K_STAR, o1)
    print(f"\nK* on Omega1: gamma_paper {star.gamma:.5g}, ||K*||_2 = {np.linalg.norm(K_STAR.K, 2):.4g}.")
    print(f"\n<!-- generated by docs/tuning_search_table.py in {time.perf_counter() - t0:.0f} s -->")


if __name__ == "__main__":
    main()
