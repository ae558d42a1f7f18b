"""Polytopes that keep the coupling of the Jacobian entries: vertices in the space of a few parameters.

:class:`ParameterPolytope` builds ``A_K`` at the ``2^r`` corners of each cell's box of parameters
(``J = J_0 + sum_k theta_k E_k + R``, :mod:`mimopi._bounds._parameterisation`), keeps the corners
that are vertices of their convex hull, and bounds the residual ``R`` in norm; :class:`AutoPolytope`
(the sound levels' default) takes it where it is the tighter description and :class:`BoxPolytope`
elsewhere. docs/levels.md explains the choice.
"""

from __future__ import annotations

import dataclasses
import itertools
import weakref
from dataclasses import dataclass, field

import numpy as np

from .._affine import NUMPY_ULPS
from .._closedloop import compose
from .._interval import IntervalError
from .._jacobian_parameters import ParameterBasis
from .._validation import as_positive_float, as_positive_int, check_choice
from ..exceptions import InputError
from ._grid import split_points
from ._options import DEFAULT_MAX_PARAMETER_VERTICES, DEFAULT_MAX_VERTICES
from ._parameterisation import (
    COORDINATES,
    DEFAULT_AFFINE_BUDGET,
    DEFAULT_MAX_PARAMETERS,
    SPREAD_FLOOR,
    automatic_basis,
    box_entry_forms,
    parameter_ranges,
)
from ._polytope import BoxPolytope, Polytope, PolytopeGroup, PolytopeMethod, PreparedPolytope, _residual_matrix

_EPS = 2.0**-52

#: Where the parameters come from: the plant's declaration, a sympy plant's expressions, or the sampled span.
PARAMETER_SOURCES = ("auto", "declared", "symbolic", "span")

#: How the parameterised polytope's ranges are bounded (an assumption of every certificate that uses it).
AFFINE_ASSUMPTION = (
    "the parameters' ranges and the residual bound come from outward-rounded affine arithmetic on the plant's code "
    f"(numpy's elementary functions assumed accurate to {NUMPY_ULPS} ulp)"
)

#: A corner is left out of the vertices only if it lies this far inside every facet of their hull (unit spans).
HULL_MARGIN = 1e-9

#: Above this many varying parameters the hull of the corners is not computed (qhull's cost grows
#: exponentially with the dimension); the corners that lie inside another cell's box are still dropped.
QHULL_MAX_DIMENSION = 6

#: An entry whose range is narrower than this fraction of the widest one does not count as varying.
VARYING_RTOL = 1e-9

#: AutoPolytope takes the parameters only when what they leave out is at most this fraction of the variation.
THIN_RESIDUAL = 0.05


@dataclass(frozen=True, eq=False)
class ParameterisedPolytope(Polytope):
    """A :class:`~mimopi.Polytope` whose vertices are corners of boxes of a few parameters.

    Every ``A_K(e, u)`` equals a convex combination of ``vertices`` (``A_K`` at the corners of the
    cells' boxes of ``theta``, for ``J = J_0 + sum_k theta_k E_k + R``) plus a matrix ``dA`` bounded
    by ``residual`` in spectral norm and by ``residual_matrix`` entry by entry (the residual ``R``,
    parameters moved into it by the vertex cap, rounding).

    Attributes
    ----------
    vertices : ndarray (nv, q, q)
    residual : float
        Spectral-norm bound of ``dA``.
    vertex_entries : tuple of str
        The parameters' labels.
    absorbed : tuple of (str, float, str)
        ``("residual", norm bound, why)``: why is "negligible" when only rounding is left out.
    n_cells : int
        Cells of the partition.
    residual_matrix : ndarray (q, q)
        Entry-wise bound of ``dA``.
    sampled : bool
        Always False.
    assumptions : tuple of str
        Which parameterisation, and how its ranges were bounded.
    parameters : dict
        ``source`` ("declared", "symbolic" or "span"), ``r``, ``labels``, ``exact``, the vertex
        counts (``corners``, ``kept_on_hull``), ``moved_to_residual`` (by the vertex cap), the
        ``residual`` norm in the entries' units, and for "span" the rank, singular values, the
        ``coordinates`` used and, when chosen automatically, both orientations' ``excursions``.

    Examples
    --------
    >>> import mimopi as mp
    >>> tank = mp.examples.quadruple_tank()
    >>> poly = mp.ParameterPolytope().build(mp.jacobian_bounds(tank, tank.default_region), tank.reference_gains.K, tank)
    >>> poly.n_vertices, poly.parameters["source"], poly.parameters["r"]
    (16, 'declared', 4)
    """

    parameters: dict = field(default_factory=dict)

    def to_dict(self):
        out = super().to_dict()
        out["parameters"] = dict(self.parameters)
        return out


