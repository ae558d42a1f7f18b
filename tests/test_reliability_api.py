"""Reliability of the library: every public entry point rejects bad input with one line naming the argument.

Table-driven over ``mimopi.__all__``: each row calls one public name with one
plausible mistake and states the exception type and the argument the message
must start with. A coverage test keeps the table in step with ``__all__``.
"""

import json
import warnings

import numpy as np
import pytest

import mimopi as mp
from mimopi import disturbances as D
from mimopi.examples import K_STAR, REGIONS, linear_plant, uav_guidance

UAV = uav_guidance()
BOX = mp.Box([-0.1, -0.1], [0.1, 0.1], samples=5)
_cache = {}


def cert():
    if "cert" not in _cache:
        _cache["cert"] = mp.certify(UAV, K_STAR, BOX)
    return _cache["cert"]


def traj():
    if "traj" not in _cache:
        _cache["traj"] = mp.simulate(UAV, K_STAR, t_end=0.5)
    return _cache["traj"]


def field():
    if "field" not in _cache:
        _cache["field"] = mp.pointwise_index(UAV, K_STAR, [np.linspace(-0.1, 0.1, 5), np.linspace(-0.1, 0.1, 5)])
    return _cache["field"]


def _sweep():
    if "sweep" not in _cache:
        _cache["sweep"] = mp.pareto_sweep(
            UAV, BOX, eps=[0.0, 0.5], level="paper", width_axes=[np.linspace(-0.1, 0.1, 5), np.linspace(-0.1, 0.1, 5)]
        )
    return _cache["sweep"]


def f_branch(e, u):
    """-e + u, with a branch on values (a comparison that has two outcomes on a sub-box: no interval run)."""
    return -e + u + np.where(e.real > 0.05, 0.0, 0.0) * e


def f_lin(e, u):
    return -e + u


def jac(M):
    return lambda e, u: np.broadcast_to(np.asarray(M, dtype=float), (e.shape[0],) + np.shape(M)).copy()


def _raises_zero(e, u):
    raise ZeroDivisionError("boom")


