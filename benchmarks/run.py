"""mimopi benchmarks: each fast route against a naive route, in the same run.

    python benchmarks/run.py [--out benchmarks/results.json] [--quick] [--only a,b [--update]]

Prints a table and writes JSON. Speed is reported as ratios (naive / fast)
measured on this machine in this run; absolute times are for context only.
A full run writes benchmarks/results.json; a partial one (--only, --quick)
writes benchmarks/results-partial.json unless --out is given, or, with
--update (full-mode rows only), merges the rows it ran into the tracked
benchmarks/results.json (each merged row records when and at what load).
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


def with_numba(fn, repeat=3, min_time=0.2):
    """Best time of ``fn`` with the compiled kernels (None when numba is not installed)."""
    from mimopi import _linalg as linalg
    from mimopi._kernels import HAVE_NUMBA

    if not HAVE_NUMBA:
        return None
    previous = linalg.set_kernels("numba")
    try:
        fn()  # compile outside the timing
        return best_of(fn, repeat=repeat, min_time=min_time)
    finally:
        linalg.set_kernels(previous)


def peak_memory(fn):
    """Peak traced allocation (bytes) of one call (numpy reports its buffers to tracemalloc)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# --------------------------------------------------------------- the naive route
def _naive_origin(plant, K):
    """A_K(0), its eigenvalues and M = cond(V) of its eigenvectors, as the paper's code computes them."""
    import mimopi as mp

    A0 = mp.closed_loop_matrix(plant, K, np.zeros(plant.n))[0]
    lam, V = np.linalg.eig(A0)
    return A0, lam, np.linalg.cond(V)


def _naive_loop(plant, K, points, A0, M):
    """Per point, one A_K(e): its spectral abscissa and ||A_K(e) - A_K(0)||_2 M^2 (a Python loop, no batching)."""
    import mimopi as mp

    alpha, excess = np.empty(len(points)), np.empty(len(points))
    for i, e in enumerate(points):
        A = mp.closed_loop_matrix(plant, K, e)[0]
        alpha[i] = np.linalg.eigvals(A).real.max()
        excess[i] = np.linalg.norm(A - A0, 2) * M**2
    return alpha, excess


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
        A0, _, M = _naive_origin(plant, K)
        pts = np.stack([m.reshape(-1) for m in np.meshgrid(*axes, indexing="ij")], axis=-1)
        alpha, excess = _naive_loop(plant, K, pts, A0, M)
        return (alpha + excess).reshape(axes[0].size, axes[1].size)

    def batched_no_dedup():
        # The batched kernels on every grid point (no duplicate removal): what batching alone gives.
        from mimopi._closedloop import closed_loop_at_origin, compose
        from mimopi._linalg import spectral_abscissa, spectral_norm, transient_constant

        mesh = np.meshgrid(*axes, indexing="ij")
        pts = np.stack([m.reshape(-1) for m in mesh], axis=-1)
        A = compose(*plant.jacobians(pts), plant.integral_outputs, K.K)
        A0 = closed_loop_at_origin(plant, K)
        M = float(transient_constant(A0, "auto")[0])
        return (spectral_abscissa(A, dedup=False) + spectral_norm(A - A0, dedup=False) * M**2).reshape(
            axes[0].size, axes[1].size
        )

    ref = naive()
    np.testing.assert_allclose(fast(), ref, atol=1e-12)
    np.testing.assert_allclose(batched_no_dedup(), ref, atol=1e-12)
    t_fast = best_of(fast)
    t_naive = best_of(naive, repeat=1 if quick else 3, min_time=0.0)
    t_nodedup = best_of(batched_no_dedup)
    field = mp.pointwise_index(plant, K, axes)
    return {
        "points": int(axes[0].size * axes[1].size),
        "distinct": int(np.unique(field.values[0]).size),
        "fast_s": t_fast,
        "naive_s": t_naive,
        "batched_no_dedup_s": t_nodedup,
        "ratio_batching_only": t_naive / t_nodedup,
        "peak_MB": peak_memory(fast) / 2**20,
        "fast_numba_s": with_numba(fast),
        "target": 50,
    }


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

        A0, _, M = _naive_origin(plant, K)
        alpha, excess = _naive_loop(plant, K, np.vstack([region.grid(), np.zeros(2)]), A0, M)
        S = excess.max()
        L = alpha.max() + S
        P = scipy.linalg.solve_continuous_lyapunov(A0.T, -np.eye(4))
        G = mp.disturbance_matrix(plant)
        return 2 * (1 - S / L) * np.linalg.norm(P @ G, 2)

    assert abs(fast() - naive()) <= 1e-10 * fast()
    # What the sound level costs on top of the sampled route: the entry bounds (interval arithmetic,
    # once per region: reusable as bounds=JacobianBounds), the storage check, the validity region.
    from mimopi._bounds import jacobian_bounds

    jb = jacobian_bounds(plant, region)
    return {
        "points": int(np.prod(region.samples)) + 1,
        "fast_s": best_of(fast),
        "naive_s": best_of(naive, 1 if quick else 3, 0.0),
        "peak_MB": peak_memory(fast) / 2**20,
        "fast_numba_s": with_numba(fast),
        "bounds_s": best_of(lambda: jacobian_bounds(plant, region)),
        "fast_reused_bounds_s": best_of(lambda: mp.certify(plant, K, region, bounds=jb)),
        "fast_grid_bounds_s": best_of(lambda: mp.certify(plant, K, region, bounds="grid")),
    }