@dataclass(frozen=True)
class ParameterPolytope(PolytopeMethod):
    """Vertices at the corners of per-cell boxes of a few parameters that keep the coupling of the entries.

    ``J(e, u) = J_0 + sum_k theta_k(e, u) E_k + R(e, u)`` with ``r <= max_parameters`` parameters.
    Each cell's box of ``theta`` and bound of ``|R|`` come from affine arithmetic through the plant's
    code on ``budget`` sub-boxes (sound: every ``theta(e, u)`` of the cell lies in its box); ``A_K`` is
    affine in ``theta``, so every ``A_K(e, u)`` lies in the hull of ``A_K`` at the corners plus a
    matrix bounded entry-wise by ``|R|`` through ``D_1 + D_2 K``. Corners inside the hull of the
    others are dropped (they add nothing to the LMI). When the vertices still exceed
    ``max_vertices``, the parameters of least effect are fixed at their midpoints and their range
    joins the residual (the certificate's reason says so).

    Parameters
    ----------
    parameters : {"auto", "declared", "symbolic", "span"}
        ``"declared"``: the plant's ``parameters`` (:class:`~mimopi.JacobianParameters`);
        ``"symbolic"``: a sympy plant's distinct nonlinear sub-expressions; ``"span"``: the span of
        the sampled Jacobian variations (SVD); ``"auto"``: the first of these that applies (symbolic
        only when it needs at most ``max_parameters``).
    max_parameters : int
        At most this many parameters (``2^r`` vertices per cell).
    budget : int
        Sub-boxes of the affine evaluation (the same grid for every partition).
    max_vertices : int
        Cap on the vertices over all cells.
    coordinates : {"auto", "entries", "principal"}
        The span's coordinates: r of the entries (the box of their ranges), the principal axes of
        the variations scaled per entry (a box aligned with the set the Jacobians fill), or
        ``"auto"``: of the two, the one whose corners lie closer to the sampled Jacobians (both
        enclose the same Jacobians soundly; ``details["polytope"]["parameters"]["excursions"]``
        has both measures, see :func:`_mean_excursion`).

    Examples
    --------
    >>> import mimopi as mp
    >>> tank = mp.examples.quadruple_tank()
    >>> c = mp.certify(tank, None, None, level="lmi", polytope=mp.ParameterPolytope())
    >>> c.feasible, c.details["polytope"]["n_vertices"], c.details["polytope"]["parameters"]["r"]
    (True, 16, 4)
    """

    parameters: str = "auto"
    max_parameters: int = DEFAULT_MAX_PARAMETERS
    budget: int = DEFAULT_AFFINE_BUDGET
    max_vertices: int = DEFAULT_MAX_PARAMETER_VERTICES
    coordinates: str = "auto"

    def __post_init__(self):
        check_choice(self.parameters, "parameters", PARAMETER_SOURCES)
        check_choice(self.coordinates, "coordinates", ("auto",) + COORDINATES)
        object.__setattr__(self, "max_parameters", as_positive_int(self.max_parameters, "max_parameters"))
        object.__setattr__(self, "budget", as_positive_int(self.budget, "budget"))
        object.__setattr__(self, "max_vertices", as_positive_int(self.max_vertices, "max_vertices"))

    def prepare(self, bounds, plant=None):
        """The vertices in parameter space for ``bounds`` (cached per plant and bounds).

        Parameters
        ----------
        bounds : JacobianBounds
            The region, its cells and the bounding grid's samples.
        plant : Plant
            The plant (its Jacobian code, or its declared or symbolic parameters, is what is bounded).

        Returns
        -------
        PreparedParameters

        Raises
        ------
        InputError
            No plant was given, or its code does not run on affine forms (the message says why).
        """
        if plant is None:
            raise InputError("plant: ParameterPolytope needs the plant (its Jacobian code) to bound the parameters")
        try:
            return _cached(plant, bounds, self, lambda: self._prepare(bounds, plant))
        except IntervalError as exc:
            raise InputError(f"polytope: the parameters of plant '{plant.name}' cannot be bounded: {exc}") from None

    def _prepare(self, bounds, plant):
        return PreparedParameters.of(self.ranges(bounds, plant), bounds, self.max_vertices)

    def ranges(self, bounds, plant):
        """The :class:`ParameterRanges` of the chosen basis on the cells of ``bounds`` (cached per plant and bounds).

        Parameters
        ----------
        bounds : JacobianBounds
            The region and its cells.
        plant : Plant
            The plant.

        Returns
        -------
        ParameterRanges

        Raises
        ------
        IntervalError
            The plant's code does not run on affine forms.
        """
        return _cached(plant, bounds, ("ranges", self), lambda: self._ranges(bounds, plant))

    def _ranges(self, bounds, plant):
        bases = self._candidates(bounds, plant)
        if len(bases) == 1:
            return parameter_ranges(plant, bounds, bases[0], self.budget)
        forms = box_entry_forms(plant, bounds, self.budget)  # the Jacobian code runs once for both
        found = [parameter_ranges(plant, bounds, b, self.budget, forms) for b in bases]
        excursions = [_mean_excursion(rg, bounds.samples["values"]) for rg in found]
        chosen = found[int(np.argmin(excursions))]
        names = [b.details["coordinates"] for b in bases]
        details = {**chosen.basis.details, "excursions": dict(zip(names, excursions))}
        return dataclasses.replace(chosen, basis=dataclasses.replace(chosen.basis, details=details))

    def basis(self, bounds, plant):
        """The :class:`ParameterBasis` this method uses for ``plant`` on ``bounds``.

        Parameters
        ----------
        bounds : JacobianBounds
            Its grid samples fix the span of the variations (``parameters="span"``).
        plant : Plant
            The plant.

        Returns
        -------
        ParameterBasis

        Raises
        ------
        IntervalError
            With ``coordinates="auto"`` the choice needs the ranges, and the plant's code does not
            run on affine forms.
        """
        bases = self._candidates(bounds, plant)
        return bases[0] if len(bases) == 1 else self.ranges(bounds, plant).basis

    def _candidates(self, bounds, plant):
        """The bases to choose from: one, or for the span with ``coordinates="auto"`` both orientations."""
        from ._symbolic import symbolic_basis

        n, m = bounds.n, bounds.m
        declared = getattr(plant, "parameters", None)
        if self.parameters == "declared" or (self.parameters == "auto" and declared is not None):
            if declared is None:
                raise InputError(
                    f"parameters: plant '{plant.name}' declares no parameters (Plant(..., parameters=...))"
                )
            return [declared.basis(plant, *split_points(plant, bounds.region, bounds.samples["X"]))]
        if self.parameters in ("symbolic", "auto") and getattr(plant, "expressions", None) is not None:
            sym = symbolic_basis(plant, bounds)
            if sym is not None and (self.parameters == "symbolic" or sym.r <= self.max_parameters):
                return [sym]
            if self.parameters == "symbolic":
                raise InputError(f"parameters: plant '{plant.name}' has no symbolic parameterisation")
        elif self.parameters == "symbolic":
            raise InputError(f"parameters: plant '{plant.name}' is not a sympy plant (Plant.from_sympy)")
        Je0, Ju0 = plant.jacobians(np.zeros((1, n)))
        J0 = np.concatenate([Je0.reshape(-1), Ju0.reshape(-1)])
        values = bounds.samples["values"]
        names = COORDINATES if self.coordinates == "auto" else (self.coordinates,)
        return [automatic_basis(values, J0, n, m, self.max_parameters, c) for c in names]