# (public name, call, exception type, the argument the message starts with)
CASES = [
    ("verify_certificate", lambda: mp.verify_certificate({"gamma": 1.0}, UAV), TypeError, "certificate:"),
    ("Plant", lambda: mp.Plant(1, 2, 2, np.eye(2)), TypeError, "f:"),
    ("Plant", lambda: mp.Plant(f_lin, 0, 1, np.eye(1)), ValueError, "n:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2.0, np.eye(2)), ValueError, "m:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, [[np.nan, 0], [0, 1]]), ValueError, "Gamma:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(3)), ValueError, "Gamma:"),
    ("Plant", lambda: mp.Plant(lambda e, u: e[:, :1], 2, 2, np.eye(2)), ValueError, "plant 'plant': f returned shape"),
    ("Plant", lambda: mp.Plant(_raises_zero, 2, 2, np.eye(2)), ValueError, "plant 'plant': f raised ZeroDivisionError"),
    ("Plant", lambda: mp.Plant(lambda e, u: e * np.nan, 2, 2, np.eye(2)), ValueError, "plant 'plant': f returned NaN"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), jac_e=jac(np.zeros((2, 2)))), ValueError, "jac_e:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), jac_u=3), TypeError, "jac_u:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), state_names=["a"]), ValueError, "state_names:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), limits=(1, 2)), TypeError, "limits:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), limits=mp.Limits([-1], [1])), ValueError, "limits:"),
    (
        "Plant",
        lambda: mp.Plant(f_lin, 2, 2, np.eye(2), default_region=mp.Box([-1], [1])),
        ValueError,
        "default_region:",
    ),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), default_region=[1, 2]), TypeError, "default_region:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), reference_gains=np.eye(2)), TypeError, "reference_gains:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), u_trim=[1, 1]), ValueError, "u_trim:"),
    ("Plant", lambda: mp.Plant(f_lin, 2, 2, np.eye(2), u_ref=[1, np.inf]), ValueError, "u_ref:"),
    ("Plant", lambda: UAV.f([[0, 0, 0]]), ValueError, "e:"),
    ("Plant", lambda: UAV.jacobians([[0, 0]], [[np.nan, 1]]), ValueError, "u:"),
    ("PIGains", lambda: mp.PIGains([[np.nan]], [[1]]), ValueError, "KP:"),
    ("PIGains", lambda: mp.PIGains("a", [[1]]), TypeError, "KP:"),
    ("PIGains", lambda: mp.PIGains(np.zeros((2, 2, 2)), np.zeros((2, 2))), ValueError, "KP:"),
    ("PIGains", lambda: mp.PIGains([[1.0]], [[1.0], [2.0]]), ValueError, "KI:"),
    ("PIGains", lambda: mp.PIGains.from_dict({"KP": [[1]]}), ValueError, "gains:"),
    ("PIGains", lambda: K_STAR.perturbed(np.inf), ValueError, "eps:"),
    ("Limits", lambda: mp.Limits([np.nan], [1]), ValueError, "limits.u_min:"),
    ("Weights", lambda: mp.Weights(s=[1.0, 0.0]), ValueError, "weights:"),
    ("Weights", lambda: mp.Weights(w=[[1.0, 2.0], [0.0, 1.0]]), ValueError, "weights:"),
    ("Weights", lambda: mp.Weights(w=np.zeros((2, 2, 2))), ValueError, "weights:"),
    (
        "certify",
        lambda: mp.certify(UAV, K_STAR, REGIONS["Omega4"], weights=mp.Weights(s=[1.0] * 3)),
        ValueError,
        "weights:",
    ),
    ("certify", lambda: mp.certify(UAV, K_STAR, REGIONS["Omega4"], weights=np.eye(2)), TypeError, "weights:"),
    (
        "certify",
        lambda: mp.certify(
            UAV,
            K_STAR,
            REGIONS["Omega4"].with_u_box(([-0.2618, 0.8], [0.2618, 1.2])).with_w_box(([-0.02] * 2, [0.02] * 2)),
            level="lmi",
            scope="plant",
            bounds="sampled",
        ),
        ValueError,
        "bounds:",
    ),
    ("Limits", lambda: mp.Limits([1], [0]), ValueError, "limits:"),
    ("Limits", lambda: mp.Limits("a", "b"), TypeError, "limits.u_min:"),
    ("Limits", lambda: mp.Limits(np.zeros((2, 2)), np.ones((2, 2))), ValueError, "limits.u_min:"),
    ("Limits", lambda: mp.Limits([-1, -1], [1]), ValueError, "limits:"),
    ("Limits", lambda: mp.Limits.from_dict([1]), TypeError, "limits:"),
    ("Box", lambda: mp.Box([1], [0]), ValueError, "region:"),
    ("Box", lambda: mp.Box([0.1], [1]), ValueError, "region:"),
    ("Box", lambda: mp.Box([np.nan], [1]), ValueError, "region lo:"),
    ("Box", lambda: mp.Box([-1], [np.inf]), ValueError, "region hi:"),
    ("Box", lambda: mp.Box([-1, -1], [1]), ValueError, "region:"),
    ("Box", lambda: mp.Box([-1], [1], samples=1), ValueError, "samples:"),
    ("Box", lambda: mp.Box([-1], [1], samples="ab"), TypeError, "samples:"),
    ("Box", lambda: mp.Box([-1, -1, -1], [1, 1, 1], samples=10**6), ValueError, "samples:"),
    ("Box", lambda: mp.Box([-1], [1], u_box=([np.nan], [1])), ValueError, "u_box lo:"),
    ("Box", lambda: mp.Box([-1], [1], u_box=5), TypeError, "u_box:"),
    ("Box", lambda: mp.Box([-1], [1], w_box=([0.1], [-0.1])), ValueError, "w_box:"),
    ("Box", lambda: mp.Box([-1], [1], w_box=([np.nan], [0.1])), ValueError, "w_box lo:"),
    (
        "close_inputs",
        lambda: mp.close_inputs(UAV, K_STAR, mp.examples.REGIONS["Omega4"], np.eye(3), None),
        ValueError,
        "P:",
    ),
    ("InputClosure", lambda: mp.InputClosure(True, 0.1, 0.2, None, None, None, 0, 0, ""), ValueError, "closure:"),
    ("Box", lambda: mp.Box([-1], [1], u_box=([1], [0])), ValueError, "u_box:"),
    ("Box", lambda: mp.Box([-1], [1], name=5), TypeError, "name:"),
    ("Box", lambda: mp.Box.from_dict({"lo": [1]}), ValueError, "region:"),
    ("closed_loop_matrix", lambda: mp.closed_loop_matrix("x", K_STAR, [0, 0]), TypeError, "plant:"),
    ("closed_loop_matrix", lambda: mp.closed_loop_matrix(UAV, K_STAR, [0, 0, 0]), ValueError, "e:"),
    ("closed_loop_matrix", lambda: mp.closed_loop_matrix(UAV, K_STAR, [np.nan, 0]), ValueError, "e:"),
    ("closed_loop_matrix", lambda: mp.closed_loop_matrix(UAV, np.eye(3), [0, 0]), ValueError, "K:"),
    ("velocity_form", lambda: mp.velocity_form(None, [0, 0]), TypeError, "plant:"),
    ("velocity_form", lambda: mp.velocity_form(UAV, [0, 0], u=[1]), ValueError, "u:"),
    ("disturbance_matrix", lambda: mp.disturbance_matrix(None), TypeError, "plant:"),
    ("closed_loop_system", lambda: mp.closed_loop_system("x", K_STAR), TypeError, "plant:"),
    ("closed_loop_system", lambda: mp.closed_loop_system(UAV, K_STAR, [[0, 0]]), ValueError, "e:"),
    ("closed_loop_system", lambda: mp.closed_loop_system(UAV, np.eye(3)), ValueError, "K:"),
    ("spectral_abscissa", lambda: mp.spectral_abscissa(np.zeros((2, 3))), ValueError, "A:"),
    ("spectral_abscissa", lambda: mp.spectral_abscissa(np.full((2, 2), np.nan)), ValueError, "A:"),
    ("spectral_abscissa", lambda: mp.spectral_abscissa("abc"), TypeError, "A:"),
    ("spectral_abscissa", lambda: mp.spectral_abscissa([1.0, 2.0]), ValueError, "A:"),
    ("transient_constant", lambda: mp.transient_constant(np.eye(2), "foo"), ValueError, "m_method:"),
    ("transient_constant", lambda: mp.transient_constant(np.full((2, 2), np.inf)), ValueError, "A:"),
    ("transient_constant", lambda: mp.transient_constant(np.zeros((2, 3))), ValueError, "A:"),
    ("pointwise_index", lambda: mp.pointwise_index("uav", K_STAR, [[0], [0]]), TypeError, "plant:"),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, [[0], [0]], convention="x"), ValueError, "convention:"),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, [[np.nan], [0]]), ValueError, "axes[0]:"),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, [[0]]), ValueError, "axes:"),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, 5), TypeError, "axes:"),
    (
        "pointwise_index",
        lambda: mp.pointwise_index(UAV, K_STAR, [np.zeros(10**4), np.zeros(10**4)]),
        ValueError,
        "axes:",
    ),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, [[0], [0]], u=[1, 2, 3]), ValueError, "u:"),
    ("pointwise_index", lambda: mp.pointwise_index(UAV, K_STAR, [[0], [0]], m_method="zz"), ValueError, "m_method:"),
    ("Field", lambda: field().plot(dims=(0, 5)), ValueError, "dims:"),
    ("Field", lambda: field().plot(dims=("a", 1)), TypeError, "dims:"),
    ("dissipativity_width", lambda: mp.dissipativity_width(None, 1), TypeError, "field:"),
    ("dissipativity_width", lambda: mp.dissipativity_width(field(), 7), ValueError, "axis:"),
    ("dissipativity_width", lambda: mp.dissipativity_width(field(), 1, rule="x"), ValueError, "rule:"),
    (
        "dissipativity_width",
        lambda: mp.dissipativity_width(field(), 1, rule="paper-code", tol=np.nan),
        ValueError,
        "tol:",
    ),
    ("dissipativity_width", lambda: mp.dissipativity_width(field(), 1, rule="paper-code", tol="a"), TypeError, "tol:"),
    ("dissipativity_width", lambda: mp.dissipativity_width(field(), 1, offset=np.inf), ValueError, "offset:"),
    ("robust_rate", lambda: mp.robust_rate(None, K_STAR), TypeError, "plant:"),
    ("robust_rate", lambda: mp.robust_rate(UAV, K_STAR, u=[1, 2, 3]), ValueError, "u:"),
    ("attractor_index", lambda: mp.attractor_index(UAV, K_STAR, u=[np.nan, 1]), ValueError, "u:"),
    ("attractor_index", lambda: mp.attractor_index(UAV, "K"), TypeError, "K:"),
    ("certify", lambda: mp.certify(None, K_STAR, BOX), TypeError, "plant:"),
    ("certify", lambda: mp.certify(UAV, np.zeros((3, 3)), BOX), ValueError, "K:"),
    ("certify", lambda: mp.certify(UAV, np.full((2, 4), np.nan), BOX), ValueError, "K:"),
    ("certify", lambda: mp.certify(UAV, "K", BOX), TypeError, "K:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, mp.Box([-1], [1])), ValueError, "region:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, [[-1, 1], [-1, 1]]), TypeError, "region:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX.with_u_box(([0], [1]))), ValueError, "region:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, level="zz"), ValueError, "level:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, convention="zz"), ValueError, "convention:"),
    (
        "certify",
        lambda: mp.certify(UAV, K_STAR, BOX, level="lyapunov", convention="paper-code"),
        ValueError,
        "convention:",
    ),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, foo=1), TypeError, "options:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, m_method="zz"), ValueError, "m_method:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, convention="paper-code", bounds="auto"), ValueError, "bounds:"),
    (
        "certify",
        lambda: mp.certify(UAV, K_STAR, BOX.with_u_box(([0, 1], [0, 1])), convention="paper-code"),
        ValueError,
        "region:",
    ),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, bounds="zz"), ValueError, "bounds:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, max_vertices=0), ValueError, "max_vertices:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, max_vertices=2.5), TypeError, "max_vertices:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, partition=0), ValueError, "partition:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, partition="a"), TypeError, "partition:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, partition=(1, 2, 3)), ValueError, "partition:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, u_samples=1), ValueError, "u_samples:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, safety=0.5), ValueError, "safety:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, safety=np.nan), ValueError, "safety:"),
    ("certify", lambda: mp.certify(UAV, K_STAR, BOX, interval_budget=0), ValueError, "interval_budget:"),
    (
        "certify",
        lambda: mp.certify(UAV, K_STAR, BOX, level="lyapunov", include_rates="no"),
        TypeError,
        "include_rates:",
    ),
    (
        "certify",
        lambda: mp.certify(UAV, K_STAR, BOX, bounds="interval", partition=(1, 1, 1, 1)),
        ValueError,
        "partition:",
    ),
    ("Certificate", lambda: mp.Certificate.from_dict({"a": 1}), ValueError, "certificate:"),
    ("Certificate", lambda: mp.Certificate.from_dict([1]), TypeError, "certificate:"),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "gamma": "x"}),
        ValueError,
        "certificate: gamma:",
    ),
    ("Certificate", lambda: mp.Certificate.from_dict({**cert().to_dict(), "P": "x"}), ValueError, "certificate: P:"),
    ("Certificate", lambda: mp.Certificate.from_dict({**cert().to_dict(), "P": [1, 2]}), ValueError, "certificate: P:"),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "feasible": "yes"}),
        ValueError,
        "certificate: feasible:",
    ),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "K": {"KP": "a"}}),
        ValueError,
        "certificate: K:",
    ),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "region": {"lo": [1]}}),
        ValueError,
        "certificate: region:",
    ),
    ("Certificate", lambda: mp.Certificate.from_dict({**cert().to_dict(), "gamma": -1.0}), ValueError, "certificate:"),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "validity": {"x": 1}}),
        ValueError,
        "certificate: validity:",
    ),
    (
        "Certificate",
        lambda: mp.Certificate.from_dict({**cert().to_dict(), "n_points": "many"}),
        ValueError,
        "certificate: n_points:",
    ),
    ("Certificate", lambda: mp.Certificate.from_json("/nonexistent.json"), ValueError, "certificate:"),
    ("Certificate", lambda: mp.Certificate.from_json("/"), ValueError, "certificate:"),
    ("CertificateLevel", lambda: mp.certify(UAV, K_STAR, BOX, level=mp.CertificateLevel()), NotImplementedError, ""),
    ("PaperLevel", lambda: mp.PaperLevel(convention="x"), ValueError, "convention:"),
    ("PaperLevel", lambda: mp.PaperLevel(m_method="x").certify(UAV, K_STAR, BOX), ValueError, "m_method:"),
    ("LyapunovLevel", lambda: mp.LyapunovLevel(bounds="x"), ValueError, "bounds:"),
    ("LyapunovLevel", lambda: mp.LyapunovLevel(safety="x"), TypeError, "safety:"),
    ("LMIPDLevel", lambda: mp.LMIPDLevel(rate_fraction=-1), ValueError, "rate_fraction:"),
    ("LMIPDLevel", lambda: mp.LMIPDLevel(rate_bound="x"), ValueError, "rate_bound:"),
    ("RefinedPartition", lambda: mp.RefinedPartition("lmi"), TypeError, "level:"),
    ("RefinedPartition", lambda: mp.RefinedPartition(min_gain=2.0), ValueError, "min_gain:"),
    ("RefinedPartition", lambda: mp.RefinedPartition(progress="yes"), TypeError, "progress:"),
    ("MaxDisturbanceBudget", lambda: mp.MaxDisturbanceBudget(gamma_max=-1), ValueError, "gamma_max:"),
    ("MaxDisturbanceBudget", lambda: mp.MaxDisturbanceBudget(gamma_max="a"), TypeError, "gamma_max:"),
    ("MinPlantGamma", lambda: mp.MinPlantGamma(budget=0), ValueError, "budget:"),
    ("plant_scope_front", lambda: mp.plant_scope_front(UAV, BOX, {}), ValueError, "gains:"),
    ("LMILevel", lambda: mp.LMILevel(max_vertices=-1), ValueError, "max_vertices:"),
    ("LMILevel", lambda: mp.LMILevel(solver="NOPE"), ValueError, "solver:"),
    ("LMILevel", lambda: mp.LMILevel(solver=3), TypeError, "solver:"),
    ("LMILevel", lambda: mp.LMILevel(solver_params=3), TypeError, "solver_params:"),
    (
        "LMILevel",
        lambda: mp.LMILevel(solver_params={"bogus_param": 1}).certify(UAV, K_STAR, BOX),
        ValueError,
        "solver_params:",
    ),
    ("simulate", lambda: mp.simulate(None), TypeError, "plant:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=0), ValueError, "t_end:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=np.nan), ValueError, "t_end:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end="1"), TypeError, "t_end:"),
    ("simulate", lambda: mp.simulate(linear_plant([[-1.0]], [[1.0]]), [[-1.0, -1.0]], e0=[1.0]), ValueError, "t_end:"),
    ("simulate", lambda: mp.simulate(linear_plant([[-1.0]], [[1.0]]), [[-1.0, -1.0]], t_end=1), ValueError, "e0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, e0=[1, 2, 3], t_end=1), ValueError, "e0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, e0=[np.nan, 2], t_end=1), ValueError, "e0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, method="Euler"), ValueError, "method:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, preset="x"), ValueError, "preset:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, limits="foo"), ValueError, "limits:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, limits=mp.Limits([-1], [1])), ValueError, "limits:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, limits=3), TypeError, "limits:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, disturbance="foo"), ValueError, "disturbance:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, disturbance=5), TypeError, "disturbance:"),
    (
        "simulate",
        lambda: mp.simulate(UAV, K_STAR, t_end=1, disturbance=D.Sinusoid([1, 1, 1], 1)),
        ValueError,
        "amplitude:",
    ),
    (
        "simulate",
        lambda: mp.simulate(UAV, K_STAR, t_end=1, disturbance=lambda t: [1, 2, 3]),
        ValueError,
        "disturbance:",
    ),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, dt=0), ValueError, "dt:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, rtol=-1), ValueError, "rtol:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, atol=np.inf), ValueError, "atol:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, t_eval=[0.5, 0.2]), ValueError, "t_eval:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, t_eval=[0.5, 2]), ValueError, "t_eval:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, u_int0="x"), ValueError, "u_int0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, u_int0=[1]), ValueError, "u_int0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, u0=[0, 1], limits="magnitude"), ValueError, "u0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, u0=[5, 5]), ValueError, "u0:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, anti_windup="clamp"), ValueError, "anti_windup:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, tracking_time=0), ValueError, "tracking_time:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, max_events=0), ValueError, "max_events:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, max_events="a"), TypeError, "max_events:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, e_bound=0), ValueError, "e_bound:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, method="RK4", step=-1), ValueError, "step:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, max_step=0), ValueError, "max_step:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, label=5), TypeError, "label:"),
    ("simulate", lambda: mp.simulate(UAV, K_STAR, t_end=1, progress="yes"), TypeError, "progress:"),
    ("simulate", lambda: mp.simulate(UAV, np.eye(3), t_end=1), ValueError, "K:"),
    ("Trajectory", lambda: mp.Trajectory.from_dict({"metadata": {}}), ValueError, "trajectory:"),
    ("Trajectory", lambda: mp.Trajectory.from_dict([]), TypeError, "trajectory:"),
    ("Trajectory", lambda: mp.Trajectory.from_json("/nonexistent.json"), ValueError, "trajectory:"),
    ("Trajectory", lambda: traj().plot("bode"), ValueError, "kind:"),
    ("metrics", lambda: mp.metrics(None), TypeError, "trajectory:"),
    ("metrics", lambda: mp.metrics(traj(), last_fraction=2), ValueError, "last_fraction:"),
    ("metrics", lambda: mp.metrics(traj(), settle_band=-1), ValueError, "settle_band:"),
    ("Metrics", lambda: mp.metrics(traj(), settle_fraction=np.nan), ValueError, "settle_fraction:"),
    ("check_dissipation", lambda: mp.check_dissipation(None, cert()), TypeError, "trajectory:"),
    ("check_dissipation", lambda: mp.check_dissipation(traj(), None), TypeError, "certificate:"),
    ("check_dissipation", lambda: mp.check_dissipation(traj(), cert(), rtol=np.nan), ValueError, "rtol:"),
    (
        "check_dissipation",
        lambda: mp.check_dissipation(mp.simulate(UAV, K_STAR.perturbed(0.1), t_end=0.2), cert()),
        ValueError,
        "certificate:",
    ),
    ("DissipationCheck", lambda: mp.check_dissipation(traj(), "cert"), TypeError, "certificate:"),
    ("disturbances", lambda: D.Sinusoid(np.nan, 1), ValueError, "amplitude:"),
    ("disturbances", lambda: D.Sinusoid("a", 1), TypeError, "amplitude:"),
    ("disturbances", lambda: D.Sinusoid([1, 2], [1, 2, 3]), ValueError, "disturbance:"),
    ("disturbances", lambda: D.Step(1, time=-1), ValueError, "time:"),
    ("disturbances", lambda: D.Step(1, rise_time=np.nan), ValueError, "rise_time:"),
    ("disturbances", lambda: D.Pulse(1, width=0), ValueError, "width:"),
    ("disturbances", lambda: D.BandLimitedNoise(1, 0), ValueError, "bandwidth:"),
    ("disturbances", lambda: D.BandLimitedNoise(1, 1, seed=1.5), TypeError, "seed:"),
    ("disturbances", lambda: D.BandLimitedNoise(1, 1, seed=-1), ValueError, "seed:"),
    ("disturbances", lambda: D.BandLimitedNoise(-1, 1), ValueError, "std:"),
    ("disturbances", lambda: D.BandLimitedNoise(1, 1, n_components=0), ValueError, "n_components:"),
    ("disturbances", lambda: D.BandLimitedNoise(1, 1, channels=0), ValueError, "channels:"),
    ("disturbances", lambda: D.FromCallable(3), TypeError, "disturbance:"),
    ("disturbances", lambda: D.FromCallable(lambda t: 0, breakpoints="ab"), TypeError, "breakpoints:"),
    ("disturbances", lambda: D.FromCallable(lambda t: 0, breakpoints=[np.nan]), ValueError, "breakpoints:"),
    ("disturbances", lambda: D.FromCallable(lambda t: 1 / 0).bind(1), ValueError, "disturbance:"),
    ("disturbances", lambda: D.Sum(1), TypeError, "disturbance:"),
    ("disturbances", lambda: D.Zero(-1), ValueError, "l:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(None, BOX), TypeError, "plant:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(UAV, None), TypeError, "region:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(UAV, BOX, method="x"), ValueError, "method:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(UAV, BOX, max_samples=0), ValueError, "max_samples:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(UAV, BOX, max_samples="a"), TypeError, "max_samples:"),
    ("jacobian_bounds", lambda: mp.jacobian_bounds(UAV, BOX, max_samples=10), ValueError, "region:"),
    (
        "jacobian_bounds",
        lambda: mp.jacobian_bounds(
            linear_plant([[-1.0]], [[1.0]]), mp.Box([-1], [1]), method="interval", partition=[1, 1, 1]
        ),
        ValueError,
        "partition:",
    ),
    (
        "JacobianBounds",
        lambda: mp.jacobian_bounds(UAV, BOX).polytope(K_STAR.K, max_vertices=0),
        ValueError,
        "max_vertices:",
    ),
    ("BoundMethod", lambda: mp.jacobian_bounds(UAV, BOX, method=mp.BoundMethod()), NotImplementedError, ""),
    ("AutoBounds", lambda: mp.certify(UAV, K_STAR, BOX, bounds=mp.AutoBounds), TypeError, "bounds:"),
    (
        "IntervalBounds",
        lambda: mp.jacobian_bounds(mp.Plant(f_branch, 2, 2, np.eye(2)), BOX, method=mp.IntervalBounds()),
        ValueError,
        "method:",
    ),
    (
        "SampledBounds",
        lambda: mp.jacobian_bounds(UAV, BOX, method=mp.SampledBounds(), safety=0.5),
        ValueError,
        "safety:",
    ),
    (
        "GridBounds",
        lambda: mp.certify(UAV, K_STAR, BOX, level="lmi", bounds=mp.GridBounds(), max_vertices=2),
        ValueError,
        "bounds:",
    ),
    ("PolytopeMethod", lambda: mp.certify(UAV, K_STAR, BOX, polytope=mp.PolytopeMethod()), NotImplementedError, ""),
    ("BoxPolytope", lambda: mp.BoxPolytope(max_vertices=0), ValueError, "max_vertices:"),
    (
        "BoxPolytope",
        lambda: mp.certify(UAV, K_STAR, BOX, polytope=mp.BoxPolytope(), max_vertices=8),
        ValueError,
        "max_vertices:",
    ),
    ("Polytope", lambda: mp.certify(UAV, K_STAR, BOX, polytope=mp.Polytope), TypeError, "polytope:"),
    (
        "ParameterisedPolytope",
        lambda: mp.certify(UAV, K_STAR, BOX, polytope=mp.ParameterisedPolytope),
        TypeError,
        "polytope:",
    ),
    (
        "VertexSelection",
        lambda: mp.certify(UAV, K_STAR, BOX, level="lmi", vertices=mp.VertexSelection()),
        NotImplementedError,
        "",
    ),
    ("AllVertices", lambda: mp.certify(UAV, K_STAR, BOX, level="lmi", vertices=mp.AllVertices), TypeError, "vertices:"),
    ("ActiveSet", lambda: mp.ActiveSet(per_round=0), ValueError, "per_round:"),
    ("AutoVertices", lambda: mp.AutoVertices(above=0), ValueError, "above:"),
    ("AutoVertices", lambda: mp.AutoVertices(active=mp.AllVertices()), TypeError, "active:"),
    ("AutoPolytope", lambda: mp.AutoPolytope(max_parameters=0), ValueError, "max_parameters:"),
    ("AutoPolytope", lambda: mp.AutoPolytope(budget=-1), ValueError, "budget:"),
    ("ParameterPolytope", lambda: mp.ParameterPolytope("bogus"), ValueError, "parameters:"),
    ("ParameterPolytope", lambda: mp.ParameterPolytope(max_vertices=0), ValueError, "max_vertices:"),
    (
        "ParameterPolytope",
        lambda: mp.certify(UAV, K_STAR, BOX, level="lmi", polytope=mp.ParameterPolytope("declared")),
        ValueError,
        "parameters:",
    ),
    ("JacobianParameters", lambda: mp.JacobianParameters(3.0, E_e=[[[1.0]]]), TypeError, "theta:"),
    ("JacobianParameters", lambda: mp.JacobianParameters(np.cos, E_e=[1.0]), ValueError, "E_e:"),
    ("JacobianParameters", lambda: mp.JacobianParameters(np.cos, E_e=[[[1.0]]], names=[]), ValueError, "names:"),
    ("BatchKernel", lambda: mp.BatchKernel()(K_STAR.K[None]), NotImplementedError, ""),
    ("BatchColumns", lambda: mp.BatchColumns(*([[False]] + [[1.0]] * 9)), ValueError, "gamma:"),
    ("BatchColumns", lambda: mp.BatchColumns(*([[False]] + [[np.inf, 1.0]] + [[1.0]] * 8)), ValueError, "gamma:"),
    ("validity_region", lambda: mp.validity_region(None, K_STAR, BOX, np.eye(4), 1.0), TypeError, "plant:"),
    ("validity_region", lambda: mp.validity_region(UAV, K_STAR, BOX, -np.eye(4), 1.0), ValueError, "P:"),
    ("validity_region", lambda: mp.validity_region(UAV, K_STAR, BOX, np.eye(3), 1.0), ValueError, "P:"),
    ("validity_region", lambda: mp.validity_region(UAV, K_STAR, BOX, np.full((4, 4), np.nan), 1.0), ValueError, "P:"),
    ("validity_region", lambda: mp.validity_region(UAV, K_STAR, BOX, np.eye(4), -1.0), ValueError, "gamma:"),
    (
        "validity_region",
        lambda: mp.validity_region(UAV, K_STAR, mp.Box([-1], [1]), np.eye(4), 1.0),
        ValueError,
        "region:",
    ),
    ("validity_region", lambda: mp.validity_region(UAV, K_STAR, None, np.eye(4), 1.0), TypeError, "region:"),
    ("ValidityRegion", lambda: cert().validity.contains(np.zeros(3)), ValueError, "s0:"),
    ("certify_many", lambda: mp.certify_many(None, [K_STAR], BOX), TypeError, "plant:"),
    ("certify_many", lambda: mp.certify_many(UAV, np.zeros((0, 2, 4)), BOX), ValueError, "gains:"),
    ("certify_many", lambda: mp.certify_many(UAV, np.full((2, 2, 4), np.nan), BOX), ValueError, "gains:"),
    ("certify_many", lambda: mp.certify_many(UAV, np.zeros((2, 3, 4)), BOX), ValueError, "gains:"),
    ("certify_many", lambda: mp.certify_many(UAV, "K", BOX), TypeError, "gains:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, chunk_size=0), ValueError, "chunk_size:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, executor="threads"), ValueError, "executor:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, executor=5), TypeError, "executor:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, max_workers=0), ValueError, "max_workers:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, memory_budget=0), ValueError, "memory_budget:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, level="x"), ValueError, "level:"),
    ("certify_many", lambda: mp.certify_many(UAV, [K_STAR], BOX, safety=0), ValueError, "safety:"),
    ("CertificateBatch", lambda: mp.certify_many(UAV, [K_STAR], BOX).best("x"), ValueError, "objective:"),
    ("CertificateBatch", lambda: mp.certify_many(UAV, [K_STAR], BOX).gains(5), ValueError, "i:"),
    ("BatchCertifier", lambda: mp.BatchCertifier(UAV, BOX, level="x"), ValueError, "level:"),
    ("BatchCertifier", lambda: mp.BatchCertifier(UAV, BOX).certify(np.eye(2)), ValueError, "gains:"),
    ("tune", lambda: mp.tune(None), TypeError, "plant:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="x"), ValueError, "method:"),
    ("tune", lambda: mp.tune(UAV, BOX, level="x"), ValueError, "level:"),
    ("tune", lambda: mp.tune(UAV, BOX, objective="x"), ValueError, "objective:"),
    ("tune", lambda: mp.tune(UAV, BOX, structure="x"), ValueError, "structure:"),
    ("tune", lambda: mp.tune(UAV, BOX, structure=np.ones((3, 3), dtype=bool)), ValueError, "structure:"),
    ("tune", lambda: mp.tune(UAV, BOX, strategy="x"), ValueError, "strategy:"),
    ("tune", lambda: mp.tune(UAV, BOX, seed=-1), ValueError, "seed:"),
    ("tune", lambda: mp.tune(UAV, BOX, seed=1.5), TypeError, "seed:"),
    ("tune", lambda: mp.tune(UAV, BOX, maxiter=0), ValueError, "maxiter:"),
    ("tune", lambda: mp.tune(UAV, BOX, popsize=0), ValueError, "popsize:"),
    ("tune", lambda: mp.tune(UAV, BOX, tol=np.nan), ValueError, "tol:"),
    ("tune", lambda: mp.tune(UAV, BOX, bounds=[[1, 0]] * 8), ValueError, "bounds:"),
    ("tune", lambda: mp.tune(UAV, BOX, bounds=[[1, 2, 3]]), ValueError, "bounds:"),
    ("tune", lambda: mp.tune(UAV, BOX, bounds="x"), TypeError, "bounds:"),
    ("tune", lambda: mp.tune(UAV, BOX, bounds=[[0, np.inf]] * 8), ValueError, "bounds:"),
    ("tune", lambda: mp.tune(UAV, BOX, limits="x"), ValueError, "limits:"),
    ("tune", lambda: mp.tune(UAV, BOX, strategy="grid", grid_points=1), ValueError, "grid_points:"),
    ("tune", lambda: mp.tune(UAV, BOX, strategy="grid", grid_points="a"), TypeError, "grid_points:"),
    ("tune", lambda: mp.tune(UAV, BOX, strategy="grid", grid_points=10**3), ValueError, "grid_points:"),
    ("tune", lambda: mp.tune(UAV, BOX, local_maxfev=0), ValueError, "local_maxfev:"),
    ("tune", lambda: mp.tune(UAV, BOX, callback=5), TypeError, "callback:"),
    ("tune", lambda: mp.tune(UAV, BOX, executor="threads"), ValueError, "executor:"),
    ("tune", lambda: mp.tune(UAV, BOX, max_workers=0), ValueError, "max_workers:"),
    ("tune", lambda: mp.tune(UAV, BOX, chunk_size=0), ValueError, "chunk_size:"),
    ("tune", lambda: mp.tune(UAV, BOX, strategy="multistart", n_starts=0), ValueError, "n_starts:"),
    ("tune", lambda: mp.tune(UAV, BOX, progress="yes"), TypeError, "progress:"),
    ("tune", lambda: mp.tune(UAV, BOX, local="no"), TypeError, "local:"),
    ("tune", lambda: mp.tune(UAV, BOX, maxiter=1, popsize=1, foo=1), TypeError, "options:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", gain_bound=-1), ValueError, "gain_bound:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", refine="x"), ValueError, "refine:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", initial_states=[[1, 2]]), ValueError, "initial_states:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", initial_states=[[np.nan] * 4]), ValueError, "initial_states:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", vertices=3), TypeError, "vertices:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", solver="NOPE"), ValueError, "solver:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", solver_params={"bogus": 1}), ValueError, "solver_params:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", solver_params=3), TypeError, "solver_params:"),
    ("tune", lambda: mp.tune(UAV, BOX, method="lmi", structure="diagonal"), ValueError, "structure:"),
    # tuning: the method and objective objects of tune()
    ("TuningMethod", lambda: mp.tune(UAV, BOX, method=mp.TuningMethod()), NotImplementedError, ""),
    ("DESearch", lambda: mp.DESearch(maxiter=0), ValueError, "maxiter:"),
    ("MultiStart", lambda: mp.MultiStart(local=None), ValueError, "local:"),
    ("GridSearch", lambda: mp.GridSearch(grid_points=1), ValueError, "grid_points:"),
    ("NelderMead", lambda: mp.NelderMead(maxfev=0), ValueError, "maxfev:"),
    ("LMISynthesis", lambda: mp.LMISynthesis(refine_tol=-1), ValueError, "refine_tol:"),
    ("IteratedLMI", lambda: mp.IteratedLMI(max_steps=0), ValueError, "max_steps:"),
    (
        "TuningObjective",
        lambda: mp.tune(UAV, BOX, objective=mp.TuningObjective(), maxiter=1, popsize=1),
        NotImplementedError,
        "",
    ),
    ("MinGamma", lambda: mp.tune(UAV, BOX, objective=mp.MinGamma, maxiter=1, popsize=1), TypeError, "objective:"),
    ("MaxRobustRate", lambda: mp.tune(UAV, BOX, method="lmi", objective=mp.MaxRobustRate()), ValueError, "objective:"),
    (
        "MinAttractorIndex",
        lambda: mp.tune(UAV, BOX, method="lmi", objective=mp.MinAttractorIndex()),
        ValueError,
        "objective:",
    ),
    ("TuneResult", lambda: mp.TuneResult.from_dict({"K": 1}), ValueError, "tune result:"),
    ("TuneResult", lambda: mp.TuneResult.from_dict(3), TypeError, "tune result:"),
    ("TuneResult", lambda: mp.TuneResult.from_json("/nonexistent"), ValueError, "tune result:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(None), TypeError, "plant:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, eps=[np.nan]), ValueError, "eps:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, eps="a"), TypeError, "eps:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, width_axis=5), ValueError, "width_axis:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, eps=[0], width_axes=[[0]]), ValueError, "width_axes:"),
    (
        "pareto_sweep",
        lambda: mp.pareto_sweep(UAV, BOX, eps=[0], width_axes=[[np.nan, 1], [0, 1]]),
        ValueError,
        "width_axes[0]:",
    ),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, candidates="a"), TypeError, "candidates:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, max_candidates=0), ValueError, "max_candidates:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, width_rule="x"), ValueError, "width_rule:"),
    ("pareto_sweep", lambda: mp.pareto_sweep(UAV, BOX, convention="x"), ValueError, "convention:"),
    ("ParetoSweep", lambda: _sweep().plot(highlight=99), ValueError, "highlight:"),
    ("ParetoSweep", lambda: _sweep().plot(highlight=1.0), TypeError, "highlight:"),
    ("falsify", lambda: mp.falsify("uav", K_STAR, cert()), TypeError, "plant:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, {"gamma": 1.0}), TypeError, "certificate:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR.perturbed(0.5), cert()), ValueError, "certificate:"),
    ("falsify", lambda: mp.falsify(UAV, np.eye(3), cert()), ValueError, "K:"),
    (
        "falsify",
        lambda: mp.falsify(UAV, K_STAR, mp.certify(UAV, K_STAR.perturbed(40.0), BOX)),
        ValueError,
        "certificate:",
    ),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), budget=0), ValueError, "budget:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), seed=1.5), TypeError, "seed:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), t_end=np.inf), ValueError, "t_end:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), max_level=-1), ValueError, "max_level:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), model="linear"), ValueError, "model:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), limits="rate"), ValueError, "limits:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), families=["nope"]), ValueError, "families:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), families=[]), ValueError, "families:"),
    ("falsify", lambda: mp.falsify(UAV, K_STAR, cert(), method="Euler"), ValueError, "method:"),
    # simulation and falsification objects (area sim)
    ("Integrator", lambda: mp.simulate(UAV, K_STAR, t_end=1, method=mp.Integrator()), NotImplementedError, ""),
    (
        "Segment",
        lambda: mp.Segment(np.sin, np.sin, 0, np.ones(2, bool), 1.0, 0.5, np.zeros(2), np.zeros(0)),
        ValueError,
        "segment:",
    ),
    (
        "SegmentSolution",
        lambda: mp.SegmentSolution(np.zeros(2), np.zeros((3, 2)), 1.0, np.zeros(2)),
        ValueError,
        "segment solution:",
    ),
    ("SolveIVP", lambda: mp.SolveIVP("Euler"), ValueError, "method:"),
    ("SolveIVP", lambda: mp.simulate(UAV, K_STAR, t_end=1, method=mp.SolveIVP(), rtol=1e-8), ValueError, "rtol:"),
    ("RK4", lambda: mp.RK4(step=-1), ValueError, "step:"),
    ("simulate_many", lambda: mp.simulate_many(UAV, K_STAR, np.zeros((2, 3)), t_end=1), ValueError, "e0s:"),
    ("simulate_many", lambda: mp.simulate_many(UAV, K_STAR, np.zeros((2, 2)), t_end=0), ValueError, "t_end:"),
    (
        "simulate_many",
        lambda: mp.simulate_many(UAV, K_STAR, np.zeros((2, 2)), 1, method="Radau"),
        ValueError,
        "method:",
    ),
    ("simulate_many", lambda: mp.simulate_many(UAV, K_STAR, np.zeros((2, 2)), 1, reduce=3), TypeError, "reduce:"),
    ("simulate_many", lambda: mp.simulate_many(UAV, K_STAR, np.zeros((2, 2)), 1, executor=3), TypeError, "executor:"),
    ("BatchRK", lambda: mp.BatchRK("Euler"), ValueError, "method:"),
    ("BatchRK", lambda: mp.BatchRK("RK45", rtol=-1), ValueError, "rtol:"),
    ("BatchRK4", lambda: mp.BatchRK4(step=0), ValueError, "step:"),
    ("AntiWindup", lambda: mp.simulate(UAV, K_STAR, t_end=1, anti_windup=mp.AntiWindup()), NotImplementedError, ""),
    ("BackCalculation", lambda: mp.BackCalculation(0), ValueError, "tracking_time:"),
    (
        "NoAntiWindup",
        lambda: mp.simulate(UAV, K_STAR, t_end=1, anti_windup=mp.NoAntiWindup(), tracking_time=1.0),
        ValueError,
        "tracking_time:",
    ),
    ("FalsificationFamily", lambda: mp.FalsificationFamily().parameter_count(None), NotImplementedError, ""),
    (
        "FalsificationCandidates",
        lambda: mp.FalsificationCandidates("x", "screen", np.zeros((2, 4)), D.ChirpSumBatch.zeros(3, 1, 2), np.ones(2)),
        ValueError,
        "candidates:",
    ),
    ("LinearWorstCaseFamily", lambda: mp.LinearWorstCaseFamily(vectors=0), ValueError, "vectors:"),
    (
        "HinfSinusoidFamily",
        lambda: mp.falsify(UAV, K_STAR, cert(), families=[mp.HinfSinusoidFamily()] * 2),
        ValueError,
        "families:",
    ),
    ("MultisineFamily", lambda: mp.MultisineFamily(atoms=0), ValueError, "atoms:"),
    ("PulsesFamily", lambda: mp.PulsesFamily(atoms=1.5), TypeError, "atoms:"),
    (
        "ChirpFamily",
        lambda: mp.falsify(UAV, K_STAR, cert(), families=[mp.ChirpFamily(), "chirp"]),
        ValueError,
        "families:",
    ),
    (
        "InitialStateFamily",
        lambda: mp.falsify(UAV, K_STAR, cert(), families=(mp.InitialStateFamily(), 3)),
        TypeError,
        "families:",
    ),
    ("reproduce", lambda: mp.reproduce(3), TypeError, "out_dir:"),
    ("set_kernels", lambda: mp.set_kernels("fortran"), ValueError, "kernels:"),
]


