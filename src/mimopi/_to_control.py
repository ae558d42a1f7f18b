"""The velocity-form closed loop as python-control systems (needs ``mimopi[control]``).

``ds/dt = A_K s + G dw/dt`` with output ``s = [de/dt; C e]``: the system whose
L2 gain from ``dw/dt`` to ``s`` a certificate's gamma bounds. For a linear plant
the sound levels' polytope is the one matrix ``A_K(0)``, and the lmi level's gamma
is its H-infinity norm (to solver accuracy).
"""

from __future__ import annotations

import numpy as np

from ._closedloop import closed_loop_matrix, disturbance_matrix
from ._from_control import require_control
from ._plant import check_plant
from ._weights import weighted_loop
from .exceptions import InputError


def signal_labels(plant):
    """Names of the velocity-form state ``s`` and of the disturbance derivative, for labelled systems."""
    C = plant.integral_outputs
    rates = [f"d({name})/dt" for name in plant.state_names]
    if C.shape == (plant.n, plant.n) and np.array_equal(C, np.eye(plant.n)):
        integrated = list(plant.state_names)
    else:
        integrated = [f"(C e)[{i}]" for i in range(C.shape[0])]
    return rates + integrated, [f"d(w{j + 1})/dt" for j in range(plant.l)]


def state_space(plant, A, name):
    """``control.StateSpace(A, G, I, 0)`` of the velocity form, with the plant's labels."""
    control = require_control("closed_loop_system")
    states, dist = signal_labels(plant)
    q = plant.q
    return control.ss(
        A,
        disturbance_matrix(plant),
        np.eye(q),
        np.zeros((q, plant.l)),
        states=states,
        inputs=dist,
        outputs=states,
        name=name,
    )


def closed_loop_system(plant, K, e=None, u=None):
    """The closed loop linearised at one point, ``ds/dt = A_K(e, u) s + G dw/dt``, as a ``control.StateSpace``.

    The state and the output are ``s = [de/dt; C e]`` and the input is ``dw/dt``:
    the system whose L2 gain every certificate's gamma bounds (``A_K(0)`` lies in
    every level's polytope, so ``gamma >= control.system_norm(sys, "inf")`` at
    ``e = 0``; for a linear plant the lmi level's gamma equals it).

    Parameters
    ----------
    plant : Plant
        The plant.
    K : PIGains or array (m, n + p)
        The gains ``[K_P, K_I]``.
    e : array_like, shape (n,), optional
        The point; default the origin.
    u : array_like, shape (m,), optional
        The input at which ``J_u`` is taken; default the plant's ``u_ref``.

    Returns
    -------
    control.StateSpace
        ``(A_K, G, I, 0)``, states and outputs named ``d(e1)/dt, ..., e1, ...``.

    Raises
    ------
    ImportError
        python-control is not installed (``pip install 'mimopi[control]'``).

    See Also
    --------
    Certificate.closed_loop : the vertices of a certificate's polytope as systems.
    Plant.from_control : a python-control system as a plant.

    Examples
    --------
    >>> import control
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, uav_guidance
    >>> sys = mp.closed_loop_system(uav_guidance(), K_STAR)
    >>> sys.nstates, sys.ninputs, sys.noutputs
    (4, 2, 4)
    >>> poles = control.poles(sys)
    >>> print(round(float(poles.real.max()), 4))  # the spectral abscissa of A_K(0)
    -0.3297
    """
    check_plant(plant)
    e = np.zeros(plant.n) if e is None else e
    e = np.asarray(e, dtype=float)
    if e.ndim != 1:
        raise InputError(f"e: expected one point, shape ({plant.n},), got {e.shape}")
    A = closed_loop_matrix(plant, K, e, None if u is None else np.asarray(u, dtype=float))[0]
    return state_space(plant, A, f"{plant.name} closed loop")


def vertex_systems(certificate, plant):
    """One ``control.StateSpace`` per vertex of ``certificate``'s polytope (``Certificate.closed_loop``)."""
    check_plant(plant)
    if certificate.vertices is None:
        raise InputError(
            f"certificate: level {certificate.level} (convention {certificate.convention}) kept no polytope "
            "vertices; use closed_loop_system(plant, K, e) at a point"
        )
    if certificate.plant != plant.name or certificate.vertices.shape[1] != plant.q:
        raise InputError(
            f"plant: the certificate is about plant '{certificate.plant}' with q = {certificate.vertices.shape[1]}, "
            f"got '{plant.name}' with q = {plant.q}"
        )
    if certificate.weights is not None:  # the vertices are the weighted loop's (s~ = [de/dt; W_z C e], W_w dw/dt)
        plant = weighted_loop(certificate.weights, plant, certificate.K.check_fits(plant), None)[0]
    return [state_space(plant, A, f"{plant.name} vertex {i}") for i, A in enumerate(certificate.vertices)]
