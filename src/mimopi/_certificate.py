"""The certificate: what a level proves about a loop on a region, and its JSON form.

A :class:`Certificate` states: for every trajectory that satisfies the listed assumptions,

    int_0^T ||s||^2 dt <= gamma^2 int_0^T ||dw/dt||^2 dt + s(0)^T P s(0),

with ``s = [de/dt; C e]``. Its ``scope`` says what about: "plant" (the plant with its actuators: the
inputs and errors are proven to stay in ``input_box`` and ``state_box``, no limit is active) or
"model". ``gamma`` is ``None`` whenever the level's condition fails; ``reason`` says why.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from ._closure import InputClosure
from ._gains import PIGains
from ._io import atomic_write_text, read_json, to_jsonable
from ._region import Box
from ._validity import ValidityRegion
from ._weights import Weights
from .exceptions import InputError, InputTypeError

#: What a certificate can be about.
SCOPES = ("plant", "model")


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
        Transient constant ``M_K`` of ``A_K(0)`` (``||exp(A t)|| <= M exp(alpha t)``).
    M_method : str
        How ``M`` was computed ("unit", "last", "exact"; empty if not used).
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
        condition fails (to compare with published numbers); None where it is
        not a positive number. It is **not** a bound unless ``feasible``;
        ``gamma`` is the certified value.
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
        Level-specific extras (for the sound levels: the entry bounds, the
        polytope, the storage check, timings).
    validity : ValidityRegion or None
        Sound levels, when feasible: initial states and disturbance energies
        for which the trajectory provably stays in the region.
    vertices : ndarray (nv, q, q) or None
        Vertices of the polytope of ``A_K`` the sound levels checked.
    solver : dict or None
        Level lmi: solver name, status, solve time, verification.
    caveat : str
        What the certificate is not, in one line, shown first, before the scope (summary, JSON, CLI): "sampled, not a
        guarantee: ..." when the sup over the region or the Jacobian ranges rest on samples; empty
        for a certificate whose bounds are guarantees.
    scope : {"model", "plant"}
        What the certificate is about. "plant": the plant with its actuators -- for disturbances in
        ``region.w_box`` and initial states in the validity region, the inputs stay in ``input_box``
        (inside the input box ``J_u`` is bounded over and the magnitude limits), the rates within the
        rate limits and the errors in ``state_box``, so no limit is active and nothing else is assumed
        but what ``assumptions`` lists. "model": the inequality holds under the listed assumptions
        (for a plant whose Jacobians vary with u and no input box: the frozen-J_u model).
    scope_note : str
        One line on what the scope means for this certificate (the first line of :meth:`summary`).
    input_box : tuple (lo, hi) or None
        Scope "plant": every input the loop can reach.
    state_box : tuple (lo, hi) or None
        Scope "plant": every error component.
    closure : InputClosure or None
        Scope "plant": how the boxes were proven (the Krawczyk closure of the plant equation).
    weights : Weights or None
        The weights gamma is measured with (``certify(..., weights=...)``): gamma bounds the gain from
        ``W_w dw/dt`` to ``W_s s`` and ``P``, the vertices and the validity region are those of the
        weighted ``s~ = [de/dt; W_z C e]``; stated in the header. None: unweighted.

    See Also
    --------
    certify : makes it.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
    >>> c.level, c.convention, c.feasible, round(c.gamma, 2), round(c.L, 4)
    ('paper', 'theorem', True, 10.56, -0.078)
    >>> mp.Certificate.from_dict(c.to_dict()).gamma == c.gamma
    True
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
    validity: ValidityRegion | None = None
    vertices: np.ndarray | None = None
    solver: dict | None = None
    scope: str = "model"
    scope_note: str = ""
    input_box: tuple | None = None
    state_box: tuple | None = None
    closure: InputClosure | None = None
    caveat: str = ""
    weights: Weights | None = None

    # True for a certificate read from a file: verify_certificate checks it against the plant before use.
    _loaded = False

    def __post_init__(self):
        # The one rule every level obeys: no gamma, no storage without feasibility.
        if not self.feasible and (self.gamma is not None or self.P is not None):
            raise InputError("certificate: gamma and P must be None when not feasible")
        if self.feasible and (self.gamma is None or not np.isfinite(self.gamma) or self.gamma <= 0):
            raise InputError("certificate: a feasible certificate needs a finite positive gamma")
        if self.scope not in SCOPES:
            raise InputError(f"certificate: scope must be one of {', '.join(map(repr, SCOPES))}, got {self.scope!r}")
        if self.scope == "plant" and self.feasible:
            if self.input_box is None or self.state_box is None or self.closure is None or not self.closure.closed:
                raise InputError("certificate: a plant-scope certificate needs its closure, input box and state box")

    def header(self):
        """The lines that open :meth:`summary` (and the JSON): what the certificate is about.

        Each function in ``HEADER_LINES`` contributes a line (or None): "sampled, not a guarantee" where the
        bounds rest on samples, the weights gamma is measured with (when not the identity), then the scope.

        Returns
        -------
        list of str

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> print(mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).header()[0])
        scope: model -- J_u of this plant varies with u: this certifies the frozen-J_u model ...
        """
        return [line for fn in HEADER_LINES if (line := fn(self))]

    @property
    def certified(self):
        """Alias of :attr:`feasible`: the level's condition holds and ``gamma`` is a certified bound."""
        return self.feasible

    def to_dict(self):
        """The certificate as a JSON-ready dict; :meth:`from_dict` reads it back.

        Returns
        -------
        dict
            One key per attribute; arrays as nested lists, the gains and region as their own dicts,
            NaN and inf as None (null).
        """

        def arr(a):
            return None if a is None else _jsonable(np.asarray(a, dtype=float))

        return {
            "caveat": self.caveat,
            "scope": self.scope,
            "header": self.header(),
            "weights": None if self.weights is None else self.weights.to_dict(),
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
            "validity": None if self.validity is None else self.validity.to_dict(),
            "vertices": arr(self.vertices),
            "solver": _jsonable(self.solver),
            "scope_note": self.scope_note,
            "input_box": _box_list(self.input_box),
            "state_box": _box_list(self.state_box),
            "closure": None if self.closure is None else _jsonable(self.closure.to_dict()),
        }

    def to_json(self, path=None):
        """The certificate as JSON text (:meth:`to_dict`, indented), written to ``path`` if given.

        Parameters
        ----------
        path : str or os.PathLike, optional
            The file to write (replaced atomically); None: only return the text.

        Returns
        -------
        str
            The JSON text.

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> c = mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
        >>> text = c.to_json("certificate.json")
        >>> round(mp.Certificate.from_json("certificate.json").gamma, 2)
        10.56
        """
        text = json.dumps(self.to_dict(), indent=2, allow_nan=False)
        if path is None:
            return text
        atomic_write_text(path, text + "\n")
        return text

    @classmethod
    def from_dict(cls, d):
        """Rebuild a certificate from the output of :meth:`to_dict`.

        Parameters
        ----------
        d : dict
            At least ``feasible``, ``gamma``, ``L``, ``S``, ``M``, ``R``, ``P``, ``eps``, ``level``,
            ``convention`` and ``reason``; the other keys default as the attributes do.

        Returns
        -------
        Certificate
            Null numbers read back as NaN (or None where the attribute allows it); ``details`` and ``solver``
            stay plain dicts.

        Raises
        ------
        InputError
            A required key is missing or a value has the wrong type or shape (the message names the key),
            or a feasible certificate's numbers do not verify (:meth:`storage_problems`).
        InputTypeError
            ``d`` is not a mapping.
        """
        if not isinstance(d, dict):
            raise InputTypeError(f"certificate: expected a mapping, got {type(d).__name__}")
        required = ("feasible", "gamma", "L", "S", "M", "R", "P", "eps", "level", "convention", "reason")
        missing = [k for k in required if k not in d]
        if missing:
            raise InputError(f"certificate: missing key(s) {', '.join(missing)}")

        def num(key, none=float("nan")):
            x = d.get(key)
            if x is None:
                return none
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise InputError(f"certificate: {key}: expected a number or null, got {x!r}"[:200])
            return float(x)

        def mat(key, ndim):
            x = d.get(key)
            if x is None:
                return None
            try:
                a = np.array(x, dtype=float)  # null entries (NaN, inf in to_dict) read back as NaN
            except (TypeError, ValueError):
                raise InputError(f"certificate: {key}: expected a numeric array") from None
            if a.ndim != ndim or a.shape[-1] != a.shape[-2]:
                raise InputError(
                    f"certificate: {key}: expected {'a square matrix' if ndim == 2 else 'square matrices'}, "
                    f"got shape {a.shape}"
                )
            return a

        def text(key, default=None):
            x = d.get(key, default)
            if not isinstance(x, str):
                raise InputError(f"certificate: {key}: expected a string, got {type(x).__name__}")
            return x

        def seq(key):
            x = d.get(key, ())
            if x is None:
                return ()
            if not isinstance(x, (list, tuple)):
                raise InputError(f"certificate: {key}: expected a list, got {type(x).__name__}")
            return tuple(x)

        def mapping(key, default):
            x = d.get(key, default)
            if x is not None and not isinstance(x, dict):
                raise InputError(f"certificate: {key}: expected a mapping, got {type(x).__name__}")
            return x

        def numbers_of(key):
            xs = seq(key)
            if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in xs):
                raise InputError(f"certificate: {key}: expected a list of numbers, got {list(xs)!r}"[:200])
            return tuple(float(x) for x in xs)

        if not isinstance(d["feasible"], bool):
            raise InputError(f"certificate: feasible: expected true or false, got {d['feasible']!r}")
        n_points = d.get("n_points", 0)
        if isinstance(n_points, bool) or not isinstance(n_points, int):
            raise InputError(f"certificate: n_points: expected an integer, got {n_points!r}")
        cert = cls(
            feasible=d["feasible"],
            gamma=num("gamma", None),
            L=num("L"),
            S=num("S"),
            M=num("M"),
            R=num("R"),
            P=mat("P", 2),
            eps=num("eps", None),
            level=text("level"),
            convention=text("convention"),
            reason=text("reason"),
            alpha0=num("alpha0"),
            alpha_sup=num("alpha_sup"),
            M_method=text("M_method", ""),
            P_tilde=mat("P_tilde", 2),
            closed_form_gamma=num("closed_form_gamma", None),
            K=None if d.get("K") is None else PIGains.from_dict(d["K"], name="certificate: K"),
            region=None if d.get("region") is None else Box.from_dict(d["region"], name="certificate: region"),
            plant=text("plant", ""),
            u_ref=numbers_of("u_ref"),
            n_points=n_points,
            assumptions=seq("assumptions"),
            details=mapping("details", {}) or {},
            validity=_validity_from(d),
            vertices=mat("vertices", 3),
            solver=mapping("solver", None),
            scope=text("scope", "model"),
            scope_note=text("scope_note", ""),
            input_box=_box_from(d, "input_box"),
            state_box=_box_from(d, "state_box"),
            closure=_closure_from(d),
            caveat=text("caveat", ""),
            weights=None if d.get("weights") is None else Weights.from_dict(d["weights"]),
        )
        problem = cert.storage_problems()
        if problem:
            raise InputError(f"certificate: does not verify: {problem}")
        # Read from outside: the plant's own check (verify_certificate) is due before it is trusted.
        object.__setattr__(cert, "_loaded", True)
        return cert

    def storage_problems(self):
        """What is wrong with a feasible certificate's own numbers, checked without the plant ("" when nothing).

        The storage must be a finite symmetric positive definite ``P``; the levels' own conditions
        (``L_K(Omega) < 0`` for level paper, ``-mu(Omega) < 0`` for level lyapunov) must hold; at every
        recorded vertex ``A_i`` the upper-left block of the dissipation LMI, ``A_i^T P + P A_i + I``,
        must be negative definite (checked in numpy with a rounding margin); a validity region needs
        a positive level ``rho`` (inf: an unbounded level set). A certificate read from a file is refused when this fails.

        Returns
        -------
        str
            The first problem found, in one line.
        """
        if not self.feasible:
            return ""
        P = None if self.P is None else np.asarray(self.P, dtype=float)
        if P is None:
            return "a feasible certificate without a storage matrix P"
        if not np.isfinite(P).all():
            return "P contains NaN or inf"
        scale = float(np.abs(P).max())
        if not scale > 0:
            return "P is zero"
        if float(np.abs(P - P.T).max()) > 1e-9 * scale:
            return "P is not symmetric"
        lam = np.linalg.eigvalsh(0.5 * (P + P.T))
        if not lam[0] > 1e-12 * lam[-1]:
            return f"P is not positive definite (smallest eigenvalue {lam[0]:.3g})"
        if self.level in ("paper", "lyapunov") and np.isfinite(self.L) and not self.L < 0:
            what = "L_K(Omega)" if self.level == "paper" else "-mu(Omega)"
            return f"{what} = {self.L:.4g} >= 0: the level's condition fails, yet the certificate says feasible"
        if self.vertices is not None:
            V = np.asarray(self.vertices, dtype=float)
            if V.shape[1:] != P.shape:
                return f"the vertices have shape {V.shape[1:]}, P {P.shape}"
            if not np.isfinite(V).all():
                return "the vertices contain NaN or inf"
            Q = np.swapaxes(V, -1, -2) @ P + P @ V + np.eye(P.shape[0])
            worst = float(np.linalg.eigvalsh(0.5 * (Q + np.swapaxes(Q, -1, -2)))[:, -1].max())
            tol = 64 * np.finfo(float).eps * P.shape[0] * (1.0 + 2.0 * float(np.abs(V).max()) * scale)
            if not worst < tol:
                return f"A_i^T P + P A_i + I is not negative definite at every recorded vertex (largest eigenvalue {worst:.3g})"
        if self.validity is not None and not self.validity.rho > 0:  # inf is an unbounded level set, not an error
            return "the validity region's level rho is not a positive number"
        return ""

    def with_gamma(self, gamma):
        """A copy of this certificate claiming another gamma: a false claim when ``gamma`` is smaller.

        For testing the checks that should break it (:func:`mimopi.falsify`,
        :func:`mimopi.check_dissipation`); the copy is not a certificate of anything. The validity
        region's gamma (its energy budget) follows; its level ``rho`` does not depend on gamma.

        Parameters
        ----------
        gamma : float
            The gamma the copy claims.

        Returns
        -------
        Certificate

        Examples
        --------
        >>> import mimopi as mp
        >>> plant = mp.examples.linear_plant([[-1.0]], [[1.0]], [[1.0]])
        >>> cert = mp.certify(plant, mp.examples.lqr_gains(plant), mp.Box([-1.0], [1.0]), level="lmi")
        >>> round(cert.with_gamma(cert.gamma / 2).gamma / cert.gamma, 3)
        0.5
        """
        validity = self.validity
        if validity is not None:
            validity = replace(validity, gamma=float(gamma))
        return replace(self, gamma=float(gamma), validity=validity)

    @classmethod
    def from_json(cls, path):
        """Read a certificate written by :meth:`to_json`.

        Parameters
        ----------
        path : str or os.PathLike
            The JSON file.

        Returns
        -------
        Certificate

        Raises
        ------
        InputError
            The file cannot be read, is not JSON or is not a certificate.
        """
        return cls.from_dict(read_json(path, "certificate"))

    def closed_loop(self, plant):
        """The linear loops this certificate covers, as python-control systems (needs ``mimopi[control]``).

        One ``control.StateSpace`` ``ds/dt = A_i s + G dw/dt``, output ``s``, per vertex ``A_i``
        of the polytope the level checked (every ``A_K(e, u)`` of the region lies in its convex
        hull, up to the norm-bounded residual in ``details["polytope"]``). ``gamma`` bounds the
        H-infinity norm of each; for a linear plant there is one vertex, ``A_K(0)``, and the lmi
        level's gamma is its H-infinity norm.

        Parameters
        ----------
        plant : Plant
            The plant the certificate is about (for ``G`` and the signal names).

        Returns
        -------
        list of control.StateSpace

        Raises
        ------
        InputError
            The certificate kept no vertices (level paper under ``paper-code``), or ``plant`` is
            another plant.

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> uav = uav_guidance()
        >>> systems = mp.certify(uav, K_STAR, REGIONS["Omega1"], level="lmi").closed_loop(uav)
        >>> len(systems), systems[0].nstates
        (2, 4)
        """
        from ._to_control import vertex_systems

        return vertex_systems(self, plant)

    def summary(self):
        """A readable multi-line summary (what the CLI prints, and ``str(certificate)``).

        Returns
        -------
        str
            The :meth:`header` (the scope first), then one aligned ``name  value`` row per quantity the level
            uses (gamma, ``L_K(Omega)``, ``S_K``, ``M_K``, ...; for scope "plant" the input and state box),
            then the validity region and the assumptions.

        Examples
        --------
        >>> import mimopi as mp
        >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
        >>> print(mp.certify(uav_guidance(), K_STAR, REGIONS["Omega1"]).summary())
        scope: model -- ...
        plant ...
        certified      yes
        gamma          10.5556
        ...
        """
        rows = [
            ("plant", self.plant),
            ("level", f"{self.level} (convention {self.convention})"),
            ("region", "" if self.region is None else _fmt_region(self.region)),
            ("certified", ("yes" + (" (sampled, not a guarantee)" if self.caveat else "")) if self.feasible else "NO"),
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
        try:
            self._detail_rows(rows)
        except (TypeError, KeyError, AttributeError, ValueError, IndexError):
            rows.insert(-1, ("details", "malformed (edited?): the solver, polytope or bounds records are not shown"))
        if self.level == "lmi":
            rows = [r for r in rows if r[0] not in ("L_K(Omega)", "S_K(Omega)", "M_K")]
        elif self.level == "lyapunov":
            rows = [
                (("-mu(Omega)", v) if k == "L_K(Omega)" else (k, v)) for k, v in rows if k not in ("S_K(Omega)", "M_K")
            ]
        if self.scope == "plant" and self.feasible:
            names = list(self.closure.details.get("names", ()))
            n = self.state_box[0].size
            rows.insert(-1, ("input box", _fmt_box(self.input_box, names[n:])))
            rows.insert(-1, ("state box", _fmt_box(self.state_box, names[:n])))
        width = max(len(k) for k, _ in rows)
        lines = self.header() + [f"{k.ljust(width)}  {v}" for k, v in rows]
        if self.validity is not None:
            lines.append("validity region:")
            lines.extend(f"  {x}" for x in self.validity.summary_lines())
        if self.assumptions:
            lines.append("assumes:")
            lines.extend(f"  - {a}" for a in self.assumptions)
        return "\n".join(lines)

    def _detail_rows(self, rows):
        """Insert the rows read from ``details`` and ``solver`` (records that a file may carry in any shape)."""
        poly = self.details.get("polytope") if isinstance(self.details, dict) else None
        if self.vertices is not None:
            text = str(len(self.vertices))
            if poly and poly.get("n_cells", 1) > 1:
                text += f" ({poly['n_cells']} cells)"
            capped = [a["entry"] for a in (poly or {}).get("absorbed", []) if a.get("why") != "negligible"]
            if capped:
                text += f"; bounded in norm, not as vertices: {', '.join(capped)}"
            rows.insert(-1, ("vertices", text))
        bounds = self.details.get("bounds") if isinstance(self.details, dict) else None
        if bounds:
            rows.insert(3, ("covers", bounds.get("covers", "")))
            methods = ", ".join(f"{e['entry']} {e['method']}" for e in bounds.get("entries", []))
            rows.insert(-1, ("entry bounds", methods or "no entry varies"))
        if self.solver:
            rows.insert(
                -1,
                (
                    "solver",
                    f"{self.solver.get('solver')} status {self.solver.get('status')}, "
                    f"{self.solver.get('solve_time', float('nan')):.3g} s",
                ),
            )

    def _repr_html_(self):
        from ._html import html_block

        rows = [
            ("certified", self.feasible),
            ("gamma", self.gamma if self.feasible else "not certified"),
            ("level", f"{self.level} (convention {self.convention})"),
            ("region", "" if self.region is None else _fmt_region(self.region)),
            ("reason", self.reason),
        ]
        return html_block(f"Certificate: plant {self.plant}", rows, self.summary())

    def __str__(self):
        return self.summary()


def _fmt(x):
    if x is None:
        return "-"
    x = float(x)
    return "-" if not np.isfinite(x) else f"{x:.6g}"


def _fmt_region(box):
    return " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(box.lo, box.hi)) + (f" ({box.name})" if box.name else "")


def _scope_line(cert):
    """The first header line: the scope and what it means here."""
    text = f"scope: {cert.scope}"
    return f"{text} -- {cert.scope_note}" if cert.scope_note else text


def _caveat_line(cert):
    """What the certificate is not (sampled bounds): before anything else, the scope included."""
    return cert.caveat or None


def _weights_line(cert):
    """What gamma measures when the certificate is weighted (before the scope: its w and s are the weighted ones)."""
    return None if cert.weights is None else cert.weights.describe()


#: The functions whose lines open a certificate's summary and JSON, in order (a function returns a line or None).
HEADER_LINES = [_caveat_line, _weights_line, _scope_line]


def _fmt_box(box, names):
    """``name in [lo, hi]`` per component (bare intervals without names)."""
    parts = [f"[{a:.5g}, {b:.5g}]" for a, b in zip(*box)]
    if len(names) == len(parts):
        return ", ".join(f"{nm} in {p}" for nm, p in zip(names, parts))
    return " x ".join(parts)


def _box_list(box):
    return None if box is None else [np.asarray(x, dtype=float).tolist() for x in box]


def _box_from(d, key):
    b = d.get(key)
    if b is None:
        return None
    try:
        lo, hi = (np.asarray(x, dtype=float) for x in b)
    except (TypeError, ValueError):
        raise InputError(f"certificate: {key}: expected [lo, hi] lists of numbers") from None
    if lo.shape != hi.shape or lo.ndim != 1 or np.any(lo > hi):
        raise InputError(f"certificate: {key}: expected [lo, hi] of equal length with lo <= hi")
    return lo, hi


def _closure_from(d):
    c = d.get("closure")
    if c is None:
        return None
    if not isinstance(c, dict):
        raise InputError(f"certificate: closure: expected a mapping, got {type(c).__name__}")
    try:
        return InputClosure.from_dict(c)
    except (TypeError, ValueError, KeyError) as exc:
        raise InputError(f"certificate: closure: malformed ({type(exc).__name__})") from None


def _validity_from(d):
    v = d.get("validity")
    if not v or d.get("P") is None or d.get("gamma") is None:
        return None
    if not isinstance(v, dict):
        raise InputError(f"certificate: validity: expected a mapping, got {type(v).__name__}")
    try:
        return ValidityRegion.from_dict(v, np.asarray(d["P"], dtype=float), float(d["gamma"]))
    except (TypeError, ValueError, KeyError) as exc:
        raise InputError(
            f"certificate: validity: malformed ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
        ) from None


def _jsonable(obj):
    return to_jsonable(obj)
