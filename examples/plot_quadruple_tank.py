"""
A multi-tank process: Johansson's quadruple tank under decentralised PI
=======================================================================

The quadruple-tank process (K. H. Johansson, "The quadruple-tank process: a multivariable
laboratory process with an adjustable zero", IEEE Trans. Control Syst. Technol. 8(3), 2000):
four tanks, two pumps, the two lower levels measured (``y = k_c [h1, h2]``). Parameters and
the minimum-phase operating point P- are the paper's; the decentralised PI controllers
``K1 = 3.0 (1 + 1/(30 s))``, ``K2 = 2.7 (1 + 1/(40 s))`` are its Section V design.

The controller acts on the measured outputs only: ``outputs=`` makes ``K_P`` (2, 2) act on ``y``,
``integral_outputs=`` integrates ``y``.
"""

import matplotlib.pyplot as plt
import numpy as np

import mimopi as mp

A_ = np.array([28.0, 32.0, 28.0, 32.0])  # cross-sections [cm^2]
a = np.array([0.071, 0.057, 0.071, 0.057])  # outlet areas [cm^2]
g, kc = 981.0, 0.5  # [cm/s^2], sensor gain [V/cm]
g1, g2, k1, k2 = 0.70, 0.60, 3.33, 3.35  # valve splits, pump gains [cm^3/(V s)]
v0 = np.array([3.0, 3.0])  # pump voltages at P- [V]
# the levels that hold at v0 (the paper prints them rounded: 12.4, 12.7, 1.8, 1.4 cm)
q_in = np.array([g1 * k1 * v0[0], g2 * k2 * v0[1], (1 - g2) * k2 * v0[1], (1 - g1) * k1 * v0[0]])
q_out = q_in + np.r_[q_in[2:], 0.0, 0.0]  # a lower tank also drains the one above it
h0 = (q_out / a) ** 2 / (2 * g)


def f(e, u):  # e = h0 - h, so de/dt = -dh/dt
    h = h0 - e
    q = a * np.sqrt(2 * g * h)
    dh = np.stack(
        [
            (-q[:, 0] + q[:, 2] + g1 * k1 * u[:, 0]) / A_[0],
            (-q[:, 1] + q[:, 3] + g2 * k2 * u[:, 1]) / A_[1],
            (-q[:, 2] + (1 - g2) * k2 * u[:, 1]) / A_[2],
            (-q[:, 3] + (1 - g1) * k1 * u[:, 0]) / A_[3],
        ],
        axis=-1,
    )
    return -dh


u_trim = v0
Cy = kc * np.eye(4)[:2]
tank = mp.Plant(
    f,
    n=4,
    m=2,
    Gamma=-np.array(
        [[g1 * k1 / A_[0], 0], [0, g2 * k2 / A_[1]], [0, (1 - g2) * k2 / A_[2]], [(1 - g1) * k1 / A_[3], 0]]
    ),
    u_trim=u_trim,
    outputs=Cy,
    integral_outputs=Cy,
    name="quadruple tank",
    state_names=["h1 err", "h2 err", "h3 err", "h4 err"],
    state_units=["cm"] * 4,
    input_names=["pump 1", "pump 2"],
    input_units=["V", "V"],
    limits=mp.Limits(u_min=[0.0, 0.0], u_max=[10.0, 10.0]),
)
K = mp.PIGains(KP=np.diag([3.0, 2.7]), KI=np.diag([3.0 / 30, 2.7 / 40]))  # on y = kc [h1, h2]
print("levels at P-", np.round(h0, 2), "cm;  full-state K_P C_y:", K.check_fits(tank).KP.round(2).tolist())

# %%
# Certificates on a box of +-1 cm around P- (the upper tanks hold only 1.4-1.8 cm).
region = mp.Box([-1.0, -1.0, -0.5, -0.5], [1.0, 1.0, 0.5, 0.5])
for level in ("paper", "lyapunov", "lmi"):
    cert = mp.certify(tank, K, region, level=level)
    print(f"{level:9s} certified={cert.feasible}  gamma={cert.gamma}")

# %%
# Only the lmi level certifies this loop: the paper's bound and the origin's Lyapunov matrix are
# too loose for its slow, lightly coupled modes. gamma bounds the gain from the rate of the pump
# disturbances to ``s = [de/dt; k_c (h1, h2) error]``.
#
# A step of the pump-1 disturbance, with the pumps' 0-10 V limits.
run = mp.simulate(tank, K, np.zeros(4), 600.0, disturbance=mp.disturbances.Step([0.3, 0.0], time=50.0), u_int0="trim")
run.plot()
plt.show()
