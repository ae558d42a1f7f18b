"""The paper's indices: the pointwise ``L_K(e)`` field, ``W_K``, ``R_K`` and ``I_K`` (Sections 3-4)."""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field

import numpy as np

from ._closedloop import closed_loop_at_origin, compose, distinct_jacobians
from ._gains import as_gains
from ._linalg import (
    lambda_max_sym,
    solve_lyapunov,
    spectral_abscissa,
    spectral_norm,
    transient_constant,
)
from ._plant import check_plant
from ._region import MAX_GRID_POINTS, grid_points
from ._validation import as_finite_float, as_float_array, as_positive_float, as_vector, check_choice
from .exceptions import InputError, InputTypeError

#: "theorem": the sound reading of the paper's text (unit-norm kappa(V), exact
#: sup when nearly defective). "paper-code": the conventions that reproduce the
#: published numbers (kappa(V) with eigenvectors scaled to last entry 1).
CONVENTIONS = ("theorem", "paper-code")

#: Bytes the per-point matrix stacks of one chunk of :func:`pointwise_index` may occupy.
POINT_CHUNK_BYTES = 64 * 2**20


def squares(M):
    """``M**2`` entry by entry as Python floats (libm ``pow``; numpy's ``x * x`` can differ in the last bit)."""
    M = np.asarray(M, dtype=float)
    return np.array([x**2 for x in M.reshape(-1).tolist()]).reshape(M.shape)


def lk_excess(A, A0, M, dedup=True):
    """``||A - A0||_2 M^2`` for every matrix of a stack: the second term of ``L_K(e)``.

    ``A`` (..., N, q, q), ``A0`` (..., q, q) and ``M`` of shape ``A0.shape[:-2]``
    (one origin and transient constant per gain). NaN where ``M`` is infinite
    and ``A = A0``.
    """
    with np.errstate(invalid="ignore"):
        return spectral_norm(A - A0[..., None, :, :], dedup=dedup) * squares(M)[..., None]


def lk_field(A, A0, M, dedup=True):
    """``alpha(A)`` and ``||A - A0||_2 M^2`` for every matrix of a stack; ``L_K(e)`` is their sum.

    The pointwise index of the paper's Section 4 at the closed-loop matrices ``A``,
    batched over points and over gains; shapes as in :func:`lk_excess`.
    ``dedup``: evaluate each distinct matrix once (the same bits).
    """
    return spectral_abscissa(A, dedup=dedup), lk_excess(A, A0, M, dedup)


def transient_method(convention, m_method=None):
    """The M_K method a convention uses unless ``m_method`` overrides it."""
    check_choice(convention, "convention", CONVENTIONS)
    if m_method is not None:
        return m_method
    return "last" if convention == "paper-code" else "auto"


