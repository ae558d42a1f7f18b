"""Gain structures: which entries of ``K = [K_P, K_I]`` a tuner may move.

A structure is an affine map from a parameter vector ``theta`` (d,) to the
stacked gains, ``vec(K) = offset + T theta``, batched over leading axes. The
tuner searches over ``theta``; everything else sees ordinary gains.

- :func:`full`: every entry free (d = m (n + p)).
- :func:`diagonal`: ``K_P`` and ``K_I`` diagonal.
- :func:`coupled`: each of ``K_P`` and ``K_I`` a diagonal plus a skew-symmetric
  part, ``[[a, b], [-b, c]]`` for m = n = 2: the form of the paper's K*
  (eq. (K2): ``K_P = [[1.6968, 0.5906], [-0.5906, 1.9556]]``,
  ``K_I = [[3.4869, 0.1784], [-0.1784, 3.4869]]``).
- :func:`masked`: a user mask of free entries, the others fixed at ``base``.
"""

from __future__ import annotations

import numpy as np

from .._gains import PIGains
from .._validation import as_float_array
from ..exceptions import InputError, InputTypeError


class GainStructure:
    """``vec(K) = offset + T theta`` (row-major vec of the (m, n + p) stacked gains).

    Parameters
    ----------
    T : array (m * (n + p), d)
    offset : array (m * (n + p),)
    m, n, p : int
    name : str
    param_names : sequence of str, length d
    """

    def __init__(self, T, offset, m, n, p, name, param_names):
        T = np.asarray(T, dtype=float)
        q = n + p
        if T.ndim != 2 or T.shape[0] != m * q:
            raise InputError(f"structure: T must have {m * q} rows, got shape {T.shape}")
        if T.shape[1] == 0:
            raise InputError("structure: no free gain entries")
        self.T = T
        self.offset = np.asarray(offset, dtype=float).reshape(m * q)
        self.m, self.n, self.p = int(m), int(n), int(p)
        self.name = str(name)
        self.param_names = tuple(param_names)
        if len(self.param_names) != T.shape[1]:
            raise InputError("structure: one name per parameter")
        self._pinv = np.linalg.pinv(T)

    @property
    def n_params(self):
        return self.T.shape[1]

    @property
    def q(self):
        return self.n + self.p

    def to_K(self, theta):
        """Stacked gains (..., m, n + p) from parameters (..., d)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1] != self.n_params:
            raise InputError(f"theta: expected {self.n_params} parameters in the last axis, got shape {theta.shape}")
        vec = self.offset + theta @ self.T.T
        return vec.reshape(theta.shape[:-1] + (self.m, self.q))

    def to_gains(self, theta):
        return PIGains.from_stacked(self.to_K(theta), self.n)

    def from_K(self, K):
        """Parameters of the structured gains nearest to ``K`` (least squares; exact if ``K`` fits)."""
        if isinstance(K, PIGains):
            K = K.K
        K = np.asarray(K, dtype=float)
        vec = K.reshape(K.shape[:-2] + (self.m * self.q,)) - self.offset
        return vec @ self._pinv.T

    def contains(self, K, tol=1e-12):
        """True if ``K`` has this structure (to ``tol``, relative to its size)."""
        if isinstance(K, PIGains):
            K = K.K
        K = np.asarray(K, dtype=float)
        back = self.to_K(self.from_K(K))
        return bool(np.abs(back - K).max() <= tol * max(1.0, np.abs(K).max()))

    def check_fits(self, plant, name="structure"):
        self.check_fits_dims(plant.m, plant.n, plant.p, name, f"plant '{plant.name}' has")
        Cy = getattr(plant, "outputs", None)
        if Cy is not None:  # a full-state structure on an output-feedback plant must act through y = C_y e
            KP = self.T.T.reshape(-1, self.m, self.q)[:, :, : self.n]
            if np.abs(KP - KP @ np.linalg.pinv(Cy) @ Cy).max(initial=0.0) > 1e-9 * max(1.0, np.abs(KP).max()):
                raise InputError(
                    f"{name}: moves K_P entries on errors plant '{plant.name}' does not measure; give a structure "
                    f"for (m, r, p) = {(self.m, Cy.shape[0], self.p)} (K_P on y = C_y e)"
                )
        return self

    def check_fits_dims(self, m, n, p, name="structure", has="the plant has"):
        if (self.m, self.n, self.p) != (m, n, p):
            raise InputError(f"{name}: is for (m, n, p) = {(self.m, self.n, self.p)}, {has} {(m, n, p)}")
        return self

    def to_dict(self):
        return {
            "name": self.name,
            "T": self.T.tolist(),
            "offset": self.offset.tolist(),
            "m": self.m,
            "n": self.n,
            "p": self.p,
            "param_names": list(self.param_names),
        }

    @classmethod
    def from_dict(cls, d):
        return cls(d["T"], d["offset"], d["m"], d["n"], d["p"], d["name"], d["param_names"])

    def __repr__(self):
        return f"GainStructure({self.name!r}, {self.n_params} parameters: {', '.join(self.param_names)})"


def _entry(block, i, j):
    return f"{block}[{i},{j}]"


def _column(m, q, entries):
    """One column of T: +-1 at the listed (row, col, sign) positions."""
    col = np.zeros(m * q)
    for i, j, s in entries:
        col[i * q + j] = s
    return col


def full(m, n, p):
    """Every entry of ``[K_P, K_I]`` free."""
    q = n + p
    names = [_entry("KP", i, j) if j < n else _entry("KI", i, j - n) for i in range(m) for j in range(q)]
    return GainStructure(np.eye(m * q), np.zeros(m * q), m, n, p, "full", names)


def diagonal(m, n, p):
    """Diagonal ``K_P`` and ``K_I`` (entries (i, i) of each block)."""
    q = n + p
    cols, names = [], []
    for block, off, width in (("KP", 0, n), ("KI", n, p)):
        for i in range(min(m, width)):
            cols.append(_column(m, q, [(i, off + i, 1.0)]))
            names.append(_entry(block, i, i))
    return GainStructure(np.stack(cols, axis=1), np.zeros(m * q), m, n, p, "diagonal", names)


def coupled(m, n, p):
    """Each block diagonal + skew-symmetric: ``[[a, b], [-b, c]]`` for 2 x 2 (the form of K*)."""
    if not m == n == p:
        raise InputError(f"structure: 'coupled' needs square blocks (m = n = p), got m={m}, n={n}, p={p}")
    q = n + p
    cols, names = [], []
    for block, off in (("KP", 0), ("KI", n)):
        for i in range(m):
            cols.append(_column(m, q, [(i, off + i, 1.0)]))
            names.append(_entry(block, i, i))
        for i in range(m):
            for j in range(i + 1, m):
                cols.append(_column(m, q, [(i, off + j, 1.0), (j, off + i, -1.0)]))
                names.append(f"{_entry(block, i, j)}=-{_entry(block, j, i)}")
    return GainStructure(np.stack(cols, axis=1), np.zeros(m * q), m, n, p, "coupled", names)


def masked(mask, n, base=None, name="mask"):
    """Free entries where ``mask`` (m, n + p) is True; the others fixed at ``base`` (default 0)."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise InputTypeError(
            f"structure: a mask must be a boolean (m, n + p) array, got {mask.dtype} of shape {mask.shape}"
        )
    m, q = mask.shape
    p = q - n
    if p < 1:
        raise InputError(f"structure: mask has {q} columns, need more than n = {n}")
    if base is None:
        offset = np.zeros((m, q))
    else:
        offset = as_float_array(base.K if isinstance(base, PIGains) else base, "base", shape=(m, q)).copy()
    offset[mask] = 0.0
    cols, names = [], []
    for i in range(m):
        for j in range(q):
            if mask[i, j]:
                cols.append(_column(m, q, [(i, j, 1.0)]))
                names.append(_entry("KP", i, j) if j < n else _entry("KI", i, j - n))
    if not cols:
        raise InputError("structure: the mask frees no entry")
    return GainStructure(np.stack(cols, axis=1), offset.reshape(-1), m, n, p, name, names)