def _row(c):
    return c.values if hasattr(c, "values") else c


@pytest.mark.parametrize("name,call,exc,prefix", CASES, ids=[f"{_row(c)[0]}-{i}" for i, c in enumerate(CASES)])
def test_bad_input_gives_one_line_naming_the_argument(name, call, exc, prefix):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(exc) as info:
            call()
    msg = str(info.value)
    if exc is NotImplementedError:
        return
    assert "\n" not in msg, msg
    assert msg.startswith(prefix), (prefix, msg)


def test_table_covers_every_public_name():
    covered = {_row(c)[0] for c in CASES}
    # falsify's result types are built by falsify (rows above), not by users.
    # get_kernels takes no argument; exception classes and namespaces are not calls.
    skip = {"__version__", "FalsificationResult", "FalsificationRun", "get_kernels"}
    skip |= {"CertificateVerification"}  # built by verify_certificate (row above)
    skip |= {"TrajectoryBatch", "BatchIntegrator"}  # built by simulate_many; the batched integrators' base class
    skip |= {"PlantFront"}  # built by plant_scope_front (row above)
    skip |= {n for n in mp.__all__ if isinstance(getattr(mp, n), type) and issubclass(getattr(mp, n), Exception)}
    skip |= {"disturbances", "examples", "exceptions", "plots"}
    missing = [n for n in mp.__all__ if n not in covered and n not in skip]
    assert not missing, missing


