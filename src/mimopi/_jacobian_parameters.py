"""Parameters the Jacobians are affine in: ``J(e, u) = J_0 + sum_k theta_k(e, u) E_k (+ R)``, declared or found.

:class:`ParameterBasis` is what the parameterised polytope works with, whatever the source;
:class:`JacobianParameters` is a plant's own declaration (``Plant(..., parameters=...)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validation import as_float_array
from .exceptions import InputError, InputTypeError, PlantCodeError

#: Relative size of a difference between J and the declared J_0 + sum theta_k E_k that counts as rounding.
IDENTITY_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class ParameterBasis:
    """``J = J_0 + sum_k theta_k E_k + R`` over the entries (row-major ``J_e`` then ``J_u``).

    Attributes
    ----------
    J0 : ndarray (E,)
    directions : ndarray (r, E)
        The ``E_k``, one per row.
    functional : ndarray (r, E) or None
        ``theta = functional @ (J - J0)`` (parameters found from the span); None when ``theta`` is
        a function of ``(e, u)``.
    theta : callable or None
        ``(e, u) -> (N, r)`` (declared or symbolic parameters), plain numpy code.
    labels : tuple of str
        A name per parameter.
    source : {"span", "declared", "symbolic"}
    exact : bool
        ``R = 0`` (declared or symbolic), up to rounding.
    details : dict
        How the basis was chosen (singular values, rank, pivots) or checked.
    assumptions : tuple of str
        What the parameterisation relies on.
    """

    J0: np.ndarray
    directions: np.ndarray
    functional: np.ndarray | None
    theta: object
    labels: tuple
    source: str
    exact: bool
    details: dict = field(default_factory=dict)
    assumptions: tuple = ()

    @property
    def r(self):
        """Number of parameters."""
        return int(self.directions.shape[0])


class JacobianParameters:
    """A plant's declaration that its Jacobians are affine in a few parameters.

    ``J_e(e, u) = J_e0 + sum_k theta_k(e, u) E_e[k]`` and ``J_u(e, u) = J_u0 + sum_k theta_k(e, u) E_u[k]``
    exactly: the parameterised polytope (:class:`mimopi.ParameterPolytope`) then has ``2^r`` vertices
    per cell and no residual. ``J_0`` is fixed by the identity at the origin. The identity is checked
    against the plant's Jacobians (at the plant's probe points when the plant is built, at every
    sample of the bounding grid when a certificate uses it): a difference beyond rounding is an
    InputError. ``theta`` must be plain numpy code (as Jacobians are) so that its ranges can be
    bounded by affine arithmetic.

    Parameters
    ----------
    theta : callable
        ``theta(e, u) -> (N, r)`` for ``e`` (N, n) and ``u`` (N, m).
    E_e : array_like (r, n, n)
        The directions of the parameters in ``J_e``.
    E_u : array_like (r, n, m), optional
        Their directions in ``J_u`` (default zero: ``J_u`` does not depend on them).
    names : sequence of str, optional
        A name per parameter (default ``theta1, theta2, ...``).

    Examples
    --------
    ``de/dt = -e - e^3 + u``: ``J_e = -1 - 3 e^2`` is affine in ``theta = e^2``.

    >>> import numpy as np
    >>> import mimopi as mp
    >>> params = mp.JacobianParameters(lambda e, u: e**2, E_e=[[[-3.0]]], names=["e^2"])
    >>> plant = mp.Plant(lambda e, u: -e - e**3 + u, 1, 1, [[1.0]], jac_e=lambda e, u: (-1 - 3 * e**2)[:, :, None],
    ...                  jac_u=lambda e, u: np.ones((e.shape[0], 1, 1)), parameters=params)
    >>> plant.parameters.r
    1
    """

    def __init__(self, theta, E_e, E_u=None, names=None):
        if not callable(theta):
            raise InputTypeError(f"theta: expected a callable theta(e, u) -> (N, r), got {type(theta).__name__}")
        self.theta = theta
        self.E_e = as_float_array(E_e, "E_e", ndim=3)
        r = self.E_e.shape[0]
        if r < 1:
            raise InputError("E_e: expected at least one parameter direction (shape (r, n, n))")
        self.E_u = None if E_u is None else as_float_array(E_u, "E_u", ndim=3)
        if self.E_u is not None and self.E_u.shape[0] != r:
            raise InputError(f"E_u: expected {r} directions (one per parameter), got {self.E_u.shape[0]}")
        names = tuple(str(x) for x in names) if names is not None else tuple(f"theta{k + 1}" for k in range(r))
        if len(names) != r:
            raise InputError(f"names: expected {r} names (one per parameter), got {len(names)}")
        self.names = names

    @property
    def r(self):
        """Number of parameters."""
        return int(self.E_e.shape[0])

    def __repr__(self):
        return f"JacobianParameters(r={self.r}, names={list(self.names)})"

    def directions(self, n, m):
        """The directions as rows over the entries (row-major ``J_e`` then ``J_u``): (r, n*n + n*m).

        Parameters
        ----------
        n, m : int
            The plant's numbers of states and inputs.

        Returns
        -------
        ndarray (r, n*n + n*m)

        Raises
        ------
        InputError
            ``E_e`` or ``E_u`` does not have the plant's shape.
        """
        if self.E_e.shape[1:] != (n, n):
            raise InputError(f"E_e: expected shape ({self.r}, {n}, {n}) for this plant, got {self.E_e.shape}")
        E_u = np.zeros((self.r, n, m)) if self.E_u is None else self.E_u
        if E_u.shape[1:] != (n, m):
            raise InputError(f"E_u: expected shape ({self.r}, {n}, {m}) for this plant, got {E_u.shape}")
        return np.concatenate([self.E_e.reshape(self.r, -1), E_u.reshape(self.r, -1)], axis=1)

    def values(self, plant, e, u):
        """``theta(e, u)`` (N, r) as floats, checked for shape and finiteness.

        Parameters
        ----------
        plant : Plant
            Names the plant in messages.
        e : ndarray (N, n)
        u : ndarray (N, m)

        Returns
        -------
        ndarray (N, r)

        Raises
        ------
        PlantCodeError
            ``theta`` raised, or returned a wrong shape, NaN or inf.
        """
        try:
            with np.errstate(all="ignore"):
                th = np.asarray(self.theta(e, u), dtype=float)
        except Exception as exc:
            msg = str(exc).splitlines()[0] if str(exc) else ""
            raise PlantCodeError(f"plant '{plant.name}': parameters.theta raised {type(exc).__name__}: {msg}") from exc
        N = e.shape[0]
        if th.shape != (N, self.r):
            if th.shape == (N,) and self.r == 1:
                th = th[:, None]
            elif not (N == 1 and th.shape == (self.r,)):
                raise PlantCodeError(
                    f"plant '{plant.name}': parameters.theta returned shape {th.shape}, expected {(N, self.r)}"
                )
            th = th.reshape(N, self.r)
        if not np.isfinite(th).all():
            raise PlantCodeError(f"plant '{plant.name}': parameters.theta returned NaN or inf")
        return th

    def offset(self, plant):
        """``J_0 = J(0, u_ref) - sum_k theta_k(0, u_ref) E_k`` over the entries (E,).

        Parameters
        ----------
        plant : Plant

        Returns
        -------
        ndarray (n*n + n*m,)
        """
        e0, u0 = np.zeros((1, plant.n)), plant.u_ref[None]
        Je, Ju = plant.jacobians(e0, u0)
        J = np.concatenate([Je.reshape(-1), Ju.reshape(-1)])
        return J - self.values(plant, e0, u0)[0] @ self.directions(plant.n, plant.m)

    def check(self, plant, e, u):
        """Check ``J = J_0 + sum_k theta_k E_k`` at the points ``(e, u)``, to rounding.

        Parameters
        ----------
        plant : Plant
        e : ndarray (N, n)
        u : ndarray (N, m)

        Returns
        -------
        float
            The largest difference relative to the Jacobians' scale.

        Raises
        ------
        InputError
            The identity fails beyond rounding at some point (the message names it and the entry).
        """
        D = self.directions(plant.n, plant.m)
        J0 = self.offset(plant)
        Je, Ju = plant.jacobians(e, u)
        J = np.concatenate([Je.reshape(e.shape[0], -1), Ju.reshape(e.shape[0], -1)], axis=1)
        model = J0[None] + self.values(plant, e, u) @ D
        scale = max(1.0, float(np.abs(J).max()), float(np.abs(model).max()))
        diff = np.abs(J - model)
        worst = float(diff.max())
        if worst > IDENTITY_RTOL * scale:
            i, k = np.unravel_index(int(np.argmax(diff)), diff.shape)
            nn = plant.n * plant.n
            label = (
                f"J_e[{k // plant.n},{k % plant.n}]" if k < nn else f"J_u[{(k - nn) // plant.m},{(k - nn) % plant.m}]"
            )
            raise InputError(
                f"parameters: J_0 + sum theta_k E_k differs from the plant's {label} by {worst:.3g} at "
                f"e={np.round(e[i], 6).tolist()}, u={np.round(u[i], 6).tolist()}: the Jacobians are not affine in "
                "the declared parameters"
            )
        return worst / scale

    def basis(self, plant, e=None, u=None):
        """The :class:`ParameterBasis` of the declaration for ``plant``, checked at ``(e, u)`` if given.

        Parameters
        ----------
        plant : Plant
        e, u : ndarray (N, n) and (N, m), optional
            Points to check the identity at (the bounding grid).

        Returns
        -------
        ParameterBasis
        """
        details = {}
        if e is not None:
            details["identity_checked_at"] = int(e.shape[0])
            details["identity_worst_relative"] = self.check(plant, e, u)
        n_checked = details.get("identity_checked_at", 0)
        return ParameterBasis(
            J0=self.offset(plant),
            directions=self.directions(plant.n, plant.m),
            functional=None,
            theta=self.theta,
            labels=self.names,
            source="declared",
            exact=True,
            details=details,
            assumptions=(
                "the Jacobians equal J_0 + sum_k theta_k(e, u) E_k exactly, as the plant declares "
                f"(checked to rounding at {n_checked} points of the bounding grid)",
            ),
        )


__all__ = ["ParameterBasis", "JacobianParameters", "IDENTITY_RTOL"]
