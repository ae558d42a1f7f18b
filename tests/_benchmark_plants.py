"""Small versions of two standard benchmark plants, written as a new user would (f only, no Jacobians).

* The quadruple-tank process of Johansson, "The quadruple-tank process", IEEE TCST 8(3), 2000: the
  minimum-phase set-up P- (its Table 1 and 2), levels h in cm, pump voltages v in V; e = h0 - h, u = v.
* A two-link planar arm (point masses at the link ends, no friction; Spong, Hutchinson and Vidyasagar,
  *Robot Modeling and Control*, 2006, sec. 7.3), e = q_ref - q and its rate, u = joint torques.
"""

import numpy as np

import mimopi as mp

_A = np.array([28.0, 32.0, 28.0, 32.0])
_a = np.array([0.071, 0.057, 0.071, 0.057])
_K = (3.33, 3.35)
_G1, _G2 = 0.7, 0.6
_g = 981.0
H0 = np.array([12.4, 12.7, 1.8, 1.4])


def _tank_rates(h, v):
    q = _a * np.sqrt(2 * _g * h)  # outflows; sqrt leaves its domain when a level goes below 0
    d1 = (-q[..., 0] + q[..., 2] + _G1 * _K[0] * v[..., 0]) / _A[0]
    d2 = (-q[..., 1] + q[..., 3] + _G2 * _K[1] * v[..., 1]) / _A[1]
    d3 = (-q[..., 2] + (1 - _G2) * _K[1] * v[..., 1]) / _A[2]
    d4 = (-q[..., 3] + (1 - _G1) * _K[0] * v[..., 0]) / _A[3]
    return np.stack([d1, d2, d3, d4], axis=-1)


def _trim_voltages():
    q = _a * np.sqrt(2 * _g * H0)
    # Tanks 3 and 4 in equilibrium: v2 = q3 A... solved from the two lower-tank equations.
    M = np.array([[_G1 * _K[0], (1 - _G2) * _K[1]], [(1 - _G1) * _K[0], _G2 * _K[1]]])
    return np.linalg.solve(M, [q[0], q[1]])


def four_tank():
    """The quadruple tank around its P- operating point, outputs h1, h2 integrated (C = [I, 0])."""
    v0 = _trim_voltages()
    h0 = H0.copy()
    # The lower tanks' levels follow from v0; the upper ones are set so that the point is an equilibrium.
    h0[2] = (((1 - _G2) * _K[1] * v0[1]) / _a[2]) ** 2 / (2 * _g)
    h0[3] = (((1 - _G1) * _K[0] * v0[0]) / _a[3]) ** 2 / (2 * _g)
    h0[0] = ((_G1 * _K[0] * v0[0] + _a[2] * np.sqrt(2 * _g * h0[2])) / _a[0]) ** 2 / (2 * _g)
    h0[1] = ((_G2 * _K[1] * v0[1] + _a[3] * np.sqrt(2 * _g * h0[3])) / _a[1]) ** 2 / (2 * _g)

    def f(e, u):
        return -_tank_rates(h0 - e, u)

    C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    return mp.Plant(f, n=4, m=2, Gamma=-np.eye(4)[:, :2], u_trim=v0, integral_outputs=C, name="four-tank"), h0


def two_link_arm(m1=1.0, m2=1.0, l1=1.0, l2=1.0, q_ref=(0.3, 0.6)):
    """A two-link arm held at ``q_ref`` against gravity: e = (q_ref - q, -dq), u = torques; M(q)^-1 tau in f."""
    g = 9.81
    qr = np.asarray(q_ref, dtype=float)

    def gravity(q1, q2):
        return (
            (m1 + m2) * g * l1 * np.cos(q1) + m2 * g * l2 * np.cos(q1 + q2),
            m2 * g * l2 * np.cos(q1 + q2),
        )

    def f(e, u):
        q1, q2 = qr[0] - e[:, 0], qr[1] - e[:, 1]
        w1, w2 = -e[:, 2], -e[:, 3]
        c2, s2 = np.cos(q2), np.sin(q2)
        m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2
        m12 = m2 * l2**2 + m2 * l1 * l2 * c2
        m22 = m2 * l2**2
        h = m2 * l1 * l2 * s2
        g1, g2 = gravity(q1, q2)
        r1 = u[:, 0] + h * (2 * w1 * w2 + w2**2) - g1
        r2 = u[:, 1] - h * w1**2 - g2
        det = m11 * m22 - m12 * m12
        a1 = (m22 * r1 - m12 * r2) / det
        a2 = (-m12 * r1 + m11 * r2) / det
        return np.stack([-w1, -w2, -a1, -a2], axis=-1) * np.array([1.0, 1.0, 1.0, 1.0])

    u_trim = np.array(gravity(qr[0], qr[1]), dtype=float)
    C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    return mp.Plant(f, n=4, m=2, Gamma=np.eye(4)[:, 2:], u_trim=u_trim, integral_outputs=C, name="two-link arm")
