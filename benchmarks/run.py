"""mimopi benchmarks: each fast route against a naive route, in the same run.

    python benchmarks/run.py [--out benchmarks/results.json] [--quick]

Prints a table and writes JSON. Speed is reported as ratios (naive / fast)
measured on this machine in this run; absolute times are for context only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import tracemalloc

import numpy as np

BENCHMARKS = []


def benchmark(fn):
    BENCHMARKS.append(fn)
    return fn


def best_of(fn, repeat=3, min_time=0.2):
    """Best wall time of ``repeat`` runs (each run repeated until ``min_time``)."""
    best = np.inf
    for _ in range(repeat):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        best = min(best, dt / n)
    return best


def peak_memory(fn):
    """Peak traced allocation (bytes) of one call (numpy reports its buffers to tracemalloc)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# ---------------------------------------------------------------------------
@benchmark
def field_vs_loop(quick=False):
    """L_K(e) on the paper's 42 x 105 grid for one K, against a per-point Python loop."""
    import mimopi as mp
    from mimopi.examples import uav

    plant = uav.uav_guidance()
    K = uav.K_STAR
    axes = uav.HEATMAP_AXES

    def fast():
        return mp.pointwise_index(plant, K, axes).values

    def naive():
        A0 = mp.closed_loop_matrix(plant, K, np.zeros(2))[0]
        _, V = np.linalg.eig(A0)
        M = np.linalg.cond(V)
        out = np.empty((axes[0].size, axes[1].size))
        for i, x in enumerate(axes[0]):
            for j, y in enumerate(axes[1]):
                A = mp.closed_loop_matrix(plant, K, np.array([x, y]))[0]
                out[i, j] = np.linalg.eigvals(A).real.max() + np.linalg.norm(A - A0, 2) * M**2
        return out

    np.testing.assert_allclose(fast(), naive(), atol=1e-12)
    t_fast = best_of(fast)
    t_naive = best_of(naive, repeat=1, min_time=0.0)
    return {"points": int(axes[0].size * axes[1].size), "fast_s": t_fast, "naive_s": t_naive,
            "peak_MB": peak_memory(fast) / 2**20}


@benchmark
def certify_paper(quick=False):
    """certify at level paper on Omega1 (40 x 20 samples) for one K, against the per-point loop."""
    import mimopi as mp
    from mimopi.examples import uav

    plant = uav.uav_guidance()
    K = uav.K_STAR
    region = uav.REGIONS["Omega1"]

    def fast():
        return mp.certify(plant, K, region).gamma

    def naive():
        import scipy.linalg

        A0 = mp.closed_loop_matrix(plant, K, np.zeros(2))[0]
        _, V = np.linalg.eig(A0)
        M = np.linalg.cond(V)
        alpha, excess = [], []
        for e in np.vstack([region.grid(), np.zeros(2)]):
            A = mp.closed_loop_matrix(plant, K, e)[0]
            alpha.append(np.linalg.eigvals(A).real.max())
            excess.append(np.linalg.norm(A - A0, 2) * M**2)
        S = max(excess)
        L = max(alpha) + S
        P = scipy.linalg.solve_continuous_lyapunov(A0.T, -np.eye(4))
        G = mp.disturbance_matrix(plant)
        return 2 * (1 - S / L) * np.linalg.norm(P @ G, 2)

    assert abs(fast() - naive()) <= 1e-10 * fast()
    return {"points": int(np.prod(region.samples)) + 1, "fast_s": best_of(fast), "naive_s": best_of(naive, 1, 0.0)}


@benchmark
def reproduce_total(quick=False):
    """The whole `mimopi reproduce` (quick mode with --quick)."""
    import tempfile

    from mimopi.reproduce import run

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        result = run(d, quick=quick, progress=False)
        total = time.perf_counter() - t0
    return {"fast_s": total, "naive_s": None, "stages": result.timings}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results.json"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", help="comma-separated benchmark names")
    args = ap.parse_args(argv)
    only = set(args.only.split(",")) if args.only else None
    results = {}
    for fn in BENCHMARKS:
        if only and fn.__name__ not in only:
            continue
        print(f"running {fn.__name__} ...", file=sys.stderr, flush=True)
        r = fn(quick=args.quick)
        if r.get("naive_s"):
            r["ratio"] = r["naive_s"] / r["fast_s"]
        r["doc"] = (fn.__doc__ or "").strip().splitlines()[0]
        results[fn.__name__] = r
    print(f"{'benchmark':<22} {'fast [s]':>10} {'naive [s]':>10} {'ratio':>8}  what")
    for name, r in results.items():
        naive = f"{r['naive_s']:.4g}" if r.get("naive_s") else "-"
        ratio = f"{r['ratio']:.0f}x" if r.get("ratio") else "-"
        print(f"{name:<22} {r['fast_s']:>10.4g} {naive:>10} {ratio:>8}  {r['doc']}")
    meta = {"python": platform.python_version(), "numpy": np.__version__, "platform": platform.platform(),
            "cpus": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump({"meta": meta, "results": results}, fh, indent=2, default=float)
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