def _paper_route(plant, K, region):
    """The paper's route for one K: a per-point loop over the region samples, then eq. (EVPs) with cvxpy.

    Returns (L, S, gamma); gamma is the EVP's value (None when A_K(0) is not
    Hurwitz or L_K(Omega) >= 0, where the EVP has no meaning).
    """
    import scipy.linalg

    import mimopi as mp
    from mimopi._sdp import paper_evp

    A0, lam, M = _naive_origin(plant, K)
    if not lam.real.max() < 0:
        return np.nan, np.nan, None
    alpha, excess = _naive_loop(plant, K, np.vstack([region.grid(), np.zeros(plant.n)]), A0, M)
    S = excess.max()
    L = alpha.max() + S
    P = scipy.linalg.solve_continuous_lyapunov(A0.T, -np.eye(A0.shape[0]))
    res = paper_evp(P, mp.disturbance_matrix(plant), 1.0 - S / L)
    return L, S, (res.value if L < 0 else None)


def _candidates(N, seed=1, scale=0.3):
    from mimopi.examples import uav

    rng = np.random.default_rng(seed)
    return uav.K_STAR.K[None] + scale * rng.standard_normal((N,) + uav.K_STAR.K.shape)


@benchmark
def certify_many_10k(quick=False):
    """certify_many on 10 000 candidates (1 000 with --quick; Omega1), against the paper's route per candidate (sampled and scaled)."""
    import mimopi as mp
    from mimopi._batch import certify_many
    from mimopi.examples import uav

    plant = uav.uav_guidance()
    region = uav.REGIONS["Omega1"]
    N = 1000 if quick else 10000
    K = _candidates(N)

    t0 = time.perf_counter()
    batch = certify_many(plant, K, region)
    t_fast = time.perf_counter() - t0
    if not quick:
        t_fast = min(t_fast, best_of(lambda: certify_many(plant, K, region), repeat=2, min_time=0.0))

    # The paper's route on a sample of the same candidates (certified and not), scaled to N.
    n_sample = 4 if quick else 12
    sample = np.linspace(0, N - 1, n_sample).astype(int)
    _paper_route(plant, uav.K_STAR, region)  # warm-up: cvxpy's import and first compilation are not timed
    t0 = time.perf_counter()
    for i in sample:
        L, S, gamma = _paper_route(plant, K[i], region)
        # Same numbers: the loop's L and S equal the batch's, the EVP's gamma its closed form. (The batch's
        # S is the sound bound over the polytope's vertices; on the UAV it equals the sampled max to
        # rounding, because the one varying entry is monotone on the box and its extremes are samples.)
        if np.isfinite(L):
            assert abs(L - batch.L[i]) <= 1e-9 * max(1.0, abs(L)), (i, L, batch.L[i])
        if gamma is not None:
            assert batch.feasible[i] and abs(gamma - batch.gamma[i]) <= 1e-5 * batch.gamma[i], (
                i,
                gamma,
                batch.gamma[i],
            )
    per_paper = (time.perf_counter() - t0) / n_sample

    # One certify call per candidate (the library's single-K route), sampled and scaled.
    n_loop = 100 if quick else 300
    t0 = time.perf_counter()
    for k in K[:n_loop]:
        mp.certify(plant, mp.PIGains.from_stacked(k, 2), region)
    per_certify = (time.perf_counter() - t0) / n_loop

    peak = {}
    for n_mem in (1000, 10000) if quick else (1000, 10000, 100000):
        Kn = _candidates(n_mem, seed=2)
        peak[str(n_mem)] = peak_memory(lambda: certify_many(plant, Kn, region)) / 2**20
    return {
        "candidates": N,
        "certified": int(batch.n_feasible),
        "points": batch.n_points,
        "distinct": batch.n_distinct,
        "fast_s": t_fast,
        "naive_s": per_paper * N,
        "per_candidate_fast_us": 1e6 * t_fast / N,
        "per_candidate_paper_route_ms": 1e3 * per_paper,
        "paper_route_sampled": int(n_sample),
        "per_candidate_certify_ms": 1e3 * per_certify,
        "ratio_vs_certify_loop": per_certify * N / t_fast,
        "peak_MB_by_N": peak,
        "chunk_size": batch.chunk_size,
        "target": 100,
        "fast_numba_s": with_numba(lambda: certify_many(plant, K, region), repeat=1 if quick else 2, min_time=0.0),
    }


