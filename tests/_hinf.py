"""An independent lower bound of the H-infinity norm of ``ds/dt = A s + G w'``, output ``s`` (test helper).

Any certificate's gamma bounds the L2 gain of the closed loop linearised at the
origin (``A_K(0)`` lies in every level's polytope), so it can never be below
this number: an independent soundness check that does not use the library.
"""

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar


def hinf_lower_bound(A, G, n_grid=3000):
    """``max_w sigma_max((j w I - A)^-1 G)`` over a frequency sweep, refined near the peaks."""
    A = np.asarray(A, dtype=float)
    G = np.asarray(G, dtype=float)
    q = A.shape[0]
    # A diagonal similarity keeps the solves accurate for badly scaled A; it is undone on the result.
    _, (d, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * d[None, :] / d[:, None]
    Gb = G / d[:, None]

    def sigma(w):
        X = np.linalg.solve(1j * w * np.eye(q) - Ab, Gb) * d[:, None]
        return float(np.linalg.svd(X, compute_uv=False)[0])

    lam = np.abs(np.linalg.eigvals(A))
    lam = lam[lam > 0]
    lo, hi = np.log10(lam.min()) - 4, np.log10(lam.max()) + 4
    w = np.concatenate([[0.0], np.logspace(lo, hi, n_grid)])
    s = np.array([sigma(x) for x in w])
    best = float(s.max())
    for i in np.argsort(s)[-3:]:
        a, b = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
        if b > a:
            r = minimize_scalar(lambda x: -sigma(x), bounds=(a, b), method="bounded", options={"xatol": 1e-12 * b})
            best = max(best, -float(r.fun))
    return best


def hinf_norm(A, B, C, rtol=1e-10):
    """``||C (sI - A)^-1 B||_inf`` for a Hurwitz ``A`` by bisection on the Hamiltonian's imaginary eigenvalues.

    ``gamma`` exceeds the norm iff ``[[A, B B^T / gamma^2], [-C^T C, -A^T]]`` has no eigenvalue on the imaginary
    axis (Boyd, Balakrishnan and Kabamba 1989); the frequency sweep gives the starting lower bound.
    """
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    lo = hinf_lower_bound(A, B @ np.eye(B.shape[1]), n_grid=400) if np.allclose(C, np.eye(A.shape[0])) else 0.0
    lo = max(lo, float(np.linalg.svd(C @ np.linalg.solve(-A, B), compute_uv=False)[0]))  # the DC gain

    def above(g):
        H = np.block([[A, B @ B.T / g**2], [-C.T @ C, -A.T]])
        ev = np.linalg.eigvals(H)
        return not np.any(np.abs(ev.real) < 1e-9 * max(1.0, float(np.abs(ev).max())))

    hi = 2.0 * lo
    while not above(hi):
        hi *= 2.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if above(mid) else (mid, hi)
    return hi