# ----------------------------------------------------------------- user code
def _plant_failing_at(bad, jacobian_fails=None):
    """A linear-like plant whose f raises inside the box ``bad`` (not at the probe points)."""

    def f(e, u):
        if np.any(np.all((e >= bad[0]) & (e <= bad[1]), axis=1)):
            raise FloatingPointError("user code failed")
        return -e + u

    def je(e, u):
        if jacobian_fails is not None and np.any(np.all((e >= jacobian_fails[0]) & (e <= jacobian_fails[1]), axis=1)):
            raise KeyError("jacobian failed")
        return np.broadcast_to(-np.eye(2), (e.shape[0], 2, 2)).copy()

    return mp.Plant(
        f,
        2,
        2,
        np.eye(2),
        jac_e=je,
        jac_u=jac(np.eye(2)),
        name="fragile",
        reference_gains=mp.PIGains(-np.eye(2), -np.eye(2)),
    )


def test_jacobian_failing_on_a_grid_point_names_plant_function_and_point():
    p = _plant_failing_at(([5, 5], [6, 6]), jacobian_fails=([0.55, 0.55], [0.65, 0.65]))
    box = mp.Box([-1, -1], [1, 1], samples=11)
    for call in (
        lambda: mp.certify(p, None, box, bounds="sampled"),
        lambda: mp.certify_many(p, [p.reference_gains], box, bounds="sampled"),
        lambda: mp.pointwise_index(p, p.reference_gains, box.axes()),
    ):
        with pytest.raises(ValueError) as info:
            call()
        msg = str(info.value)
        assert msg.startswith("plant 'fragile': jac_e raised KeyError") and "e=[0.6 0.6]" in msg and "u=[" in msg, msg
        assert isinstance(info.value.__cause__, KeyError)