STRUCTURES = {"full": full, "diagonal": diagonal, "coupled": coupled}


def through_outputs(structure, Cy):
    """The structure of ``[K_P, K_I]`` (m, r + p) on measured outputs ``y = C_y e`` as full-state gains
    ``[K_P C_y, K_I]`` (m, n + p): ``vec(K) = (I_m kron M^T) (offset + T theta)``, ``M = diag(C_y, I_p)``."""
    r, n = Cy.shape
    p = structure.p
    if structure.n != r:
        raise InputError(f"structure: is for r = {structure.n} outputs, the plant measures {r}")
    M = np.block([[Cy, np.zeros((r, p))], [np.zeros((p, n)), np.eye(p)]])
    E = np.kron(np.eye(structure.m), M.T)
    return GainStructure(
        E @ structure.T, E @ structure.offset, structure.m, n, p, structure.name, structure.param_names
    )


def make_structure(spec, plant, base=None):
    """A :class:`GainStructure` for ``plant`` from a name, a boolean mask or a structure.

    For a plant with measured outputs ``y = C_y e`` the name or mask is for the gains on ``y``,
    ``[K_P, K_I]`` of shape (m, r + p), and the structure returned maps them to ``[K_P C_y, K_I]``.
    """
    Cy = getattr(plant, "outputs", None)
    r = plant.n if Cy is None else Cy.shape[0]
    if isinstance(spec, GainStructure):
        if Cy is not None and spec.n == r:
            return through_outputs(spec.check_fits_dims(plant.m, r, plant.p), Cy)
        return spec.check_fits(plant)
    if isinstance(spec, str):
        if spec not in STRUCTURES:
            raise InputError(
                f"structure: must be one of {', '.join(map(repr, STRUCTURES))}, a boolean mask or a GainStructure; got {spec!r}"
            )
        structure = STRUCTURES[spec](plant.m, r, plant.p)
    elif isinstance(spec, (np.ndarray, list, tuple)):
        mask = np.asarray(spec)
        if mask.dtype != bool:
            raise InputTypeError(f"structure: a mask must be boolean, got dtype {mask.dtype}")
        if mask.shape != (plant.m, r + plant.p):
            on = "" if Cy is None else f" (K_P on the {r} measured outputs)"
            raise InputError(f"structure: mask must have shape ({plant.m}, {r + plant.p}){on}, got {mask.shape}")
        structure = masked(mask, r, base=base)
    else:
        raise InputTypeError(
            f"structure: expected a name, a boolean mask or a GainStructure, got {type(spec).__name__}"
        )
    return structure if Cy is None else through_outputs(structure, Cy)


__all__ = ["GainStructure", "full", "diagonal", "coupled", "masked", "make_structure", "through_outputs", "STRUCTURES"]
