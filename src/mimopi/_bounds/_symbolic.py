"""Exact parameters of a sympy plant: its Jacobian is affine in the distinct nonlinear sub-expressions of its entries."""

from __future__ import annotations

import numpy as np

from .._jacobian_parameters import ParameterBasis
from ._grid import entry_labels


def symbolic_basis(plant, bounds):
    """The :class:`ParameterBasis` of a sympy plant (:meth:`mimopi.Plant.from_sympy`), or None if it has none.

    Every entry of ``J_e`` and ``J_u``, expanded, is a sum of numeric coefficients times monomials;
    the distinct non-constant monomials over all entries are the parameters (``theta_k`` is the
    monomial itself, ``E_k`` its coefficients), the constant terms are ``J_0``: the identity
    ``J = J_0 + sum_k theta_k E_k`` is exact. Monomials that do not vary over the bounds' box
    (functions of the inputs without an input box) join ``J_0`` at ``u_ref``.

    Parameters
    ----------
    plant : Plant
        Built by :meth:`~mimopi.Plant.from_sympy` (it keeps ``expressions`` and ``symbols``).
    bounds : JacobianBounds
        Only its input box matters (whether ``u`` varies).

    Returns
    -------
    ParameterBasis or None
        None when the plant has no symbols or no monomial varies.
    """
    import sympy as sp

    symbols = getattr(plant, "symbols", None)
    if symbols is None:
        return None
    e_sym, u_sym = symbols
    exprs = plant.expressions
    entries = list(exprs.jacobian(e_sym)) + list(exprs.jacobian(u_sym))
    frozen = {} if bounds.u_box is not None else dict(zip(u_sym, plant.u_ref.tolist()))
    varying = set(e_sym) | (set(u_sym) if bounds.u_box is not None else set())
    J0 = np.zeros(len(entries))
    atoms, coefs = [], []
    for k, entry in enumerate(entries):
        for term in sp.Add.make_args(sp.expand(entry)):
            coeff, mono = term.as_coeff_Mul()
            if not (mono.free_symbols & varying):
                J0[k] += float((coeff * mono).subs(frozen))
                continue
            if mono not in atoms:
                atoms.append(mono)
                coefs.append(np.zeros(len(entries)))
            coefs[atoms.index(mono)][k] += float(coeff)
    if not atoms:
        return None
    directions = np.array(coefs)
    fn = sp.lambdify(list(e_sym) + list(u_sym), atoms, "numpy")
    n, m = plant.n, plant.m

    def theta(e, u):
        cols = [e[:, i] for i in range(n)] + [u[:, j] for j in range(m)]
        N = e.shape[0]
        return np.stack([np.broadcast_to(np.asarray(v), (N,)) for v in fn(*cols)], axis=-1)

    labels = entry_labels(n, m)
    names = []
    for a, d in zip(atoms, directions):
        where = [labels[i] for i in np.nonzero(d)[0]]
        names.append(f"{sp.sstr(a)} (in {', '.join(where)})")
    return ParameterBasis(
        J0=J0,
        directions=directions,
        functional=None,
        theta=theta,
        labels=tuple(names),
        source="symbolic",
        exact=True,
        details={"monomials": len(atoms)},
        assumptions=(),
    )


__all__ = ["symbolic_basis"]