def test_jacobian_that_cannot_run_on_intervals_falls_back_to_sampled_bounds():
    calls = {"object": 0}

    def je(e, u):
        if e.dtype == object:
            calls["object"] += 1
            raise RuntimeError("my code does not do intervals")
        return np.broadcast_to(-np.eye(2), (e.shape[0], 2, 2)) + 0.1 * np.sin(e)[:, :, None] * np.eye(2)

    def f(e, u):  # neither runs on intervals: the branch has two outcomes on some sub-boxes
        return -e + 0.1 * (1 - np.cos(e)) + u + np.where(e.real > 0.05, 0.0, 0.0) * e

    p = mp.Plant(f, 2, 2, np.eye(2), jac_e=je, jac_u=jac(np.eye(2)), name="no-intervals")
    K = mp.PIGains(-np.eye(2), -np.eye(2))
    box = mp.Box([-0.3, -0.3], [0.3, 0.3], samples=9)
    c = mp.certify(p, K, box, level="lyapunov")
    assert calls["object"] >= 1
    assert c.feasible, c.reason
    reasons = c.details["bounds"]["details"]["interval_unavailable"]
    assert "jac_e does not run on intervals (RuntimeError: my code does not do intervals)" in reasons["e"]
    assert "f does not run on intervals (IntervalError" in reasons["e"]
    assert c.caveat.startswith("sampled, not a guarantee")
    assert all("interval" not in e["method"] for e in c.details["bounds"]["entries"] if e["entry"].startswith("J_e"))
    with pytest.raises(ValueError, match="^method: interval bounds unavailable for plant 'no-intervals'"):
        mp.jacobian_bounds(p, box, method="interval")


