"""A python-control system as a mimopi plant: ``Plant.from_control``.

The system ``dx/dt = updfcn(t, x, v, params)`` is taken around an operating point
``(x_op, u_op)`` with ``updfcn(t, x_op, u_op) = 0``. mimopi's error is the set-point
minus the state, ``e = x_op - x`` (the convention ``e = r - y`` of the paper, so that
``u = K_P e + K_I int(C e)`` is ordinary negative feedback); hence
``f(e, u) = -updfcn(t, x_op - e, u)`` and a disturbance that enters the system as
``dx/dt = ... + Gamma_x w`` enters the plant as ``Gamma = -Gamma_x``.
"""

from __future__ import annotations

import numpy as np

from ._validation import as_float_array, as_vector
from .exceptions import InputError, InputTypeError

#: Relative step of the central differences that find how a disturbance input enters a nonlinear system.
_DIFF_STEP = 1e-6


def require_control(what):
    """Import python-control, or raise ImportError naming the extra that installs it."""
    try:
        import control
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(f"{what} needs python-control: pip install 'mimopi[control]'") from exc
    return control


def plant_from_control(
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
    """Build ``cls(f, n, m, Gamma, ...)`` from a ``control.StateSpace`` or ``control.NonlinearIOSystem``."""
    control = require_control("Plant.from_control")
    if not isinstance(sys, control.NonlinearIOSystem):  # StateSpace is a NonlinearIOSystem
        raise InputTypeError(
            f"sys: expected a control.StateSpace or control.NonlinearIOSystem, got {type(sys).__name__}"
        )
    if sys.isdtime(strict=True):
        raise InputError(f"sys: '{sys.name}' is a discrete-time system (dt={sys.dt}); mimopi needs continuous time")
    n = int(sys.nstates)
    if n < 1:
        raise InputError(f"sys: '{sys.name}' has no states")
    u_idx, w_idx = _split_inputs(sys, inputs, disturbances)
    x_op = np.zeros(n) if x_op is None else as_vector(x_op, "x_op", n)
    u_op = np.zeros(len(u_idx)) if u_op is None else as_vector(u_op, "u_op", len(u_idx))
    t = float(t)
    linear = isinstance(sys, control.StateSpace)
    if linear and params:
        raise InputError("params: a control.StateSpace has no parameters")
    update = _linear_update(sys) if linear else _nonlinear_update(sys, params)
    rhs = _Rhs(update, t, x_op, u_idx, w_idx, int(sys.ninputs))

    residual = rhs(np.zeros((1, n)), u_op[None, :])[0]
    if np.linalg.norm(residual) > 1e-8 * max(1.0, np.linalg.norm(x_op), np.linalg.norm(u_op)):
        raise InputError(
            f"x_op, u_op: not an equilibrium of '{sys.name}': dx/dt = {(-residual).tolist()} there "
            "(control.find_eqpt finds one)"
        )
    G = _disturbance_matrix(sys, rhs, Gamma, w_idx, u_op, linear)
    if linear:
        A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)[:, u_idx]
        kwargs.setdefault("jac_e", lambda e, u: np.broadcast_to(A, (e.shape[0], n, n)).copy())
        kwargs.setdefault("jac_u", lambda e, u: np.broadcast_to(-B, (e.shape[0], n, len(u_idx))).copy())
    kwargs.setdefault("name", sys.name)
    kwargs.setdefault("state_names", list(sys.state_labels))
    kwargs.setdefault("input_names", [sys.input_labels[i] for i in u_idx])
    plant = cls(
        rhs,
        n,
        len(u_idx),
        G,
        u_trim=u_op,
        integral_outputs=_output_matrix(sys, integral_outputs, u_idx, linear, "integral_outputs"),
        outputs=_output_matrix(sys, outputs, u_idx, linear, "outputs"),
        **kwargs,
    )
    plant.x_op = x_op
    plant.x_op.setflags(write=False)
    return plant


class _Rhs:
    """``f(e, u) = -updfcn(t, x_op - e, [u, w = 0])`` on a batch (a loop over points for a nonlinear system)."""

    def __init__(self, update, t, x_op, u_idx, w_idx, n_inputs):
        self.update, self.t, self.x_op = update, t, x_op
        self.u_idx, self.w_idx, self.n_inputs = u_idx, w_idx, n_inputs

    def full_input(self, u, w=None):
        v = np.zeros((u.shape[0], self.n_inputs), dtype=np.result_type(u, float if w is None else w))
        v[:, self.u_idx] = u
        if w is not None:
            v[:, self.w_idx] = w
        return v

    def __call__(self, e, u, w=None):
        x = self.x_op[None, :] - e
        return -self.update(self.t, x, self.full_input(u, w))


def _linear_update(sys):
    A, B = np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)

    def update(t, x, v):
        return x @ A.T + v @ B.T

    return update


