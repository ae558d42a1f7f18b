"""Polytopes of the closed loop's velocity-form matrices, and the exact gamma of a storage at their vertices."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._closedloop import velocity_form
from ..exceptions import InputError


@dataclass(frozen=True, eq=False)
class JacobianVertices:
    """Vertices of a polytope of velocity-form matrices: ``A_i(K) = D1_i + D2_i K``.

    Attributes
    ----------
    D1, D2 : ndarray (V, q, q), (V, q, m)
    entries : tuple of dict
        The varying entries: matrix ("D1"/"D2"), row, column, lo, hi.
    sound : bool
        True only if the entry ranges are bounded over the continuous region
        (not just sampled).
    method : str
    """

    D1: np.ndarray
    D2: np.ndarray
    entries: tuple
    sound: bool
    method: str

    def to_dict(self):
        return {
            "n_vertices": int(self.D1.shape[0]),
            "entries": list(self.entries),
            "sound": self.sound,
            "method": self.method,
        }


def _box_vertices(lo, hi, base, varying, max_entries):
    """The ``2**k`` corners of the box of the ``k`` varying flat entries (the others at ``base``).

    Vertex ``v`` takes ``hi`` at entry ``varying[b]`` where bit ``b`` of ``v`` is set, else ``lo``.
    """
    k = varying.size
    if k > max_entries:
        raise InputError(
            f"region: {k} Jacobian entries vary over the region ({2**k} vertices); at most {max_entries} are supported"
        )
    bits = (np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1
    verts = np.tile(base, (2**k, 1))
    verts[:, varying] = np.where(bits == 1, hi[varying], lo[varying])
    return verts


def _entry_records(varying, lo, hi, c1, m):
    """The :attr:`JacobianVertices.entries` of flat indices into ``[vec(D1 part) (c1 x c1), vec(D2 part) (. x m)]``."""
    out = []
    for idx in varying:
        matrix, row, col = (
            ("D1", idx // c1, idx % c1) if idx < c1 * c1 else ("D2", (idx - c1 * c1) // m, (idx - c1 * c1) % m)
        )
        out.append({"matrix": matrix, "row": int(row), "col": int(col), "lo": float(lo[idx]), "hi": float(hi[idx])})
    return tuple(out)


def jacobian_vertices(plant, region, u_samples=5, max_entries=12):
    """The box of the ranges of the varying entries of ``(D1, D2)``, as vertices.

    The ranges are **sampled**: taken over the region's grid (and, if the
    region has a ``u_box``, a ``u_samples``-per-input grid of it), so the
    polytope contains every sampled closed-loop matrix but is not proven to
    contain the matrices between samples (``sound=False``). Entries that do not
    vary keep their value.

    Parameters
    ----------
    plant : Plant
    region : Box
    u_samples : int
        Points per input of the ``u_box`` grid.
    max_entries : int
        At most this many varying entries (2**k vertices).

    Returns
    -------
    JacobianVertices
    """
    e = np.vstack([region.grid(), np.zeros((1, plant.n))])
    if region.u_box is None:
        D1, D2 = velocity_form(plant, e)
        where = "the region grid"
    else:
        u_axes = [np.linspace(a, b, u_samples) if b > a else np.array([a]) for a, b in zip(*region.u_box)]
        u = np.stack([m.reshape(-1) for m in np.meshgrid(*u_axes, indexing="ij")], axis=-1)
        ee = np.repeat(e, u.shape[0], axis=0)
        uu = np.tile(u, (e.shape[0], 1))
        D1, D2 = velocity_form(plant, ee, uu)
        where = f"the region grid x a {u_samples}-per-input grid of u_box"
    q, m = plant.q, plant.m
    flat = np.concatenate([D1.reshape(D1.shape[0], -1), D2.reshape(D2.shape[0], -1)], axis=1)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    scale = max(1.0, float(np.abs(flat).max()))
    varying = np.nonzero(hi - lo > 1e-12 * scale)[0]
    verts = _box_vertices(lo, hi, flat[0], varying, max_entries)
    return JacobianVertices(
        D1=verts[:, : q * q].reshape(-1, q, q),
        D2=verts[:, q * q :].reshape(-1, q, m),
        entries=_entry_records(varying, lo, hi, q, m),
        sound=False,
        method=f"sampled ranges on {where} ({e.shape[0]} error samples)",
    )


def cell_vertices(plant, bounds, max_vertices=1024):
    """Vertices of the per-cell boxes of a :class:`~mimopi.JacobianBounds`: every varying entry a coordinate.

    In each cell of the bounds' partition the ``2^k`` corners of the box of its
    ``k`` varying entries; together they span a polytope (``A_i(K) = D1_i +
    D2_i K``, affine in K) that contains every ``A_K(e, u)`` of the region, for
    every K -- what a synthesis over K needs (the levels' own polytope may fix
    some entries for a given K).

    Parameters
    ----------
    plant : Plant
    bounds : JacobianBounds
    max_vertices : int
        Refuse more vertices than this (an InputError naming the region).

    Returns
    -------
    JacobianVertices
    """
    n, m, q = plant.n, plant.m, plant.q
    D1s, D2s = [], []
    for lo, hi in zip(bounds.cell_lo, bounds.cell_hi):
        varying = np.nonzero(hi > lo)[0]
        vals = _box_vertices(lo, hi, 0.5 * (lo + hi), varying, int(np.log2(max_vertices)))
        D1 = np.zeros((vals.shape[0], q, q))
        D1[:, :n, :n] = vals[:, : n * n].reshape(-1, n, n)
        D1[:, n:, :n] = bounds.integral_outputs
        D2 = np.zeros((vals.shape[0], q, m))
        D2[:, :n, :] = vals[:, n * n :].reshape(-1, n, m)
        D1s.append(D1)
        D2s.append(D2)
    D1, D2 = np.concatenate(D1s), np.concatenate(D2s)
    if D1.shape[0] > max_vertices:
        raise InputError(f"region: {D1.shape[0]} vertices over the cells of the partition; at most {max_vertices}")
    lo = np.concatenate([bounds.J_e_lo.reshape(-1), bounds.J_u_lo.reshape(-1)])
    hi = np.concatenate([bounds.J_e_hi.reshape(-1), bounds.J_u_hi.reshape(-1)])
    return JacobianVertices(
        D1=D1,
        D2=D2,
        entries=_entry_records(np.nonzero(hi > lo)[0], lo, hi, n, m),
        sound=bool(bounds.sound),
        method=f"corners of the entry ranges of {bounds.cell_lo.shape[0]} cell(s) ({bounds.method} bounds)",
    )


def sound_jacobian_vertices(plant, region, max_entries=12, **bound_options):
    """Vertices of the box of **sound** ranges of the varying Jacobian entries (the default of ``method="lmi"``).

    The ranges come from :func:`mimopi.jacobian_bounds` (interval arithmetic through the plant's
    code, or a bound the user stated), so every ``A_K(e, u)`` on the region (and its ``u_box``) is
    a convex combination of the vertices; where a range rests on samples instead, ``sound`` is False.
    ``bound_options`` pass through to ``jacobian_bounds`` (``method``, ``u_samples``, ...).
    """
    from .._bounds._jacobian import jacobian_bounds

    jb = jacobian_bounds(plant, region, **bound_options)
    if jb.failed:
        raise InputError(
            f"region: the bounds of {', '.join(jb.failed)} failed their check; pass vertices=jacobian_vertices "
            "(sampled ranges, not sound) or refine the region's samples"
        )
    n, m, q = plant.n, plant.m, plant.q
    lo = np.concatenate([jb.J_e_lo.reshape(-1), jb.J_u_lo.reshape(-1)])
    hi = np.concatenate([jb.J_e_hi.reshape(-1), jb.J_u_hi.reshape(-1)])
    varying = np.nonzero(hi > lo)[0]
    vals = _box_vertices(lo, hi, 0.5 * (lo + hi), varying, max_entries)
    nv = vals.shape[0]
    D1 = np.zeros((nv, q, q))
    D1[:, :n, :n] = vals[:, : n * n].reshape(-1, n, n)
    D1[:, n:, :n] = plant.integral_outputs
    D2 = np.zeros((nv, q, m))
    D2[:, :n, :] = vals[:, n * n :].reshape(-1, n, m)
    # J_e / J_u entries sit at the same (row, col) in D1 / D2, so the records index by n.
    return JacobianVertices(
        D1=D1,
        D2=D2,
        entries=_entry_records(varying, lo, hi, n, m),
        sound=bool(jb.sound),
        method=f"sound ranges ({jb.method}) from mimopi.bounds.jacobian_bounds",
    )


def vertex_gamma(D1, D2, K, P, G, S=None):
    """The smallest gamma with ``[[A_i^T P + P A_i + S^T S, P G], [G^T P, -gamma^2 I]] <= 0`` at every vertex.

    Exact for fixed ``P`` (no solver): ``gamma_i^2 = lambda_max(G^T P Q_i^-1 P G)``
    with ``Q_i = -(A_i^T P + P A_i + S^T S)``; ``inf`` if some ``Q_i`` is not positive
    definite. ``S`` is the output map of the gain (default the identity; ``diag(I, W_z)``
    with weights, and then ``G`` is ``G W_w^-1``). Returns (gamma, per-vertex gammas).

    Examples
    --------
    Scalar loop ``s' = -2 s + w`` with ``P = 1/2``: ``gamma = 1/2``.

    >>> import numpy as np
    >>> from mimopi._tuning import vertex_gamma
    >>> g, per = vertex_gamma(np.array([[[-2.0]]]), np.zeros((1, 1, 1)), np.zeros((1, 1)), np.array([[0.5]]), np.eye(1))
    >>> print(round(g, 12))
    0.5
    """
    A = D1 + D2 @ K
    P = 0.5 * (P + P.T)
    q = P.shape[0]
    Q = -(np.swapaxes(A, -1, -2) @ P + P @ A + (np.eye(q) if S is None else S.T @ S))
    Q = 0.5 * (Q + np.swapaxes(Q, -1, -2))
    per = np.full(A.shape[0], np.inf)
    for i, Qi in enumerate(Q):  # a handful of vertices
        try:
            Lc = np.linalg.cholesky(Qi)
        except np.linalg.LinAlgError:
            continue
        Z = np.linalg.solve(Lc, P @ G)
        per[i] = float(np.sqrt(max(np.linalg.eigvalsh(Z.T @ Z)[-1], 0.0)))
    return float(per.max()), per


__all__ = ["cell_vertices", "JacobianVertices", "jacobian_vertices", "sound_jacobian_vertices", "vertex_gamma"]