@dataclass(frozen=True)
class AutoPolytope(PolytopeMethod):
    """The sound levels' default: :class:`ParameterPolytope` where it keeps a coupling, else :class:`BoxPolytope`.

    The parameters are used when at least two entries vary, fewer parameters than varying entries
    describe them (``r < k``: entries share a physical quantity), and what they leave out is thin
    (the residual is at most :data:`THIN_RESIDUAL` of the entries' variation) -- then the box of the
    k entry ranges is a k-dimensional box around an r-dimensional set and the parameterised
    polytope is the smaller description, with ``2^r`` instead of ``2^k`` vertices per cell. Where
    one entry varies (the UAV without an input box) the box is exact and is kept; where the entries
    vary independently (``r = k``) the parameters are the entries themselves. The choice and its
    reason are in ``details["polytope"]``.

    Parameters
    ----------
    max_vertices : int
        Cap on the box polytope's vertices.
    negligible : float
        :class:`BoxPolytope`'s relative effect below which an entry is not a vertex coordinate.
    max_parameters, budget, coordinates
        As in :class:`ParameterPolytope`.
    max_parameter_vertices : int
        Cap on the parameterised polytope's vertices over all cells (:class:`ParameterPolytope`'s
        ``max_vertices``).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"], level="lmi").details["polytope"]["n_vertices"]
    2
    >>> c = mp.certify(mp.examples.quadruple_tank(), None, None, level="lmi")
    >>> c.details["polytope"]["parameters"]["source"], c.details["polytope"]["n_vertices"]
    ('declared', 16)
    """

    max_vertices: int = DEFAULT_MAX_VERTICES
    negligible: float = 1e-12
    max_parameters: int = DEFAULT_MAX_PARAMETERS
    budget: int = DEFAULT_AFFINE_BUDGET
    coordinates: str = "auto"
    max_parameter_vertices: int = DEFAULT_MAX_PARAMETER_VERTICES

    def __post_init__(self):
        object.__setattr__(self, "max_vertices", as_positive_int(self.max_vertices, "max_vertices"))
        object.__setattr__(self, "negligible", as_positive_float(self.negligible, "negligible", strict=False))
        object.__setattr__(self, "max_parameters", as_positive_int(self.max_parameters, "max_parameters"))
        object.__setattr__(self, "budget", as_positive_int(self.budget, "budget"))
        check_choice(self.coordinates, "coordinates", ("auto",) + COORDINATES)
        object.__setattr__(
            self, "max_parameter_vertices", as_positive_int(self.max_parameter_vertices, "max_parameter_vertices")
        )

    def prepare(self, bounds, plant=None):
        """:class:`ParameterPolytope`'s prepared polytope where the rule above picks it, else :class:`BoxPolytope`'s.

        Parameters
        ----------
        bounds : JacobianBounds
            Per-cell ranges of the Jacobian entries.
        plant : Plant, optional
            Needed for the parameters; without it the box is used.

        Returns
        -------
        PreparedPolytope
        """
        box = BoxPolytope(self.max_vertices, self.negligible)
        widths = (bounds.cell_hi - bounds.cell_lo).max(axis=0)
        k = int((widths > VARYING_RTOL * widths.max(initial=0.0)).sum())  # outward rounding widens constants
        if plant is None or k <= 1:
            return box.prepare(bounds)
        method = ParameterPolytope(
            "auto", self.max_parameters, self.budget, self.max_parameter_vertices, self.coordinates
        )
        try:
            prepared = method.prepare(bounds, plant)
        except InputError:
            return box.prepare(bounds)  # the code does not run on affine forms: the entries' own ranges
        radii = 0.5 * (bounds.cell_hi - bounds.cell_lo)
        variation = float(np.linalg.norm(radii.max(axis=0)))
        thin = prepared.residual_norm <= THIN_RESIDUAL * variation
        if prepared.r < k and thin:
            why = (
                f"{k} entries vary but {prepared.r} parameters describe them (residual {prepared.residual_norm:.3g}, "
                f"{prepared.residual_norm / variation:.2%} of the variation): the parameterised polytope"
            )
            return prepared.with_choice(why)
        return box.prepare(bounds)


