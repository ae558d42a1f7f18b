"""Where a search moves: coordinates of the structure's parameters in a box, under an optional gain bound."""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError

#: A coordinate within this fraction of its box width from a face is on that face (loose on purpose:
#: a local stage stalls just short of a face as often as it reaches it).
FACE_TOL = 1e-3
#: Default reach of the search box: ``span`` times the reference scale on either side of the reference gains.
DEFAULT_SPAN = 1000.0
#: Bisection steps of the gain-bound repair when the structure has fixed entries (2^-60 of the step).
_BISECTIONS = 60


def scipy_rng_kw(fn, seed):
    """``rng=`` or (older scipy) ``seed=``: a Generator from ``seed`` for the scipy routine ``fn``."""
    params = inspect.signature(fn).parameters
    rng = np.random.default_rng(seed)
    return {"rng": rng} if "rng" in params else {"seed": rng}


def spectral_norms(K):
    """``||K||_2`` of every matrix of a stack (..., m, q)."""
    return np.linalg.norm(np.asarray(K, dtype=float), 2, axis=(-2, -1))


@dataclass(frozen=True, eq=False)
class SearchSpace:
    """The coordinates ``x`` a search moves in, the box they range over, and the gains they stand for.

    ``theta = x`` (linear), or, with ``scale`` given, ``theta = center + scale *
    sinh(x)``: linear near the reference gains ``center`` (on the scale of
    ``scale``), logarithmic far from them, so one box reaches from fine steps
    to gains ``span`` times larger. ``core`` is the box of ``x`` around the
    reference (a search samples it as densely as the rest). With ``gain_bound``
    a candidate outside ``||K(theta)||_2 <= gain_bound`` is *repaired*: scaled
    towards the structure's fixed entries (``theta -> t theta``) until its norm
    equals the bound, so the objective stays continuous up to the bound.

    Attributes
    ----------
    structure : GainStructure
    box, core : ndarray (d, 2)
        In coordinates ``x``.
    center, scale : ndarray (d,) or None
        None: linear coordinates.
    gain_bound : float or None
    kind : str
        "default" (the wide default box), "user" (``bounds=``) or "gain bound".
    """

    structure: object
    box: np.ndarray
    core: np.ndarray
    center: np.ndarray | None = None
    scale: np.ndarray | None = None
    gain_bound: float | None = None
    kind: str = "user"

    def __post_init__(self):
        if self.gain_bound is not None:
            fixed = spectral_norms(self.structure.to_K(np.zeros(self.structure.n_params)))
            if not fixed < self.gain_bound:
                raise InputError(
                    f"gain_bound: the fixed entries of structure {self.structure.name!r} alone have ||K||_2 = "
                    f"{float(fixed):.6g} >= {self.gain_bound:g}"
                )

    @classmethod
    def linear(cls, structure, box, gain_bound=None, kind="user"):
        """``theta = x`` on ``box``."""
        return cls(structure, box, box, None, None, gain_bound, kind)

    @classmethod
    def around(cls, structure, theta0, scale, span=DEFAULT_SPAN, gain_bound=None):
        """The wide default: ``theta = theta0 + scale sinh(x)``, ``|theta - theta0| <= span scale``; core ``+- scale``."""
        reach = np.arcsinh(span)
        box = np.tile([-reach, reach], (theta0.size, 1))
        core = np.tile([-np.arcsinh(1.0), np.arcsinh(1.0)], (theta0.size, 1))
        return cls(structure, box, core, np.asarray(theta0, float), np.asarray(scale, float), gain_bound, "default")

    @classmethod
    def for_gain_bound(cls, structure, gain_bound):
        """Linear, on the box that holds every parameter with ``||K||_2 <= gain_bound`` (an entry is at most the norm)."""
        half = gain_bound + np.abs(structure.offset).max(initial=0.0)
        return cls.linear(structure, np.tile([-half, half], (structure.n_params, 1)), gain_bound, "gain bound")

    def theta(self, x):
        """Structure parameters (k, d) of coordinates ``x`` (k, d), repaired into the gain bound."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        theta = x if self.scale is None else self.center + self.scale * np.sinh(x)
        return self._repair(theta)

    def coords(self, theta):
        """Coordinates of parameters ``theta`` (d,) (the inverse of :meth:`theta` without the repair)."""
        theta = np.asarray(theta, dtype=float)
        return theta if self.scale is None else np.arcsinh((theta - self.center) / self.scale)

    def sample(self, n, rng):
        """``n`` Latin-hypercube points of the box, half of them in the core around the reference (coordinates).

        Parameters
        ----------
        n : int
        rng : numpy.random.Generator or seed
        """
        from scipy.stats import qmc

        d = self.box.shape[0]
        unit = qmc.LatinHypercube(d=d, **scipy_rng_kw(qmc.LatinHypercube, rng)).random(n)
        lo, hi = self.box[:, 0], self.box[:, 1]
        pts = lo + unit * (hi - lo)
        if self.core is not self.box:
            # The core keeps its share of the points: a wide box would leave the reference neighbourhood empty.
            k = n // 2
            clo, chi = np.maximum(self.core[:, 0], lo), np.minimum(self.core[:, 1], hi)
            pts[:k] = clo + unit[:k] * (chi - clo)
        return pts

    def _repair(self, theta):
        """Each row scaled by the largest ``t`` in (0, 1] with ``||K(t theta)||_2 <= gain_bound``."""
        if self.gain_bound is None:
            return theta
        norms = spectral_norms(self.structure.to_K(theta))
        over = norms > self.gain_bound
        if not over.any():
            return theta
        t = np.ones(theta.shape[0])
        if not self.structure.offset.any():
            t[over] = self.gain_bound / norms[over]  # ||K|| is homogeneous in theta
        else:
            # ||offset + t T theta||_2 is convex in t and below the bound at t = 0: bisect its crossing.
            lo, hi = np.zeros(over.sum()), np.ones(over.sum())
            sub = theta[over]
            for _ in range(_BISECTIONS):
                mid = 0.5 * (lo + hi)
                inside = spectral_norms(self.structure.to_K(mid[:, None] * sub)) <= self.gain_bound
                lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
            t[over] = lo
        return theta * t[:, None]

    def faces(self, theta):
        """The faces of the box the parameters ``theta`` (d,) lie on: a tuple of (index, "lower" or "upper")."""
        x = self.coords(theta)
        lo, hi = self.box[:, 0], self.box[:, 1]
        tol = FACE_TOL * (hi - lo)
        out = []
        for i in range(x.size):
            if x[i] <= lo[i] + tol[i]:
                out.append((i, "lower"))
            elif x[i] >= hi[i] - tol[i]:
                out.append((i, "upper"))
        return tuple(out)

    def face_names(self, faces):
        """``("KP[0,0] (upper bound 3.39)", ...)`` for the faces of :meth:`faces` (the bound as a gain)."""
        names = self.structure.param_names
        edges = self.box if self.scale is None else self.center[:, None] + self.scale[:, None] * np.sinh(self.box)
        return tuple(f"{names[i]} ({side} bound {edges[i, 0 if side == 'lower' else 1]:.6g})" for i, side in faces)

    def bounds_as_gains(self):
        """The box in structure parameters (d, 2) (what :attr:`TuneResult.bounds` reports)."""
        if self.scale is None:
            return self.box.copy()
        return self.center[:, None] + self.scale[:, None] * np.sinh(self.box)

    def gain_bound_active(self, theta, rtol=1e-6):
        """True if ``||K(theta)||_2`` is on the gain bound (to ``rtol``)."""
        if self.gain_bound is None:
            return False
        return bool(spectral_norms(self.structure.to_K(theta)) >= self.gain_bound * (1 - rtol))


__all__ = ["SearchSpace", "spectral_norms", "scipy_rng_kw", "FACE_TOL", "DEFAULT_SPAN"]
