"""γ-dissipativity certificates (the paper's Theorem 1 and tighter levels).

A :class:`Certificate` states: for every trajectory that stays in the region
with no actuator limit active (and under the level's listed assumptions),

    int_0^T ||s||^2 dt <= gamma^2 int_0^T ||dw/dt||^2 dt + s(0)^T P s(0),

with ``s = [de/dt; C e]``. ``gamma`` is ``None`` whenever the level's
condition fails; ``reason`` says why.

Levels are strategy objects (:class:`PaperLevel`, :class:`LyapunovLevel`);
``certify(..., level="paper")`` picks one by name.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from ._validation import check_choice
from .closedloop import compose, disturbance_matrix, velocity_form
from .gains import PIGains, as_gains
from .indices import CONVENTIONS, transient_method
from .linalg import (
    lambda_max_sym,
    lyapunov_paper_code,
    solve_lyapunov,
    spectral_abscissa,
    spectral_norm,
    transient_constant,
)
from .region import Box


def _finite_or_none(x):
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


@dataclass(frozen=True, eq=False)
class Certificate:
    """The outcome of :func:`certify`.

    Attributes
    ----------
    feasible : bool
        True when the level's sufficient condition holds on the region.
    gamma : float or None
        The certified L2-gain bound; None unless ``feasible``.
    L : float
        ``L_K(Omega)`` (level paper); ``-mu(Omega)`` for level lyapunov. The
        certificate exists only if ``L < 0``.
    S : float
        ``S_K(Omega) = sup ||A_K(e) - A_K(0)|| M_K^2`` (level paper).
    M : float
        Transient constant ``M_K`` of ``A_K(0)``; ``M_method`` says how.
    R : float
        ``R_K = 1 / lambda_max(P~_K)`` (NaN if A_K(0) is not Hurwitz).
    P : ndarray or None
        Storage matrix of ``V(s) = 1/2 s^T P s``; None unless ``feasible``.
    eps : float or None
        The ``epsilon_K`` of Theorem 1 (2 at the optimum).
    level, convention : str
    reason : str
        Why the certificate holds or fails, in one line.
    alpha0, alpha_sup : float
        Spectral abscissa of A_K(0) and its sup over the region samples.
    P_tilde : ndarray or None
        Solution of ``A_K(0)^T P + P A_K(0) + I = 0``.
    closed_form_gamma : float or None
        The value of the level's closed-form gamma expression even where the
        condition fails (to compare with published numbers). It is **not** a
        bound unless ``feasible``; ``gamma`` is the certified value.
    K : PIGains
    region : Box
    plant : str
    u_ref : tuple
        Input at which J_u was taken.
    n_points : int
        Number of region samples the sup was taken over.
    assumptions : tuple of str
        What the guarantee relies on beyond the computation.
    details : dict
        Level-specific extras.
    """

    feasible: bool
    gamma: float | None
    L: float
    S: float
    M: float
    R: float
    P: np.ndarray | None
    eps: float | None
    level: str
    convention: str
    reason: str
    alpha0: float = float("nan")
    alpha_sup: float = float("nan")
    M_method: str = ""
    P_tilde: np.ndarray | None = None
    closed_form_gamma: float | None = None
    K: PIGains | None = None
    region: Box | None = None
    plant: str = ""
    u_ref: tuple = ()
    n_points: int = 0
    assumptions: tuple = ()
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        # The one rule every level obeys: no gamma, no storage without feasibility.
        if not self.feasible and (self.gamma is not None or self.P is not None):
            raise ValueError("certificate: gamma and P must be None when not feasible")
        if self.feasible and (self.gamma is None or not np.isfinite(self.gamma) or self.gamma <= 0):
            raise ValueError("certificate: a feasible certificate needs a finite positive gamma")

    @property
    def certified(self):
        return self.feasible

    def to_dict(self):
        """JSON-ready dict (NaN and inf become null)."""

        def arr(a):
            return None if a is None else np.asarray(a).tolist()

        return {
            "feasible": bool(self.feasible),
            "gamma": _finite_or_none(self.gamma),
            "L": _finite_or_none(self.L),
            "S": _finite_or_none(self.S),
            "M": _finite_or_none(self.M),
            "R": _finite_or_none(self.R),
            "P": arr(self.P),
            "eps": _finite_or_none(self.eps),
            "level": self.level,
            "convention": self.convention,
            "reason": self.reason,
            "alpha0": _finite_or_none(self.alpha0),
            "alpha_sup": _finite_or_none(self.alpha_sup),
            "M_method": self.M_method,
            "P_tilde": arr(self.P_tilde),
            "closed_form_gamma": _finite_or_none(self.closed_form_gamma),
            "K": None if self.K is None else self.K.to_dict(),
            "region": None if self.region is None else self.region.to_dict(),
            "plant": self.plant,
            "u_ref": list(self.u_ref),
            "n_points": int(self.n_points),
            "assumptions": list(self.assumptions),
            "details": _jsonable(self.details),
        }

    def to_json(self, path=None):
        text = json.dumps(self.to_dict(), indent=2)
        if path is None:
            return text
        from ._io import atomic_write_text

        atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_dict(cls, d):
        """Rebuild a certificate from :meth:`to_dict` output."""
        if not isinstance(d, dict):
            raise TypeError(f"certificate: expected a mapping, got {type(d).__name__}")
        required = ("feasible", "gamma", "L", "S", "M", "R", "P", "eps", "level", "convention", "reason")
        missing = [k for k in required if k not in d]
        if missing:
            raise ValueError(f"certificate: missing key(s) {', '.join(missing)}")

        def num(x):
            return float("nan") if x is None else float(x)

        def mat(x):
            return None if x is None else np.asarray(x, dtype=float)

        return cls(
            feasible=bool(d["feasible"]),
            gamma=None if d["gamma"] is None else float(d["gamma"]),
            L=num(d["L"]),
            S=num(d["S"]),
            M=num(d["M"]),
            R=num(d["R"]),
            P=mat(d["P"]),
            eps=None if d["eps"] is None else float(d["eps"]),
            level=d["level"],
            convention=d["convention"],
            reason=d["reason"],
            alpha0=num(d.get("alpha0")),
            alpha_sup=num(d.get("alpha_sup")),
            M_method=d.get("M_method", ""),
            P_tilde=mat(d.get("P_tilde")),
            closed_form_gamma=d.get("closed_form_gamma"),
            K=None if d.get("K") is None else PIGains.from_dict(d["K"]),
            region=None if d.get("region") is None else Box.from_dict(d["region"]),
            plant=d.get("plant", ""),
            u_ref=tuple(d.get("u_ref", ())),
            n_points=int(d.get("n_points", 0)),
            assumptions=tuple(d.get("assumptions", ())),
            details=d.get("details", {}) or {},
        )

    @classmethod
    def from_json(cls, path):
        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except OSError as exc:
            raise ValueError(f"certificate: cannot read {path}: {exc.strerror or exc}") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"certificate: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None
        return cls.from_dict(data)

    def summary(self):
        """A readable multi-line summary (what the CLI prints)."""
        rows = [
            ("plant", self.plant),
            ("level", f"{self.level} (convention {self.convention})"),
            ("region", "" if self.region is None else _fmt_region(self.region)),
            ("certified", "yes" if self.feasible else "NO"),
            ("gamma", f"{self.gamma:.6g}" if self.feasible else "not certified"),
            ("L_K(Omega)", _fmt(self.L)),
            ("S_K(Omega)", _fmt(self.S)),
            ("M_K", f"{_fmt(self.M)} ({self.M_method})" if self.M_method else _fmt(self.M)),
            ("alpha(A_K(0))", _fmt(self.alpha0)),
            ("sup alpha", _fmt(self.alpha_sup)),
            ("R_K", _fmt(self.R)),
            ("samples", str(self.n_points)),
            ("reason", self.reason),
        ]
        width = max(len(k) for k, _ in rows)
        lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
        if self.assumptions:
            lines.append("assumes:")
            lines.extend(f"  - {a}" for a in self.assumptions)
        return "\n".join(lines)

    def __str__(self):
        return self.summary()


def _fmt(x):
    if x is None:
        return "-"
    x = float(x)
    return "-" if not np.isfinite(x) else f"{x:.6g}"


def _fmt_region(box):
    return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(box.lo, box.hi)) + (f" ({box.name})" if box.name else "")


def _jsonable(obj):
    from ._io import to_jsonable

    return to_jsonable(obj)


# --------------------------------------------------------------------- levels
class CertificateLevel:
    """Base class of certificate levels (strategy objects).

    Subclasses implement :meth:`certify` and set ``name``.
    """

    name = "base"

    def certify(self, plant, K, region):  # pragma: no cover - interface
        raise NotImplementedError

    def __repr__(self):
        return f"{type(self).__name__}()"


def _common(plant, gains, region, convention):
    """What every level needs: A_K over the region samples and at the origin."""
    pts = region.grid()
    if convention == "theorem":
        # The proof needs alpha_sup >= alpha(A_K(0)): the origin is always a sample.
        pts = np.vstack([pts, np.zeros((1, plant.n))])
    D1, D2 = velocity_form(plant, pts)
    A = compose(D1, D2, gains.K)
    D10, D20 = velocity_form(plant, np.zeros((1, plant.n)))
    A0 = compose(D10, D20, gains.K)[0]
    return pts, A, A0


def _base_assumptions(plant, region, n_points):
    return (
        f"the sup over the region is taken on {n_points} sampled points, not bounded over the continuous box",
        f"J_u is frozen at u_ref = {np.round(plant.u_ref, 6).tolist()} while u moves",
        "the trajectory stays in the region",
        "no actuator magnitude or rate limit is active",
    )


def _not_hurwitz(plant, gains, region, level, convention, A0, alpha0, n_points, M=np.nan, M_method=""):
    return Certificate(
        feasible=False,
        gamma=None,
        L=np.nan,
        S=np.nan,
        M=float(M),
        R=np.nan,
        P=None,
        eps=None,
        level=level,
        convention=convention,
        reason=f"A_K(0) is not Hurwitz: spectral abscissa {alpha0:.6g} >= 0, no gain K stabilises the origin this way",
        alpha0=alpha0,
        M_method=M_method,
        K=gains,
        region=region,
        plant=plant.name,
        u_ref=tuple(plant.u_ref.tolist()),
        n_points=n_points,
        assumptions=_base_assumptions(plant, region, n_points),
    )


class PaperLevel(CertificateLevel):
    """The paper's Theorem 1 with the closed form of eq. (EVPs).

    ``L_K(Omega) = sup alpha(A_K(e)) + S_K(Omega)``; if negative,
    ``gamma = 2 (1 - S/L) ||P~ G||`` with storage ``P = 2 (1 - S/L) P~``.

    Parameters
    ----------
    convention : {"theorem", "paper-code"}
        ``"paper-code"`` follows SPEC section 3 exactly (last-entry kappa, max of
        pointwise L, ``|2(1 - S/L)| lambda_max(P_c)``).
    m_method : str, optional
        Override how M_K is computed.
    """

    name = "paper"

    def __init__(self, convention="theorem", m_method=None):
        self.convention = check_choice(convention, "convention", CONVENTIONS)
        self.m_method = transient_method(convention, m_method)

    def __repr__(self):
        return f"PaperLevel(convention={self.convention!r}, m_method={self.m_method!r})"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        pts, A, A0 = _common(plant, gains, region, self.convention)
        n_points = pts.shape[0]
        alpha0 = float(spectral_abscissa(A0))
        M, M_method = transient_constant(A0, self.m_method)
        M, M_method = float(M), str(M_method)
        if not alpha0 < 0:
            return _not_hurwitz(plant, gains, region, self.name, self.convention, A0, alpha0, n_points, M, M_method)
        P_tilde = solve_lyapunov(A0)
        R = float(1.0 / lambda_max_sym(P_tilde))
        alpha = spectral_abscissa(A)
        excess = spectral_norm(A - A0) * M**2 if np.isfinite(M) else np.full(alpha.shape, np.inf)
        alpha_sup = float(alpha.max())
        if self.convention == "paper-code":
            L = float((alpha + excess).max())
            S = float(excess.max())
        else:
            S = float(excess.max())
            L = alpha_sup + S
        G = disturbance_matrix(plant)
        assumptions = _base_assumptions(plant, region, n_points)
        common = dict(
            L=L,
            S=S,
            M=M,
            R=R,
            level=self.name,
            convention=self.convention,
            alpha0=alpha0,
            alpha_sup=alpha_sup,
            M_method=M_method,
            P_tilde=P_tilde,
            K=gains,
            region=region,
            plant=plant.name,
            u_ref=tuple(plant.u_ref.tolist()),
            n_points=n_points,
            assumptions=assumptions,
        )
        if not np.isfinite(M):
            return Certificate(
                feasible=False, gamma=None, P=None, eps=None,
                reason="no finite transient constant M_K: the rightmost eigenvalue of A_K(0) is defective",
                **common,
            )
        factor = 1.0 - S / L if L != 0 else np.inf
        if self.convention == "paper-code":
            closed = abs(2.0 * factor) * float(lambda_max_sym(lyapunov_paper_code(A0)))
        else:
            closed = 2.0 * factor * float(spectral_norm(P_tilde @ G))
        details = {"pointwise_L_max": float((alpha + excess).max()), "factor_1_minus_S_over_L": float(factor)}
        if not L < 0:
            return Certificate(
                feasible=False, gamma=None, P=None, eps=None,
                reason=(
                    f"L_K(Omega) = {L:.4g} >= 0: Theorem 1's condition fails on the region "
                    f"(sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})"
                ),
                closed_form_gamma=closed if np.isfinite(closed) else None,
                details=details,
                **common,
            )
        P = 2.0 * factor * P_tilde
        return Certificate(
            feasible=True, gamma=float(closed), P=P, eps=2.0,
            reason=f"L_K(Omega) = {L:.4g} < 0 (sup alpha = {alpha_sup:.4g}, S_K = {S:.4g})",
            closed_form_gamma=float(closed),
            details=details,
            **common,
        )


class LyapunovLevel(CertificateLevel):
    """Test ``P~`` directly over the region (SPEC section 4).

    ``mu(Omega) = min_e -lambda_max(A_K(e)^T P~ + P~ A_K(e))``; if ``mu > 0``,
    ``P = (2 / mu) P~`` and ``gamma = 2 ||P~ G|| / mu``. No M_K is needed.
    ``L`` reports ``-mu``.
    """

    name = "lyapunov"
    convention = "theorem"

    def certify(self, plant, K, region):
        gains = as_gains(K, plant)
        pts, A, A0 = _common(plant, gains, region, "theorem")
        n_points = pts.shape[0]
        alpha0 = float(spectral_abscissa(A0))
        if not alpha0 < 0:
            return _not_hurwitz(plant, gains, region, self.name, self.convention, A0, alpha0, n_points)
        P_tilde = solve_lyapunov(A0)
        R = float(1.0 / lambda_max_sym(P_tilde))
        lyap = np.swapaxes(A, -1, -2) @ P_tilde + P_tilde @ A
        mu = float(-lambda_max_sym(lyap).max())
        G = disturbance_matrix(plant)
        closed = 2.0 * float(spectral_norm(P_tilde @ G)) / mu if mu > 0 else None
        common = dict(
            L=-mu, S=np.nan, M=np.nan, R=R, level=self.name, convention=self.convention,
            alpha0=alpha0, alpha_sup=float(spectral_abscissa(A).max()), M_method="",
            P_tilde=P_tilde, K=gains, region=region, plant=plant.name,
            u_ref=tuple(plant.u_ref.tolist()), n_points=n_points,
            assumptions=_base_assumptions(plant, region, n_points), details={"mu": mu},
        )
        if not mu > 0:
            return Certificate(
                feasible=False, gamma=None, P=None, eps=None,
                reason=f"mu(Omega) = {mu:.4g} <= 0: P~ is not a common Lyapunov matrix on the region",
                **common,
            )
        return Certificate(
            feasible=True, gamma=closed, P=(2.0 / mu) * P_tilde, eps=2.0,
            reason=f"mu(Omega) = {mu:.4g} > 0: P~ decreases along every A_K(e) on the region",
            closed_form_gamma=closed, **common,
        )


LEVELS = {"paper": PaperLevel, "lyapunov": LyapunovLevel}


def register_level(name, cls):
    """Make a level class available to :func:`certify` by name."""
    LEVELS[name] = cls


def make_level(level="paper", convention="theorem", **options):
    """A level object from a name (or pass an existing level through)."""
    if isinstance(level, CertificateLevel):
        return level
    if not isinstance(level, str) or level not in LEVELS:
        raise ValueError(f"level: must be one of {', '.join(map(repr, LEVELS))}; got {level!r}")
    cls = LEVELS[level]
    if level == "paper":
        return cls(convention=convention, **options)
    if convention != "theorem":
        raise ValueError(f"convention: level {level!r} has only the 'theorem' convention, got {convention!r}")
    return cls(**options)


def resolve_region(plant, region, name="region"):
    if region is None:
        if plant.default_region is None:
            raise ValueError(f"{name}: plant '{plant.name}' has no default region; pass a Box")
        region = plant.default_region
    if not isinstance(region, Box):
        raise TypeError(f"{name}: expected a mimopi.Box, got {type(region).__name__}")
    return region.check_fits(plant, name)


def certify(plant, K=None, region=None, level="paper", convention="theorem", **options):
    """Certify that gains ``K`` make ``plant`` γ-dissipative on ``region``.

    Parameters
    ----------
    plant : Plant
    K : PIGains or array (m, n + p), optional
        Default: the plant's ``reference_gains``.
    region : Box, optional
        Default: the plant's ``default_region``.
    level : {"paper", "lyapunov", ...} or CertificateLevel
        Which sufficient condition to test (SPEC sections 2 and 4).
    convention : {"theorem", "paper-code"}
        For level "paper": the sound reading of the text, or the conventions
        that reproduce the published numbers.
    **options
        Passed to the level (e.g. ``m_method`` for "paper").

    Returns
    -------
    Certificate
        ``gamma`` is None unless the condition holds; ``reason`` says why.
    """
    from .plant import Plant

    if not isinstance(plant, Plant):
        raise TypeError(f"plant: expected a mimopi.Plant, got {type(plant).__name__}")
    if K is None:
        if plant.reference_gains is None:
            raise ValueError(f"K: plant '{plant.name}' has no reference gains; pass PIGains")
        K = plant.reference_gains
    gains = as_gains(K, plant)
    region = resolve_region(plant, region)
    lvl = make_level(level, convention, **options)
    return lvl.certify(plant, gains, region)


def with_gamma(certificate, gamma):
    """A copy of a feasible certificate with another gamma (for tests of the checks)."""
    return replace(certificate, gamma=float(gamma))