@dataclass(frozen=True, eq=False)
class PreparedParameters(PreparedPolytope):
    """:class:`ParameterPolytope` prepared for one :class:`JacobianBounds`: the vertex Jacobians and the residual.

    ``Je`` (nv, n, n) and ``Ju`` (nv, n, m) are the Jacobians at the kept corners, ``rho`` (E,) the
    entry-wise bound of everything between them and the plant's Jacobians (the residual, the
    parameters moved into it, the rounding of forming the corners); ``C`` the integral outputs.
    """

    Je: np.ndarray
    Ju: np.ndarray
    rho: np.ndarray
    C: np.ndarray
    n: int
    m: int
    n_cells: int
    info: dict
    assumptions: tuple = ()

    @property
    def n_vertices(self):
        return int(self.Je.shape[0])

    @property
    def exact(self):
        return False

    @property
    def r(self):
        return int(self.info["r"])

    @property
    def residual_norm(self):
        """Frobenius norm of the entry-wise residual bound, in the entries' units."""
        return float(np.linalg.norm(self.rho))

    def with_choice(self, why):
        """The same prepared polytope, with the reason it was chosen recorded in its ``parameters``."""
        info = {**self.info, "chosen": why}
        return PreparedParameters(
            self.Je, self.Ju, self.rho, self.C, self.n, self.m, self.n_cells, info, self.assumptions
        )

    @classmethod
    def of(cls, ranges, bounds, max_vertices):
        """The vertices of :class:`ParameterRanges` (corners kept on the hull, parameters capped), and the residual."""
        basis = ranges.basis
        lo, hi = ranges.theta_lo, ranges.theta_hi
        rho = ranges.residual.max(axis=0) if ranges.residual.size else np.zeros(basis.J0.size)
        active = list(range(basis.r))
        moved = []
        while True:
            pts = _hull_vertices(_corners(lo[:, active], hi[:, active]), lo[:, active], hi[:, active])
            if pts.shape[0] <= max_vertices or not active:
                break
            # The parameter of least effect (largest radius over the cells times its direction) joins the residual.
            effect = [(0.5 * (hi[:, k] - lo[:, k])).max() * np.abs(basis.directions[k]).max() for k in active]
            i = int(np.argmin(effect))
            moved.append((basis.labels[active.pop(i)], float(effect[i])))
        theta = np.tile(0.5 * (lo.min(axis=0) + hi.max(axis=0)), (pts.shape[0], 1))
        theta[:, active] = pts
        for k in set(range(basis.r)) - set(active):
            half = 0.5 * (hi[:, k].max() - lo[:, k].min())
            rho = rho + np.nextafter(half, np.inf) * np.abs(basis.directions[k])
        J = basis.J0[None] + theta @ basis.directions
        # Rounding of forming the corners: (r + 2) eps of |J0| + |theta| |E| per entry.
        rounding = (basis.r + 4) * _EPS * (np.abs(basis.J0)[None] + np.abs(theta) @ np.abs(basis.directions))
        rho = np.nextafter(rho + rounding.max(axis=0, initial=0.0), np.inf)
        n, m = bounds.n, bounds.m
        nn = n * n
        info = {
            "source": basis.source,
            "r": basis.r,
            "labels": list(basis.labels),
            "n_cells": int(lo.shape[0]),
            "corners": int(lo.shape[0] * 2 ** len(active)),
            "kept_on_hull": int(pts.shape[0]),
            "moved_to_residual": [{"parameter": lb, "effect": e} for lb, e in moved],
            "residual": float(np.linalg.norm(rho)),
            "exact": bool(basis.exact),
            "max_vertices": int(max_vertices),
            "sub_boxes": int(ranges.n_boxes),
            **basis.details,
        }
        return cls(
            Je=J[:, :nn].reshape(-1, n, n),
            Ju=J[:, nn:].reshape(-1, n, m),
            rho=rho,
            C=np.array(bounds.integral_outputs, dtype=float),
            n=n,
            m=m,
            n_cells=int(lo.shape[0]),
            info=info,
            assumptions=basis.assumptions + (AFFINE_ASSUMPTION,),
        )

    def groups(self, K):
        """One :class:`PolytopeGroup` for all gains ``K`` (NK, m, q): the vertex coordinates do not depend on K."""
        K = np.asarray(K, dtype=float)
        V = compose(self.Je, self.Ju, self.C, K)
        E = _residual_matrix(K, np.ones(self.rho.size, dtype=bool), self.rho, self.Je, self.Ju, self.C.shape[0])
        E = np.nextafter(E, np.inf)
        return [PolytopeGroup(np.arange(K.shape[0]), V, _spectral_bound(E), E)]

    def polytope(self, K):
        """The :class:`ParameterisedPolytope` of one gain ``K`` (m, q)."""
        g = self.groups(np.asarray(K, dtype=float)[None])[0]
        residual = float(g.residual[0])
        moved = self.info["moved_to_residual"]
        if moved:
            names = ", ".join(x["parameter"] for x in moved)
            why = f"the parameters {names}, by the vertex cap max_vertices={self.info['max_vertices']}"
            if not self.info["exact"]:
                why += f", and what the other {self.r - len(moved)} parameters leave out"
        elif self.info["exact"]:
            why = "negligible"  # the rounding of forming the corners only
        else:
            why = f"what the {self.r} parameters leave out"
        return ParameterisedPolytope(
            vertices=g.vertices[0],
            residual=residual,
            vertex_entries=tuple(self.info["labels"]),
            absorbed=(("residual", residual, why),),
            n_cells=self.n_cells,
            residual_matrix=g.residual_matrix[0],
            assumptions=(self.description(residual),) + self.assumptions,
            parameters=dict(self.info),
        )

    def description(self, residual):
        """One line: which parameterisation the vertices come from, why, and the norm of what is left out."""
        info = self.info
        source = {
            "declared": "declared by the plant",
            "symbolic": "the distinct nonlinear sub-expressions of the sympy plant's Jacobian",
            "span": (
                f"the span of the sampled Jacobian variations (numerical rank {info.get('rank')}), "
                + ("along its principal axes" if info.get("coordinates") == "principal" else "in entry coordinates")
            ),
        }[info["source"]]
        text = (
            f"the polytope of A_K has as vertices the corners of the boxes of {info['r']} parameters theta_k with "
            f"J = J_0 + sum_k theta_k E_k + R ({source}): {', '.join(info['labels'])}; {info['kept_on_hull']} of "
            f"{info['corners']} corners over {info['n_cells']} cell(s) are vertices, and R is bounded in norm by "
            f"{residual:.3g}"
        )
        return text + (f" ({info['chosen']})" if info.get("chosen") else "")


