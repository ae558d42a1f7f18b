"""Polytopes of closed-loop matrices built from Jacobian bounds: one gain (certify) or a stack (certify_many)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._closedloop import compose
from .._validation import as_positive_float, as_positive_int
from ..exceptions import InputError
from ._grid import entry_labels
from ._options import DEFAULT_MAX_VERTICES

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class Polytope:
    """A polytope of closed-loop matrices containing every ``A_K(e, u)`` on the box, for one gain.

    Every ``A_K(e, u)`` equals a convex combination of ``vertices`` plus a
    matrix ``dA`` of spectral norm at most ``residual`` (the entries absorbed
    into a norm bound instead of being vertex coordinates, and rounding) and,
    entry by entry, ``|dA| <= residual_matrix`` (the same perturbations bounded
    per entry: much tighter for badly scaled matrices; None when not known).

    Attributes
    ----------
    vertices : ndarray (nv, q, q)
    residual : float
        Spectral-norm bound of ``dA``.
    vertex_entries : tuple of str
        The entries that are vertex coordinates (in some cell).
    absorbed : tuple of (str, float, str)
        The entries bounded in norm instead: label, largest norm bound, why
        ("negligible" or the vertex cap).
    n_cells : int
        Cells of the partition (each contributes its vertices).
    residual_matrix : ndarray (q, q) or None
        Entry-wise bound of ``dA``.
    sampled : bool
        The vertices are the grid samples themselves (the paper's sampled
        supremum, ``bounds="grid"``), not a hull of anything.
    assumptions : tuple of str
        What the polytope relies on beyond the entries' ranges (e.g. how its parameters were bounded).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> poly = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"]).polytope(K_STAR.K)
    >>> poly.n_vertices, poly.vertex_entries, poly.exact
    (2, ('J_e[1,1]',), False)
    """

    vertices: np.ndarray
    residual: float
    vertex_entries: tuple
    absorbed: tuple
    n_cells: int = 1
    residual_matrix: np.ndarray | None = None
    sampled: bool = False
    assumptions: tuple = ()

    @classmethod
    def of_samples(cls, A):
        """The grid samples taken as the vertices: the paper's sampled supremum (no bound, no residual).

        Parameters
        ----------
        A : ndarray (N, q, q)
            ``A_K`` at the N grid points.

        Returns
        -------
        Polytope
            ``vertices = A``, ``residual = 0`` and ``sampled = True``.
        """
        return cls(vertices=A, residual=0.0, vertex_entries=("grid samples",), absorbed=(), sampled=True)

    @property
    def n_vertices(self):
        """Number of vertices ``nv``."""
        return int(self.vertices.shape[0])

    @property
    def exact(self):
        """Every ``A_K(e, u)`` considered is a vertex, formed as the level forms it: nothing varies between them."""
        return self.sampled or (not self.vertex_entries and not self.absorbed)

    def norm_note(self):
        """What is bounded in norm instead of as vertex coordinates, for a certificate's reason ("" when nothing is).

        Returns
        -------
        str
            ``"; bounded in norm: <what> (norm <size>), ..."``, entries below the negligible threshold left out.
        """
        parts = [f"{label} ({why}, norm {w:.3g})" for label, w, why in self.absorbed if why != "negligible"]
        return "; bounded in norm instead of as vertex coordinates: " + ", ".join(parts) if parts else ""

    def to_dict(self):
        """JSON-ready summary (vertex count, cells, which entries are vertices and which are absorbed, residual).

        Returns
        -------
        dict
            ``{"n_vertices", "grid": True}`` for sampled vertices; else ``n_vertices``, ``n_cells``,
            ``vertex_entries``, ``absorbed`` (entry, norm bound, why), ``residual`` and ``residual_matrix``.
            The vertices themselves are left out.
        """
        if self.sampled:
            return {"n_vertices": self.n_vertices, "grid": True}
        return {
            "n_vertices": self.n_vertices,
            "n_cells": int(self.n_cells),
            "vertex_entries": list(self.vertex_entries),
            "absorbed": [{"entry": a, "norm_bound": float(w), "why": why} for a, w, why in self.absorbed],
            "residual": float(self.residual),
            "residual_matrix": None if self.residual_matrix is None else self.residual_matrix.tolist(),
        }


@dataclass(frozen=True, eq=False)
class PolytopeGroup:
    """The polytopes of the gains ``K[index]`` (a group sharing its vertex coordinates), stacked.

    ``vertices`` (k, nv, q, q), ``residual`` (k,) and ``residual_matrix``
    (k, q, q) or None, as :class:`Polytope` has them for one gain.
    """

    index: np.ndarray
    vertices: np.ndarray
    residual: np.ndarray
    residual_matrix: np.ndarray | None = None


class PolytopeMethod:
    """How a polytope containing every ``A_K(e, u)`` is built from :class:`JacobianBounds`.

    :meth:`prepare` returns the K-independent part (a :class:`PreparedPolytope`:
    arrays only, picklable, so batches can ship it to worker processes);
    :meth:`build` is one gain's :class:`Polytope`. Instances are compared by
    value: make subclasses frozen dataclasses. The sound levels take one as
    their ``polytope`` option (default :class:`BoxPolytope`).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> uav = uav_guidance()
    >>> prepared = mp.BoxPolytope().prepare(mp.jacobian_bounds(uav, REGIONS["Omega1"]))
    >>> [g.vertices.shape for g in prepared.groups(K_STAR.K[None])]
    [(1, 2, 4, 4)]
    >>> c = mp.certify(uav, K_STAR, REGIONS["Omega1"], level="lyapunov", polytope=mp.BoxPolytope(max_vertices=1))
    >>> c.details["polytope"]["absorbed"][0]["why"]
    'vertex cap max_vertices=1'
    """

    def prepare(self, bounds, plant=None):  # pragma: no cover - interface
        """The part of the construction that does not depend on the gains.

        Parameters
        ----------
        bounds : JacobianBounds
            Per-cell ranges of the entries of ``J_e`` and ``J_u`` over the region (and input box).
        plant : Plant, optional
            The plant the bounds are of (a method that bounds more than the entries' ranges runs its code).

        Returns
        -------
        PreparedPolytope
            Arrays only (picklable); its ``groups(K)`` gives the polytopes of a stack of gains and its
            ``polytope(K)`` one gain's :class:`Polytope`.
        """
        raise NotImplementedError

    def build(self, bounds, K, plant=None):
        """The :class:`Polytope` of one gain: ``prepare(bounds, plant).polytope(K)``.

        Parameters
        ----------
        bounds : JacobianBounds
            Per-cell ranges of the Jacobian entries.
        K : array_like (m, q)
            Stacked gains ``[K_P, K_I]``.
        plant : Plant, optional
            Passed to :meth:`prepare`.

        Returns
        -------
        Polytope
            Contains every ``A_K(e, u) = D_1 + D_2 K`` with ``(e, u)`` in the bounds' box.
        """
        return self.prepare(bounds, plant).polytope(np.asarray(K, dtype=float))


class PreparedPolytope:
    """The K-independent part of a :class:`PolytopeMethod` for one :class:`JacobianBounds`.

    Attributes ``n_vertices`` (the most vertices a gain can get: it sizes the
    batches' chunks) and ``exact`` (:attr:`Polytope.exact` for every gain).
    """

    n_vertices = 0
    exact = False

    def groups(self, K):  # pragma: no cover - interface
        """A list of :class:`PolytopeGroup` covering the gains ``K`` (NK, m, q)."""
        raise NotImplementedError

    def polytope(self, K):  # pragma: no cover - interface
        """The :class:`Polytope` of one gain ``K`` (m, q), equal to its group's bit for bit."""
        raise NotImplementedError


@dataclass(frozen=True)
class BoxPolytope(PolytopeMethod):
    """The box of entry ranges per cell, at most ``max_vertices`` vertices in all, the rest bounded in norm.

    In each cell of the bounds' partition, the entries that vary are vertex
    coordinates (``2^k`` vertices) in decreasing order of their effect on
    ``A_K`` (radius times the norm of their direction in ``D1 + D2 K``), up to
    the cell's share of ``max_vertices``; the others, and those whose effect is
    below ``negligible * max(1, ||A_center||)``, are fixed at their midpoint and
    bounded in norm (:attr:`Polytope.residual`, with the rounding of forming
    ``D1 + D2 K``) -- sound but conservative. Which entries are vertex
    coordinates depends on K.

    Parameters
    ----------
    max_vertices : int
        Cap on the vertices over all cells (at least the number of cells).
    negligible : float
        Relative effect below which an entry is not a vertex coordinate.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> jb = mp.jacobian_bounds(uav_guidance(), REGIONS["Omega1"])
    >>> mp.BoxPolytope(max_vertices=64).build(jb, K_STAR.K).n_vertices
    2
    """

    max_vertices: int = DEFAULT_MAX_VERTICES
    negligible: float = 1e-12

    def __post_init__(self):
        object.__setattr__(self, "max_vertices", as_positive_int(self.max_vertices, "max_vertices"))
        object.__setattr__(self, "negligible", as_positive_float(self.negligible, "negligible", strict=False))

    def prepare(self, bounds, plant=None):
        """Per cell the entries' ranges, midpoints and radii, and the vertex coordinates allowed per cell.

        Parameters
        ----------
        bounds : JacobianBounds
            Per-cell ranges of the Jacobian entries.
        plant : Plant, optional
            Not used (the entries' ranges are all a box needs).

        Returns
        -------
        CellBoxes
            The prepared polytope; each cell may have ``2^kmax`` vertices with
            ``kmax = floor(log2(max_vertices // n_cells))``.

        Raises
        ------
        InputError
            ``max_vertices`` is smaller than the number of cells.
        """
        lo, hi = bounds.cell_lo, bounds.cell_hi
        n_cells = lo.shape[0]
        if n_cells > self.max_vertices:
            raise InputError(f"max_vertices: {self.max_vertices} is fewer than the {n_cells} cells of the partition")
        mid = 0.5 * (lo + hi)
        return CellBoxes(
            lo=lo,
            hi=hi,
            mid=mid,
            rad=np.nextafter(np.maximum(hi - mid, mid - lo), np.inf),
            varying=hi > lo,
            kmax=int(np.floor(np.log2(self.max_vertices // n_cells))),
            C=np.array(bounds.integral_outputs, dtype=float),
            n=bounds.n,
            m=bounds.m,
            max_vertices=self.max_vertices,
            negligible=self.negligible,
        )


@dataclass(frozen=True, eq=False)
class _CellChoice:
    """Which varying entries of one cell are vertex coordinates, for a stack of gains (sorted by impact)."""

    var: np.ndarray  # (nvar,) the cell's varying entries
    order: np.ndarray  # (NK, nvar) positions in var, by decreasing impact (stable)
    impact: np.ndarray  # (NK, nvar) in that order
    pick: np.ndarray  # (NK, nvar) vertex coordinate
    small: np.ndarray  # (NK, nvar) negligible
    residual: np.ndarray  # (NK,) sum of the impacts not picked, in that order


@dataclass(frozen=True, eq=False)
class CellBoxes(PreparedPolytope):
    """:class:`BoxPolytope` prepared for one :class:`JacobianBounds`: per cell the ranges, centres, radii.

    ``lo``, ``hi``, ``mid``, ``rad``, ``varying`` are (n_cells, E) with
    E = n*n + n*m (row-major ``J_e`` then ``J_u``); ``kmax`` is the vertex
    coordinates allowed per cell.
    """

    lo: np.ndarray
    hi: np.ndarray
    mid: np.ndarray
    rad: np.ndarray
    varying: np.ndarray
    kmax: int
    C: np.ndarray
    n: int
    m: int
    max_vertices: int
    negligible: float

    @property
    def n_vertices(self):
        return int(sum(2 ** min(self.kmax, int(v.sum())) for v in self.varying))

    @property
    def exact(self):
        return not self.varying.any()

    def _split(self, vals):
        nn = self.n * self.n
        return vals[..., :nn].reshape(vals.shape[:-1] + (self.n, self.n)), vals[..., nn:].reshape(
            vals.shape[:-1] + (self.n, self.m)
        )

    def _choices(self, K):
        """Per cell, the :class:`_CellChoice` of every gain (None for a cell where nothing varies)."""
        NK, n, nn = K.shape[0], self.n, self.n * self.n
        direction = np.concatenate([np.ones((NK, nn)), np.tile(np.linalg.norm(K, axis=2), (1, n))], axis=1)
        out = []
        for c in range(self.lo.shape[0]):
            var = np.nonzero(self.varying[c])[0]
            if var.size == 0:
                out.append(None)
                continue
            Je, Ju = self._split(self.mid[c][None])
            A_c = compose(Je, Ju, self.C, K)[:, 0]
            scale = np.maximum(1.0, np.linalg.svd(A_c, compute_uv=False).max(axis=-1, initial=0))
            impact = (self.rad[c][None] * direction)[:, var]
            # Decreasing impact (a stable sort): the first kmax non-negligible entries are vertex
            # coordinates, the others' impacts are summed in that order.
            order = np.argsort(-impact, axis=1, kind="stable")
            imp = np.take_along_axis(impact, order, axis=1)
            small = ~(imp > self.negligible * scale[:, None])
            pick = ~small & (np.arange(var.size)[None] < self.kmax)
            res = np.zeros(NK)
            for j in range(var.size):
                res = res + np.where(pick[:, j], 0.0, imp[:, j])
            out.append(_CellChoice(var, order, imp, pick, small, res))
        return out

    def groups(self, K):
        K = np.asarray(K, dtype=float)
        return self._groups(K, self._choices(K))

    def _groups(self, K, choices):
        NK, E = K.shape[0], self.lo.shape[1]
        n_cells = self.lo.shape[0]
        chosen = np.zeros((NK, n_cells, E), dtype=bool)
        for c, ch in enumerate(choices):
            if ch is not None:
                rows = np.nonzero(ch.pick)
                chosen[rows[0], c, ch.var[ch.order[rows]]] = True
        if NK == 1:  # one gain, one group (np.unique would cost more than the rest)
            sig, group = chosen.reshape(1, -1), np.zeros(1, dtype=int)
        else:
            sig, group = np.unique(chosen.reshape(NK, -1), axis=0, return_inverse=True)
            group = group.reshape(-1)
        return [
            self._group(K, np.nonzero(group == g)[0], sig[g].reshape(n_cells, E), choices) for g in range(sig.shape[0])
        ]

    def _group(self, K, idx, chosen, choices):
        """The polytopes of the gains ``K[idx]``, whose vertex coordinates are ``chosen`` (n_cells, E)."""
        Kg, absK = K[idx], np.abs(K[idx])
        E, m, p = self.lo.shape[1], self.m, self.C.shape[0]
        V_parts, residual, E_all = [], np.zeros(idx.size), None
        for c, ch in enumerate(choices):
            ks = np.nonzero(chosen[c])[0]  # ascending
            nv = 2**ks.size
            vals = np.broadcast_to(self.mid[c], (nv, E)).copy()
            bits = (np.arange(nv)[:, None] >> np.arange(ks.size)[None, :]) & 1
            for col, k in enumerate(ks):
                vals[:, k] = np.where(bits[:, col] == 1, self.hi[c][k], self.lo[c][k])
            Je, Ju = self._split(vals)
            V_parts.append(compose(Je, Ju, self.C, Kg))
            # Rounding of D1 + D2 K (m products and sums per entry).
            D2K_abs = np.abs(Ju)[None] @ absK[:, None]
            rounding = (m + 2) * _EPS * np.linalg.norm(D2K_abs, axis=(-2, -1)).max(axis=1, initial=0.0)
            rounding = rounding + 2 * _EPS * float(np.linalg.norm(Je, axis=(-2, -1)).max(initial=0.0))
            absorbed_res = np.zeros(idx.size) if ch is None else ch.residual[idx]
            residual = np.maximum(residual, absorbed_res + rounding)
            absorbed = self.varying[c] & ~chosen[c]
            E_c = _residual_matrix(Kg, absorbed, self.rad[c], Je, Ju, p)
            E_all = E_c if E_all is None else np.maximum(E_all, E_c)
        V = V_parts[0] if len(V_parts) == 1 else np.concatenate(V_parts, axis=1)
        return PolytopeGroup(idx, V, np.nextafter(residual, np.inf), np.nextafter(E_all, np.inf))

    def polytope(self, K):
        K = np.asarray(K, dtype=float)[None]
        choices = self._choices(K)
        group = self._groups(K, choices)[0]
        labels = entry_labels(self.n, self.m)
        absorbed, vertex_labels = {}, set()
        for ch in choices:
            if ch is None:
                continue
            for j in range(ch.var.size):
                k, impact = int(ch.var[ch.order[0, j]]), float(ch.impact[0, j])
                if ch.pick[0, j]:
                    vertex_labels.add(labels[k])
                    continue
                why = "negligible" if ch.small[0, j] else f"vertex cap max_vertices={self.max_vertices}"
                prev = absorbed.get(labels[k])
                if prev is None or prev[0] < impact or (prev[1] == "negligible" and why != "negligible"):
                    absorbed[labels[k]] = (max(impact, prev[0] if prev else 0.0), why)
        return Polytope(
            vertices=group.vertices[0],
            residual=float(group.residual[0]),
            vertex_entries=tuple(lb for lb in labels if lb in vertex_labels),
            absorbed=tuple((lb, w, why) for lb, (w, why) in absorbed.items()),
            n_cells=self.lo.shape[0],
            residual_matrix=group.residual_matrix[0],
        )


def _residual_matrix(K, absorbed, rad, Je, Ju, p):
    """Entry-wise bound of ``A_K(e, u)`` minus its point of the vertex hull, for a stack of gains.

    Parameters
    ----------
    K : array (NK, m, q)
    absorbed : bool array (n*n + n*m,)
        Entries bounded in norm instead of as vertex coordinates (fixed at their midpoint).
    rad : array (n*n + n*m,)
        Their radii.
    Je, Ju : arrays (nv, n, n), (nv, n, m)
        The cell's vertex Jacobians (for the rounding of ``D1 + D2 K``).
    p : int
        Rows of the integral outputs.

    Returns
    -------
    ndarray (NK, q, q)
        An absorbed ``J_e[i, j]`` moves ``A[i, j]`` by at most its radius, an absorbed
        ``J_u[i, j]`` moves row i by at most its radius times ``|K[j, :]|``; forming
        ``D1 + D2 K`` rounds each entry by at most ``(m + 2) eps (|J_u| |K|) + 2 eps |J_e|``.
    """
    NK, m, q = K.shape
    n = Je.shape[-1]
    nn = n * n
    dJe = np.where(absorbed[:nn], rad[:nn], 0.0).reshape(n, n)
    dJu = np.where(absorbed[nn:], rad[nn:], 0.0).reshape(n, m)
    absK = np.abs(K)
    top = dJu[None] @ absK
    top[:, :, :n] += dJe
    rnd = (m + 2) * _EPS * (np.abs(Ju)[None] @ absK[:, None]).max(axis=1, initial=0.0)
    rnd[:, :, :n] += 2 * _EPS * np.abs(Je).max(axis=0, initial=0.0)
    E = np.zeros((NK, n + p, q))
    E[:, :n, :] = top + rnd
    return E
