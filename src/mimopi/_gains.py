"""MIMO-PI gains ``K = [K_P, K_I]``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._io import read_json
from ._validation import as_float_array, as_mapping
from .exceptions import InputError, InputTypeError


@dataclass(frozen=True, eq=False)
class PIGains:
    """Gains of the coupled MIMO-PI controller ``u = K_P e + K_I int(C e) dt``.

    Parameters
    ----------
    KP : array_like, shape (m, n)
        Proportional gain.
    KI : array_like, shape (m, p)
        Integral gain (``p = n`` for the paper's structure).

    Raises
    ------
    InputError
        A gain that is not a matrix, has NaN or inf, or whose rows differ from
        the other's.

    See Also
    --------
    PIGains.from_stacked, PIGains.from_json

    Examples
    --------
    >>> import mimopi as mp
    >>> K = mp.PIGains(KP=[[1.0, 0.0], [0.0, 2.0]], KI=[[0.5, 0.0], [0.0, 0.5]])
    >>> K.m, K.n, K.p
    (2, 2, 2)
    >>> K.perturbed(0.5).KP.tolist()
    [[0.5, 0.0], [0.0, 1.5]]
    """

    KP: np.ndarray
    KI: np.ndarray

    def __post_init__(self):
        KP = as_float_array(self.KP, "KP")
        KI = as_float_array(self.KI, "KI")
        if KP.ndim == 1:
            KP = KP[None, :]
        if KI.ndim == 1:
            KI = KI[None, :]
        if KP.ndim != 2:
            raise InputError(f"KP: expected a matrix (m, n), got shape {np.shape(self.KP)}")
        if KI.ndim != 2:
            raise InputError(f"KI: expected a matrix (m, p), got shape {np.shape(self.KI)}")
        if KP.shape[0] != KI.shape[0]:
            raise InputError(f"KI: expected {KP.shape[0]} rows like KP, got shape {KI.shape}")
        KP, KI = KP.copy(), KI.copy()
        KP.setflags(write=False)
        KI.setflags(write=False)
        object.__setattr__(self, "KP", KP)
        object.__setattr__(self, "KI", KI)

    # ----------------------------------------------------------------- shape
    @property
    def m(self):
        """Number of inputs (rows of both gains)."""
        return self.KP.shape[0]

    @property
    def n(self):
        """Number of errors (columns of ``KP``)."""
        return self.KP.shape[1]

    @property
    def p(self):
        """Number of integrated errors (columns of ``KI``)."""
        return self.KI.shape[1]

    @property
    def K(self):
        """Stacked ``[K_P, K_I]``, shape (m, n + p)."""
        return np.hstack([self.KP, self.KI])

    def check_fits(self, plant, name="K"):
        """These gains, checked to fit ``plant``, as the loop applies them.

        For a plant with measured outputs ``y = C_y e`` (``Plant(..., outputs=C_y)``),
        ``KP`` may be (m, r), acting on ``y``; the loop then applies the full-state
        gain ``K_P C_y``, which is what is returned. A full-state ``KP`` (m, n) is
        accepted for such a plant only if it acts through ``y`` (``KP = K C_y``).

        Parameters
        ----------
        plant : Plant
        name : str
            The argument's name in the error message.

        Returns
        -------
        PIGains
            ``self``, or ``[K_P C_y, K_I]`` for output feedback with ``KP`` (m, r).

        Raises
        ------
        InputError
            ``KP`` is not (m, n) (or (m, r)) or ``KI`` is not (m, p) for the plant, or a
            full-state ``KP`` uses errors the plant does not measure.
        """
        Cy = getattr(plant, "outputs", None)
        on_outputs = Cy is not None and self.KP.shape == (plant.m, Cy.shape[0])  # the plant forbids a square C_y
        if not on_outputs and self.KP.shape != (plant.m, plant.n):
            want = f"({plant.m}, {plant.n})" if Cy is None else f"({plant.m}, {Cy.shape[0]}) on its outputs"
            raise InputError(f"{name}: KP has shape {self.KP.shape}, plant '{plant.name}' needs {want}")
        if self.KI.shape != (plant.m, plant.p):
            raise InputError(f"{name}: KI has shape {self.KI.shape}, plant '{plant.name}' needs ({plant.m}, {plant.p})")
        if on_outputs:
            return PIGains(self.KP @ Cy, self.KI)
        if Cy is not None:
            unmeasured = self.KP - (self.KP @ np.linalg.pinv(Cy)) @ Cy
            if np.abs(unmeasured).max() > 1e-9 * max(1.0, np.abs(self.KP).max()):
                raise InputError(
                    f"{name}: KP ({plant.m}, {plant.n}) acts on errors plant '{plant.name}' does not measure "
                    f"(outputs y = C_y e, {Cy.shape[0]} rows); give KP of shape ({plant.m}, {Cy.shape[0]})"
                )
        return self

    # ------------------------------------------------------------ factories
    @classmethod
    def from_stacked(cls, K, n):
        """Split a stacked ``[K_P, K_I]`` of shape (m, n + p) after column ``n``.

        Parameters
        ----------
        K : array_like, shape (m, n + p)
        n : int
            Number of columns of ``K_P``.

        Returns
        -------
        PIGains
        """
        K = as_float_array(K, "K", ndim=2)
        if not 0 < n < K.shape[1]:
            raise InputError(f"K: cannot split shape {K.shape} after {n} columns")
        return cls(K[:, :n], K[:, n:])

    def perturbed(self, eps):
        """``K - eps [I, I]``, the paper's perturbation of K* (Table 3).

        Parameters
        ----------
        eps : float

        Returns
        -------
        PIGains
        """
        eps = float(eps)
        if not np.isfinite(eps):
            raise InputError(f"eps: must be finite, got {eps}")
        return PIGains(self.KP - eps * np.eye(self.m, self.n), self.KI - eps * np.eye(self.m, self.p))

    # ------------------------------------------------------------------- I/O
    def to_dict(self):
        """The gains as nested lists (JSON-ready).

        Returns
        -------
        dict
            ``{"KP": [[...]], "KI": [[...]]}``.
        """
        return {"KP": self.KP.tolist(), "KI": self.KI.tolist()}

    @classmethod
    def from_dict(cls, d, name="gains"):
        """Gains from ``{"KP": ..., "KI": ...}``, or from a result dict that holds them under ``"K"``.

        Parameters
        ----------
        d : dict
        name : str
            The argument's name in error messages.

        Returns
        -------
        PIGains
        """
        if isinstance(d, dict) and isinstance(d.get("K"), dict):  # a TuneResult/Certificate JSON
            d = d["K"]
        d = as_mapping(d, name, ("KP", "KI"))
        return cls(d["KP"], d["KI"])

    @classmethod
    def from_json(cls, path):
        """Read gains from a JSON file holding ``{"KP": [[...]], "KI": [[...]]}``.

        A certificate or tuning result JSON (which stores the gains under ``"K"``)
        is accepted too.

        Parameters
        ----------
        path : str or os.PathLike

        Returns
        -------
        PIGains

        Raises
        ------
        InputError
            The file cannot be read, is not JSON or has no gains.
        """
        return cls.from_dict(read_json(path, "gains"), name="gains")

    def __eq__(self, other):
        if not isinstance(other, PIGains):
            return NotImplemented
        return (
            self.KP.shape == other.KP.shape
            and self.KI.shape == other.KI.shape
            and bool(np.array_equal(self.KP, other.KP) and np.array_equal(self.KI, other.KI))
        )

    def __hash__(self):
        return hash((self.KP.tobytes(), self.KI.tobytes(), self.KP.shape, self.KI.shape))

    def __repr__(self):
        return f"PIGains(KP={self.KP.tolist()}, KI={self.KI.tolist()})"


def as_gains(K, plant=None, name="K"):
    """Accept ``PIGains`` or a stacked array (m, n + p); check it fits ``plant``."""
    if isinstance(K, PIGains):
        gains = K
    elif isinstance(K, (list, tuple, np.ndarray)):
        if plant is None:
            raise InputTypeError(f"{name}: a stacked gain array needs a plant to split it; pass PIGains")
        arr = as_float_array(K, name, ndim=2)
        widths = {plant.n + plant.p: plant.n, getattr(plant, "r", plant.n) + plant.p: getattr(plant, "r", plant.n)}
        if arr.shape[0] != plant.m or arr.shape[1] not in widths:
            want = " or ".join(f"({plant.m}, {w})" for w in sorted(widths))
            raise InputError(f"{name}: expected shape {want} for [KP, KI], got {arr.shape}")
        gains = PIGains.from_stacked(arr, widths[arr.shape[1]])
    else:
        raise InputTypeError(f"{name}: expected PIGains or an array [KP, KI], got {type(K).__name__}")
    if plant is not None:
        gains = gains.check_fits(plant, name)
    return gains