def _mean_excursion(ranges, values, max_corners=4096, max_samples=4096, chunk=256):
    """How far the corners stick out: their mean distance to the nearest sampled Jacobian, entries scaled by spread.

    Over the corners of the box of theta over all sub-boxes (at most ``max_corners`` of them, evenly
    spaced in binary order) and at most ``max_samples`` of the samples (evenly spaced; a chunk's distances
    stay a few MB on the largest grids): that box does not depend on the partition (the sub-box grid is the
    box's), so the same orientation is chosen for every partition and refinements stay nested. Both orientations
    of a span enclose the same Jacobians; the one whose corners are nearer the real ones makes the
    smaller polytope where the storage is decided.
    """
    basis = ranges.basis
    lo, hi = ranges.hull_lo, ranges.hull_hi
    r = lo.size
    count = 2**r if r < 62 else max_corners
    index = np.unique(np.linspace(0, count - 1, min(count, max_corners)).astype(np.int64))
    corners = np.where((index[:, None] >> np.arange(r, dtype=np.int64)) & 1, hi, lo)
    values = values[np.unique(np.linspace(0, values.shape[0] - 1, min(values.shape[0], max_samples)).astype(int))]
    D = values - basis.J0[None]
    spread = D.std(axis=0)
    scale = np.maximum(spread, SPREAD_FLOOR * spread.max(initial=0.0))
    scale = np.where(scale > 0, scale, 1.0)
    Y = D / scale
    total = 0.0
    for i in range(0, corners.shape[0], chunk):
        X = (corners[i : i + chunk] @ basis.directions) / scale
        d2 = (X * X).sum(axis=1)[:, None] - 2.0 * X @ Y.T + (Y * Y).sum(axis=1)[None]
        total += float(np.sqrt(np.maximum(d2.min(axis=1), 0.0)).sum())
    return total / corners.shape[0]


