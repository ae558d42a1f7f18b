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
