"""
The paper's UAV: a certificate at each level, and the L_K(e) field
==================================================================

The benchmark of the paper: guidance of a UAV's course and flight-path angle by bank angle and
load factor, under the published gains K* (eq. K2), on the region Omega1.
"""

import matplotlib.pyplot as plt

import mimopi as mp
from mimopi.examples import K_STAR, REGIONS, uav, uav_guidance

plant = uav_guidance()
for level in ("paper", "lyapunov", "lmi"):
    cert = mp.certify(plant, K_STAR, REGIONS["Omega1"], level=level)
    print(f"{level:9s} certified={cert.feasible}  gamma={cert.gamma:.4g}")

# %%
# The pointwise index L_K(e) on the paper's grid, with its zero line: the dissipativity width
# W_K is the extent of {L_K < 0} along e_gamma.
field = mp.pointwise_index(plant, K_STAR, uav.HEATMAP_AXES)
print("W_K along e_gamma:", round(float(mp.dissipativity_width(field, axis=1)), 3))
field.plot()
plt.show()