def _spectral_bound(E):
    """Upper bounds of ``||E_i||_2`` for a stack of nonnegative matrices (the SVD's error allowed for)."""
    q = E.shape[-1]
    s = np.linalg.norm(E, 2, axis=(-2, -1))
    fro = np.linalg.norm(E, axis=(-2, -1))
    return np.nextafter(np.minimum(s + 8 * q * _EPS * fro, fro * (1 + 4 * q * q * _EPS)), np.inf)


def _corners(lo, hi):
    """All corners of the boxes ``[lo[c], hi[c]]`` (n_cells, r), without repeats (a zero-width axis has one)."""
    if lo.shape[1] == 0:
        return np.zeros((1, 0))
    pts = [
        np.array(list(itertools.product(*[sorted({a, b}) for a, b in zip(lo[c], hi[c])]))) for c in range(lo.shape[0])
    ]
    return np.unique(np.concatenate(pts, axis=0), axis=0)


def _hull_vertices(pts, lo, hi):
    """Points whose convex hull contains every point of ``pts`` (N, r), corners of the boxes ``[lo[c], hi[c]]``.

    The bounding box's corners where the points nearly fill it; else, in up to :data:`QHULL_MAX_DIMENSION`
    dimensions, the points qhull finds on the hull and those it cannot place clearly inside (all of them if
    qhull fails); in more dimensions (where qhull's cost explodes) the corners that lie in no other box.
    """
    N, r = pts.shape
    if N <= 2 or r == 0:
        return pts
    span = pts.max(axis=0) - pts.min(axis=0)
    dims = np.nonzero(span > 0)[0]
    if dims.size == 0:
        return pts[:1]
    if dims.size == 1:
        j = dims[0]
        return pts[[int(np.argmin(pts[:, j])), int(np.argmax(pts[:, j]))]]
    box = _corners(pts.min(axis=0)[None], pts.max(axis=0)[None])
    # The bounding box contains every point: its corners are always a sound set of vertices, and the right one
    # when each of them is (up to HULL_MARGIN of the spans) a corner of some cell (the cells tile a box).
    if _each_near_a_point(box, pts, HULL_MARGIN * np.maximum(span, _EPS)):
        return box
    pts = pts[~_inside_other_box(pts, lo, hi)]
    if dims.size > QHULL_MAX_DIMENSION or pts.shape[0] <= dims.size + 1:
        return pts
    from scipy.spatial import ConvexHull, QhullError

    # Scaled to unit spans so that qhull's tolerances mean the same along every parameter.
    scaled = (pts[:, dims] - pts[:, dims].min(axis=0)) / span[dims]
    try:
        hull = ConvexHull(scaled)
    except QhullError:
        return pts
    # qhull decides with tolerances: a point is dropped only where it lies clearly inside every facet
    # (by HULL_MARGIN of the unit spans, far above the rounding of the facets' equations); others are kept.
    inside = (scaled @ hull.equations[:, :-1].T + hull.equations[:, -1]).max(axis=1) < -HULL_MARGIN
    keep = np.zeros(pts.shape[0], dtype=bool)
    keep[hull.vertices] = True
    return pts[keep | ~inside]


