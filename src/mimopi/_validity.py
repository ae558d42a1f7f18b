"""Region of validity of a certificate: the initial states and disturbance energies it is guaranteed for.

With ``V(s) = 1/2 s^T P s`` and ``dV/dt <= 1/2 (gamma^2 ||dw/dt||^2 - ||s||^2)`` in the region, the
level set ``s^T P s < rho`` inside the region keeps ``e(t)`` in it; docs/levels.md derives ``rho``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular

from ._gains import as_gains
from ._plant import check_plant
from ._region import Box
from ._validation import as_bool, as_float_array, as_positive_float
from .exceptions import InputError, InputTypeError

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class ValidityRegion:
    """Initial states and disturbance energies for which a certificate holds.

    The guarantee: if ``s(0)^T P s(0) + gamma^2 E < rho`` with
    ``E = int ||dw/dt||^2 dt`` and the inputs stay in the covered input box,
    then ``e(t)`` stays in the region (and, if ``rates_covered``, every rate
    limit stays inactive) for all t, so the dissipation inequality holds.

    Attributes
    ----------
    P : ndarray (q, q)
    gamma : float
    rho : float
        The guaranteed level.
    rho_region : float
        Largest level whose e-projection lies in the region.
    rho_rate : float
        Largest level on which ``|K_j s|`` stays within the rate limits (inf if none).
    binding : str
        What fixes ``rho`` (a face of the box or a rate limit).
    rates_covered : bool
        Rate limits are inactive on the whole level set ``rho``.
    rates_could_be_active : bool
        Some rate limit could be active on the ``rho_region`` level set.
    uncovered_axes : tuple of str
        Error axes not determined by ``s`` (``C`` has no row for them): their
        staying in the region is still an assumption.
    e_extent, edot_extent : ndarray (n,)
        ``max |e_i|`` and ``max |de_i/dt|`` on the level set ``rho`` (NaN when not determined).
    rate_extent : ndarray (m,)
        ``max |du_j/dt|`` on the level set ``rho``.
    rate_limit : ndarray (m,)
        The symmetric rate limit used per input (inf if none).
    state_names, input_names : tuple of str
        Names of the error axes and inputs (for the summary).
    details : dict
        The levels ``rho`` of every face and rate limit.
    scope : {"model", "plant"}
        "plant" when ``rho`` is also the level at which the inputs and the uncovered axes are proven to stay
        in their boxes (the certificate's closure): then nothing about ``u`` is assumed.

    See Also
    --------
    validity_region : computes it; :attr:`Certificate.validity` holds it.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> v = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).validity
    >>> print(round(float(v.rho), 4), v.binding)
    0.2978 rate limit of phi (0.523599)
    >>> bool(v.contains([0.0, 0.0, 0.01, 0.01], energy=1e-4))
    True
    """

    P: np.ndarray
    gamma: float
    rho: float
    rho_region: float
    rho_rate: float
    binding: str
    rates_covered: bool
    rates_could_be_active: bool
    uncovered_axes: tuple
    e_extent: np.ndarray
    edot_extent: np.ndarray
    rate_extent: np.ndarray
    rate_limit: np.ndarray
    state_names: tuple = ()
    input_names: tuple = ()
    details: dict = field(default_factory=dict)
    scope: str = "model"

    @property
    def max_energy(self):
        """Largest ``int ||dw/dt||^2`` covered from ``s(0) = 0`` (strictly less than this)."""
        return self.rho / self.gamma**2

    def level(self, s0):
        """The storage level ``s0^T P s0`` of velocity-form states ``s0 = [de/dt; C e]``.

        Parameters
        ----------
        s0 : array_like (q,) or (N, q)
            One state or a batch.

        Returns
        -------
        float or ndarray (N,)

        Raises
        ------
        InputError
            ``s0`` is not of length q (or (N, q)).
        """
        s0 = as_float_array(s0, "s0")
        q = self.P.shape[0]
        if s0.ndim not in (1, 2) or s0.shape[-1] != q:
            raise InputError(
                f"s0: expected velocity-form states of length {q} (shape ({q},) or (N, {q})), got {s0.shape}"
            )
        return np.einsum("...i,ij,...j->...", s0, self.P, s0)

    def energy_budget(self, s0):
        """Disturbance energy ``E = int ||dw/dt||^2 dt`` still covered from ``s0``: ``(rho - s0^T P s0) / gamma^2``.

        Parameters
        ----------
        s0 : array_like (q,) or (N, q)
            Initial velocity-form states.

        Returns
        -------
        float or ndarray (N,)
            The guarantee holds for every energy strictly below it; negative where ``s0`` is outside the level
            set (no energy is covered).

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> v = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).validity
        >>> bool(v.energy_budget([0.0, 0.0, 0.0, 0.0]) == v.max_energy)
        True
        """
        return (self.rho - self.level(s0)) / self.gamma**2

    def boundary_points(self, n, rng=None, fraction=1.0):
        """Random states on the level set ``s^T P s = fraction * rho`` (to test the guarantee by simulation).

        With ``P = L L^T``, ``s = L^-T z`` for standard normal ``z``, scaled onto the level set: the
        directions are uniform in the metric of ``P``.

        Parameters
        ----------
        n : int
            Number of states.
        rng : int or numpy.random.Generator, optional
            Seed or generator.
        fraction : float
            Fraction of ``rho`` (below 1: strictly inside the guaranteed set).

        Returns
        -------
        ndarray (n, q)

        Examples
        --------
        >>> import mimopi as mp
        >>> import numpy as np
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> v = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).validity
        >>> S = v.boundary_points(3, rng=0, fraction=0.5)
        >>> np.round(v.level(S) / v.rho, 12).tolist()
        [0.5, 0.5, 0.5]
        """
        rng = np.random.default_rng(rng)
        Z = rng.standard_normal((int(n), self.P.shape[0]))
        L = np.linalg.cholesky(self.P)

        S = solve_triangular(L.T, Z.T, lower=False).T
        S *= np.sqrt(fraction * self.rho / self.level(S))[:, None]
        return S

    def contains(self, s0, energy=0.0):
        """Whether the guarantee covers initial states ``s0`` with disturbance energy ``energy``.

        Parameters
        ----------
        s0 : array_like (q,) or (N, q)
            Initial velocity-form states ``[de/dt(0); C e(0)]``.
        energy : float or array_like (N,)
            ``int ||dw/dt||^2 dt`` of the disturbance.

        Returns
        -------
        bool or ndarray of bool (N,)
            True where ``s0^T P s0 + gamma^2 energy < rho``.
        """
        return self.level(s0) + self.gamma**2 * np.asarray(energy, dtype=float) < self.rho

    def to_dict(self):
        """The region as a JSON-ready dict (without ``P`` and ``gamma``, which the certificate stores).

        Returns
        -------
        dict
            The levels, extents, rate limits, :meth:`statement` and ``details``; a level is None (null) where
            it is infinite (no face of the box and no rate limit constrains ``s``).
        """

        def num(x):
            return float(x) if np.isfinite(x) else None

        def arr(a):
            return [num(x) for x in np.asarray(a, dtype=float)]

        return {
            "rho": num(self.rho),
            "rho_region": num(self.rho_region),
            "rho_rate": num(self.rho_rate),
            "binding": self.binding,
            "max_energy": num(self.max_energy),
            "rates_covered": bool(self.rates_covered),
            "rates_could_be_active": bool(self.rates_could_be_active),
            "uncovered_axes": list(self.uncovered_axes),
            "e_extent": arr(self.e_extent),
            "edot_extent": arr(self.edot_extent),
            "rate_extent": arr(self.rate_extent),
            "rate_limit": arr(self.rate_limit),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "statement": self.statement(),
            "scope": self.scope,
            **self.details,
        }

    @classmethod
    def from_dict(cls, d, P, gamma):
        """Rebuild a region from the output of :meth:`to_dict` and its certificate's storage and gain.

        Parameters
        ----------
        d : dict
            The output of :meth:`to_dict` (``rho`` required).
        P : array_like (q, q)
            The certificate's storage matrix.
        gamma : float
            The certificate's gamma.

        Returns
        -------
        ValidityRegion
            Null levels read back as inf, null extents as NaN.
        """

        def arr(a):
            return np.array([np.nan if x is None else float(x) for x in (a or [])], dtype=float)

        def num(x, default=np.inf):
            return default if x is None else float(x)

        rl = arr(d.get("rate_limit"))
        rl[np.isnan(rl)] = np.inf
        return cls(
            P=np.asarray(P, dtype=float),
            gamma=float(gamma),
            rho=num(d["rho"]),
            rho_region=num(d.get("rho_region")),
            rho_rate=num(d.get("rho_rate")),
            binding=d.get("binding", ""),
            rates_covered=bool(d.get("rates_covered", False)),
            rates_could_be_active=bool(d.get("rates_could_be_active", True)),
            uncovered_axes=tuple(d.get("uncovered_axes", ())),
            e_extent=arr(d.get("e_extent")),
            edot_extent=arr(d.get("edot_extent")),
            rate_extent=arr(d.get("rate_extent")),
            rate_limit=rl,
            details={"include_rates": d.get("include_rates", True)},
            state_names=tuple(str(x) for x in d.get("state_names") or ()),
            input_names=tuple(str(x) for x in d.get("input_names") or ()),
            scope=d.get("scope", "model") if d.get("scope") in ("model", "plant") else "model",
        )

    def statement(self):
        """The guarantee in one sentence.

        Returns
        -------
        str

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> print(mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).validity.statement())
        if s(0)^T P s(0) + 10.5556^2 * int||dw/dt||^2 < 0.297847 (from rest: int||dw/dt||^2 < 0.00267316)
        and u stays in the covered input box, then e stays in the region and no rate limit is active
        """
        head = (
            f"if s(0)^T P s(0) + {self.gamma:.6g}^2 * int||dw/dt||^2 < {self.rho:.6g} "
            f"(from rest: int||dw/dt||^2 < {self.max_energy:.6g})"
        )
        if self.scope == "plant":
            return (
                f"{head}, w(t) stays in the w_box and (e(0), u(0)) lies in the closure's start box, then u and e "
                "stay in the certificate's input and state boxes and no actuator limit is active"
            )
        s = f"{head} and u stays in the covered input box, then e stays in the region"
        if self.rates_covered:
            s += " and no rate limit is active"
        if self.uncovered_axes:
            s += f" (axes {', '.join(self.uncovered_axes)} assumed to stay in it)"
        return s

    def summary_lines(self):
        """The region in a few lines (what :meth:`Certificate.summary` prints under "validity region").

        Returns
        -------
        list of str
            The level ``rho`` and what binds it, the extents of ``e`` on the level set, and the input rates
            against their limits (when the plant has rate limits).
        """
        names = self.state_names or tuple(f"e{i + 1}" for i in range(len(self.e_extent)))
        ext = ", ".join(f"|{nm}| <= {x:.4g}" for nm, x in zip(names, self.e_extent) if np.isfinite(x))
        lines = [
            f"rho = {self.rho:.6g} ({self.binding}); from rest: int||dw/dt||^2 < {self.max_energy:.6g}",
            f"on the level set: {ext}" if ext else "on the level set: -",
        ]
        if np.isfinite(self.rate_limit).any():
            inp = self.input_names or tuple(f"u{j + 1}" for j in range(len(self.rate_extent)))
            rates = ", ".join(
                f"|{_rate_of(nm)}| <= {x:.4g} (limit {lim:.4g})"
                for nm, x, lim in zip(inp, self.rate_extent, self.rate_limit)
            )
            lines.append(f"rates: {rates}" + ("" if self.rates_covered else " - limits may be active"))
        return lines


def _rate_of(name):
    """``d<name>/dt`` for an identifier such as ``u1``, ``d(<name>)/dt`` for any other name (``pump 1``)."""
    return f"d{name}/dt" if name.isidentifier() else f"d({name})/dt"


def _quad_inv(L, c):
    """``c^T P^-1 c`` for P = L L^T (c may be a stack (k, q))."""
    # numpy's solve: scipy's solve_triangular costs ~1 ms of overhead per call for these small matrices
    y = np.linalg.solve(L, np.atleast_2d(c).T)
    return np.sum(y * y, axis=0)


def covered_axes(plant):
    """The error axes the velocity-form state determines, and the rows that pick them out of ``s``.

    ``e_i = w^T (C e)`` needs ``C^T w = unit_i``: solvable iff ``e_i`` lies in the row space of ``C``.

    Returns
    -------
    covered : ndarray of bool (n,)
    c : ndarray (k, q)
        ``c[j] @ s = e_i`` for the j-th covered axis ``i``.
    """
    n, q = plant.n, plant.q
    C = plant.integral_outputs
    W, *_ = np.linalg.lstsq(C.T, np.eye(n), rcond=None)  # (p, n): column i is w for e_i
    covered = np.linalg.norm(C.T @ W - np.eye(n), axis=0) <= 1e-10 * max(1.0, np.abs(C).max())
    axes = np.flatnonzero(covered)
    c = np.zeros((axes.size, q))
    c[:, n:] = W[:, axes].T
    return covered, c


def validity_region(plant, K, region, P, gamma, include_rates=True, rho_max=None, rho_max_reason=""):
    """The region of validity of storage ``P`` with gain ``gamma``: the largest level set of ``s^T P s`` in the region.

    ``rho = min_i h_i^2 / (c_i^T P^-1 c_i)`` over the faces ``|e_i| <= h_i`` of
    the box (``c_i`` picks ``e_i`` out of ``s = [de/dt; C e]``); with
    ``include_rates`` also below the level where ``|K_j s|`` could reach a
    rate limit. If ``s(0)^T P s(0) + gamma^2 int ||dw/dt||^2 < rho``, ``e(t)``
    stays in the region.

    Parameters
    ----------
    plant : Plant
        The plant (its limits and integral outputs).
    K : PIGains or array (m, q)
        The gains (for the input rates ``K s``).
    region : Box
        The region the certificate holds on (symmetric about 0 or not).
    P : array (q, q), symmetric positive definite
        The storage matrix of ``V(s) = 1/2 s^T P s``.
    gamma : float
        The certified gain.
    include_rates : bool
        Cap ``rho`` so that the plant's rate limits cannot be active.
    rho_max : float, optional
        A further cap on ``rho`` (the level at which a certificate's inputs are proven to stay in their box);
        the region's ``scope`` is then "plant".
    rho_max_reason : str
        What fixes ``rho_max`` (the region's ``binding`` when it is the smallest).

    Returns
    -------
    ValidityRegion

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> uav = uav_guidance()
    >>> c = mp.certify(uav, K_STAR, REGIONS["Omega1"])
    >>> v = mp.validity_region(uav, K_STAR, REGIONS["Omega1"], c.P, c.gamma, include_rates=False)
    >>> bool(v.rho >= c.validity.rho), v.rates_covered
    (True, False)
    """
    check_plant(plant)
    Km = as_gains(K, plant).K
    if not isinstance(region, Box):
        raise InputTypeError(f"region: expected a mimopi.Box, got {type(region).__name__}")
    region.check_fits(plant)
    P = as_float_array(P, "P", shape=(plant.q, plant.q))
    P = 0.5 * (P + P.T)
    gamma = as_positive_float(gamma, "gamma")
    include_rates = as_bool(include_rates, "include_rates")
    n, q = plant.n, plant.q
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise InputError("P: not positive definite, no level set to speak of") from None
    covered, c = covered_axes(plant)
    axes = np.flatnonzero(covered)
    # c_i^T P^-1 c_i (e_i^2 <= rho d_i on the level set rho), one solve per axis: a multi-column solve
    # rounds differently in the last bit for badly scaled P, and the published validity numbers are kept.
    d = np.array([_quad_inv(L, ci)[0] for ci in c])
    b = np.minimum(-region.lo, region.hi)[axes]
    uncovered = tuple(plant.state_names[i] for i in range(n) if not covered[i])
    if axes.size:
        rho_faces = b * b / d
        k = int(np.argmin(rho_faces))
        rho_region, face = rho_faces[k], f"face |{plant.state_names[axes[k]]}| <= {b[k]:g}"
    else:
        rho_region, face = np.inf, "no face of the box constrains s"
    limits = plant.limits
    rate_limit = np.full(plant.m, np.inf)
    if limits is not None:
        rate_limit = np.minimum(-np.asarray(limits.du_min, dtype=float), np.asarray(limits.du_max, dtype=float))
    kq = _quad_inv(L, Km)  # K_j P^-1 K_j^T
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_rates = np.where(np.isfinite(rate_limit) & (kq > 0), rate_limit**2 / kq, np.inf)
    j_rate = int(np.argmin(rho_rates)) if rho_rates.size else 0
    rho_rate = float(rho_rates.min()) if rho_rates.size else np.inf
    if include_rates and rho_rate < rho_region:
        rho, binding = rho_rate, f"rate limit of {plant.input_names[j_rate]} ({rate_limit[j_rate]:g})"
    else:
        rho, binding = rho_region, face
    # Rounding: shrink by a few ulps so the strict inequalities survive floating point.
    rho = float(rho) * (1.0 - 16 * q * _EPS) if np.isfinite(rho) else rho
    if rho_max is not None and rho_max < rho:
        rho, binding = float(rho_max), rho_max_reason
    rates_covered = bool(rho <= rho_rate)
    rates_active = bool(rho_region > rho_rate)
    e_ext = np.full(n, np.nan)
    e_ext[axes] = np.sqrt(rho * d)
    edot = np.sqrt(rho * _quad_inv(L, np.eye(q)[:n]))
    rate_ext = np.sqrt(rho * kq)
    return ValidityRegion(
        P=P,
        gamma=float(gamma),
        rho=rho,
        rho_region=float(rho_region),
        rho_rate=rho_rate,
        binding=binding,
        rates_covered=rates_covered,
        rates_could_be_active=rates_active,
        uncovered_axes=uncovered,
        e_extent=e_ext,
        edot_extent=edot,
        rate_extent=rate_ext,
        rate_limit=rate_limit,
        state_names=tuple(plant.state_names),
        input_names=tuple(plant.input_names),
        details={"include_rates": bool(include_rates)},
        scope="model" if rho_max is None else "plant",
    )


__all__ = ["ValidityRegion", "covered_axes", "validity_region"]