def test_user_f_failing_in_tune_names_the_point():
    p = _plant_failing_at(([5, 5], [6, 6]))
    with pytest.raises(
        ValueError,
        match=r"^simulate: at t = 0 s: plant 'fragile': f raised FloatingPointError: user "
        r"code failed at e=\[5.5 5.5\]",
    ):
        mp.simulate(p, e0=[5.5, 5.5], t_end=1.0)

    def je(e, u):
        if np.any(np.abs(e[:, 0] - 0.3) < 0.01):
            raise ArithmeticError("bad point")
        return np.broadcast_to(-np.eye(2), (e.shape[0], 2, 2)).copy()

    q = mp.Plant(
        lambda e, u: -e + u,
        2,
        2,
        np.eye(2),
        jac_e=je,
        jac_u=jac(np.eye(2)),
        name="tuned",
        reference_gains=mp.PIGains(-np.eye(2), -np.eye(2)),
    )
    with pytest.raises(ValueError) as info:
        mp.tune(q, mp.Box([-0.3, -0.3], [0.3, 0.3], samples=3), maxiter=1, popsize=1, local=False, progress=False)
    assert str(info.value).startswith(
        "plant 'tuned': jac_e raised ArithmeticError: bad point at e=[ 0.3 -0.3], u=[0. 0.]"
    )