def _each_near_a_point(targets, pts, tol, chunk=256):
    """Whether every row of ``targets`` lies within ``tol`` (per axis) of some row of ``pts``."""
    for i in range(0, targets.shape[0], chunk):
        near = np.all(np.abs(targets[i : i + chunk, None, :] - pts[None, :, :]) <= tol, axis=-1)
        if not np.all(np.any(near, axis=1)):
            return False
    return True


def _inside_other_box(pts, lo, hi, chunk=2048):
    """Which points lie in a box ``[lo[c], hi[c]]`` without being one of its corners (exact comparisons).

    Such a point is a convex combination of two other points of that box (move it along an axis where it
    lies strictly between the faces), so it is no vertex of the hull of all the boxes: the extreme points
    are never dropped, and the hull of the rest is the hull of every box.
    """
    out = np.zeros(pts.shape[0], dtype=bool)
    for i in range(0, pts.shape[0], chunk):
        p = pts[i : i + chunk, None, :]
        within = np.all((lo[None] <= p) & (p <= hi[None]), axis=-1)
        between = np.any((lo[None] < p) & (p < hi[None]), axis=-1)
        out[i : i + chunk] = np.any(within & between, axis=1)
    return out


_CACHE = weakref.WeakKeyDictionary()


def _cached(plant, bounds, method, compute):
    """``compute()`` remembered per plant and bounds object (both weakly) and per method."""
    try:
        per_plant = _CACHE.setdefault(plant, weakref.WeakKeyDictionary())
        per_bounds = per_plant.setdefault(bounds, {})
    except TypeError:  # not weak-referenceable: no cache
        return compute()
    if method not in per_bounds:
        per_bounds[method] = compute()
    return per_bounds[method]


__all__ = [
    "PARAMETER_SOURCES",
    "THIN_RESIDUAL",
    "ParameterisedPolytope",
    "ParameterPolytope",
    "AutoPolytope",
    "PreparedParameters",
    "ParameterBasis",
]
