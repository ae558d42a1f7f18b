"""Linear matrix inequalities assembled in stacked form directly for CLARABEL (no cvxpy compilation).

A problem is a decision vector ``x``, a linear objective, sign constraints and
a list of LMI stacks: ``N`` symmetric ``k x k`` matrices ``F_j(x) = C_j + sum_i
x_i F_ji <= 0``, each an affine map of ``x`` whose coefficients are written in
one vectorised pass over the ``N`` copies (e.g. the vertices of a polytope).
CLARABEL solves ``min c^T x`` s.t. ``A x + s = b``, ``s`` in a product of
cones; a PSD cone ``PSDTriangleConeT(k)`` holds the upper triangle of a
symmetric matrix in column-major order, ``(0,0), (0,1), (1,1), (0,2), ...``,
with the off-diagonal entries scaled by ``sqrt(2)`` (so the inner product of
two such vectors is the trace inner product of the matrices). ``F_j(x) <= 0``
is ``s = -svec(F_j(x))`` in that cone, i.e. ``b = -svec(C_j)``, ``A = svec(F_ji)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_SQRT2 = np.sqrt(2.0)


def _triangle_index(r, c):
    """Position of entry ``(r, c)``, ``r <= c``, in a column-major upper triangle."""
    return c * (c + 1) // 2 + r


class SymmetricVariable:
    """A symmetric ``q x q`` matrix of decision variables: ``P[j, k] = P[k, j] = x[index[j, k]]``."""

    def __init__(self, first, q):
        self.q = int(q)
        iu, ju = np.triu_indices(self.q)
        self.index = np.empty((self.q, self.q), dtype=np.int64)
        # Column-major upper triangle, so that x[first:first + q(q+1)/2] is the unscaled triangle of P.
        k = first + _triangle_index(iu, ju)
        self.index[iu, ju] = k
        self.index[ju, iu] = k
        self.first = int(first)
        self.size = self.q * (self.q + 1) // 2

    def value(self, x):
        """The matrix at the decision vector ``x``."""
        return np.asarray(x, dtype=float)[self.index]


class LMIStack:
    """``N`` symmetric ``k x k`` matrices, each affine in the decision vector; the LMI is ``F_j(x) <= 0``.

    Terms are added block by block; each upper-triangle entry ``(r, c)``,
    ``r <= c``, receives its coefficients once (its mirror is implied).
    ``A`` arguments may be one matrix (shared by all copies) or ``N`` stacked.
    """

    def __init__(self, n_copies, size):
        self.n = int(n_copies)
        self.k = int(size)
        self.constant = np.zeros((self.n, self.k, self.k))
        self._rows, self._vars, self._vals = [], [], []

    def _stacked(self, M, shape):
        M = np.asarray(M, dtype=float)
        if M.ndim == len(shape):
            M = np.broadcast_to(M, (self.n, *shape))
        if M.shape != (self.n, *shape):
            raise ValueError(f"expected shape {(self.n, *shape)}, got {M.shape}")
        return M

    def _add(self, r, c, var, val):
        """Coefficients ``val`` (N, ...) of variables ``var`` (...) in entries ``(r, c)`` (...), r <= c."""
        r, c, var = np.broadcast_arrays(r, c, var)
        if np.any(r > c):
            raise ValueError("LMIStack: terms are given on the upper triangle (r <= c)")
        scale = np.where(r == c, 1.0, _SQRT2)
        pos = _triangle_index(r, c)
        T = self.k * (self.k + 1) // 2
        rows = np.arange(self.n)[:, None] * T + pos.reshape(1, -1)
        self._rows.append(rows.ravel())
        self._vars.append(np.broadcast_to(var.reshape(1, -1), rows.shape).ravel())
        self._vals.append((np.broadcast_to(val, (self.n, *r.shape)).reshape(self.n, -1) * scale.reshape(1, -1)).ravel())

    def add_lyapunov(self, r0, P, A):
        """``A_j^T P + P A_j`` in the diagonal block at ``r0`` (P a :class:`SymmetricVariable`)."""
        q = P.q
        A = self._stacked(A, (q, q))
        a, b = np.triu_indices(q)
        c = np.arange(q)
        # (A^T P + P A)_ab = sum_c A_ca P_cb + sum_c A_cb P_ca.
        ra, rb = (r0 + a)[:, None], (r0 + b)[:, None]
        self._add(ra, rb, P.index[c[None, :], b[:, None]], A[:, c[None, :], a[:, None]])
        self._add(ra, rb, P.index[c[None, :], a[:, None]], A[:, c[None, :], b[:, None]])

    def add_product(self, r0, c0, P, G):
        """``P G_j`` in the off-diagonal block at ``(r0, c0)`` (and ``G_j^T P`` in its mirror); ``c0 >= r0 + q``."""
        q = P.q
        G = np.asarray(G, dtype=float)
        G = self._stacked(G, (q, G.shape[-1]))
        l = G.shape[-1]
        a, b, c = np.meshgrid(np.arange(q), np.arange(l), np.arange(q), indexing="ij")
        # (P G)_ab = sum_c P_ac G_cb.
        self._add(r0 + a, c0 + b, P.index[a, c], G[:, c, b])

    def add_variable(self, r0, P, coef=1.0):
        """``coef * P`` in the diagonal block at ``r0``."""
        a, b = np.triu_indices(P.q)
        self._add(r0 + a, r0 + b, P.index[a, b], np.full(a.shape, float(coef)))

    def add_scaled_identity(self, r0, size, var, coef=1.0):
        """``coef * x[var] * I`` in the diagonal block of ``size`` at ``r0``."""
        d = r0 + np.arange(size)
        self._add(d, d, np.full(size, int(var)), np.full(size, float(coef)))

    def add_constant(self, r0, c0, M):
        """A constant block ``M`` (one matrix or ``N``) at ``(r0, c0)``; a diagonal block must be symmetric."""
        M = np.asarray(M, dtype=float)
        M = self._stacked(M, M.shape[-2:])
        h, w = M.shape[1:]
        self.constant[:, r0 : r0 + h, c0 : c0 + w] += M
        if r0 != c0:
            self.constant[:, c0 : c0 + w, r0 : r0 + h] += np.swapaxes(M, 1, 2)

    def coefficients(self, n_vars):
        """``(A, b)`` of ``s = b - A x = -svec(F(x))``, one ``k(k+1)/2`` row block per copy."""
        from scipy import sparse

        T = self.k * (self.k + 1) // 2
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(self._vars) if self._vars else np.zeros(0, dtype=np.int64)
        vals = np.concatenate(self._vals) if self._vals else np.zeros(0)
        A = sparse.csc_matrix((vals, (rows, cols)), shape=(self.n * T, n_vars))
        # Structural zeros (zero Jacobian entries, cancelled terms) would enter CLARABEL's KKT pattern.
        A.eliminate_zeros()
        a, b = np.triu_indices(self.k)
        C = self.constant[:, a, b] * np.where(a == b, 1.0, _SQRT2)[None, :]
        order = np.argsort(_triangle_index(a, b))
        return A, -C[:, order].ravel()

    def value(self, x, n_vars):
        """The ``N`` matrices ``F_j(x)`` (for checks: the LMI holds when their eigenvalues are <= 0)."""
        A, b = self.coefficients(n_vars)
        s = A @ np.asarray(x, dtype=float) - b  # = svec(F(x))
        T = self.k * (self.k + 1) // 2
        a, c = np.triu_indices(self.k)
        pos = _triangle_index(a, c)
        s = s.reshape(self.n, T)[:, pos] / np.where(a == c, 1.0, _SQRT2)
        F = np.zeros((self.n, self.k, self.k))
        F[:, a, c] = s
        F[:, c, a] = s
        return F


@dataclass(frozen=True)
class ConicSolution:
    """What :meth:`DirectClarabel.solve` returned: the classified outcome and the decision vector (or None)."""

    outcome: object
    x: np.ndarray | None


class DirectClarabel:
    """A semidefinite program built for CLARABEL's own API: variables, LMI stacks, ``min c^T x``.

    Examples
    --------
    >>> import numpy as np
    >>> prob = DirectClarabel()
    >>> P = prob.symmetric(2)
    >>> lmi = prob.lmi(1, 2)  # P >= I, i.e. I - P <= 0
    >>> lmi.add_variable(0, P, -1.0)
    >>> lmi.add_constant(0, 0, np.eye(2))
    >>> sol = prob.solve({P.index[0, 0]: 1.0, P.index[1, 1]: 1.0})
    >>> sol.outcome.status, np.round(P.value(sol.x), 6).tolist()
    ('optimal', [[1.0, 0.0], [0.0, 1.0]])
    """

    def __init__(self):
        self.n_vars = 0
        self.lmis = []
        self._nonneg = []

    def scalar(self, nonneg=False):
        """A new scalar variable's index (``x[i] >= 0`` if ``nonneg``)."""
        i = self.n_vars
        self.n_vars += 1
        if nonneg:
            self._nonneg.append(i)
        return i

    def symmetric(self, q):
        """A new symmetric ``q x q`` matrix variable."""
        P = SymmetricVariable(self.n_vars, q)
        self.n_vars += P.size
        return P

    def lmi(self, n_copies, size):
        """A new stack of ``n_copies`` LMIs ``F_j(x) <= 0`` of ``size x size`` (fill it with its ``add_*``)."""
        stack = LMIStack(n_copies, size)
        self.lmis.append(stack)
        return stack

    def data(self, objective):
        """CLARABEL's ``(q, A, b, cones)`` for ``min sum objective[i] x[i]``."""
        import clarabel
        from scipy import sparse

        c = np.zeros(self.n_vars)
        for i, w in objective.items():
            c[int(i)] += float(w)
        blocks, rhs, cones = [], [], []
        if self._nonneg:
            idx = np.asarray(self._nonneg)
            blocks.append(sparse.csc_matrix((-np.ones(idx.size), (np.arange(idx.size), idx)), (idx.size, self.n_vars)))
            rhs.append(np.zeros(idx.size))
            cones.append(clarabel.NonnegativeConeT(int(idx.size)))
        for stack in self.lmis:
            A, b = stack.coefficients(self.n_vars)
            blocks.append(A)
            rhs.append(b)
            cones.extend(clarabel.PSDTriangleConeT(stack.k) for _ in range(stack.n))
        return c, sparse.vstack(blocks, format="csc"), np.concatenate(rhs), cones

    def solve(self, objective, solver_params=None):
        """Solve; the status is classified by :func:`mimopi._solver.solve_clarabel` (only "optimal" has an x)."""
        from .._solver import solve_clarabel

        c, A, b, cones = self.data(objective)
        outcome, x = solve_clarabel(c, A, b, cones, solver_params)
        return ConicSolution(outcome, x if outcome.accepted else None)


__all__ = ["DirectClarabel", "LMIStack", "SymmetricVariable", "ConicSolution"]