@dataclass(frozen=True, eq=False)
class Field:
    """The pointwise index ``L_K(e)`` on a grid.

    Attributes
    ----------
    values : ndarray
        ``L_K(e)``, shape ``tuple(len(a) for a in axes)`` (ij indexing).
    axes : tuple of ndarray
        Grid coordinates per error axis.
    alpha : ndarray
        ``alpha(A_K(e))`` on the grid (same shape as ``values``).
    excess : ndarray
        ``||A_K(e) - A_K(0)|| M_K^2`` on the grid.
    M : float
        Transient constant of ``A_K(0)``.
    M_method : str
        How ``M`` was computed ("unit", "last", "exact").
    alpha0 : float
        Spectral abscissa of ``A_K(0)``.
    convention : {"theorem", "paper-code"}
    K : PIGains or None
    plant_name : str
    state_names, state_units : tuple of str
        Names and units of the error axes (for plots and CSV headers).
    meta : dict
        Free-form extras.

    See Also
    --------
    pointwise_index : makes it.
    dissipativity_width : its width ``W_K`` along one axis.

    Examples
    --------
    >>> import mimopi as mp
    >>> import numpy as np
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> f = mp.pointwise_index(uav_guidance(), K_STAR, [np.linspace(-1, 1, 5), np.linspace(-0.5, 0.5, 11)])
    >>> f.shape, f.points().shape
    ((5, 11), (55, 2))
    """

    values: np.ndarray
    axes: tuple
    alpha: np.ndarray
    excess: np.ndarray
    M: float
    M_method: str
    alpha0: float
    convention: str
    K: object = None
    plant_name: str = ""
    state_names: tuple = ()
    state_units: tuple = ()
    meta: dict = dc_field(default_factory=dict)

    def _repr_html_(self):
        from ._html import html_block

        finite = self.values[np.isfinite(self.values)]
        rows = [
            ("plant", self.plant_name),
            ("convention", self.convention),
            ("grid", " x ".join(str(a.size) for a in self.axes)),
            ("L_K range", f"[{finite.min():.4g}, {finite.max():.4g}]" if finite.size else "-"),
            ("share with L_K < 0", f"{np.mean(self.values < 0):.3f}"),
            ("M_K", f"{self.M:.4g} ({self.M_method})"),
        ]
        return html_block("Field: the pointwise index L_K(e)", rows)

    @property
    def shape(self):
        """Shape of the grid, ``tuple(len(a) for a in axes)``."""
        return self.values.shape

    def points(self):
        """The grid points, in the order of ``values.reshape(-1)``.

        Returns
        -------
        ndarray (N, n)
            One row per grid point (ij indexing: the last axis varies fastest).
        """
        return grid_points(self.axes)

    def plot(self, ax=None, **kwargs):
        """Heatmap of ``L_K(e)`` with the zero line ``L_K(e) = 0``: :func:`mimopi.plots.plot_field` of this field.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw here; default a new figure.
        **kwargs
            The other options of :func:`~mimopi.plots.plot_field` (``dims``, ``zero_line``, ``cmap``, ...).

        Returns
        -------
        matplotlib Axes
        """
        from ._plots.field import plot_field

        return plot_field(self, ax=ax, **kwargs)

    def to_csv(self, path):
        """Write the field as CSV: one row per grid point with its coordinates, ``L``, ``alpha`` and ``excess``.

        The header names the error axes by :attr:`state_names` (``e1``, ``e2``, ... without them); the
        rows follow :meth:`points`.

        Parameters
        ----------
        path : str or os.PathLike
            The file to write (replaced atomically).
        """
        from ._io import atomic_write_text

        pts = self.points()
        names = list(self.state_names) if self.state_names else [f"e{i + 1}" for i in range(pts.shape[1])]
        header = ",".join(names + ["L", "alpha", "excess"])
        data = np.column_stack([pts, self.values.reshape(-1), self.alpha.reshape(-1), self.excess.reshape(-1)])
        lines = [header] + [",".join(f"{v:.10g}" for v in row) for row in data]
        atomic_write_text(path, "\n".join(lines) + "\n")

    def to_dict(self):
        """JSON-ready dict: the plant, convention, gains, ``M_K``, ``alpha(A_K(0))``, the axes and ``L_K(e)``.

        Returns
        -------
        dict
            ``alpha`` and ``excess`` on the grid are left out (:meth:`to_csv` writes them).
        """
        return {
            "plant": self.plant_name,
            "convention": self.convention,
            "K": None if self.K is None else self.K.to_dict(),
            "M": self.M,
            "M_method": self.M_method,
            "alpha0": self.alpha0,
            "axes": [a.tolist() for a in self.axes],
            "values": self.values.tolist(),
        }


