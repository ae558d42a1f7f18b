"""Weights on the performance output ``s = [de/dt; C e]`` and on ``dw/dt``: what a certificate's gamma measures.

A certificate bounds the L2 gain from ``dw/dt`` to ``s``. With weights it bounds

    int_0^T ||W_s s||^2 dt <= gamma^2 int_0^T ||W_w dw/dt||^2 dt + s~(0)^T P s~(0),

``W_s = diag(I_n, W_z)``. Both weights are exact transformations of the same loop (nothing about the plant or the
controller changes): ``W_z C e`` is integrated with the gain ``K_I W_z^-1`` (``K_I C e`` unchanged) and the
disturbance enters as ``Gamma W_w^-1`` times ``w~ = W_w w`` (``Gamma w`` unchanged). A weight on the ``de/dt`` part
of ``s`` is a change of the error coordinates ``e~ = W_e e`` (the region, ``f`` and ``K_P`` change with it), so it is
refused, not transformed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ._gains import PIGains
from ._validation import as_float_array
from .exceptions import InputError, InputTypeError


def _weight_matrix(value, name):
    """A positive-definite weight: a vector of positive diagonal entries, or a symmetric positive-definite matrix."""
    W = as_float_array(value, name)
    if W.ndim == 1:
        if W.size == 0 or not np.all(W > 0):
            raise InputError(f"weights: {name} must have positive diagonal entries, got {W.tolist()}")
        W = np.diag(W)
    elif W.ndim != 2 or W.shape[0] != W.shape[1] or W.shape[0] == 0:
        raise InputError(f"weights: {name} must be a vector (diagonal) or a square matrix, got shape {W.shape}")
    if not np.allclose(W, W.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(W).max()))):
        raise InputError(f"weights: {name} ({W.shape[0]}x{W.shape[0]}) must be symmetric")
    if not float(np.linalg.eigvalsh(W).min()) > 0:
        raise InputError(f"weights: {name} ({W.shape[0]}x{W.shape[0]}) must be positive definite")
    W = W.copy()
    W.setflags(write=False)
    return W


@dataclass(frozen=True, eq=False)
class Weights:
    """Weights on the performance output ``s = [de/dt; C e]`` and on the disturbance derivative ``dw/dt``.

    A certificate made with weights (``certify(..., weights=...)``) bounds the weighted L2 gain

    ``int ||W_s s||^2 <= gamma^2 int ||W_w dw/dt||^2 + s~(0)^T P s~(0)``, ``W_s = diag(I, W_z)``,

    of the same loop: its storage ``P`` is that of ``s~ = [de/dt; W_z C e]``. Both weights are exact
    transformations (the integrator acts on ``W_z C e`` with the gain ``K_I W_z^-1``, the disturbance
    enters as ``Gamma W_w^-1`` times ``w~ = W_w w``), so the plant's trajectories are unchanged; a plant-scope
    region's ``w_box`` is mapped to the box containing ``W_w w_box``.

    Parameters
    ----------
    s : array_like, optional
        The weight on ``s``: ``W_z`` on its integrated part ``C e``, shape (p,) (diagonal) or (p, p); or the
        whole ``W_s``, shape (n + p,) or (n + p, n + p), whose ``de/dt`` block must be the identity (a weight
        there is a change of the error coordinates ``e~ = W_e e``: write ``f`` in them). Default identity.
    w : array_like, shape (l,) or (l, l), optional
        The weight ``W_w`` on ``dw/dt``. Default identity.

    Raises
    ------
    InputError
        A weight that is not a positive vector or a symmetric positive-definite matrix; against a plant
        (:meth:`check_fits`), a wrong shape or a weight on ``de/dt``.

    Examples
    --------
    >>> import mimopi as mp
    >>> W = mp.Weights(s=[2.0, 2.0], w=[[1.0, 0.0], [0.0, 4.0]])
    >>> W.s.tolist(), W.w.diagonal().tolist()
    ([[2.0, 0.0], [0.0, 2.0]], [1.0, 4.0])
    """

    s: np.ndarray | None = None
    w: np.ndarray | None = None

    def __post_init__(self):
        for key in ("s", "w"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _weight_matrix(value, key))

    def check_fits(self, plant):
        """The weights ``(W_z, W_w)`` for ``plant``, shapes (p, p) and (l, l); None where a weight is the identity.

        Parameters
        ----------
        plant : Plant

        Returns
        -------
        tuple of (ndarray or None)

        Raises
        ------
        InputError
            A shape that is neither (p, p) nor (n + p, n + p) for ``s`` nor (l, l) for ``w``, or a weight on
            ``de/dt``.
        """
        n, p, l_ = plant.n, plant.p, plant.l
        Wz = self.s
        if Wz is not None and Wz.shape[0] == n + p and Wz.shape[0] != p:
            off = np.abs(Wz[:n, n:]).max(initial=0.0)
            if np.abs(Wz[:n, :n] - np.eye(n)).max() > 0 or off > 0:
                raise InputError(
                    f"weights: s weights de/dt (its first {n} rows and columns are not [I 0]): that is a change of "
                    "the error coordinates e~ = W_e e; write f, the region and K_P in them, or weight only C e"
                )
            Wz = Wz[n:, n:]
        if Wz is not None and Wz.shape[0] != p:
            raise InputError(
                f"weights: s has shape {self.s.shape}, plant '{plant.name}' needs ({p}, {p}) on C e or "
                f"({n + p}, {n + p}) on s"
            )
        if self.w is not None and self.w.shape[0] != l_:
            raise InputError(f"weights: w has shape {self.w.shape}, plant '{plant.name}' needs ({l_}, {l_})")
        return tuple(None if W is None or np.array_equal(W, np.eye(W.shape[0])) else W for W in (Wz, self.w))

    def to_dict(self):
        """The weights as a JSON-ready dict (``s`` and ``w`` as nested lists or None).

        Returns
        -------
        dict
        """
        return {k: None if getattr(self, k) is None else getattr(self, k).tolist() for k in ("s", "w")}

    @classmethod
    def from_dict(cls, d):
        """Read :meth:`to_dict`'s output back.

        Parameters
        ----------
        d : dict

        Returns
        -------
        Weights
        """
        if not isinstance(d, dict):
            raise InputError(f"weights: expected a dict with 's' and 'w', got {type(d).__name__}")
        return cls(s=d.get("s"), w=d.get("w"))

    def describe(self):
        """One line: what gamma measures with these weights (the certificate's header line).

        Returns
        -------
        str
        """
        s = "I" if self.s is None else _fmt(self.s)
        w = "I" if self.w is None else _fmt(self.w)
        return (
            f"weights: gamma bounds the gain from W_w dw/dt to diag(I, W_z) s, W_z = {s} on C e, W_w = {w}; "
            "w, s and P below are the weighted W_w w, s~ = [de/dt; W_z C e] and its storage"
        )


def _fmt(W):
    if np.array_equal(W, np.diag(np.diag(W))):
        return "diag(" + ", ".join(f"{x:.4g}" for x in np.diag(W)) + ")"
    return "[" + "; ".join(" ".join(f"{x:.4g}" for x in row) for row in W) + "]"


def as_weights(weights, plant):
    """``weights`` (a Weights or None) checked against ``plant``, with ``s`` as ``W_z`` (p, p) and identity weights
    dropped; None when both are the identity."""
    if weights is None:
        return None
    if not isinstance(weights, Weights):
        raise InputTypeError(f"weights: expected a mimopi.Weights, got {type(weights).__name__}")
    Wz, Ww = weights.check_fits(plant)
    return None if Wz is None and Ww is None else Weights(s=Wz, w=Ww)  # s as W_z (p, p): what a certificate records


def loop_gain_stack(weights, K, n):
    """Stacked physical gains ``[K_P, K_I]`` (N, m, n + p) as the weighted loop's ``[K_P, K_I W_z^-1]``.

    One batched solve per call, the same arithmetic for one candidate (N = 1) as for many, so a batch and
    one-by-one :func:`~mimopi.certify` give the same bits. No weights (None) or no ``W_z``: ``K`` itself."""
    Wz = None if weights is None else weights.s
    if Wz is None:
        return K
    KI = np.linalg.solve(np.broadcast_to(Wz.T, (K.shape[0],) + Wz.shape), K[:, :, n:].transpose(0, 2, 1))
    return np.concatenate([K[:, :, :n], KI.transpose(0, 2, 1)], axis=2)


def storage_scaling(weights, plant):
    """``T = diag(I_n, W_z)``: ``s~ = T s``, so a weighted storage ``s~' P s~`` is ``s' (T P T) s``."""
    T = np.eye(plant.q)
    if weights is not None and weights.s is not None:
        T[plant.n :, plant.n :] = weights.s
    return T


def weighted_plant(weights, plant, region=None):
    """``(plant, region)`` in the weighted coordinates: ``C -> W_z C``, ``Gamma -> Gamma W_w^-1``, the region's
    ``w_box`` mapped to the box around ``W_w w_box`` (exact for a diagonal ``W_w``, a sound enclosure otherwise);
    the reference gains, if any, as the loop's ``[K_P, K_I W_z^-1]``. ``weights`` as :func:`as_weights` gives."""
    Wz, Ww = weights.s, weights.w
    loop = copy.copy(plant)
    if Wz is not None:
        C = Wz @ plant.integral_outputs
        C.setflags(write=False)
        loop.integral_outputs = C
    if Ww is not None:
        G = np.linalg.solve(Ww.T, plant.Gamma.T).T
        G.setflags(write=False)
        loop.Gamma = G
        if region is not None and region.w_box is not None:
            lo, hi = (np.asarray(x, dtype=float) for x in region.w_box)
            mid, half = Ww @ (0.5 * (lo + hi)), np.abs(Ww) @ (0.5 * (hi - lo))
            region = region.with_w_box((mid - half, mid + half))
    if plant.reference_gains is not None:
        ref = plant.reference_gains.check_fits(plant).K[None]
        loop.reference_gains = PIGains.from_stacked(loop_gain_stack(weights, ref, plant.n)[0], plant.n)
    return loop, region


def weighted_loop(weights, plant, gains, region):
    """The same loop in the weighted coordinates: :func:`weighted_plant` and the gains ``[K_P, K_I W_z^-1]``."""
    weights = as_weights(weights, plant)
    if weights is None:
        return plant, gains, region
    loop, region = weighted_plant(weights, plant, region)
    K = loop_gain_stack(weights, gains.check_fits(plant).K[None], plant.n)[0]
    return loop, PIGains.from_stacked(K, plant.n), region


def weighted_run(weights, s, integrals):
    """A run's weighted signals: ``(s~, int ||W_s s||^2, int ||W_w dw/dt||^2)`` at its output times.

    ``s`` (T, n + p) is the run's ``[de/dt; C e]``, ``integrals`` its running integrals with the Gram
    quadratures ``ce_gram`` = int (C e)(C e)' and ``w_dot_gram`` = int (dw/dt)(dw/dt)'
    (:attr:`Trajectory.integrals`): ``int ||W_s s||^2 = int ||s||^2 + tr((W_z' W_z - I) ce_gram)`` and
    ``int ||W_w dw/dt||^2 = tr(W_w' W_w w_dot_gram)`` (inf where ``int ||dw/dt||^2`` is: after a jump of w).
    ``weights`` as :func:`as_weights` gives (None: the unweighted signals)."""
    lhs, w_sq = integrals["s_sq"], integrals["omega_dot_sq"]
    if weights is None:
        return s, lhs, w_sq
    if "ce_gram" not in integrals or "w_dot_gram" not in integrals:
        raise InputError(
            "trajectory: it records no int (C e)(C e)' and int (dw/dt)(dw/dt)' (a run of simulate does; not a "
            "batch's run or an older file): a weighted certificate's inequality needs them"
        )
    s = np.array(s, dtype=float)
    if weights.s is not None:
        p = weights.s.shape[0]
        s[:, -p:] = s[:, -p:] @ weights.s.T
        lhs = lhs + np.einsum("ij,tji->t", weights.s.T @ weights.s - np.eye(p), integrals["ce_gram"])
    if weights.w is not None:
        w_sq = np.where(
            np.isinf(w_sq), np.inf, np.einsum("ij,tji->t", weights.w.T @ weights.w, integrals["w_dot_gram"])
        )
    return s, lhs, w_sq


def weighted_channels(weights, plant):
    """``(S, G_w)`` of the velocity form ``ds/dt = A_K s + G dw/dt`` in the physical ``s``: the output ``S s = W_s s``
    (``S = diag(I_n, W_z)``) and the input matrix ``G_w = G W_w^-1`` of the weighted ``W_w dw/dt`` -- the
    bounded-real inequality of the weighted gain is ``A'P + PA + S'S + P G_w G_w' P / gamma^2 <= 0``.
    ``weights`` as :func:`as_weights` gives (None: ``S = I``, ``G_w = G``)."""
    from ._closedloop import disturbance_matrix

    G = disturbance_matrix(plant)
    if weights is not None and weights.w is not None:
        G = np.linalg.solve(weights.w.T, G.T).T
    return storage_scaling(weights, plant), G


__all__ = ["Weights"]
