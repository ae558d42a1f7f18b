"""
A plant written from scratch: two tanks, from certificate to tuning to falsification
====================================================================================

Two tanks in cascade with a pump each, written as ``f(e, u)`` with ``e = h_ref - h`` (the
set-point minus the level), with actuator limits, names and units, reference gains and a
default region travelling with the plant. The same plant as the README's second example.
"""

import matplotlib.pyplot as plt
import numpy as np

import mimopi as mp

a, h_ref = 0.5, np.array([0.5, 1.0])


def f(e, u):  # de/dt = -dh/dt; dh1/dt = q1 - a sqrt(h1), dh2/dt = a sqrt(h1) - a sqrt(h2) + q2
    q_out1, q_out2 = a * np.sqrt(h_ref[0] - e[:, 0]), a * np.sqrt(h_ref[1] - e[:, 1])
    return -np.stack([u[:, 0] - q_out1, q_out1 - q_out2 + u[:, 1]], axis=-1)


tanks = mp.Plant(
    f,
    n=2,
    m=2,
    Gamma=-np.eye(2),
    u_trim=[a * np.sqrt(0.5), a * (1.0 - np.sqrt(0.5))],
    name="two tanks",
    state_names=["h1 err", "h2 err"],
    state_units=["m", "m"],
    input_names=["pump 1", "pump 2"],
    input_units=["m/s", "m/s"],
    limits=mp.Limits(u_min=[0, 0], u_max=[1, 1], du_min=[-0.5, -0.5], du_max=[0.5, 0.5]),
    reference_gains=mp.PIGains(KP=np.diag([2.0, 2.0]), KI=np.diag([1.0, 1.0])),
    default_region=mp.Box([-0.2, -0.3], [0.2, 0.3]),
)
cert = mp.certify(tanks, level="lmi")
print(cert.summary())

# %%
# The LMI synthesis designs gains with the smallest synthesis bound that respect the rate limits
# on an invariant ellipsoid inside the region; they are then certified at every level.
result = mp.tune(tanks, method="lmi")
print(result.K)
print({level: (c.gamma and round(c.gamma, 3)) for level, c in result.certificates.items()})

# %%
# Trying to break the reference gains' certificate by simulation (a small budget): every ratio
# stays below 1, the bound holds on the runs tried.
falsified = mp.falsify(tanks, tanks.reference_gains, cert, budget=12, seed=0)
print("worst ratio", round(falsified.worst_ratio, 3), "violated:", falsified.violated)
falsified.plot()
plt.show()
