"""python-control interop: Plant.from_control, closed_loop_system, Certificate.closed_loop.

The central cross-check: for a linear plant the lmi level's gamma is the H-infinity norm of the
velocity-form loop, computed here independently by python-control (Hamiltonian bisection),
on random loops and on badly scaled ones.
"""

import sys

import numpy as np
import pytest

import mimopi as mp
from mimopi.examples import K_STAR, REGIONS, uav_guidance

try:
    import control
except ImportError:  # the tests of the extra skip; the last test checks the error without it
    control = None

needs_control = pytest.mark.skipif(control is None, reason="python-control is not installed (mimopi[control])")


def hinf_norm(system):
    """``control.system_norm(system, "inf")``; the system padded square (same norm) for python-control's
    own bisection, which without slycot handles only as many inputs as outputs."""
    q, l = system.noutputs, system.ninputs
    B = np.hstack([system.B, np.zeros((system.nstates, max(q - l, 0)))])
    C = np.vstack([system.C, np.zeros((max(l - q, 0), system.nstates))])
    k = max(q, l)
    return float(control.system_norm(control.ss(system.A, B, C, np.zeros((k, k))), "inf", tol=1e-10))


def random_loop(rng, n, m, scale_decades=0.0):
    """A random LTI plant from a control.StateSpace and a stabilising PI gain (LQR on the velocity form)."""
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    W = rng.standard_normal((n, 2))
    T = np.diag(10.0 ** rng.uniform(-scale_decades, scale_decades, n))  # badly scaled coordinates
    Ti = np.linalg.inv(T)
    # m outputs (the first m states) integrated: with p > m no gain stabilises the velocity form
    sys_ = control.ss(T @ A @ Ti, np.hstack([T @ B, T @ W]), np.eye(n)[:m], 0)
    plant = mp.Plant.from_control(
        sys_, disturbances=[m, m + 1], integral_outputs="outputs", default_region=mp.Box(-np.ones(n), np.ones(n))
    )
    D1, D2 = mp.velocity_form(plant, np.zeros((1, n)))
    K_lqr, _, _ = control.lqr(D1[0], -D2[0], np.eye(n + m), np.eye(m))  # u_dot = K s, so -K is LQR's gain
    return plant, mp.PIGains.from_stacked(K_lqr, n)


@needs_control
@pytest.mark.parametrize("seed,n,m,decades", [(0, 2, 1, 0.0), (1, 3, 2, 0.0), (2, 3, 3, 0.0), (3, 2, 2, 1.5)])
def test_lmi_gamma_of_an_lti_loop_is_its_hinf_norm(seed, n, m, decades):
    plant, K = random_loop(np.random.default_rng(seed), n, m, decades)
    cert = mp.certify(plant, K, level="lmi")
    assert cert.feasible and cert.vertices.shape[0] == 1
    norm = hinf_norm(mp.closed_loop_system(plant, K))
    assert cert.gamma == pytest.approx(norm, rel=1e-7)
    assert cert.gamma >= norm * (1 - 1e-9)  # verified in numpy: never below the true gain
    (vertex,) = cert.closed_loop(plant)
    np.testing.assert_array_equal(vertex.A, mp.closed_loop_system(plant, K).A)


@needs_control
def test_badly_scaled_loop_across_six_decades():
    plant, K = random_loop(np.random.default_rng(7), 3, 2, scale_decades=3.0)
    cert = mp.certify(plant, K, level="lmi")
    assert cert.feasible
    assert cert.gamma == pytest.approx(hinf_norm(mp.closed_loop_system(plant, K)), rel=1e-7)


@needs_control
def test_state_space_becomes_the_plant_with_e_equal_r_minus_y():
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    sys_ = control.ss(A, B, [[1.0, 0.0]], 0, states=["pos", "vel"], inputs=["F"], name="mass")
    x_op = np.array([0.5, 0.0])
    u_op = np.array([1.0])  # A x_op + B u_op = 0
    plant = mp.Plant.from_control(sys_, x_op, u_op, integral_outputs="outputs")
    e = np.array([[0.1, -0.2], [0.3, 0.4]])
    u = np.array([[1.5], [0.7]])
    # e = x_op - x, so de/dt = -dx/dt at x = x_op - e
    np.testing.assert_allclose(plant.f(e, u), -((x_op - e) @ A.T + u @ B.T), rtol=1e-14, atol=1e-15)
    Je, Ju = plant.jacobians(e, u)
    np.testing.assert_array_equal(Je[0], A)
    np.testing.assert_array_equal(Ju[0], -B)
    assert plant.integral_outputs.tolist() == [[1.0, 0.0]] and plant.p == 1
    assert plant.state_names == ("pos", "vel") and plant.input_names == ("F",) and plant.name == "mass"
    np.testing.assert_array_equal(plant.Gamma, -B)  # default: a disturbance added to the input
    # positive gains on e = r - y are negative feedback: they stabilise the mass-spring-damper
    K = mp.PIGains(KP=[[2.0, 1.5]], KI=[[1.0]])
    assert mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lmi").feasible
    # a PI on the measured output only: u = K_P (y_op - y) + K_I int(y_op - y), checked against the H-infinity norm
    pi = mp.Plant.from_control(sys_, x_op, u_op, integral_outputs="outputs", outputs="outputs")
    K_y = mp.PIGains(KP=[[2.0]], KI=[[1.0]])
    cert = mp.certify(pi, K_y, mp.Box([-1, -1], [1, 1]), level="lmi")
    assert cert.K.KP.tolist() == [[2.0, 0.0]]
    assert cert.gamma == pytest.approx(hinf_norm(mp.closed_loop_system(pi, K_y)), rel=1e-7)
    minus = mp.PIGains(KP=-K.KP, KI=-K.KI)  # the same gains for e = y - r: not stabilising
    assert "not Hurwitz" in mp.certify(plant, minus, mp.Box([-1, -1], [1, 1]), level="lmi").reason