@benchmark
def certify_lmi(quick=False):
    """certify at level lmi on Omega1; the SDPs of eq. (EVPs) and the LMI synthesis."""
    import cvxpy as cp

    import mimopi as mp
    from mimopi._sdp import paper_evp
    from mimopi._solver import DEFAULT_SOLVER
    from mimopi.examples import uav

    plant = uav.uav_guidance()
    K = uav.K_STAR
    region = uav.REGIONS["Omega1"]
    out = {
        "certify_lmi_s": best_of(lambda: mp.certify(plant, K, region, level="lmi"), repeat=3, min_time=0.0),
        "certify_lmi_gamma": mp.certify(plant, K, region, level="lmi").gamma,
    }
    c = mp.certify(plant, K, region)
    G = mp.disturbance_matrix(plant)
    out["paper_evp_s"] = best_of(lambda: paper_evp(c.P_tilde, G, 1 - c.S / c.L), repeat=3, min_time=0.0)
    from mimopi._tuning import tune

    out["tune_lmi_s"] = best_of(lambda: tune(plant, region, method="lmi", progress=False), repeat=1, min_time=0.0)

    # The storage LMI of the lyapunov/lmi levels over the region samples:
    # min gamma^2 s.t. [[A^T P + P A + I, P G], [G^T P, -gamma^2 I]] <= 0 at every sample A.
    # Naive: one block per sample (801); fast: one block per distinct sample (21); same problem, same optimum.
    from mimopi._closedloop import compose, distinct_jacobians

    pts = np.vstack([region.grid(), np.zeros((1, 2))])
    Je, Ju = plant.jacobians(pts)
    A_all = compose(Je, Ju, plant.integral_outputs, K.K)
    Je_d, Ju_d, _ = distinct_jacobians(Je, Ju)
    A_dist = compose(Je_d, Ju_d, plant.integral_outputs, K.K)
    q, l = G.shape

    from mimopi._solver import solve_sdp

    def sampled_lmi(As):
        P = cp.Variable((q, q), symmetric=True)
        t = cp.Variable()
        cons = [P >> 1e-8 * np.eye(q)]
        for A in As:
            blk = cp.bmat([[A.T @ P + P @ A + np.eye(q), P @ G], [G.T @ P, -t * np.eye(l)]])
            cons.append((blk + blk.T) / 2 << 0)
        outcome = solve_sdp(cp.Problem(cp.Minimize(t), cons), DEFAULT_SOLVER)
        # classified as the library does: only "optimal" is a solution (CLARABEL may stop at
        # "optimal_inaccurate" on the 801 blocks; its t is then not a number to compare)
        return (float(np.sqrt(t.value)) if outcome.accepted else None), outcome.status

    t0 = time.perf_counter()
    g_all, st_all = sampled_lmi(A_all)
    t_all = time.perf_counter() - t0
    t_dist = best_of(lambda: sampled_lmi(A_dist), repeat=2, min_time=0.0)
    g_dist, st_dist = sampled_lmi(A_dist)
    if g_all is not None and g_dist is not None:  # the same problem: the same optimum
        assert abs(g_all - g_dist) <= 1e-5 * g_all, (g_all, g_dist)
    out.update(
        {
            "sampled_lmi_blocks": int(A_all.shape[0]),
            "distinct_blocks": int(A_dist.shape[0]),
            "sampled_lmi_gamma": g_dist,
            "sampled_lmi_status": st_all,
            "distinct_lmi_status": st_dist,
            "fast_s": t_dist,
            "naive_s": t_all,
        }
    )
    return out


@benchmark
def certify_parameterised(quick=False):
    """The four-tank (n = 4, r = 4 physical parameters) at level lmi: 2^r vertices vs the per-entry box's 2^6."""
    import mimopi as mp

    plant = mp.examples.quadruple_tank()
    K, region = plant.reference_gains.K, plant.default_region
    fast = mp.certify(plant, K, region, level="lmi")
    naive = mp.certify(plant, K, region, level="lmi", polytope=mp.BoxPolytope())
    assert fast.details["polytope"]["n_vertices"] == 16 and fast.gamma <= naive.gamma
    return {
        "fast_s": best_of(lambda: mp.certify(plant, K, region, level="lmi"), repeat=1 if quick else 3, min_time=0.0),
        "naive_s": best_of(
            lambda: mp.certify(plant, K, region, level="lmi", polytope=mp.BoxPolytope()), repeat=1, min_time=0.0
        ),
        "vertices": fast.details["polytope"]["n_vertices"],
        "box_vertices": naive.details["polytope"]["n_vertices"],
        "gamma": fast.gamma,
        "box_gamma": naive.gamma,
    }


