"""Jupyter's rich display: ``_repr_html_`` of the result objects shows their key values, escaped."""

import numpy as np

import mimopi as mp
from mimopi.examples import K_STAR, REGIONS, linear_plant, uav_guidance


def test_result_objects_render_as_html():
    uav = uav_guidance()
    cert = mp.certify(uav, K_STAR, REGIONS["Omega1"])
    html = cert._repr_html_()
    assert html.startswith("<div>") and "Certificate: plant uav" in html and "10.5556" in html
    assert "<details>" in html and "&lt;" in html  # the summary's "< 0" is escaped
    field = mp.pointwise_index(uav, K_STAR, [np.linspace(-1, 1, 5), np.linspace(-0.5, 0.5, 7)])
    assert "5 x 7" in field._repr_html_()
    traj = mp.simulate(uav, t_end=1.0)
    assert "Trajectory" in traj._repr_html_() and "uav" in traj._repr_html_()
    tuned = mp.tune(uav, REGIONS["Omega1"], method="lmi", progress=False)
    assert "TuneResult" in tuned._repr_html_() and "K_P" in tuned._repr_html_()
    plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], -np.eye(2))
    K = mp.PIGains(KP=np.eye(2), KI=np.eye(2))
    lin = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    res = mp.falsify(plant, K, lin, budget=3, t_end=3.0, n_out=60, verify=1, families=["initial-state"])
    assert "FalsificationResult" in res._repr_html_() and "worst ratio" in res._repr_html_()