def test_worker_errors_propagate_from_executors(monkeypatch):
    """A kernel that fails in a worker raises the same exception in the caller; the pool is not left hanging."""
    import importlib
    from concurrent.futures import ThreadPoolExecutor

    batch = importlib.import_module("mimopi._batch")
    K = np.stack([K_STAR.perturbed(e).K for e in np.linspace(-1, 0.5, 12)])
    calls = {"n": 0}
    real = batch._run_chunk

    def flaky(static, chunk):
        calls["n"] += 1
        if calls["n"] == 2:
            raise MemoryError("worker ran out of memory")
        return real(static, chunk)

    monkeypatch.setattr(batch, "_run_chunk", flaky)
    with ThreadPoolExecutor(max_workers=2) as pool:
        with pytest.raises(MemoryError, match="worker ran out of memory"):
            mp.certify_many(UAV, K, BOX, executor=pool, chunk_size=3)
        # The same pool still works afterwards.
        monkeypatch.setattr(batch, "_run_chunk", real)
        out = mp.certify_many(UAV, K, BOX, executor=pool, chunk_size=3)
    ref = mp.certify_many(UAV, K, BOX)
    np.testing.assert_array_equal(out.gamma, ref.gamma)


def test_plant_errors_surface_before_workers_start():
    """certify_many evaluates the plant in the caller (workers get arrays only): same error with a process pool."""
    p = _plant_failing_at(([5, 5], [6, 6]), jacobian_fails=([0.55, 0.55], [0.65, 0.65]))
    box = mp.Box([-1, -1], [1, 1], samples=11)
    with pytest.raises(ValueError, match="^plant 'fragile': jac_e raised KeyError"):
        mp.certify_many(p, [p.reference_gains], box, executor="process", max_workers=1, bounds="sampled")


