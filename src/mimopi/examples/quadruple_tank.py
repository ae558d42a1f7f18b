"""The quadruple-tank process (Johansson 2000) at its minimum-phase operating point, with its decentralised PI."""

from __future__ import annotations

import numpy as np

from .._gains import PIGains
from .._jacobian_parameters import JacobianParameters
from .._limits import Limits
from .._plant import Plant
from .._region import Box

#: Table I of Johansson (2000): tank and outlet cross sections (cm^2), level sensor gain (V/cm), gravity (cm/s^2).
TANK_PARAMETERS = {
    "A": (28.0, 32.0, 28.0, 32.0),
    "a": (0.071, 0.057, 0.071, 0.057),
    "kc": 0.50,
    "g": 981.0,
}

#: The minimum-phase operating point P- of Johansson (2000), Table II: pump gains (cm^3/(V s)), valve settings,
#: pump voltages (V).
OPERATING_POINT_MINUS = {"k": (3.33, 3.35), "gamma": (0.70, 0.60), "v": (3.0, 3.0)}

#: The decentralised PI controllers for P- in Johansson (2000), Section VI: (K_1, T_i1) = (3.0, 30 s) from y_1 to
#: u_1 and (K_2, T_i2) = (2.7, 40 s) from y_2 to u_2.
JOHANSSON_PI = {"K": (3.0, 2.7), "Ti": (30.0, 40.0)}


def _equilibrium(A, a, g, k, gamma, v):
    """The levels ``h`` (cm) with ``dh/dt = 0`` at the pump voltages ``v`` (the model's own operating point)."""
    q = lambda flow, area: (flow / area) ** 2 / (2.0 * g)  # noqa: E731 - level whose outflow is `flow`
    h3 = q((1.0 - gamma[1]) * k[1] * v[1], a[2])
    h4 = q((1.0 - gamma[0]) * k[0] * v[0], a[3])
    h1 = q(gamma[0] * k[0] * v[0] + (1.0 - gamma[1]) * k[1] * v[1], a[0])
    h2 = q(gamma[1] * k[1] * v[1] + (1.0 - gamma[0]) * k[0] * v[0], a[1])
    return np.array([h1, h2, h3, h4])


def quadruple_tank(pump_limit=10.0, rate_limit=1.0, half_widths=(2.0, 2.0, 0.4, 0.4)):
    """The quadruple-tank process of Johansson (2000) at P-, with its decentralised PI (n = 4, m = 2, p = 2).

    Model (Johansson 2000, eq. (1), Table I): four tanks, levels ``h_i`` (cm),
    pump voltages ``v_j`` (V); tanks 3 and 4 drain into tanks 1 and 2::

        dh1/dt = -a1/A1 sqrt(2 g h1) + a3/A1 sqrt(2 g h3) + gamma1 k1/A1 v1
        dh2/dt = -a2/A2 sqrt(2 g h2) + a4/A2 sqrt(2 g h4) + gamma2 k2/A2 v2
        dh3/dt = -a3/A3 sqrt(2 g h3) + (1 - gamma2) k2/A3 v2
        dh4/dt = -a4/A4 sqrt(2 g h4) + (1 - gamma1) k1/A4 v1

    at the minimum-phase setting P- (Table II: ``k = (3.33, 3.35)``,
    ``gamma = (0.70, 0.60)``, ``v = (3, 3)``). The set-point is the model's own
    equilibrium at ``v = (3, 3)``: ``h = (12.26, 12.78, 1.63, 1.41)`` cm
    (Table II measures (12.4, 12.7, 1.8, 1.4)). The error is ``e = h_set - h``,
    the measured outputs are ``y = kc (h1, h2)`` and the integrators act on
    them: ``C = kc [I, 0]``, so the velocity-form state is ``s = (de/dt, C e)``
    (q = 6). Disturbances ``w`` (cm^3/s) are inflows into the four tanks:
    ``Gamma = -diag(1/A_i)``.

    One outflow derivative ``d(sqrt(2 g h3))/dh3`` appears in ``J_e[0,2]`` and
    ``J_e[2,2]`` with opposite signs (likewise for tank 4): the Jacobian is
    affine in four physical parameters ``theta_i = sqrt(g / (2 h_i))``, while six
    entries vary. The plant declares them (``parameters``): the sound levels'
    polytope then has the ``2^4`` corners of the box of the ``theta_i`` as
    vertices, which is exact, instead of the ``2^6`` corners of the box of the
    six entries.

    Parameters
    ----------
    pump_limit : float
        Pump voltages are limited to ``[0, pump_limit]`` V (an assumption, not from the paper).
    rate_limit : float
        ``|dv/dt| <= rate_limit`` V/s (an assumption, not from the paper).
    half_widths : sequence of 4 floats
        Half widths (cm) of the default region around the set-point.

    Returns
    -------
    Plant
        ``reference_gains`` the paper's decentralised PI (:data:`JOHANSSON_PI`):
        ``K_P = diag(K_1, K_2) C``, ``K_I = diag(K_1 / T_i1, K_2 / T_i2)``; the
        trim input ``(3, 3)`` V; ``params`` holds the constants and the set-point.

    Examples
    --------
    >>> import mimopi as mp
    >>> tank = mp.examples.quadruple_tank()
    >>> tank.n, tank.m, tank.p
    (4, 2, 2)
    >>> tank.params["h_set"].round(2).tolist()
    [12.26, 12.78, 1.63, 1.41]
    >>> tank.reference_gains.KP.round(3).tolist()
    [[1.5, 0.0, 0.0, 0.0], [0.0, 1.35, 0.0, 0.0]]
    """
    A = np.array(TANK_PARAMETERS["A"])
    a = np.array(TANK_PARAMETERS["a"])
    kc, g = TANK_PARAMETERS["kc"], TANK_PARAMETERS["g"]
    k = np.array(OPERATING_POINT_MINUS["k"])
    gamma = np.array(OPERATING_POINT_MINUS["gamma"])
    v0 = np.array(OPERATING_POINT_MINUS["v"])
    h_set = _equilibrium(A, a, g, k, gamma, v0)
    # Pump i feeds a fraction gamma_i into the lower tank i and the rest into the upper tank of the other side.
    B = np.array(
        [
            [gamma[0] * k[0] / A[0], 0.0],
            [0.0, gamma[1] * k[1] / A[1]],
            [0.0, (1.0 - gamma[1]) * k[1] / A[2]],
            [(1.0 - gamma[0]) * k[0] / A[3], 0.0],
        ]
    )
    out = a / A  # outflow coefficients a_i / A_i

    def dh(h, u):
        s = np.sqrt(2.0 * g * h)
        return (
            np.stack(
                [
                    -out[0] * s[:, 0] + (a[2] / A[0]) * s[:, 2],
                    -out[1] * s[:, 1] + (a[3] / A[1]) * s[:, 3],
                    -out[2] * s[:, 2],
                    -out[3] * s[:, 3],
                ],
                axis=-1,
            )
            + u @ B.T
        )

    def f(e, u):
        return -dh(h_set - e, u)

    # d sqrt(2 g h) / dh = sqrt(g / (2 h)); e = h_set - h, so J_e = d(dh/dt)/dh and J_u = -B.
    def outflow_derivatives(e, u):
        return np.sqrt(g / (2.0 * (h_set - e)))

    # J_e = sum_i theta_i E_i with theta_i = d sqrt(2 g h_i)/dh_i: tank i's outflow leaves tank i and (i = 3, 4)
    # enters the tank below it.
    E = np.zeros((4, 4, 4))
    for i in range(4):
        E[i, i, i] = -out[i]
    E[2, 0, 2], E[3, 1, 3] = a[2] / A[0], a[3] / A[1]

    def jac_e(e, u):
        return np.einsum("nk,kij->nij", outflow_derivatives(e, u), E)

    def jac_u(e, u):
        J = np.zeros((e.shape[0], 4, 2), dtype=np.result_type(e, u))
        J[:] = -B
        return J

    C = kc * np.hstack([np.eye(2), np.zeros((2, 2))])
    Kp, Ti = np.array(JOHANSSON_PI["K"]), np.array(JOHANSSON_PI["Ti"])
    gains = PIGains(KP=np.diag(Kp) @ C, KI=np.diag(Kp / Ti))
    hw = np.asarray(half_widths, dtype=float)
    plant = Plant(
        f,
        4,
        2,
        Gamma=-np.diag(1.0 / A),
        jac_e=jac_e,
        jac_u=jac_u,
        name="quadruple-tank",
        u_trim=v0,
        integral_outputs=C,
        limits=Limits(u_min=[0.0, 0.0], u_max=[pump_limit] * 2, du_min=[-rate_limit] * 2, du_max=[rate_limit] * 2),
        reference_gains=gains,
        default_region=Box(-hw, hw, samples=5, name="P- box"),
        state_names=("e_h1", "e_h2", "e_h3", "e_h4"),
        input_names=("v1", "v2"),
        state_units=("cm",) * 4,
        input_units=("V", "V"),
        parameters=JacobianParameters(outflow_derivatives, E, names=[f"d sqrt(2 g h{i})/dh{i}" for i in range(1, 5)]),
    )
    plant.params = {**TANK_PARAMETERS, **OPERATING_POINT_MINUS, "h_set": h_set, "pi": JOHANSSON_PI}
    return plant


__all__ = ["quadruple_tank", "TANK_PARAMETERS", "OPERATING_POINT_MINUS", "JOHANSSON_PI"]
