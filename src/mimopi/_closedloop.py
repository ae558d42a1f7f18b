"""The velocity-form closed loop ``ds/dt = A_K(e, u) s + G dw/dt`` (paper eq. (5)).

With ``s = [de/dt; C e]`` (``C = I`` in the paper): ``A_K = D1 + D2 K`` with
``D1 = [[J_e, 0], [C, 0]]``, ``D2 = [[J_u], [0]]`` and ``G = [[Gamma], [0]]``.
Every function is batched over points (``e`` (N, n), ``u`` (N, m)) and returns
stacks (N, q, q), ``q = n + p``; :func:`compose` is the one place where
``D1 + D2 K`` is formed.
"""

from __future__ import annotations

import numpy as np

from ._distinct import distinct
from ._gains import as_gains
from ._plant import check_plant
from ._validation import points_2d
from .exceptions import InputError


def velocity_matrices(Je, Ju, C):
    """``(D1, D2)`` from stacks of Jacobians ``J_e`` (N, n, n), ``J_u`` (N, n, m) and ``C`` (p, n)."""
    N, n, m = Ju.shape
    q = n + C.shape[0]
    D1 = np.zeros((N, q, q))
    D1[:, :n, :n] = Je
    D1[:, n:, :n] = C
    D2 = np.zeros((N, q, m))
    D2[:, :n, :] = Ju
    return D1, D2


def compose(Je, Ju, C, K):
    """``A = D1 + D2 K`` from stacks of Jacobians, for one gain or a stack of gains.

    ``J_e`` (N, n, n), ``J_u`` (N, n, m), ``C`` (p, n); ``K`` (m, q) gives
    (N, q, q), a stack (NK, m, q) gives (NK, N, q, q). The product is formed as
    ``D2 K`` with ``D2`` of q rows for every caller: BLAS may round a one-row
    product (n = 1) differently, and per matrix the stacked product is the
    single one bit for bit (broadcast ``matmul``; ``einsum`` sums in another order).
    """
    D1, D2 = velocity_matrices(np.asarray(Je, dtype=float), np.asarray(Ju, dtype=float), np.asarray(C, dtype=float))
    K = np.asarray(K, dtype=float)
    A = D2 @ K if K.ndim == 2 else D2[None] @ K[:, None]
    A += D1  # in place: the same sums as D1 + D2 K, without a second stack
    return A


def distinct_jacobians(Je, Ju):
    """The distinct ``(J_e, J_u)`` pairs of a stack of points (exact bit patterns, :mod:`mimopi._distinct`).

    What does not depend on K is reduced once: plants whose Jacobians depend on a
    few coordinates repeat the same pair at many points (the UAV's depend on
    ``e_gamma`` only). Returns ``(Je_d, Ju_d, inverse)``, the distinct pairs in
    order of first occurrence and the index of each point's pair.
    """
    N = Je.shape[0]
    first, inverse = distinct(np.concatenate([Je.reshape(N, -1), Ju.reshape(N, -1)], axis=1))
    return Je[first], Ju[first], inverse


def velocity_form(plant, e, u=None):
    """``(D1, D2)`` of the velocity-form loop at the points ``(e, u)``.

    Parameters
    ----------
    plant : Plant
        The plant (its Jacobians and integral outputs ``C``).
    e : array_like (N, n)
        Error states.
    u : array_like (N, m), optional
        Inputs at which ``J_u`` is taken; default the plant's ``u_ref``.

    Returns
    -------
    D1 : ndarray (N, q, q)
        ``[[J_e, 0], [C, 0]]``.
    D2 : ndarray (N, q, m)
        ``[[J_u], [0]]``.

    See Also
    --------
    closed_loop_matrix : ``A_K = D1 + D2 K``.

    Examples
    --------
    >>> import mimopi as mp
    >>> import numpy as np
    >>> D1, D2 = mp.velocity_form(mp.examples.uav_guidance(), np.zeros((1, 2)))
    >>> D1.shape, D2.shape
    ((1, 4, 4), (1, 4, 2))
    """
    check_plant(plant)
    Je, Ju = plant.jacobians(e, u)
    return velocity_matrices(Je, Ju, plant.integral_outputs)


def check_disturbance_enters(plant):
    """Refuse a plant whose ``Gamma`` is zero (see :func:`disturbance_matrix`)."""
    check_plant(plant)
    if not np.any(plant.Gamma):
        raise InputError(
            f"Gamma: plant '{plant.name}' has Gamma = 0, so no disturbance enters the loop: its L2 gain from "
            "dw/dt is exactly 0 on any region where it is stable, and there is no gamma to certify"
        )


def disturbance_matrix(plant):
    """``G = [[Gamma], [0]]``, the disturbance matrix of the velocity form.

    Parameters
    ----------
    plant : Plant
        The plant (its disturbance input matrix ``Gamma``).

    Returns
    -------
    ndarray (q, l)

    Raises
    ------
    InputError
        ``Gamma`` is zero: no disturbance enters the loop, its L2 gain is exactly 0 and there is no
        gamma to certify (every level, the tuning and the falsification refuse it the same way).

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.disturbance_matrix(mp.examples.uav_guidance()).shape
    (4, 2)
    """
    check_disturbance_enters(plant)
    G = np.zeros((plant.q, plant.l))
    G[: plant.n] = plant.Gamma
    return G


def closed_loop_matrix(plant, K, e, u=None):
    """``A_K(e, u) = D1(e, u) + D2(e, u) K`` for a batch of points.

    Parameters
    ----------
    plant : Plant
        The plant (its Jacobians and integral outputs ``C``).
    K : PIGains or array (m, q)
        The gains ``[K_P, K_I]``.
    e : array_like (N, n) or (n,)
        Error states.
    u : array_like (N, m) or (m,), optional
        Inputs at which ``J_u`` is taken; default the plant's ``u_ref``.

    Returns
    -------
    ndarray (N, q, q)

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> A0 = mp.closed_loop_matrix(uav_guidance(), K_STAR, [0.0, 0.0])[0]
    >>> print(round(float(mp.spectral_abscissa(A0)), 4))
    -0.3297
    """
    check_plant(plant)
    gains = as_gains(K, plant)
    e = points_2d(e, "e", plant.n)
    Je, Ju = plant.jacobians(e, u)
    return compose(Je, Ju, plant.integral_outputs, gains.K)


def closed_loop_at_origin(plant, K, u=None):
    """``A_K(0)``: the closed-loop matrix at ``e = 0``, ``u = u_ref``; shape (q, q)."""
    return closed_loop_matrix(plant, K, np.zeros((1, plant.n)), u)[0]


def origin_jacobians(plant):
    """``J_e``, ``J_u`` at ``e = 0``, ``u = u_ref`` as stacks of one: what ``A_K(0)`` is composed from."""
    return plant.jacobians(np.zeros((1, plant.n)), None)


__all__ = [
    "velocity_form",
    "velocity_matrices",
    "distinct_jacobians",
    "disturbance_matrix",
    "compose",
    "closed_loop_matrix",
    "closed_loop_at_origin",
    "origin_jacobians",
]