@benchmark
def lmi_direct_vs_cvxpy(quick=False):
    """level lmi: the storage SDP assembled directly for CLARABEL vs as cvxpy expressions (whole certify, same run)."""
    import mimopi as mp
    from mimopi.examples.scalable import scalable_plant

    attitude = mp.examples.rigid_body_attitude()
    tank = mp.examples.quadruple_tank()
    n10 = scalable_plant(10)
    every = {"vertices": mp.AllVertices()}  # the assembly compared on the full SDP (not the default's active set)
    cases = [
        ("attitude (n = 6), default polytope", attitude, {}, 3),
        ("attitude (n = 6), per-entry BoxPolytope", attitude, {"polytope": mp.BoxPolytope(), **every}, 1),
        ("four-tank (n = 4)", tank, {}, 3),
        # 1024 vertices of 30 x 30 blocks are beyond CLARABEL's KKT system (dense PSD scaling blocks); 16 here.
        ("scalable n = 10, max_vertices = 16", n10, {"max_vertices": 16}, 1),
    ]
    if quick:
        cases = cases[:1] + cases[2:3]
    rows = []
    for label, plant, options, repeat in cases:
        K, region = plant.reference_gains, plant.default_region
        row = {"case": label}
        for assembly in ("direct", "cvxpy"):
            print(f"  {label}: {assembly} ...", file=sys.stderr, flush=True)
            cert = mp.certify(plant, K, region, level="lmi", assembly=assembly, **options)
            row[f"{assembly}_s"] = best_of(
                lambda: mp.certify(plant, K, region, level="lmi", assembly=assembly, **options),
                repeat=repeat if assembly == "direct" else 1,
                min_time=0.0,
            )
            attempts = cert.solver.get("attempts", [])
            row[f"{assembly}_sdp_s"] = sum(a["seconds"] for a in attempts)
            row[f"{assembly}_gamma"] = cert.gamma
            row[f"{assembly}_status"] = ", ".join(f"{a['scaling']}: {a['status']}" for a in attempts)
        row["vertices"] = cert.details["polytope"]["n_vertices"]
        row["ratio"] = row["cvxpy_s"] / row["direct_s"]
        rows.append(row)
    return {"fast_s": rows[0]["direct_s"], "naive_s": rows[0]["cvxpy_s"], "rows": rows}