def pointwise_index(plant, K, axes, convention="theorem", u=None, m_method=None):
    """``L_K(e) = alpha(A_K(e)) + ||A_K(e) - A_K(0)||_2 M_K^2`` on a grid.

    Parameters
    ----------
    plant : Plant
        The plant.
    K : PIGains or array (m, q)
        The gains ``[K_P, K_I]``.
    axes : sequence of 1-d arrays, one per error coordinate
        Use a length-1 array to fix a coordinate (slices of larger plants).
    convention : {"theorem", "paper-code"}
        How M_K is computed (unit-norm kappa vs last-entry scaling).
    u : array (m,), optional
        Input at which J_u is taken; default ``plant.u_ref``.
    m_method : {"auto", "unit", "last", "exact"}, optional
        Override the M_K method (see :func:`mimopi.transient_constant`).

    Returns
    -------
    Field

    See Also
    --------
    dissipativity_width : the width of the field's ``L_K(e) < 0`` domain.

    Examples
    --------
    >>> import mimopi as mp
    >>> import numpy as np
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> f = mp.pointwise_index(uav_guidance(), K_STAR, [np.array([0.0]), np.linspace(-0.5, 0.5, 5)])
    >>> np.round(f.values, 4)
    array([[ 0.0442, -0.1336, -0.3297, -0.1644, -0.0023]])
    """
    check_plant(plant)
    gains = as_gains(K, plant)
    check_choice(convention, "convention", CONVENTIONS)
    u = None if u is None else as_vector(u, "u", plant.m)
    if isinstance(axes, np.ndarray) and axes.ndim == 1 and plant.n == 1:
        axes = [axes]
    try:
        axes = [np.atleast_1d(as_float_array(a, f"axes[{i}]")) for i, a in enumerate(axes)]
    except TypeError:
        raise InputTypeError("axes: expected a sequence of 1-d coordinate arrays, one per error axis") from None
    if len(axes) != plant.n:
        raise InputError(f"axes: expected {plant.n} coordinate arrays (one per error axis), got {len(axes)}")
    for i, a in enumerate(axes):
        if a.ndim != 1 or a.size == 0:
            raise InputError(f"axes[{i}]: expected a non-empty 1-d array, got shape {a.shape}")
    total = float(np.prod([float(a.size) for a in axes]))
    if total > MAX_GRID_POINTS:
        raise InputError(f"axes: the grid would have {total:.3g} points (more than {MAX_GRID_POINTS:,})")
    pts = grid_points(axes)
    A0 = closed_loop_at_origin(plant, gains, None if u is None else u[None])
    M, methods = transient_constant(A0, transient_method(convention, m_method))
    N = pts.shape[0]
    alpha = np.empty(N)
    excess = np.empty(N)
    # Chunks of grid points bound the memory of the (N, q, q) stacks for any grid size;
    # within a chunk A_K(e) is evaluated once per distinct (J_e, J_u) and scattered back. Those
    # matrices are already distinct: the kernels' own deduplication would only cost (5-10%).
    step = max(1, POINT_CHUNK_BYTES // (8 * plant.q * (plant.q + plant.m) * 4))
    for lo in range(0, N, step):
        sl = slice(lo, min(N, lo + step))
        uu = None if u is None else np.broadcast_to(u, (sl.stop - sl.start, plant.m))
        Je, Ju, inverse = distinct_jacobians(*plant.jacobians(pts[sl], uu))
        a, x = lk_field(compose(Je, Ju, plant.integral_outputs, gains.K), A0, M, dedup=False)
        alpha[sl], excess[sl] = a[inverse], x[inverse]
    shape = tuple(a.size for a in axes)
    return Field(
        values=(alpha + excess).reshape(shape),
        axes=tuple(axes),
        alpha=alpha.reshape(shape),
        excess=excess.reshape(shape),
        M=float(M),
        M_method=str(methods),
        alpha0=float(spectral_abscissa(A0)),
        convention=convention,
        K=gains,
        plant_name=plant.name,
        state_names=plant.state_names,
        state_units=plant.state_units,
    )


def dissipativity_width(field, axis, rule="theorem", tol=0.01, offset=0.01):
    """The dissipativity domain width W_K of a field along one axis.

    Parameters
    ----------
    field : Field
        From :func:`pointwise_index`.
    axis : int
        The error axis along which the width is measured (1 = e_gamma for the UAV).
    rule : {"theorem", "paper-code"}
        ``"theorem"``: the length of the interval, on the axis-parallel line
        through the origin, on which ``L_K(e) < 0``, with the zero crossings
        interpolated linearly between grid points (0 if ``L_K(0) >= 0``).
        ``"paper-code"``: the extent along ``axis`` of all grid points with
        ``|L_K(e) + offset| <= tol`` (the paper's zero-line rule; NaN if none).
    tol, offset : float
        Parameters of the paper-code rule.

    Returns
    -------
    float
        ``W_K`` in the axis' units.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, uav, uav_guidance
    >>> f = mp.pointwise_index(uav_guidance(), K_STAR, uav.HEATMAP_AXES)
    >>> round(mp.dissipativity_width(f, axis=1), 4)
    0.9372
    """
    if not isinstance(field, Field):
        raise InputTypeError(f"field: expected a Field from pointwise_index, got {type(field).__name__}")
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or not 0 <= axis < len(field.axes):
        raise InputError(f"axis: must be an integer in 0..{len(field.axes) - 1}, got {axis!r}")
    check_choice(rule, "rule", ("theorem", "paper-code"))
    tol = as_positive_float(tol, "tol", strict=False)
    offset = as_finite_float(offset, "offset")
    coords = field.axes[axis]
    if rule == "paper-code":
        mask = np.abs(field.values + offset) <= tol
        if not mask.any():
            return float("nan")
        idx = np.nonzero(mask)[axis]
        sel = coords[idx]
        return float(sel.max() - sel.min())
    # The line through the grid point nearest the origin.
    index = [int(np.argmin(np.abs(a))) for a in field.axes]
    index[axis] = slice(None)
    line = field.values[tuple(index)]
    i0 = int(np.argmin(np.abs(coords)))
    if not line[i0] < 0:
        return 0.0

    def crossing(step):
        i = i0
        while 0 <= i + step < line.size and line[i + step] < 0:
            i += step
        if not 0 <= i + step < line.size:
            return coords[i]  # still negative at the grid's edge
        a, b = line[i], line[i + step]
        return coords[i] + (coords[i + step] - coords[i]) * (-a) / (b - a)

    return float(crossing(+1) - crossing(-1))


def _at_origin(plant, K, u, index):
    """``index(A_K(0), P~)`` as a float, NaN when ``A_K(0)`` is not Hurwitz (``P~`` does not exist)."""
    check_plant(plant)
    gains = as_gains(K, plant)
    u = None if u is None else as_vector(u, "u", plant.m)
    A0 = closed_loop_at_origin(plant, gains, None if u is None else np.atleast_2d(u))
    P = solve_lyapunov(A0)
    return float(index(A0, P)) if np.isfinite(P).all() else float("nan")


def robust_rate(plant, K, u=None):
    """``R_K = 1 / lambda_max(P~_K)``, the convergence-rate index of the prior work.

    ``P~_K`` solves ``A_K(0)^T P + P A_K(0) + I = 0``.

    Parameters
    ----------
    plant : Plant
        The plant.
    K : PIGains or array (m, q)
        The gains ``[K_P, K_I]``.
    u : array (m,), optional
        Input at which ``J_u`` is taken; default ``plant.u_ref``.

    Returns
    -------
    float
        NaN when ``A_K(0)`` is not Hurwitz (no rate exists).

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> round(mp.robust_rate(uav_guidance(), K_STAR), 4)
    0.4599
    """
    return _at_origin(plant, K, u, lambda A0, P: 1.0 / lambda_max_sym(P))


def attractor_index(plant, K, u=None):
    """``I_K = tau(P~) / (R_K sigma_min(A_K(0)))``, tau = lambda_max / lambda_min.

    The prior work's attractor-size index (the one the paper's K* minimises).

    Parameters
    ----------
    plant, K, u
        As in :func:`robust_rate`.

    Returns
    -------
    float
        NaN when ``A_K(0)`` is not Hurwitz.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> round(mp.attractor_index(uav_guidance(), K_STAR), 3)
    4.916
    """
    return _at_origin(plant, K, u, _attractor)


def _attractor(A0, P):
    lam = np.linalg.eigvalsh(P)  # one decomposition for both ends (lambda_max_sym/lambda_min_sym each ran one)
    lmin, lmax = float(lam[0]), float(lam[-1])
    R = 1.0 / lmax
    smin = float(np.linalg.svd(A0, compute_uv=False)[-1])
    return (lmax / lmin) / (R * smin)
