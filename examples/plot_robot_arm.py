"""
A robot arm: a two-link planar manipulator held at a pose
=========================================================

The two-link arm with point masses at the link ends (the standard model of Spong, Hutchinson
and Vidyasagar, *Robot Modeling and Control*, Sec. 7.3), held at ``q_ref`` against gravity by
a PI on the joint angles plus velocity feedback. ``n = 4`` errors (angles and rates), ``m = 2``
torques: with fewer inputs than errors only the angles are integrated (``integral_outputs``).
The gains are an LQR design on the velocity form at the pose, computed here with scipy.
"""

import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg

import mimopi as mp

m1, m2, l1, l2, g = 1.0, 1.0, 1.0, 1.0, 9.81
q_ref = np.array([np.pi / 4, -np.pi / 6])


def dynamics(q, qd, tau):
    """``qdd`` from ``M(q) qdd + c(q, qd) + g(q) = tau``, batched (N, 2); works on complex input."""
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    M = np.empty(q.shape[:1] + (2, 2), dtype=np.result_type(q, tau))
    M[:, 0, 0] = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2
    M[:, 0, 1] = M[:, 1, 0] = m2 * l2**2 + m2 * l1 * l2 * c2
    M[:, 1, 1] = m2 * l2**2
    h = m2 * l1 * l2 * s2
    coriolis = np.stack([-h * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2), h * qd[:, 0] ** 2], axis=-1)
    grav = np.stack(
        [
            (m1 + m2) * g * l1 * np.cos(q[:, 0]) + m2 * g * l2 * np.cos(q[:, 0] + q[:, 1]),
            m2 * g * l2 * np.cos(q[:, 0] + q[:, 1]),
        ],
        axis=-1,
    )
    return np.linalg.solve(M, (tau - coriolis - grav)[..., None])[..., 0]


def f(e, u):  # e = [q_ref - q, -qd]: de/dt = [-qd, -qdd]
    q, qd = q_ref - e[:, :2], -e[:, 2:]
    return np.concatenate([-qd, -dynamics(q, qd, u)], axis=1)


tau0 = np.array(
    [(m1 + m2) * g * l1 * np.cos(q_ref[0]) + m2 * g * l2 * np.cos(q_ref.sum()), m2 * g * l2 * np.cos(q_ref.sum())]
)
C = np.eye(4)[:2]
arm = mp.Plant(
    f,
    n=4,
    m=2,
    Gamma=-np.vstack([np.zeros((2, 2)), np.eye(2)]),  # disturbance torques (per unit inertia)
    u_trim=tau0,
    integral_outputs=C,
    name="two-link arm",
    state_names=["q1 err", "q2 err", "qd1 err", "qd2 err"],
    state_units=["rad", "rad", "rad/s", "rad/s"],
    input_names=["tau1", "tau2"],
    input_units=["N m", "N m"],
)
print(arm.jacobian_methods)

# %%
# LQR on the velocity form ``ds/dt = D1 s + D2 du/dt`` at the pose (weights Q = I, R = 0.01 I):
# ``du/dt = -K_lqr s``, so ``K = -K_lqr``.
D1, D2 = (x[0] for x in mp.velocity_form(arm, np.zeros((1, 4))))
X = scipy.linalg.solve_continuous_are(D1, D2, np.eye(6), 0.01 * np.eye(2))
K = mp.PIGains.from_stacked(-(D2.T @ X) / 0.01, 4)
print("K_P =", K.KP.round(2).tolist(), "\nK_I =", K.KI.round(2).tolist())

# %%
# Certificates on a box of +-0.01 rad and +-0.03 rad/s around the pose. Ten Jacobian entries vary
# (the inertia, Coriolis and gravity terms depend on q2 and the rates), so the box polytope of
# independent entries has 2^10 = 1024 vertices; on +-0.05 rad one of them is no longer Hurwitz
# and no common quadratic storage exists over it, although every A_K(e) of that box may be.
region = mp.Box([-0.01, -0.01, -0.03, -0.03], [0.01, 0.01, 0.03, 0.03])
for level in ("paper", "lyapunov", "lmi"):
    cert = mp.certify(arm, K, region, level=level)
    print(f"{level:9s} certified={cert.feasible}  gamma={cert.gamma}")

# %%
# A run from 0.008 rad off the pose in both joints.
run = mp.simulate(arm, K, [0.008, -0.008, 0.0, 0.0], 3.0, limits=None, u_int0="trim")
run.plot()
plt.show()
