"""
A python-control system: a pendulum, and its certified loop back as StateSpace
==============================================================================

A ``control.NonlinearIOSystem`` (a damped pendulum with a torque input and a disturbance
torque, its parameters in ``params``) becomes a mimopi plant at an operating point with
``Plant.from_control``; the certificate's polytope vertices come back as ``control.StateSpace``,
whose largest singular value over frequency stays below the certified gamma.
"""

import control
import matplotlib.pyplot as plt
import numpy as np

import mimopi as mp


def update(t, x, u, params):
    g, l, c = params["g"], params["l"], params["c"]
    return np.array([x[1], -(g / l) * np.sin(x[0]) - c * x[1] + u[0] + u[1]])


pendulum = control.nlsys(
    update,
    None,
    states=["theta", "omega"],
    inputs=["tau", "d"],
    params={"g": 9.81, "l": 1.0, "c": 0.2},
    name="pendulum",
)
theta0 = 0.4
plant = mp.Plant.from_control(
    pendulum, [theta0, 0.0], [9.81 * np.sin(theta0)], disturbances=["d"], integral_outputs=[[1.0, 0.0]]
)
print(plant, plant.state_names)
K = mp.PIGains(KP=[[6.0, 3.0]], KI=[[4.0]])
cert = mp.certify(plant, K, mp.Box([-0.3, -0.3], [0.3, 0.3]), level="lmi")
print("certified:", cert.feasible, " gamma =", round(cert.gamma, 4))

# %%
# Every vertex of the polytope as a StateSpace from d(w)/dt to s = [de/dt; e_theta]: its
# H-infinity norm is at most gamma (a common storage bounds them all at once).
w = np.logspace(-2, 2, 400)
fig, ax = plt.subplots(layout="constrained")
for i, system in enumerate(cert.closed_loop(plant)):
    gain = np.linalg.norm(system(1j * w)[:, 0, :], axis=0)  # one input: sigma_max is the column's norm
    ax.semilogx(w, gain, lw=1, label=f"vertex {i}")
at_setpoint = mp.closed_loop_system(plant, K)
ax.semilogx(w, np.linalg.norm(at_setpoint(1j * w)[:, 0, :], axis=0), "k--", label="at the set-point")
ax.axhline(cert.gamma, color="C3", label=f"certified gamma = {cert.gamma:.3f}")
ax.set_xlabel("frequency [rad/s]")
ax.set_ylabel("gain from d(w)/dt to s")
ax.legend(fontsize=8)
plt.show()
