"""The controlled plant ``de/dt = f(e, u) + Gamma w(t)`` and its Jacobians, batched over points.

Everything downstream talks to a plant only through :meth:`Plant.f` and :meth:`Plant.jacobians`.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np

from ._gains import PIGains
from ._jacobian_parameters import JacobianParameters
from ._limits import Limits
from ._region import Box
from ._validation import as_float_array, as_vector, points_2d
from .exceptions import InputError, InputTypeError, PlantCodeError

#: Ways a Jacobian can be obtained, best first.
JACOBIAN_METHODS = ("analytic", "symbolic", "complex-step", "central-difference")

_COMPLEX_STEP = 1e-30


def check_plant(plant, name="plant"):
    """Raise TypeError unless ``plant`` is a :class:`mimopi.Plant`."""
    if not isinstance(plant, Plant):
        raise InputTypeError(f"{name}: expected a mimopi.Plant, got {type(plant).__name__}")
    return plant


class Plant:
    """A nonlinear plant ``de/dt = f(e, u) + Gamma w`` for MIMO-PI analysis.

    Parameters
    ----------
    f : callable
        ``f(e, u) -> (N, n)`` for ``e`` of shape (N, n) and ``u`` of shape (N, m).
        Must be vectorised over the first axis (plain numpy code is).
    n, m : int
        Number of error states and of inputs.
    Gamma : array_like, shape (n, l)
        Disturbance input matrix.
    jac_e, jac_u : callable, optional
        Analytic Jacobians ``(e, u) -> (N, n, n)`` and ``(e, u) -> (N, n, m)``.
        When absent they are computed by complex-step differentiation (exact to
        rounding for real-analytic numpy code) or, when ``f`` does not accept
        complex input, by central differences (with a warning).
    u_ref : array_like, shape (m,), optional
        Input at which ``J_u`` is evaluated in ``A_K = D1 + D2 K`` for the
        certificate (the paper writes ``A_K(e)``: ``J_u`` at one fixed input).
        Default: ``u_trim`` if given, else zeros.
    name : str, optional
        Used in messages and reports.
    u_trim : array_like, shape (m,), optional
        Trim input, ``f(0, u_trim) = 0``. Checked on construction.
    integral_outputs : array_like, shape (p, n), optional
        The errors the integrator acts on, ``u = K_P e + K_I int(C e)``. Default
        identity (the paper's structure). A plant with fewer inputs than states
        needs ``p <= m``: with ``C = I`` and ``m < n`` the closed loop has
        ``n - m`` eigenvalues at zero for every gain.
    outputs : array_like, shape (r, n), optional
        The measured outputs ``y = C_y e`` the proportional action acts on (output
        feedback): ``u = K_P C_y e + K_I int(C e)`` with ``K_P`` of shape (m, r).
        Default: every error is measured (``C_y = I``, ``K_P`` (m, n)). The loop and
        every certificate then use the full-state gain ``K_P C_y``.
    limits : Limits, optional
        Actuator magnitude and rate limits.
    reference_gains : PIGains, optional
        Gains the plant ships with (used by the CLI when none are given).
    default_region : Box, optional
        Region used by the CLI when none is given.
    state_names, input_names : sequence of str, optional
        Names of the states and inputs (for reports and plots); default
        ``e1, e2, ...`` and ``u1, u2, ...``.
    state_units, input_units : sequence of str, optional
        Their units; default empty.
    parameters : JacobianParameters, optional
        Parameters the Jacobians are affine in (``J = J_0 + sum_k theta_k E_k``), checked at the probe
        points; the parameterised polytope of the sound levels then uses them.

    Raises
    ------
    InputError
        A wrong shape or value, a ``u_trim`` with ``f(0, u_trim) != 0``, or a
        Jacobian that disagrees with a finite-difference estimate of ``f``.
    PlantCodeError
        ``f`` raised, or returned a wrong shape, NaN or inf at the origin.

    See Also
    --------
    mimopi.examples.linear_plant, Plant.from_sympy

    Examples
    --------
    The scalar plant ``de/dt = -e + u``; without Jacobians, complex-step
    differentiation finds them (exact to rounding):

    >>> import mimopi as mp
    >>> plant = mp.Plant(lambda e, u: -e + u, n=1, m=1, Gamma=[[1.0]], name="first-order")
    >>> plant.jacobian_methods
    {'e': 'complex-step', 'u': 'complex-step'}
    >>> J_e, J_u = plant.jacobians([[0.5]])
    >>> print(J_e[0, 0, 0], J_u[0, 0, 0])
    -1.0 1.0
    """

    def __init__(
        self,
        f,
        n,
        m,
        Gamma,
        jac_e=None,
        jac_u=None,
        u_ref=None,
        name=None,
        *,
        u_trim=None,
        integral_outputs=None,
        outputs=None,
        limits=None,
        reference_gains=None,
        default_region=None,
        state_names=None,
        input_names=None,
        state_units=None,
        input_units=None,
        parameters=None,
        _jacobian_method=None,
    ):
        if not callable(f):
            raise InputTypeError(f"f: expected a callable f(e, u), got {type(f).__name__}")
        for nm, v in (("n", n), ("m", m)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"{nm}: expected a positive integer, got {v!r}")
        self.n, self.m = int(n), int(m)
        self.name = str(name) if name is not None else "plant"
        self._f = f

        G = as_float_array(Gamma, "Gamma")
        if G.ndim == 1 and self.n == 1:
            G = G[None, :]
        if G.ndim != 2 or G.shape[0] != self.n:
            raise InputError(f"Gamma: expected shape ({self.n}, l), got {np.shape(Gamma)}")
        G = G.copy()
        G.setflags(write=False)
        self.Gamma = G

        if integral_outputs is None:
            C = np.eye(self.n)
        else:
            C = as_float_array(integral_outputs, "integral_outputs", ndim=2)
            if C.shape[1] != self.n:
                raise InputError(f"integral_outputs: expected shape (p, {self.n}), got {C.shape}")
        C = C.copy()
        C.setflags(write=False)
        self.integral_outputs = C

        if outputs is None:
            self.outputs = None
        else:
            Cy = as_float_array(outputs, "outputs", ndim=2).copy()
            if Cy.shape[1] != self.n or Cy.shape[0] < 1:
                raise InputError(f"outputs: expected shape (r, {self.n}), got {Cy.shape}")
            if Cy.shape[0] == self.n:  # KP (m, n) would be ambiguous: on e, or on y = C_y e?
                raise InputError(
                    f"outputs: a square C_y ({self.n} rows) is a change of the error coordinates, not a choice of "
                    "measurements; write f in those coordinates, or omit outputs"
                )
            Cy.setflags(write=False)
            self.outputs = Cy

        self.u_trim = None if u_trim is None else as_vector(u_trim, "u_trim", self.m)
        if u_ref is None:
            u_ref = self.u_trim if self.u_trim is not None else np.zeros(self.m)
        self.u_ref = as_vector(u_ref, "u_ref", self.m)
        for a in (self.u_trim, self.u_ref):
            if a is not None:
                a.setflags(write=False)

        for nm, fn in (("jac_e", jac_e), ("jac_u", jac_u)):
            if fn is not None and not callable(fn):
                raise InputTypeError(f"{nm}: expected a callable (e, u) -> array, got {type(fn).__name__}")
        self._jac_e_user, self._jac_u_user = jac_e, jac_u

        if limits is not None and not isinstance(limits, Limits):
            raise InputTypeError(f"limits: expected a mimopi.Limits, got {type(limits).__name__}")
        if limits is not None and limits.m != self.m:
            raise InputError(f"limits: expected bounds for {self.m} inputs, got {limits.m}")
        self.limits = limits
        self.reference_gains = reference_gains
        if default_region is not None:
            if not isinstance(default_region, Box):
                raise InputTypeError(f"default_region: expected a mimopi.Box, got {type(default_region).__name__}")
            if default_region.n != self.n:
                raise InputError(
                    f"default_region: has {default_region.n} axes, plant '{self.name}' has {self.n} states"
                )
        self.default_region = default_region
        self.state_names = tuple(state_names) if state_names else tuple(f"e{i + 1}" for i in range(self.n))
        self.input_names = tuple(input_names) if input_names else tuple(f"u{i + 1}" for i in range(self.m))
        self.state_units = tuple(state_units) if state_units else ("",) * self.n
        self.input_units = tuple(input_units) if input_units else ("",) * self.m
        for nm, seq, k in (
            ("state_names", self.state_names, self.n),
            ("input_names", self.input_names, self.m),
            ("state_units", self.state_units, self.n),
            ("input_units", self.input_units, self.m),
        ):
            if len(seq) != k:
                raise InputError(f"{nm}: expected {k} entries, got {len(seq)}")

        if reference_gains is not None:
            if not isinstance(reference_gains, PIGains):
                raise InputTypeError(f"reference_gains: expected PIGains, got {type(reference_gains).__name__}")
            reference_gains.check_fits(self, "reference_gains")

        # Check f once at the reference point: right shape, finite, and the origin an equilibrium.
        f0 = self.f(np.zeros((1, self.n)), self.u_ref[None, :])
        if self.u_trim is not None:
            ft = self.f(np.zeros((1, self.n)), self.u_trim[None, :])
            if np.linalg.norm(ft) > 1e-8 * max(1.0, np.linalg.norm(self.u_trim)):
                raise InputError(f"u_trim: f(0, u_trim) = {ft[0].tolist()} is not zero for plant '{self.name}'")
        self.f_at_origin = f0[0]

        self.jacobian_methods = self._choose_jacobian_methods(_jacobian_method)
        if parameters is not None:
            if not isinstance(parameters, JacobianParameters):
                raise InputTypeError(
                    f"parameters: expected a mimopi.JacobianParameters, got {type(parameters).__name__}"
                )
            parameters.check(self, *self._probe_points())
        self.parameters = parameters

    # ------------------------------------------------------------------ calls
    @property
    def p(self):
        """Number of integrated errors (rows of ``integral_outputs``)."""
        return self.integral_outputs.shape[0]

    @property
    def r(self):
        """Number of measured outputs the proportional gain acts on (``n`` without ``outputs``)."""
        return self.n if self.outputs is None else self.outputs.shape[0]

    @property
    def l(self):  # noqa: E743 - the paper's symbol for the disturbance size
        """Number of disturbance channels."""
        return self.Gamma.shape[1]

    @property
    def q(self):
        """Size of the velocity-form state ``s = [de/dt; C e]``."""
        return self.n + self.p

    def _call(self, fn, label, e, u, shape_tail):
        try:
            with np.errstate(all="ignore"):
                # Copies: user code that writes into its arguments must not change the caller's state
                # (the simulation's e is a view of the integrator's state vector).
                out = fn(np.array(e, copy=True), np.array(u, copy=True))
        except PlantCodeError:
            raise  # a Plant built on another Plant: the inner one already named its function and point
        except Exception as exc:  # user code: re-raise with the point where it failed
            where = _first_failing_point(fn, e, u)
            pe, pu = (e, u) if where is None else (e[where : where + 1], u[where : where + 1])
            msg = str(exc).splitlines()[0] if str(exc) else ""
            raise PlantCodeError(
                f"plant '{self.name}': {label} raised {type(exc).__name__}: {msg} at e={_fmt_point(pe)}, u={_fmt_point(pu)}"
            ) from exc
        try:
            out = np.asarray(out)
        except Exception as exc:
            raise PlantCodeError(f"plant '{self.name}': {label} returned something that is not an array") from exc
        N = e.shape[0]
        want = (N,) + shape_tail
        if out.shape != want:
            # A plant written for one point may return (n,) for N == 1.
            if N == 1 and out.shape == shape_tail:
                out = out[None]
            else:
                raise PlantCodeError(f"plant '{self.name}': {label} returned shape {out.shape}, expected {want}")
        if np.iscomplexobj(out) and not np.iscomplexobj(e) and not np.iscomplexobj(u):
            raise PlantCodeError(f"plant '{self.name}': {label} returned complex values for real input")
        if not np.isfinite(out).all():
            bad = np.nonzero(~np.isfinite(out).reshape(N, -1).all(axis=1))[0][0]
            raise PlantCodeError(
                f"plant '{self.name}': {label} returned NaN or inf at e={_fmt_point(e[bad : bad + 1])}, u={_fmt_point(u[bad : bad + 1])}"
            )
        return out

    def _prepare(self, e, u):
        e = points_2d(e, "e", self.n)
        if u is None:
            u = np.broadcast_to(self.u_ref, (e.shape[0], self.m))
        else:
            u = points_2d(u, "u", self.m)
            if u.shape[0] == 1 and e.shape[0] > 1:
                u = np.broadcast_to(u, (e.shape[0], self.m))
            elif u.shape[0] != e.shape[0]:
                raise InputError(f"u: expected {e.shape[0]} rows to match e, got {u.shape[0]}")
        return e, u

    def f(self, e, u=None):
        """Evaluate ``f`` on a batch of points.

        Parameters
        ----------
        e : array_like, shape (N, n) or (n,)
            Errors.
        u : array_like, shape (N, m), (1, m) or (m,), optional
            Inputs; default ``u_ref`` at every point.

        Returns
        -------
        ndarray, shape (N, n)

        Raises
        ------
        PlantCodeError
            The plant's ``f`` raised or returned a wrong shape, NaN or inf (the
            message names the point).
        """
        e, u = self._prepare(e, u)
        return self._call(self._f, "f", e, u, (self.n,)).astype(float, copy=False)

    def jacobians(self, e, u=None):
        """Both Jacobians of ``f`` at a batch of points.

        Parameters
        ----------
        e : array_like, shape (N, n) or (n,)
            Errors.
        u : array_like, shape (N, m), (1, m) or (m,), optional
            Inputs; default ``u_ref`` at every point.

        Returns
        -------
        J_e : ndarray, shape (N, n, n)
            ``df/de``.
        J_u : ndarray, shape (N, n, m)
            ``df/du``.
        """
        e, u = self._prepare(e, u)
        return self._jac_e(e, u), self._jac_u(e, u)

    def jac_e(self, e, u=None):
        """``J_e = df/de`` at a batch of points (``e`` and ``u`` as in :meth:`jacobians`).

        Parameters
        ----------
        e : array_like, shape (N, n) or (n,)
        u : array_like, shape (N, m), (1, m) or (m,), optional

        Returns
        -------
        ndarray, shape (N, n, n)
        """
        e, u = self._prepare(e, u)
        return self._jac_e(e, u)

    def jac_u(self, e, u=None):
        """``J_u = df/du`` at a batch of points (``e`` and ``u`` as in :meth:`jacobians`).

        Parameters
        ----------
        e : array_like, shape (N, n) or (n,)
        u : array_like, shape (N, m), (1, m) or (m,), optional

        Returns
        -------
        ndarray, shape (N, n, m)
        """
        e, u = self._prepare(e, u)
        return self._jac_u(e, u)

    # ------------------------------------------------------------ Jacobians
    def _jac_e(self, e, u):
        meth = self.jacobian_methods["e"]
        if meth in ("analytic", "symbolic"):
            return self._call(self._jac_e_user, "jac_e", e, u, (self.n, self.n)).astype(float, copy=False)
        return self._numeric_jacobian(e, u, wrt="e", method=meth)

    def _jac_u(self, e, u):
        meth = self.jacobian_methods["u"]
        if meth in ("analytic", "symbolic"):
            return self._call(self._jac_u_user, "jac_u", e, u, (self.n, self.m)).astype(float, copy=False)
        return self._numeric_jacobian(e, u, wrt="u", method=meth)

    def _numeric_jacobian(self, e, u, wrt, method):
        N = e.shape[0]
        x = e if wrt == "e" else u
        k = x.shape[1]
        # Perturb every coordinate of every point in one batched call: (N*k, .).
        eye = np.eye(k)
        if method == "complex-step":
            self._check_finite_f(e, u)
            xs = (x[:, None, :] + 1j * _COMPLEX_STEP * eye[None]).reshape(N * k, k)
            other = np.repeat(u if wrt == "e" else e, k, axis=0).astype(complex)
            args = (xs, other) if wrt == "e" else (other, xs)
            out = self._call(self._f, "f (complex-step)", *args, (self.n,))
            J = np.imag(out).reshape(N, k, self.n) / _COMPLEX_STEP
        else:
            h = np.cbrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(x))  # (N, k)
            step = h[:, :, None] * eye[None]
            xp = (x[:, None, :] + step).reshape(N * k, k)
            xm = (x[:, None, :] - step).reshape(N * k, k)
            other = np.repeat(u if wrt == "e" else e, k, axis=0)
            fp = self._call(self._f, "f", *((xp, other) if wrt == "e" else (other, xp)), (self.n,))
            fm = self._call(self._f, "f", *((xm, other) if wrt == "e" else (other, xm)), (self.n,))
            J = ((fp - fm).reshape(N, k, self.n)) / (2 * h[:, :, None])
        return np.swapaxes(J, 1, 2)

    def _check_finite_f(self, e, u):
        """Refuse points where f itself is not finite: complex arithmetic runs past f's real domain (a square
        root or logarithm of a negative number) and would return a finite but meaningless derivative there."""
        try:
            self._call(self._f, "f", e, u, (self.n,))
        except PlantCodeError as exc:
            text = str(exc)
            if "returned NaN or inf" not in text:
                raise
            raise PlantCodeError(
                text.replace(
                    "f returned NaN or inf", "f is not finite (outside its domain?), so its Jacobian does not exist,"
                )
            ) from exc

    def _choose_jacobian_methods(self, forced):
        methods = {}
        if forced is not None:
            methods = {"e": forced, "u": forced}
        for key, user in (("e", self._jac_e_user), ("u", self._jac_u_user)):
            if key in methods:
                continue
            if user is not None:
                methods[key] = "analytic"
        # The probe points and their central-difference Jacobians serve both the complex-step
        # test and the checks of user Jacobians: computed once.
        e, u = self._probe_points()
        central = {}

        def central_difference(key):
            if key not in central:
                central[key] = self._numeric_jacobian(e, u, key, "central-difference")
            return central[key]

        missing = [k for k in ("e", "u") if k not in methods]
        if missing:
            ok = self._complex_step_works(e, u, central_difference)
            for k in missing:
                methods[k] = "complex-step" if ok else "central-difference"
            if not ok:
                warnings.warn(
                    f"plant '{self.name}': f does not support complex-step differentiation; "
                    f"J_{'/J_'.join(missing)} by central differences (relative accuracy about 1e-10 to 1e-7)",
                    UserWarning,
                    stacklevel=3,
                )
        # Analytic Jacobians are checked once against a numerical estimate: a wrong hand
        # derivation would otherwise silently give a wrong certificate.
        for key in ("e", "u"):
            if methods[key] in ("analytic", "symbolic"):
                self._check_user_jacobian(key, e, u, central_difference(key))
        return methods

    def _probe_points(self):
        """Points near the origin (scales 1e-2 and 0.2) where f is finite, for Jacobian checks.

        Non-analytic code (abs, clip) only shows away from 0, hence the larger scale. The
        origin (at ``u_ref``) is always kept: the constructor has evaluated f there already.
        """
        rng = np.random.default_rng(0)
        e = [np.zeros(self.n)]
        u = [self.u_ref]
        for scale in (1e-2, 0.2):
            e.append(scale * rng.standard_normal(self.n))
            u.append(self.u_ref + scale * rng.standard_normal(self.m))
        e, u = np.array(e), np.array(u)
        keep = [0]
        for i in range(1, e.shape[0]):
            try:
                with np.errstate(all="ignore"):
                    out = np.asarray(self._f(e[i : i + 1], u[i : i + 1]), dtype=float)
                if np.isfinite(out).all():
                    keep.append(i)
            except Exception:
                pass
        return e[keep], u[keep]

    def _complex_step_works(self, e, u, central_difference):
        """Does complex-step differentiation of f agree with central differences at the probe points?"""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", np.exceptions.ComplexWarning if hasattr(np, "exceptions") else Warning)
                out = self._f(e.astype(complex), u.astype(complex))
                out = np.asarray(out)
            if not np.iscomplexobj(out) or out.shape != (e.shape[0], self.n) or not np.isfinite(out).all():
                return False
            Jc = np.concatenate(
                [self._numeric_jacobian(e, u, "e", "complex-step"), self._numeric_jacobian(e, u, "u", "complex-step")],
                axis=2,
            )
        except Exception:
            return False
        Jd = np.concatenate([central_difference("e"), central_difference("u")], axis=2)
        # Non-analytic code (abs, max, clip) runs on complex input but gives a wrong derivative.
        return bool(np.allclose(Jc, Jd, rtol=1e-6, atol=1e-7 * max(1.0, np.abs(Jd).max())))

    def _check_user_jacobian(self, key, e, u, Jd):
        """Refuse a user Jacobian that differs from the central-difference estimate ``Jd`` at the probe points."""
        user = self._jac_e_user if key == "e" else self._jac_u_user
        k = self.n if key == "e" else self.m
        Ja = self._call(user, f"jac_{key}", e, u, (self.n, k))
        if not np.allclose(Ja, Jd, rtol=1e-4, atol=1e-5 * max(1.0, np.abs(Jd).max())):
            worst = float(np.abs(Ja - Jd).max())
            raise InputError(
                f"jac_{key}: does not match a finite-difference estimate of df/d{key} for plant '{self.name}' "
                f"(largest difference {worst:.3g})"
            )

    # ------------------------------------------------------------ factories
    @classmethod
    def from_sympy(cls, exprs, e_symbols, u_symbols, Gamma, params=None, **kwargs):
        """Build a plant from sympy expressions, with exact Jacobians.

        Parameters
        ----------
        exprs : sequence of sympy expressions
            The n components of ``f(e, u)``.
        e_symbols, u_symbols : sequence of sympy symbols
            The states and the inputs.
        Gamma : array_like (n, l)
            Disturbance input matrix.
        params : dict, optional
            Values substituted for other symbols before differentiation.
        **kwargs
            Passed to :class:`Plant` (``u_ref``, ``name``, ``limits``, ...).

        Returns
        -------
        Plant
            With ``jacobian_methods`` ``"symbolic"`` and the expressions (after
            substitution) as ``expressions``.
        """
        try:
            import sympy as sp
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("Plant.from_sympy needs sympy: pip install 'mimopi[sympy]'") from exc
        e_symbols = list(e_symbols)
        u_symbols = list(u_symbols)
        exprs = sp.Matrix(list(exprs))
        if params:
            exprs = exprs.subs(params)
        if exprs.shape[0] != len(e_symbols):
            raise InputError(f"exprs: expected {len(e_symbols)} expressions (one per e symbol), got {exprs.shape[0]}")
        free = exprs.free_symbols - set(e_symbols) - set(u_symbols)
        if free:
            raise InputError(f"exprs: symbols {sorted(map(str, free))} are neither states, inputs nor params")
        n, m = len(e_symbols), len(u_symbols)
        Je = exprs.jacobian(e_symbols)
        Ju = exprs.jacobian(u_symbols)
        args = e_symbols + u_symbols
        f_num = sp.lambdify(args, list(exprs), "numpy")
        je_num = sp.lambdify(args, Je.tolist(), "numpy")
        ju_num = sp.lambdify(args, Ju.tolist(), "numpy")

        def _batched(fun, shape):
            def call(e, u):
                cols = [e[:, i] for i in range(e.shape[1])] + [u[:, j] for j in range(u.shape[1])]
                out = fun(*cols)
                N = e.shape[0]
                flat = [np.broadcast_to(np.asarray(v), (N,)) for v in _flatten(out)]
                return np.stack(flat, axis=-1).reshape((N,) + shape)

            return call

        plant = cls(
            _batched(f_num, (n,)),
            n,
            m,
            Gamma,
            jac_e=_batched(je_num, (n, n)),
            jac_u=_batched(ju_num, (n, m)),
            _jacobian_method="symbolic",
            **kwargs,
        )
        plant.expressions = exprs
        plant.symbols = (e_symbols, u_symbols)
        return plant

    @classmethod
    def from_control(
        cls,
        sys,
        x_op=None,
        u_op=None,
        *,
        params=None,
        inputs=None,
        disturbances=None,
        Gamma=None,
        integral_outputs=None,
        outputs=None,
        t=0.0,
        **kwargs,
    ):
        """Build a plant from a python-control system at an operating point (needs ``mimopi[control]``).

        The system ``dx/dt = updfcn(t, x, v, params)`` (a ``control.NonlinearIOSystem``, or a
        ``control.StateSpace`` ``dx/dt = A x + B v``) is taken around ``(x_op, u_op)``, which must
        be an equilibrium. The error is the set-point minus the state, ``e = x_op - x``
        (``e = r - y``), so ``f(e, u) = -updfcn(t, x_op - e, u)`` and ``u = K_P e + K_I int(C e)``
        is ordinary negative feedback; a disturbance entering the system as ``Gamma_x w``
        enters the plant as ``Gamma = -Gamma_x``.

        Parameters
        ----------
        sys : control.StateSpace or control.NonlinearIOSystem
            A continuous-time system.
        x_op : array_like, shape (nstates,), optional
            The operating point (set-point) of the state; default zeros.
        u_op : array_like, shape (m,), optional
            The controlled inputs there (the plant's ``u_trim``); default zeros. Disturbance
            inputs are zero at the operating point.
        params : dict, optional
            Parameter values for ``updfcn``, over ``sys.params`` (nonlinear systems only).
        inputs : sequence of str or int, optional
            The system inputs the controller drives (names or indices); default every input
            not listed in ``disturbances``.
        disturbances : sequence of str or int, optional
            System inputs that are disturbances ``w``; their matrix ``d updfcn / dw`` must be
            constant (checked). Default none.
        Gamma : array_like, shape (nstates, l), optional
            Instead of ``disturbances``: the matrix through which ``w`` enters ``dx/dt``.
            Without either, ``w`` is added to the controlled inputs (``Gamma_x = d updfcn / du``
            at the operating point: input disturbances).
        integral_outputs : array_like (p, nstates) or "outputs", optional
            What the integrator acts on, as in :class:`Plant`; ``"outputs"`` integrates the
            system's outputs ``y_op - y = C e`` (a StateSpace with no feedthrough from the
            controlled inputs). Default the identity.
        outputs : array_like (r, nstates) or "outputs", optional
            The measurements the proportional gain acts on, as in :class:`Plant`;
            ``"outputs"``: the system's outputs (output feedback ``u = K_P (y_op - y) + ...``).
            Default every state.
        t : float
            The time at which ``updfcn`` is evaluated (the plant is time-invariant).
        **kwargs
            Passed to :class:`Plant` (``limits``, ``reference_gains``, ``default_region``, ...);
            ``name``, ``state_names`` and ``input_names`` default to the system's labels.

        Returns
        -------
        Plant
            With ``x_op`` as an attribute; analytic Jacobians (``A`` and ``-B``) for a StateSpace,
            complex-step (or central differences) for a nonlinear system.

        Raises
        ------
        InputError
            ``(x_op, u_op)`` is not an equilibrium, a discrete-time system, an unknown input
            name, disturbances that do not enter linearly.
        ImportError
            python-control is not installed.

        See Also
        --------
        closed_loop_system : the closed loop back as a ``control.StateSpace``.

        Examples
        --------
        >>> import control
        >>> import mimopi as mp
        >>> sys = control.ss([[0.0, 1.0], [-2.0, -0.5]], [[0.0, 0.0], [1.0, 0.3]], [[1.0, 0.0]], 0,
        ...                  inputs=["u", "w"], states=["pos", "vel"], name="mass")
        >>> plant = mp.Plant.from_control(sys, disturbances=["w"], integral_outputs="outputs")
        >>> plant.n, plant.m, plant.l, plant.p, plant.state_names
        (2, 1, 1, 1, ('pos', 'vel'))
        >>> plant.Gamma.ravel().tolist()
        [-0.0, -0.3]
        """
        from ._from_control import plant_from_control

        return plant_from_control(
            cls,
            sys,
            x_op,
            u_op,
            params=params,
            inputs=inputs,
            disturbances=disturbances,
            Gamma=Gamma,
            integral_outputs=integral_outputs,
            outputs=outputs,
            t=t,
            **kwargs,
        )

    def with_u_ref(self, u_ref):
        """A copy of this plant whose certificate Jacobian ``J_u`` is taken at ``u_ref``.

        Parameters
        ----------
        u_ref : array_like, shape (m,)

        Returns
        -------
        Plant
        """
        new = copy.copy(self)
        arr = as_vector(u_ref, "u_ref", self.m)
        arr.setflags(write=False)
        new.u_ref = arr
        return new

    def __repr__(self):
        return (
            f"Plant(name={self.name!r}, n={self.n}, m={self.m}, l={self.l}, p={self.p}, "
            f"jacobians={self.jacobian_methods})"
        )

    def describe(self):
        """The plant's dimensions and metadata (for reports and JSON).

        Returns
        -------
        dict
            ``name``, ``n``, ``m``, ``l``, ``p``, ``outputs``, ``u_ref``, ``u_trim``,
            ``jacobian_methods``, ``state_names``, ``input_names``.
        """
        return {
            "name": self.name,
            "n": self.n,
            "m": self.m,
            "l": self.l,
            "p": self.p,
            "outputs": None if self.outputs is None else self.outputs.tolist(),
            "u_ref": self.u_ref.tolist(),
            "u_trim": None if self.u_trim is None else self.u_trim.tolist(),
            "jacobian_methods": dict(self.jacobian_methods),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
        }


def _flatten(obj):
    if isinstance(obj, (list, tuple)):
        for item in obj:
            yield from _flatten(item)
    else:
        yield obj


def _first_failing_point(fn, e, u):
    """On the error path only: the first point of a batch on which ``fn`` fails (None if no single one does).

    Bisects on prefixes of the batch (a prefix fails once it holds a failing point): about log2(N) calls,
    so the point named is the failing one however deep in the batch it lies.
    """

    def fails(k):
        try:
            with np.errstate(all="ignore"):
                fn(np.array(e[:k]), np.array(u[:k]))
        except Exception:
            return True
        return False

    N = e.shape[0]
    if N == 1:
        return 0
    if not fails(N):
        return None
    lo, hi = 0, N  # fails(hi) is True, fails(lo) is False (an empty prefix does not fail)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fails(mid):
            hi = mid
        else:
            lo = mid
    return hi - 1


def _fmt_point(x):
    x = np.asarray(x)
    if x.ndim == 2 and x.shape[0] > 1:
        return f"<batch of {x.shape[0]} points, first {np.array2string(np.real(x[0]), precision=4)}>"
    return np.array2string(np.real(x.reshape(-1)), precision=4)
