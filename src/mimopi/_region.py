"""Regions of the error space: boxes containing the origin, and their sample grids."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace

import numpy as np

from ._validation import as_mapping, as_vector
from .exceptions import InputError, InputTypeError

#: Target number of grid points of the default sample of a box.
DEFAULT_SAMPLE_BUDGET = 4096

#: Largest sample grid a box accepts (the grid is materialised by every level).
MAX_GRID_POINTS = 10_000_000


def grid_points(axes):
    """The points of the product grid of ``axes`` (1-d arrays), shape (prod(len), d), in ij order."""
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=-1)


def default_samples(n):
    """Points per axis for an n-dimensional box: odd (so 0 is a sample), at least 3."""
    k = int(np.floor(DEFAULT_SAMPLE_BUDGET ** (1.0 / n)))
    if k % 2 == 0:
        k -= 1
    return max(3, k)


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned box ``lo <= e <= hi`` that contains the origin.

    Parameters
    ----------
    lo, hi : array_like, shape (n,)
        Lower and upper corners, ``lo < hi`` and ``lo <= 0 <= hi``.
    samples : int or sequence of int, optional
        Points per axis of the sampled supremum (a linspace per axis, so the
        box's corners and edges are always included). Default
        :func:`default_samples` (odd, so the origin is a sample too).
    u_box : tuple (u_lo, u_hi), optional
        Box of inputs the certificate must cover (used by the sound levels);
        ``None`` means J_u is taken at the plant's ``u_ref``.
    w_box : tuple (w_lo, w_hi), optional
        Bound on the disturbance amplitude, ``w_lo <= w(t) <= w_hi`` for all t
        (one entry per disturbance channel). ``int ||dw/dt||^2`` alone does not
        bound ``w``, and a constant ``w`` moves the equilibrium input: with a
        ``w_box`` (and a ``u_box``) :func:`certify` proves that the inputs and
        errors stay in a box (scope "plant").
    name : str, optional
        Used in messages and reports.

    Raises
    ------
    InputError
        An empty or inverted axis, a box without the origin, or a sample grid
        with fewer than 2 points per axis or more than ``MAX_GRID_POINTS``.

    Examples
    --------
    >>> import mimopi as mp
    >>> box = mp.Box([-0.7, -0.3], [0.7, 0.3], samples=(3, 5), name="Omega1")
    >>> box.grid().shape
    (15, 2)
    >>> box.contains([[0.0, 0.0], [1.0, 0.0]]).tolist()
    [True, False]
    >>> mp.Box.symmetric([0.1, 0.06]).widths.tolist()
    [0.2, 0.12]
    """

    lo: np.ndarray
    hi: np.ndarray
    samples: tuple | None = None
    u_box: tuple | None = None
    name: str | None = None
    w_box: tuple | None = None

    def __post_init__(self):
        lo = as_vector(self.lo, "region lo")
        hi = as_vector(self.hi, "region hi")
        if lo.shape != hi.shape:
            raise InputError(f"region: lo has {lo.size} entries but hi has {hi.size}")
        if np.any(lo >= hi):
            i = int(np.nonzero(lo >= hi)[0][0])
            raise InputError(f"region: axis {i} is empty or inverted (lo={lo[i]:g} >= hi={hi[i]:g})")
        if np.any(lo > 0) or np.any(hi < 0):
            i = int(np.nonzero((lo > 0) | (hi < 0))[0][0])
            raise InputError(f"region: must contain the origin, axis {i} is [{lo[i]:g}, {hi[i]:g}]")
        with np.errstate(over="ignore"):
            wide = ~np.isfinite(hi - lo) | (np.maximum(np.abs(lo), np.abs(hi)) > 1e300)
        if wide.any():
            i = int(np.nonzero(wide)[0][0])
            raise InputError(
                f"region: axis {i} is [{lo[i]:g}, {hi[i]:g}], too wide for floating point (its samples would overflow)"
            )
        n = lo.size
        if self.samples is None:
            samples = (default_samples(n),) * n
        elif isinstance(self.samples, numbers.Integral) and not isinstance(self.samples, bool):
            samples = (int(self.samples),) * n
        else:
            # A string is not a sequence of counts ("55" is not (5, 5)), and 2.9 is not 2.
            if isinstance(self.samples, (str, bytes)) or not hasattr(self.samples, "__iter__"):
                raise InputTypeError(f"samples: expected an int or {n} ints, got {self.samples!r}")
            items = list(self.samples)
            if any(isinstance(s, bool) or not isinstance(s, numbers.Integral) for s in items):
                raise InputTypeError(f"samples: expected an int or {n} ints, got {self.samples!r}")
            samples = tuple(int(s) for s in items)
            if len(samples) != n:
                raise InputError(f"samples: expected {n} entries (one per axis), got {len(samples)}")
        if any(s < 2 for s in samples):
            raise InputError(f"samples: need at least 2 points per axis (the box's edges), got {samples}")
        total = int(np.prod([float(s) for s in samples]))
        if total > MAX_GRID_POINTS:
            raise InputError(
                f"samples: {samples} makes a grid of {total:.3g} points (more than {MAX_GRID_POINTS:,}); "
                "use fewer points per axis"
            )
        if self.name is not None and not isinstance(self.name, str):
            raise InputTypeError(f"name: expected a string, got {type(self.name).__name__}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "samples", samples)
        object.__setattr__(self, "u_box", _as_pair_box(self.u_box, "u_box"))
        object.__setattr__(self, "w_box", _as_pair_box(self.w_box, "w_box"))

    @classmethod
    def symmetric(cls, half_widths, **kwargs):
        """The box ``|e_i| <= half_widths[i]``.

        Parameters
        ----------
        half_widths : array_like, shape (n,)
        **kwargs
            ``samples``, ``u_box``, ``w_box``, ``name``, as for :class:`Box`.

        Returns
        -------
        Box
        """
        h = as_vector(half_widths, "half_widths")
        return cls(-h, h, **kwargs)

    @property
    def n(self):
        """Number of axes."""
        return self.lo.size

    @property
    def center(self):
        """The box's centre ``(lo + hi) / 2``."""
        return 0.5 * (self.lo + self.hi)

    @property
    def widths(self):
        """``hi - lo`` per axis."""
        return self.hi - self.lo

    def axes(self):
        """The per-axis sample coordinates (linspace, edges included).

        Returns
        -------
        list of ndarray
            ``samples[i]`` points on axis ``i``.
        """
        return [np.linspace(a, b, k) for a, b, k in zip(self.lo, self.hi, self.samples)]

    def grid(self):
        """All sample points, in ij order.

        Returns
        -------
        ndarray, shape (prod(samples), n)
        """
        return grid_points(self.axes())

    def corners(self):
        """The 2**n corners.

        Returns
        -------
        ndarray, shape (2**n, n)
        """
        n = self.n
        bits = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1
        return np.where(bits == 1, self.hi, self.lo)

    def sample_points(self, limit=400):
        """At most about ``limit`` points of the sample grid, spread over it, with the corners and the origin.

        Parameters
        ----------
        limit : int
            Grid points kept when the grid is larger (the corners and the origin are added).

        Returns
        -------
        ndarray, shape (N, n)
        """
        pts = self.grid()
        if pts.shape[0] > limit:
            idx = np.unique(np.linspace(0, pts.shape[0] - 1, limit).round().astype(int))
            pts = np.concatenate([pts[idx], self.corners()])
        return np.concatenate([pts, np.zeros((1, self.n))])

    def contains(self, e, tol=0.0):
        """Which points lie in the box.

        Parameters
        ----------
        e : array_like, shape (N, n) or (n,)
        tol : float
            The box is widened by ``tol`` on every side.

        Returns
        -------
        ndarray of bool, shape (N,)
        """
        e = np.atleast_2d(e)
        return np.all((e >= self.lo - tol) & (e <= self.hi + tol), axis=-1)

    def with_samples(self, samples):
        """The same box sampled with ``samples`` points per axis.

        Parameters
        ----------
        samples : int or sequence of int

        Returns
        -------
        Box
        """
        return replace(self, samples=samples)

    def with_u_box(self, u_box):
        """The same box with the input box ``u_box`` the certificate must cover.

        Parameters
        ----------
        u_box : tuple (u_lo, u_hi) or None

        Returns
        -------
        Box
        """
        return replace(self, u_box=u_box)

    def with_w_box(self, w_box):
        """The same box with the disturbance amplitude bound ``w_box``.

        Parameters
        ----------
        w_box : tuple (w_lo, w_hi) or None
            ``w_lo <= w(t) <= w_hi`` for all t, one entry per disturbance channel.

        Returns
        -------
        Box

        Examples
        --------
        >>> import mimopi as mp
        >>> box = mp.Box.symmetric([0.1, 0.06]).with_w_box(([-0.02, -0.02], [0.02, 0.02]))
        >>> box.w_box[1].tolist()
        [0.02, 0.02]
        """
        return replace(self, w_box=w_box)

    def check_fits(self, plant, name="region"):
        """This box, checked to fit ``plant`` (one axis per state, one input bound per input).

        Parameters
        ----------
        plant : Plant
        name : str
            The argument's name in the error message.

        Returns
        -------
        Box
            ``self``.

        Raises
        ------
        InputError
            The box, its ``u_box`` or its ``w_box`` has the wrong size for the plant.
        """
        if self.n != plant.n:
            raise InputError(f"{name}: has {self.n} axes, plant '{plant.name}' has {plant.n} states")
        if self.u_box is not None and self.u_box[0].size != plant.m:
            raise InputError(f"{name}: u_box has {self.u_box[0].size} inputs, plant '{plant.name}' has {plant.m}")
        if self.w_box is not None and self.w_box[0].size != plant.l:
            raise InputError(
                f"{name}: w_box has {self.w_box[0].size} channels, plant '{plant.name}' has {plant.l} disturbances"
            )
        return self

    def to_dict(self):
        """The box as a JSON-ready dict (``u_box``, ``w_box`` and ``name`` only when set).

        Returns
        -------
        dict
        """
        d = {"lo": self.lo.tolist(), "hi": self.hi.tolist(), "samples": list(self.samples)}
        for key in ("u_box", "w_box"):
            box = getattr(self, key)
            if box is not None:
                d[key] = [box[0].tolist(), box[1].tolist()]
        if self.name:
            d["name"] = self.name
        return d

    @classmethod
    def from_dict(cls, d, name="region"):
        """A box from the dict of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
        name : str
            The argument's name in error messages.

        Returns
        -------
        Box
        """
        d = as_mapping(d, name, ("lo", "hi"))
        return cls(
            d["lo"], d["hi"], samples=d.get("samples"), u_box=d.get("u_box"), name=d.get("name"), w_box=d.get("w_box")
        )

    def __repr__(self):
        parts = ", ".join(f"[{a:g}, {b:g}]" for a, b in zip(self.lo, self.hi))
        extra = "".join(
            f", {key}={[box[0].tolist(), box[1].tolist()]}"
            for key, box in (("u_box", self.u_box), ("w_box", self.w_box))
            if box is not None
        )
        nm = f"{self.name}: " if self.name else ""
        return f"Box({nm}{parts}, samples={self.samples}{extra})"


def _as_pair_box(box, name):
    """``(lo, hi)`` read-only vectors of equal length with ``lo <= hi`` (or None)."""
    if box is None:
        return None
    if isinstance(box, (str, bytes)):
        raise InputTypeError(f"{name}: expected a pair (lo, hi), got a string {box!r}")
    try:
        lo, hi = box
    except (TypeError, ValueError):
        raise InputTypeError(f"{name}: expected a pair (lo, hi)") from None
    lo = as_vector(lo, f"{name} lo")
    hi = as_vector(hi, f"{name} hi")
    if lo.shape != hi.shape:
        raise InputError(f"{name}: lo has {lo.size} entries but hi has {hi.size}")
    if np.any(lo > hi):
        i = int(np.nonzero(lo > hi)[0][0])
        raise InputError(f"{name}: channel {i} is inverted (lo={lo[i]:g} > hi={hi[i]:g})")
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi
