"""A two-link planar robot arm (the planar elbow manipulator of Spong, Hutchinson and Vidyasagar 2006) in a vertical plane."""

from __future__ import annotations

import numpy as np

from .._limits import Limits
from .._plant import Plant
from .._region import Box
from .attitude import lqr_gains

#: Two uniform slender links of 1 kg and 1 m (centres of mass at mid-length, I = m l^2 / 12), g = 9.81 m/s^2.
ARM_PARAMETERS = {"m": (1.0, 1.0), "l": (1.0, 1.0), "lc": (0.5, 0.5), "I": (1.0 / 12.0, 1.0 / 12.0), "g": 9.81}

#: The pose the arm is held at (rad): shoulder 45 degrees above the horizontal, elbow bent 90 degrees.
ARM_POSE = (np.pi / 4, np.pi / 2)


def _inertia_constants(p):
    """``(alpha, beta, delta)`` with ``d11 = alpha + 2 beta cos q2``, ``d12 = delta + beta cos q2``, ``d22 = delta``."""
    (m1, m2), (l1, _), (c1, c2), (i1, i2) = p["m"], p["l"], p["lc"], p["I"]
    return m1 * c1**2 + m2 * (l1**2 + c2**2) + i1 + i2, m2 * l1 * c2, m2 * c2**2 + i2


def two_link_arm(pose=ARM_POSE, torque_limits=(30.0, 15.0), torque_rate_limits=(300.0, 150.0), half_widths=None):
    """The planar elbow manipulator (n = 4, m = 2, p = 2) held at a pose against gravity, with LQR-designed PI gains.

    Model (Spong, Hutchinson and Vidyasagar, *Robot Modeling and Control*,
    2006, Section 7.4.2: the planar elbow manipulator, angles from the
    horizontal, gravity in the plane)::

        M(q2) q'' + c(q2, q') + g(q) = tau + M(q2) w,
        M = [[alpha + 2 beta cos q2, delta + beta cos q2], [delta + beta cos q2, delta]],
        c = -beta sin q2 (2 q1' q2' + q2'^2, -q1'^2),
        g = ((m1 lc1 + m2 l1) g0 cos q1 + m2 lc2 g0 cos(q1 + q2), m2 lc2 g0 cos(q1 + q2)),

    with the link data of :data:`ARM_PARAMETERS` and ``w`` an acceleration
    disturbance (rad/s^2). The state is ``x = (q1, q2, q1', q2')``, the error
    ``e = x_set - x`` with ``x_set = (pose, 0, 0)``, the input ``u = tau`` (N m)
    and the integrators act on the joint angles (``C = [I, 0]``, q = 6). The
    inertia matrix depends on the elbow angle only, but its inverse enters
    ``J_u`` and, with the Coriolis and gravity terms, most of ``J_e``: far
    more entries vary than there are physical quantities behind them.

    Parameters
    ----------
    pose : (float, float)
        Joint angles (rad) of the set-point; the trim torque balances gravity there.
    torque_limits, torque_rate_limits : (float, float)
        Symmetric limits on ``|tau_j|`` (N m) and ``|dtau_j/dt|`` (N m/s), around zero.
    half_widths : sequence of 4 floats, optional
        Half widths of the default region (rad, rad/s); default (0.1, 0.1, 0.2, 0.2).

    Returns
    -------
    Plant
        With analytic Jacobians; ``reference_gains`` from LQR on the velocity
        form at the set-point (:func:`lqr_gains`, ``Q = I``, ``R = 0.01 I``, the
        design of the velocity-form state feedback ``dtau/dt = K s``); the trim
        torque as ``u_trim``.

    Examples
    --------
    >>> import mimopi as mp
    >>> arm = mp.examples.two_link_arm()
    >>> arm.n, arm.m, arm.q, arm.u_trim.round(3).tolist()
    (4, 2, 6, [6.937, -3.468])
    """
    p = ARM_PARAMETERS
    alpha, beta, delta = _inertia_constants(p)
    (m1, m2), (l1, _), (c1, c2) = p["m"], p["l"], p["lc"]
    g0 = p["g"]
    k1, k2 = (m1 * c1 + m2 * l1) * g0, m2 * c2 * g0
    x_set = np.array([pose[0], pose[1], 0.0, 0.0])

    def accel_terms(x):
        """``M^-1`` (its entries), the bias ``c + g`` and the trigonometric factors, elementwise over points."""
        q1, q2, w1, w2 = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        cq2, sq2 = np.cos(q2), np.sin(q2)
        d11, d12 = alpha + 2.0 * beta * cq2, delta + beta * cq2
        det = d11 * delta - d12 * d12
        inv = (delta / det, -d12 / det, d11 / det)  # (M^-1)_11, _12 = _21, _22
        h = beta * sq2
        cos1, cos12 = np.cos(q1), np.cos(q1 + q2)
        bias = (-h * (2.0 * w1 * w2 + w2 * w2) + k1 * cos1 + k2 * cos12, h * w1 * w1 + k2 * cos12)
        return inv, bias, (cq2, sq2, np.sin(q1), np.sin(q1 + q2))

    def f(e, u):
        x = x_set - e
        (i11, i12, i22), (b1, b2), _ = accel_terms(x)
        r1, r2 = u[:, 0] - b1, u[:, 1] - b2
        return -np.stack([x[:, 2], x[:, 3], i11 * r1 + i12 * r2, i12 * r1 + i22 * r2], axis=-1)

    def jac_e(e, u):
        x = x_set - e
        w1, w2 = x[:, 2], x[:, 3]
        (i11, i12, i22), (b1, b2), (cq2, sq2, s1, s12) = accel_terms(x)
        r1, r2 = u[:, 0] - b1, u[:, 1] - b2
        a1, a2 = i11 * r1 + i12 * r2, i12 * r1 + i22 * r2  # q''
        # d(bias)/dq1, d(bias)/dq2, d(bias)/dq' (c does not depend on q1, g not on q').
        db_q1 = (-k1 * s1 - k2 * s12, -k2 * s12)
        hc = beta * cq2
        db_q2 = (-hc * (2.0 * w1 * w2 + w2 * w2) - k2 * s12, hc * w1 * w1 - k2 * s12)
        h = beta * sq2
        db_w1 = (-2.0 * h * w2, 2.0 * h * w1)
        db_w2 = (-2.0 * h * (w1 + w2), 0.0 * w1)
        # dM/dq2 q'' = -beta sin q2 (2 a1 + a2, a1).
        dM = (-h * (2.0 * a1 + a2), -h * a1)
        J = np.zeros((e.shape[0], 4, 4), dtype=np.result_type(e, u))
        J[:, 0, 2] = 1.0
        J[:, 1, 3] = 1.0
        for col, v in ((0, db_q1), (1, (db_q2[0] + dM[0], db_q2[1] + dM[1])), (2, db_w1), (3, db_w2)):
            # d q''/dx_col = -M^-1 (d bias/dx_col + dM/dx_col q''); e = x_set - x flips the sign twice.
            J[:, 2, col] = -(i11 * v[0] + i12 * v[1])
            J[:, 3, col] = -(i12 * v[0] + i22 * v[1])
        return J

    def jac_u(e, u):
        x = x_set - e
        (i11, i12, i22), _, _ = accel_terms(x)
        J = np.zeros((e.shape[0], 4, 2), dtype=np.result_type(e, u))
        J[:, 2, 0], J[:, 2, 1], J[:, 3, 0], J[:, 3, 1] = -i11, -i12, -i12, -i22
        return J

    trim = np.array([k1 * np.cos(pose[0]) + k2 * np.cos(pose[0] + pose[1]), k2 * np.cos(pose[0] + pose[1])])
    hw = np.array((0.1, 0.1, 0.2, 0.2) if half_widths is None else half_widths, dtype=float)
    plant = Plant(
        f,
        4,
        2,
        Gamma=-np.vstack([np.zeros((2, 2)), np.eye(2)]),
        jac_e=jac_e,
        jac_u=jac_u,
        name="two-link-arm",
        u_trim=trim,
        integral_outputs=np.hstack([np.eye(2), np.zeros((2, 2))]),
        limits=Limits.symmetric(torque_limits, torque_rate_limits),
        default_region=Box(-hw, hw, samples=5, name="arm box"),
        state_names=("e_q1", "e_q2", "e_dq1", "e_dq2"),
        input_names=("tau1", "tau2"),
        state_units=("rad", "rad", "rad/s", "rad/s"),
        input_units=("N m", "N m"),
    )
    plant.params = {**ARM_PARAMETERS, "pose": tuple(pose), "x_set": x_set}
    plant.reference_gains = lqr_gains(plant, state_weight=1.0, input_weight=0.01)
    return plant


__all__ = ["two_link_arm", "ARM_PARAMETERS", "ARM_POSE"]