def _nonlinear_update(sys, params):
    if params is not None and not isinstance(params, dict):
        raise InputTypeError(f"params: expected a dict, got {type(params).__name__}")
    values = {**(sys.params or {}), **(params or {})}
    updfcn = sys.updfcn

    def update(t, x, v):
        rows = [np.asarray(updfcn(t, x[i], v[i], values)).reshape(-1) for i in range(x.shape[0])]
        return np.array(rows) if rows else np.zeros(x.shape)

    return update


def _labels_to_indices(sys, items, what):
    labels = list(sys.input_labels)
    out = []
    for item in [items] if isinstance(items, (str, int, np.integer)) else list(items):
        if isinstance(item, str):
            if item not in labels:
                raise InputError(f"{what}: '{item}' is not an input of '{sys.name}' (inputs {labels})")
            out.append(labels.index(item))
        elif isinstance(item, (int, np.integer)) and not isinstance(item, bool) and 0 <= item < len(labels):
            out.append(int(item))
        else:
            raise InputError(f"{what}: expected input names or indices 0..{len(labels) - 1}, got {item!r}")
    if len(set(out)) != len(out):
        raise InputError(f"{what}: an input is listed twice")
    return out


def _split_inputs(sys, inputs, disturbances):
    """Indices of the controlled inputs and of the disturbance inputs; every input is exactly one of them."""
    w_idx = [] if disturbances is None else _labels_to_indices(sys, disturbances, "disturbances")
    if inputs is None:
        u_idx = [i for i in range(sys.ninputs) if i not in w_idx]
    else:
        u_idx = _labels_to_indices(sys, inputs, "inputs")
        if set(u_idx) & set(w_idx):
            raise InputError("inputs, disturbances: an input is listed as both")
        left = [sys.input_labels[i] for i in range(sys.ninputs) if i not in u_idx and i not in w_idx]
        if left:
            raise InputError(f"inputs: {left} are neither controlled inputs nor disturbances; list them in one")
    if not u_idx:
        raise InputError(f"inputs: '{sys.name}' has no controlled input left")
    return u_idx, w_idx


def _disturbance_matrix(sys, rhs, Gamma, w_idx, u_op, linear):
    """The plant's ``Gamma`` (error coordinates): ``-Gamma_x``, or ``-df/dw`` of the disturbance inputs."""
    n = int(sys.nstates)
    if Gamma is not None:
        if w_idx:
            raise InputError("Gamma: give either Gamma or disturbances, not both")
        G = as_float_array(Gamma, "Gamma", ndim=2)
        if G.shape[0] != n:
            raise InputError(f"Gamma: expected shape ({n}, l) (the system's states), got {G.shape}")
        return -G
    if linear:
        B = np.asarray(sys.B, dtype=float)
        return -B[:, w_idx] if w_idx else -B[:, rhs.u_idx]  # default: disturbances added to the inputs
    if not w_idx:
        return -_input_matrix(rhs, np.zeros(n), u_op, "u")
    rng = np.random.default_rng(0)
    G0 = _input_matrix(rhs, np.zeros(n), u_op, "w")
    scale = 0.1 * np.maximum(1.0, np.abs(rhs.x_op))
    for _ in range(2):
        e = scale * rng.standard_normal(n)
        u = u_op + 0.1 * np.maximum(1.0, np.abs(u_op)) * rng.standard_normal(u_op.size)
        Gi = _input_matrix(rhs, e, u, "w")
        if not np.allclose(Gi, G0, rtol=1e-5, atol=1e-7 * max(1.0, np.abs(G0).max())):
            raise InputError(
                f"disturbances: the disturbance inputs of '{sys.name}' do not enter as a constant matrix "
                "(dx/dt = f(x, u) + Gamma w is needed); pass Gamma for the disturbance you mean"
            )
    return -G0


def _input_matrix(rhs, e, u, wrt):
    """``d updfcn / d(u or w)`` at one point by central differences (the disturbance path of a nonlinear system)."""
    k = len(rhs.u_idx) if wrt == "u" else len(rhs.w_idx)
    cols = []
    for j in range(k):
        h = _DIFF_STEP * (max(1.0, abs(u[j])) if wrt == "u" else 1.0)
        step = np.zeros(k)
        step[j] = h
        if wrt == "u":
            fp, fm = rhs(e[None], (u + step)[None]), rhs(e[None], (u - step)[None])
        else:
            fp, fm = rhs(e[None], u[None], step[None]), rhs(e[None], u[None], -step[None])
        cols.append(-(fp - fm)[0] / (2 * h))  # rhs is -updfcn
    return np.stack(cols, axis=1)


def _output_matrix(sys, value, u_idx, linear, what):
    """``value``, or for ``"outputs"`` the system's output matrix ``C`` (``y_op - y = C e``)."""
    if not (isinstance(value, str) and value == "outputs"):
        return value
    if not linear:
        raise InputError(f"{what}: 'outputs' needs a control.StateSpace (a linear output map); pass a matrix (p, n)")
    D = np.asarray(sys.D, dtype=float)[:, u_idx]
    if np.any(D != 0):
        raise InputError(f"{what}: the outputs of sys feed the inputs through (D != 0); pass a matrix")
    return np.asarray(sys.C, dtype=float)