def pendulum():
    """A damped pendulum with torque input and an additive disturbance torque (the parameters are params)."""

    def update(t, x, u, params):
        g, l, c = params["g"], params["l"], params["c"]
        return np.array([x[1], -(g / l) * np.sin(x[0]) - c * x[1] + u[0] + u[1]])

    return control.nlsys(
        update, None, states=["theta", "omega"], inputs=["tau", "d"], params={"g": 9.81, "l": 1.0, "c": 0.2}
    )


@needs_control
def test_nonlinear_system_at_an_operating_point():
    sys_ = pendulum()
    theta0 = 0.4
    u0 = [9.81 / 2.0 * np.sin(theta0)]  # l = 2 below: the torque that holds the pendulum at theta0
    plant = mp.Plant.from_control(
        sys_, [theta0, 0.0], u0, params={"l": 2.0}, disturbances=["d"], integral_outputs=[[1.0, 0.0]]
    )
    assert plant.jacobian_methods == {"e": "complex-step", "u": "complex-step"}
    np.testing.assert_allclose(plant.Gamma, [[0.0], [-1.0]], atol=1e-9)
    lin = sys_.linearize([theta0, 0.0], [u0[0], 0.0], params={"l": 2.0, "g": 9.81, "c": 0.2})
    Je, Ju = plant.jacobians(np.zeros(2), u0)
    np.testing.assert_allclose(Je[0], lin.A, rtol=1e-6, atol=1e-8)  # control's linearisation: finite differences
    np.testing.assert_allclose(Ju[0], -lin.B[:, :1], rtol=1e-6, atol=1e-8)
    e = np.array([0.2, -0.1])
    expected = -sys_.updfcn(0.0, np.array([theta0, 0.0]) - e, np.array([u0[0] + 0.3, 0.0]), {**sys_.params, "l": 2.0})
    np.testing.assert_allclose(plant.f(e, [u0[0] + 0.3])[0], expected, rtol=1e-14)

    # the same plant written by hand gives the same certificate
    def f(e, u):
        th, om = theta0 - e[:, 0], -e[:, 1]
        return -np.stack([om, -(9.81 / 2.0) * np.sin(th) - 0.2 * om + u[:, 0]], axis=-1)

    by_hand = mp.Plant(f, 2, 1, [[0.0], [-1.0]], u_trim=u0, integral_outputs=[[1.0, 0.0]], name="pendulum")
    K = mp.PIGains(KP=[[6.0, 3.0]], KI=[[4.0]])
    region = mp.Box([-0.3, -0.3], [0.3, 0.3])
    a = mp.certify(plant, K, region, level="lmi")
    b = mp.certify(by_hand, K, region, level="lmi")
    assert a.feasible and a.gamma == pytest.approx(b.gamma, rel=1e-6)


@needs_control
def test_certificate_vertices_as_systems_bound_their_hinf_norms():
    uav = uav_guidance()
    cert = mp.certify(uav, K_STAR, REGIONS["Omega1"], level="lmi")
    systems = cert.closed_loop(uav)
    assert len(systems) == cert.vertices.shape[0]
    norms = [hinf_norm(s) for s in systems]
    assert max(norms) <= cert.gamma
    assert hinf_norm(mp.closed_loop_system(uav, K_STAR)) <= cert.gamma
    with pytest.raises(mp.InputError, match="kept no polytope vertices"):
        mp.certify(uav, K_STAR, REGIONS["Omega1"], convention="paper-code").closed_loop(uav)
    with pytest.raises(mp.InputError, match="plant: the certificate is about plant 'uav'"):
        cert.closed_loop(mp.examples.linear_plant(-np.eye(2), np.eye(2)))


@needs_control
def test_bad_systems_are_one_line_errors():
    A = np.array([[-1.0, 0.0], [0.0, -2.0]])
    sys_ = control.ss(A, np.eye(2), np.eye(2), 0, inputs=["a", "b"])
    with pytest.raises(mp.InputError, match="x_op, u_op: not an equilibrium"):
        mp.Plant.from_control(sys_, [1.0, 0.0])
    with pytest.raises(mp.InputError, match="disturbances: 'c' is not an input"):
        mp.Plant.from_control(sys_, disturbances=["c"])
    with pytest.raises(mp.InputError, match="discrete-time"):
        mp.Plant.from_control(control.ss(0.5, 1.0, 1.0, 0, dt=0.1))
    with pytest.raises(mp.InputError, match="feed the inputs through"):
        mp.Plant.from_control(control.ss(A, np.eye(2), np.eye(2), np.eye(2)), integral_outputs="outputs")
    with pytest.raises(mp.InputError, match="neither controlled inputs nor disturbances"):
        mp.Plant.from_control(sys_, inputs=["a"])
    with pytest.raises(mp.InputTypeError, match="sys: expected a control.StateSpace"):
        mp.Plant.from_control("not a system")

    def update(t, x, u, params):  # the disturbance multiplies the state: not Gamma w
        return np.array([-x[0] + u[0] * (1 + x[0]) + u[1] * x[0]])

    with pytest.raises(mp.InputError, match="do not enter as a constant matrix"):
        mp.Plant.from_control(control.nlsys(update, None, states=1, inputs=2), disturbances=[1])


def test_without_python_control_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control now raises ImportError
    with pytest.raises(ImportError, match=r"mimopi\[control\]"):
        mp.closed_loop_system(uav_guidance(), K_STAR)