@benchmark
def lmi_active_set(quick=False):
    """level lmi: the storage SDP on an active set of vertices grown until all pass vs on every vertex (same run)."""
    import mimopi as mp
    from mimopi._gains import as_gains

    attitude = mp.examples.rigid_body_attitude()
    tank = mp.examples.quadruple_tank()
    box = {"polytope": mp.BoxPolytope()}
    cases = [
        ("attitude (n = 6), per-entry BoxPolytope", attitude, box),
        ("attitude (n = 6), default polytope", attitude, {}),
        ("four-tank (n = 4), per-entry BoxPolytope", tank, box),
        ("four-tank (n = 4), default polytope", tank, {}),
    ]
    if quick:
        cases = cases[1:]
    rows = []
    for label, plant, options in cases:
        K, region = plant.reference_gains, plant.default_region
        mp.LMILevel(**options)._prepare(plant, as_gains(K, plant), region)  # the bounds, cached, outside the timing
        row = {"case": label}
        for key, selection in (("all", mp.AllVertices()), ("active", mp.ActiveSet())):
            print(f"  {label}: {key} ...", file=sys.stderr, flush=True)
            level = mp.LMILevel(vertices=selection, **options)
            t0, c0 = time.perf_counter(), time.process_time()
            cert = level.certify(plant, K, region)  # one solve, timed and read (an SDP of seconds: no repeats)
            row[f"{key}_s"], row[f"{key}_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
            sel = cert.details["vertex_selection"]
            row[f"{key}_gamma"] = cert.gamma
            row[f"{key}_used"], row[f"{key}_rounds"] = sel["used"], sel["rounds"]
        row["vertices"] = sel["total"]
        row["ratio"] = row["all_s"] / row["active_s"]
        row["load_average"] = _load()
        rows.append(row)
    return {"fast_s": rows[0]["active_s"], "naive_s": rows[0]["all_s"], "rows": rows}


def _uav_runs(N, seed=0):
    """N initial errors over Omega1's attitude range and N two-atom chirp disturbances (one per run)."""
    from mimopi.disturbances import ChirpSumBatch

    rng = np.random.default_rng(seed)
    e0s = rng.uniform(-1, 1, (N, 2)) * [np.pi / 3, np.pi / 6]
    chirps = ChirpSumBatch.zeros(N, 2, 2)
    chirps.amplitude[:] = rng.uniform(-0.2, 0.2, chirps.amplitude.shape)
    chirps.frequency[:] = rng.uniform(0.1, 2.0, chirps.frequency.shape)
    chirps.phase[:] = rng.uniform(0, 2 * np.pi, chirps.phase.shape)
    return e0s, chirps


@benchmark
def simulate_many_vs_loop(quick=False):
    """simulate_many on N UAV runs (plant limits, chirps, RK45), against simulate once per run (a sample, scaled)."""
    import mimopi as mp
    from mimopi.examples import uav

    plant, K = uav.uav_guidance(), uav.K_STAR
    N, M = (40, 10) if quick else (400, 40)
    e0s, chirps = _uav_runs(N)
    kw = dict(t_end=10.0, dt=0.01)
    mp.simulate_many(plant, K, e0s[:2], disturbances=chirps.take(slice(0, 2)), **kw)  # imports, caches
    t0 = time.perf_counter()
    runs = mp.simulate_many(plant, K, e0s, disturbances=chirps, **kw)
    fast = time.perf_counter() - t0
    # the naive route on every (N / M)-th of the same runs, scaled to N
    sample = np.arange(0, N, N // M)
    t0 = time.perf_counter()
    loop = [mp.simulate(plant, K, e0s[i], disturbance=chirps.chirp_sum(i), **kw) for i in sample]
    per_run = (time.perf_counter() - t0) / sample.size
    err = max(float(np.abs(runs[i].e - tr.e).max()) for i, tr in zip(sample, loop) if runs.completed[i])
    same = all(runs.status[i].split(":")[0] == tr.metadata["status"].split(":")[0] for i, tr in zip(sample, loop))
    assert err < 1e-4 and same, err
    return {
        "runs": N,
        "completed": int(runs.completed.sum()),  # the others diverge (a large e0 against a large chirp)
        "limit_active_in_sample": f"{sum(bool(tr.limit_active) for tr in loop)} of {sample.size}",
        "max_abs_error_difference": err,
        "fast_ms_per_run": 1e3 * fast / N,
        "naive_ms_per_run": 1e3 * per_run,
        "fast_s": fast,
        "naive_s": per_run * N,
        "naive_is_estimate": f"{sample.size} of the runs simulated one by one, scaled to {N}",
        "target": 20,
    }


@benchmark
def falsify_10k(quick=False):
    """falsify, UAV at K* (lyapunov, Omega4): 10 000 runs (300 with --quick), in process and on 2 processes, vs simulate per run."""
    import mimopi as mp
    from mimopi.examples import uav

    plant, K = uav.uav_guidance(), uav.K_STAR
    cert = mp.certify(plant, K, uav.REGIONS["Omega4"], level="lyapunov")
    budget = 300 if quick else 10000
    load_before = _load()
    t0, c0 = time.perf_counter(), time.process_time()
    res = mp.falsify(plant, K, cert, budget=budget, seed=0)
    fast, fast_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
    pooled = mp.falsify(plant, K, cert, budget=budget, seed=0, executor="process", max_workers=2)
    pool_s, pool_cpu = time.perf_counter() - t0, time.process_time() - c0
    pool_workers_cpu = _children_cpu() - k0  # the pool's workers, reaped when the search shut it down
    load_after_pool = _load()
    assert abs(pooled.worst_ratio - res.worst_ratio) <= 1e-9 * res.worst_ratio
    # The naive route: the same budget of runs, each a simulate call (a sample timed, scaled to the budget).
    M = 10 if quick else 30
    e0s, chirps = _uav_runs(M, seed=1)
    e0s *= 0.05  # inside Omega4, as falsify's runs are
    T = res.settings["t_end"]
    t0 = time.perf_counter()
    for i in range(M):
        mp.simulate(plant, K, e0s[i], T, disturbance=chirps.chirp_sum(i), dt=T / res.settings["n_out"])
    per_run = (time.perf_counter() - t0) / M
    return {
        "budget": budget,
        "n_evaluated": res.n_evaluated,
        "n_valid": res.n_valid,
        "worst_ratio": res.worst_ratio,
        "violated": bool(res.violated),
        "screen_rtol": res.settings["screen_rtol"],
        "process_pool_s": pool_s,
        "process_pool_parent_cpu_s": pool_cpu,
        "process_pool_workers_cpu_s": pool_workers_cpu,
        "load_average_after_pool": load_after_pool,
        "fast_cpu_s": fast_cpu,  # this process's CPU time: what the search costs whatever the machine's load
        "load_average_before": load_before,
        "target_s": 60,
        "naive_ms_per_run": 1e3 * per_run,
        "fast_s": fast,
        "naive_s": per_run * budget,
        "naive_is_estimate": f"{M} simulate calls timed, scaled to the budget",
    }


def _children_cpu():
    """CPU seconds of this process's reaped children (a process pool's workers once it has shut down)."""
    t = os.times()
    return t.children_user + t.children_system


def _naive_field_per_point(plant, K, pts):
    """Seconds per point of the per-point loop (eigvals + norm per point, as in field_vs_loop)."""
    A0, _, M = _naive_origin(plant, K)
    t0 = time.perf_counter()
    _naive_loop(plant, K, pts, A0, M)
    return (time.perf_counter() - t0) / len(pts)


@benchmark
def scaling_grid(quick=False):
    """pointwise_index time against the number of grid points (UAV: 1 distinct A per e_gamma; scalable n=2: all distinct)."""
    import mimopi as mp
    from mimopi.examples import uav
    from mimopi.examples.scalable import scalable_plant

    rows = []
    sides = (10, 32, 100, 316) if quick else (10, 32, 100, 316, 1000)
    for name, plant, half in (
        ("uav", uav.uav_guidance(), (np.pi / 3, np.pi / 6)),
        ("scalable2", scalable_plant(2), (0.3, 0.3)),
    ):
        K = plant.reference_gains
        rng = np.random.default_rng(0)
        sample = rng.uniform(-1, 1, (200, 2)) * np.asarray(half)
        naive_pp = _naive_field_per_point(plant, K, sample)
        for side in sides:
            axes = [np.linspace(-h, h, side) for h in half]
            t = best_of(
                lambda: mp.pointwise_index(plant, K, axes),
                repeat=2 if side >= 316 else 3,
                min_time=0.0 if side >= 316 else 0.2,
            )
            peak = peak_memory(lambda: mp.pointwise_index(plant, K, axes)) / 2**20
            N = side * side
            rows.append(
                {
                    "plant": name,
                    "points": N,
                    "distinct": side if name == "uav" else N,
                    "fast_s": t,
                    "us_per_point": 1e6 * t / N,
                    "naive_s_est": naive_pp * N,
                    "ratio": naive_pp * N / t,
                    "peak_MB": peak,
                }
            )
    return {"fast_s": sum(r["fast_s"] for r in rows), "naive_s": None, "rows": rows}


@benchmark
def scaling_candidates(quick=False):
    """certify_many time and peak memory against the number of candidates (UAV, Omega1)."""
    from mimopi._batch import certify_many
    from mimopi.examples import uav

    plant = uav.uav_guidance()
    region = uav.REGIONS["Omega1"]
    rows = []
    for N in (10, 100, 1000, 10000) if quick else (10, 100, 1000, 10000, 100000):
        K = _candidates(N, seed=3)
        t = best_of(
            lambda: certify_many(plant, K, region), repeat=1 if N >= 10000 else 3, min_time=0.0 if N >= 1000 else 0.2
        )
        peak = peak_memory(lambda: certify_many(plant, K, region)) / 2**20
        out_MB = K.nbytes / 2**20 + N * 10 * 8 / 2**20  # the gains and the ten result arrays
        rows.append(
            {"candidates": N, "fast_s": t, "us_per_candidate": 1e6 * t / N, "peak_MB": peak, "result_MB": out_MB}
        )
    return {"fast_s": sum(r["fast_s"] for r in rows), "naive_s": None, "rows": rows}


@benchmark
def scaling_plant_size(quick=False):
    """certify and certify_many against the plant size n = 2, 6, 10 (scalable test plant, ~1024 samples, no duplicates)."""
    import mimopi as mp
    from mimopi._batch import certify_many
    from mimopi._linalg import spectral_abscissa, spectral_norm
    from mimopi.examples.scalable import scalable_plant

    samples = {2: (32, 32), 6: (4, 4, 4, 4, 2, 2), 10: (2,) * 10}
    rows = []
    for n, smp in samples.items():
        plant = scalable_plant(n, samples=smp)
        region = plant.default_region
        K = plant.reference_gains
        t_cert = best_of(lambda: mp.certify(plant, K, region), repeat=3, min_time=0.1)
        t_cert_numba = with_numba(lambda: mp.certify(plant, K, region), repeat=3, min_time=0.1)
        pts = region.grid()
        naive_pp = _naive_field_per_point(plant, K, pts[:: max(1, len(pts) // 100)])
        n_pts = pts.shape[0] + 1
        rng = np.random.default_rng(4)
        C = 20 if quick else 100
        Ks = K.K[None] * (1 + 0.05 * rng.standard_normal((C,) + K.K.shape))
        t_many = best_of(lambda: certify_many(plant, Ks, region), repeat=1 if quick else 2, min_time=0.0)
        b = certify_many(plant, Ks, region)
        q = plant.q
        X = rng.standard_normal((20000 // n, q, q))
        t_eig = best_of(lambda: spectral_abscissa(X, dedup=False), repeat=3, min_time=0.1) / X.shape[0]
        t_norm = best_of(lambda: spectral_norm(X, dedup=False), repeat=3, min_time=0.1) / X.shape[0]
        rows.append(
            {
                "n": n,
                "q": q,
                "points": n_pts,
                "distinct": b.n_distinct,
                "certify_s": t_cert,
                "certify_numba_s": t_cert_numba,
                "naive_loop_s": naive_pp * n_pts,
                "ratio": naive_pp * n_pts / t_cert,
                "certify_many_us_per_candidate": 1e6 * t_many / C,
                "us_per_candidate_sample": 1e6 * t_many / (C * b.n_distinct),
                "eigvals_us": 1e6 * t_eig,
                "norm_us": 1e6 * t_norm,
            }
        )
    return {"fast_s": sum(r["certify_s"] for r in rows), "naive_s": None, "rows": rows}


@benchmark
def reproduce_total(quick=False):
    """The whole `mimopi reproduce` (its quick mode with --quick)."""
    import tempfile

    from mimopi._report._reproduce import reproduce as run

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        result = run(d, quick=quick, progress=False)
        total = time.perf_counter() - t0
    return {"fast_s": total, "naive_s": None, "stages": result.timings}


def _f(x, fmt="{:.3g}"):
    return "-" if x is None else fmt.format(x)


def markdown(results):
    """Markdown tables of a results dict (what docs/performance.md shows)."""
    out = []
    head = [r for r in results.values() if "rows" not in r]
    if head:
        out += [
            "| benchmark | fast | naive | ratio | target | fast, numba kernels | what |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r in results.items():
            if "rows" in r:
                continue
            ratio = f"{r['ratio']:.0f}x" if r.get("ratio") else "-"
            target = f">= {r['target']}x" if r.get("target") else "-"
            out.append(
                f"| {name} | {_f(r['fast_s'], '{:.4g} s')} | {_f(r.get('naive_s'), '{:.4g} s')} | {ratio} | "
                f"{target} | {_f(r.get('fast_numba_s'), '{:.4g} s')} | {r['doc']} |"
            )
        out.append("")
    if "scaling_grid" in results:
        out += [
            "| plant | grid points | distinct A | time | per point | naive loop (est.) | ratio | peak memory |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in results["scaling_grid"]["rows"]:
            out.append(
                f"| {r['plant']} | {r['points']} | {r['distinct']} | {r['fast_s'] * 1e3:.3g} ms | "
                f"{r['us_per_point']:.3g} us | {r['naive_s_est']:.3g} s | {r['ratio']:.0f}x | {r['peak_MB']:.3g} MB |"
            )
        out.append("")
    if "scaling_candidates" in results:
        out += [
            "| candidates | time | per candidate | peak memory (tracemalloc) | of which gains + results |",
            "|---|---|---|---|---|",
        ]
        for r in results["scaling_candidates"]["rows"]:
            out.append(
                f"| {r['candidates']} | {r['fast_s']:.3g} s | {r['us_per_candidate']:.3g} us | "
                f"{r['peak_MB']:.3g} MB | {r['result_MB']:.3g} MB |"
            )
        out.append("")
    if "lmi_direct_vs_cvxpy" in results:
        out += [
            "| case | vertices | direct | cvxpy route | ratio | SDP (build + solve), direct / cvxpy | gamma, direct | gamma, cvxpy |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in results["lmi_direct_vs_cvxpy"]["rows"]:
            out.append(
                f"| {r['case']} | {r['vertices']} | {r['direct_s']:.3g} s | {r['cvxpy_s']:.3g} s | {r['ratio']:.1f}x | "
                f"{r['direct_sdp_s']:.3g} s / {r['cvxpy_sdp_s']:.3g} s | {_f(r['direct_gamma'], '{:.8g}')} | "
                f"{_f(r['cvxpy_gamma'], '{:.8g}')} |"
            )
        out.append("")
    if "lmi_active_set" in results:
        out += [
            "| case | vertices | all vertices | active set | ratio | vertices used (rounds) | gamma, all | "
            "gamma, active set | load |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in results["lmi_active_set"]["rows"]:
            out.append(
                f"| {r['case']} | {r['vertices']} | {r['all_s']:.3g} s | {r['active_s']:.3g} s | {r['ratio']:.1f}x | "
                f"{r['active_used']} ({r['active_rounds']}) | {_f(r['all_gamma'], '{:.8g}')} | "
                f"{_f(r['active_gamma'], '{:.8g}')} | {_f(r['load_average'], '{:.2f}')} |"
            )
        out.append("")
    if "scaling_plant_size" in results:
        out += [
            "| n | q = 2n | samples (distinct) | certify | per-point loop | ratio | certify, numba "
            "| certify_many per candidate | per candidate x sample | eigvals per matrix | norm per matrix |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in results["scaling_plant_size"]["rows"]:
            out.append(
                f"| {r['n']} | {r['q']} | {r['points']} ({r['distinct']}) | {r['certify_s'] * 1e3:.3g} ms | "
                f"{r['naive_loop_s'] * 1e3:.3g} ms | {r['ratio']:.1f}x | "
                f"{_f(r.get('certify_numba_s') and r['certify_numba_s'] * 1e3, '{:.3g} ms')} | "
                f"{r['certify_many_us_per_candidate'] / 1e3:.3g} ms | "
                f"{r['us_per_candidate_sample']:.3g} us | {r['eigvals_us']:.3g} us | {r['norm_us']:.3g} us |"
            )
        out.append("")
    return "\n".join(out)


def _load():
    """The 1-minute load average (None where the platform has none): how shared the machine was."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def _merged(path, meta, results):
    """The tracked results with the rows of this run merged in (the other rows and the file's meta kept; the
    merged rows' names and this run's meta recorded under ``meta["updates"]``)."""
    with open(path, encoding="utf-8") as fh:
        tracked = json.load(fh)
    tracked["results"].update(results)
    tracked["meta"].setdefault("updates", []).append({**meta, "rows": sorted(results)})
    return tracked


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "--out",
        help="JSON file to write (default benchmarks/results.json for a full run, "
        "benchmarks/results-partial.json with --only or --quick, so a partial run never replaces the full results)",
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", help="comma-separated benchmark names")
    ap.add_argument("--markdown", help="also write the tables as Markdown to this file")
    ap.add_argument(
        "--update",
        action="store_true",
        help="merge the rows of this (full-mode) run into the tracked benchmarks/results.json, keeping its other rows",
    )
    args = ap.parse_args(argv)
    if args.update and (args.quick or args.out):
        ap.error("--update: merges full-mode rows into the tracked results.json (not with --quick or --out)")
    only = set(args.only.split(",")) if args.only else None
    known = {fn.__name__ for fn in BENCHMARKS}
    if only and not only <= known:
        ap.error(f"--only: unknown benchmark(s) {', '.join(sorted(only - known))} (known: {', '.join(sorted(known))})")
    if args.out is None:
        name = "results-partial.json" if (only or args.quick) and not args.update else "results.json"
        args.out = os.path.join(os.path.dirname(os.path.abspath(__file__)), name)
    results = {}
    for fn in BENCHMARKS:
        if only and fn.__name__ not in only:
            continue
        print(f"running {fn.__name__} ...", file=sys.stderr, flush=True)
        r = fn(quick=args.quick)
        if r.get("naive_s"):
            r["ratio"] = r["naive_s"] / r["fast_s"]
        r["doc"] = (fn.__doc__ or "").strip().splitlines()[0]
        r["load_average_after"] = _load()
        results[fn.__name__] = r
    print(f"{'benchmark':<22} {'fast [s]':>10} {'naive [s]':>10} {'ratio':>8}  what")
    for name, r in results.items():
        naive = f"{r['naive_s']:.4g}" if r.get("naive_s") else "-"
        ratio = f"{r['ratio']:.0f}x" if r.get("ratio") else "-"
        print(f"{name:<22} {r['fast_s']:>10.4g} {naive:>10} {ratio:>8}  {r['doc']}")
    meta = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    written = _merged(args.out, meta, results) if args.update else {"meta": meta, "results": results}
    tmp = args.out + ".tmp"  # a crash while writing leaves the previous file whole
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(written, fh, indent=2, default=float)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}", file=sys.stderr)
    for name, r in results.items():
        if r.get("target") and r.get("ratio"):
            verdict = "met" if r["ratio"] >= r["target"] else "NOT MET"
            print(f"target {name}: {r['ratio']:.0f}x against >= {r['target']}x: {verdict}")
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as fh:
            fh.write(markdown(results) + "\n")
        print(f"wrote {args.markdown}", file=sys.stderr)


if __name__ == "__main__":
    main()