# ----------------------------------------------------------- JSON round trips
def test_json_of_every_level_round_trips(tmp_path):
    region = mp.examples.REGIONS["Omega3"]
    certs = [mp.certify(UAV, K_STAR, region, level=lvl) for lvl in ("paper", "lyapunov", "lmi")]
    certs.append(mp.certify(UAV, K_STAR, region, convention="paper-code"))
    certs.append(mp.certify(UAV, K_STAR.perturbed(1.0), mp.examples.REGIONS["Omega1"], level="lmi"))
    certs.append(mp.certify(UAV, K_STAR, region.with_u_box(([-0.1, 0.9], [0.1, 1.0])), level="lmi", partition=2))
    for c in certs:
        assert c.level != "lmi" or c.solver is not None
        path = tmp_path / "c.json"
        c.to_json(path)
        back = mp.Certificate.from_json(path)
        assert json.loads(back.to_json()) == json.loads(c.to_json())
        for name in ("P", "P_tilde", "vertices"):
            a, b = getattr(c, name), getattr(back, name)
            assert (a is None and b is None) or np.array_equal(a, b), name
        assert back.gamma == c.gamma and back.K == c.K
        if c.validity is not None:
            assert back.validity.rho == c.validity.rho
            s0 = 0.01 * np.ones(UAV.q)
            assert back.validity.contains(s0) == c.validity.contains(s0)


def test_tune_result_round_trips(tmp_path):
    r = mp.tune(
        UAV, mp.Box([-0.1, -0.1], [0.1, 0.1], samples=3), maxiter=2, popsize=2, local=False, seed=3, progress=False
    )
    path = tmp_path / "t.json"
    r.to_json(path)
    back = mp.TuneResult.from_json(path)
    assert json.loads(back.to_json()) == json.loads(r.to_json())
    assert back.K == r.K and back.gamma == r.gamma
    assert mp.PIGains.from_json(path) == r.K  # certify --gains reads a tune result


def test_trajectory_round_trips(tmp_path):
    tr = mp.simulate(UAV, K_STAR, t_end=3.0, disturbance=D.Step([0.01, 0.01], time=1.0))
    assert np.isinf(tr.integrals["omega_dot_sq"][-1])
    path = tmp_path / "t.json"
    tr.to_json(path)
    back = mp.Trajectory.from_json(path)
    for name in mp.Trajectory.ARRAYS:
        assert np.array_equal(getattr(back, name), getattr(tr, name)), name
    for k, v in tr.integrals.items():
        assert np.array_equal(back.integrals[k], v), k
    assert back.gains == tr.gains and back.metadata == json.loads(tr.to_json())["metadata"]
    assert json.loads(back.to_json()) == json.loads(tr.to_json())


def test_json_output_is_strict_json(tmp_path):
    """No NaN/Infinity tokens: every writer maps non-finite numbers to null."""
    c = mp.certify(UAV, K_STAR.perturbed(20.0), BOX)  # not Hurwitz: NaN fields
    assert not c.feasible
    text = c.to_json()
    json.loads(text, parse_constant=lambda x: (_ for _ in ()).throw(AssertionError(x)))
