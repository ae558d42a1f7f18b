"""Which vertex LMIs enter the storage SDP: all of them, or an active set grown until every vertex passes.

The storage SDP on a subset ``S`` of the vertices is a relaxation of the one on
all of them (fewer constraints, the same objective), so its optimum is a lower
bound of the full one; when its storage ``(P, gamma)`` passes the floating-point
check of :func:`mimopi._sdp.verify_storage` at *every* vertex, it is a feasible
point of the full problem too, hence (to solver accuracy) its optimum. The
active-set strategy solves on a few vertices, checks them all in numpy, adds
the violated ones worst first and solves again (a cutting-plane method over
the finite set of vertex constraints).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._linalg import lambda_max_sym
from .._validation import as_positive_int
from ..exceptions import InputTypeError
from ._check import margins_and_check


class VertexSelection:
    """How the lmi level chooses the vertices whose LMIs its storage SDP is solved on.

    :meth:`solve` gets ``solve(indices)``, the storage SDP on ``vertices[indices]``
    (an :class:`~mimopi._sdp.LMIResult`), and returns the result and a record of
    the rounds (``details["vertex_selection"]`` of the certificate). Whatever the
    strategy, a returned storage has passed the check at every vertex.

    Examples
    --------
    >>> import mimopi as mp
    >>> from mimopi.examples import K_STAR, REGIONS, uav_guidance
    >>> c = mp.LMILevel(vertices=mp.AllVertices()).certify(uav_guidance(), K_STAR, REGIONS["Omega1"])
    >>> c.details["vertex_selection"]["used"], c.details["vertex_selection"]["total"]
    (2, 2)
    """

    name = "base"

    def solve(self, solve, vertices, G, residual=0.0, residual_matrix=None, start=None):  # pragma: no cover
        """The storage SDP over ``vertices``, solved through ``solve(indices)``.

        Parameters
        ----------
        solve : callable
            ``solve(indices)``: the storage SDP on ``vertices[indices]`` (an LMIResult).
        vertices : array (nv, q, q)
        G : array (q, l)
        residual, residual_matrix
            The perturbations around the hull, as in :func:`mimopi._sdp.verify_storage`.
        start : array (q, q), optional
            A storage to rank the vertices by before any solve (the level passes ``2 P~`` of ``A_K(0)``).

        Returns
        -------
        result : LMIResult
            Its storage (when ``ok``) verified at every vertex.
        record : dict
            ``selection``, ``rounds``, ``used`` (vertices in the last solve), ``total``, ``added``
            (vertices added per round), ``seconds`` (each round's SDP time) and, for a fallback, why.
        """
        raise NotImplementedError


@dataclass(frozen=True)
class AllVertices(VertexSelection):
    """Every vertex's LMI in one solve (what the default :class:`AutoVertices` does up to 64 vertices).

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.LMILevel(vertices=mp.AllVertices()).vertices
    AllVertices()
    """

    name = "all"

    def solve(self, solve, vertices, G, residual=0.0, residual_matrix=None, start=None):
        nv = int(np.shape(vertices)[0])
        res = solve(np.arange(nv))
        return res, _record(self.name, 1, nv, nv, seconds=[res.solve_time])


@dataclass(frozen=True)
class ActiveSet(VertexSelection):
    """Solve on a few vertices, add the ones the storage violates, repeat until every vertex passes.

    The first solve takes the ``initial`` vertices at which the starting
    storage ``P0`` decays least (largest ``lambda_max(A_i^T P0 + P0 A_i)``). Each
    round checks every vertex's LMI at the returned ``(P, gamma)`` in numpy
    (:func:`mimopi._sdp.vertex_margins`, the quantity the certificate's check
    bounds) and adds up to ``per_round`` of the violated ones, worst first. The
    answer is accepted only when :func:`mimopi._sdp.verify_storage` passes at
    all vertices. A subset the solver reports infeasible ends the rounds (the
    full problem has its constraints and more), with the status a full solve
    reporting infeasibility gives; any other failure of a subset solve, a
    violated vertex already in the subset, or ``max_rounds`` reached: the SDP
    is solved on all vertices, as by :class:`AllVertices`.

    Parameters
    ----------
    initial : int, optional
        Vertices in the first solve (default 16).
    per_round : int, optional
        Violated vertices added per round, at most (default 16).
    max_rounds : int, optional
        Subset solves before falling back to all vertices (default 10).

    Examples
    --------
    >>> import mimopi as mp
    >>> plant = mp.examples.quadruple_tank()
    >>> level = mp.LMILevel(polytope=mp.BoxPolytope(), vertices=mp.ActiveSet(initial=8))
    >>> c = level.certify(plant, plant.reference_gains, plant.default_region)
    >>> sel = c.details["vertex_selection"]
    >>> c.feasible, sel["total"], sel["used"] < sel["total"]
    (True, 64, True)
    """

    initial: int = 16
    per_round: int = 16
    max_rounds: int = 10

    name = "active-set"

    def __post_init__(self):
        for name in ("initial", "per_round", "max_rounds"):
            as_positive_int(getattr(self, name), name)

    def solve(self, solve, vertices, G, residual=0.0, residual_matrix=None, start=None):
        V = np.asarray(vertices, dtype=float)
        nv = V.shape[0]
        chosen = _least_decay(V, start)[: self.initial]
        added, seconds = [], []
        why = f"max_rounds={self.max_rounds} reached"
        for rounds in range(1, self.max_rounds + 1):
            res = solve(np.sort(chosen))
            seconds.append(res.solve_time)
            if chosen.size == nv or (not res.ok and res.status == "infeasible"):
                # All vertices (the full problem itself), or a relaxation the solver reports infeasible.
                return res, _record(self.name, rounds, chosen.size, nv, added, seconds)
            if not res.ok:
                why = f"a subset solve failed ({res.status})"
                break
            worst, tol, check = margins_and_check(res.P, res.gamma, V, G, residual, residual_matrix)
            violated = np.nonzero(worst > -tol)[0]
            if violated.size == 0:
                if check.ok:
                    return _widened(res, check, nv), _record(self.name, rounds, chosen.size, nv, added, seconds)
                why = f"no vertex is violated but the check fails ({check.detail or 'P is not positive definite'})"
                break
            new = np.setdiff1d(violated, chosen)
            if new.size == 0:
                why = "the check over all vertices fails at vertices already in the subset"
                break
            new = new[np.argsort(-worst[new], kind="stable")][: self.per_round]
            added.append(int(new.size))
            chosen = np.concatenate([chosen, new])
        res = solve(np.arange(nv))
        seconds.append(res.solve_time)
        record = _record(self.name, rounds + 1, nv, nv, added, seconds)
        record["fallback"] = f"solved on all vertices: {why}"
        return res, record


@dataclass(frozen=True)
class AutoVertices(VertexSelection):
    """The lmi level's default: :class:`AllVertices` up to ``above`` vertices, :class:`ActiveSet` beyond.

    Where measured (docs/performance.md, row ``lmi_active_set``) the active set was faster at
    64 vertices already (1.1-1.9x) and by far at 1024 (92x); up to 64 the default keeps the
    single solve, so the results published for those polytopes are unchanged bit for bit.

    Parameters
    ----------
    above : int, optional
        Vertex count above which the active set is used (default 64).
    active : ActiveSet, optional
        The active set used then (default ``ActiveSet()``).

    Examples
    --------
    >>> import mimopi as mp
    >>> mp.AutoVertices().choose(1024)
    ActiveSet(initial=16, per_round=16, max_rounds=10)
    >>> mp.AutoVertices().choose(64)
    AllVertices()
    """

    above: int = 64
    active: ActiveSet = ActiveSet()

    name = "auto"

    def __post_init__(self):
        as_positive_int(self.above, "above")
        if not isinstance(self.active, ActiveSet):
            raise InputTypeError(f"active: expected an ActiveSet, got {type(self.active).__name__}")

    def choose(self, n_vertices):
        """The strategy used for ``n_vertices`` vertices.

        Parameters
        ----------
        n_vertices : int

        Returns
        -------
        VertexSelection
            ``active`` above ``above`` vertices, else :class:`AllVertices`.
        """
        return self.active if n_vertices > self.above else AllVertices()

    def solve(self, solve, vertices, G, residual=0.0, residual_matrix=None, start=None):
        chosen = self.choose(int(np.shape(vertices)[0]))
        return chosen.solve(solve, vertices, G, residual, residual_matrix, start)


def _least_decay(V, P0):
    """Vertex indices, the ones where ``P0`` decays least first (all in order when there is no ``P0``)."""
    if P0 is None:
        return np.arange(V.shape[0])
    P0 = 0.5 * (P0 + P0.T)
    lam = lambda_max_sym(np.swapaxes(V, 1, 2) @ P0 + P0 @ V)
    return np.argsort(-lam, kind="stable")


def _widened(res, check, nv):
    """The subset's result with the check over all ``nv`` vertices in place of the subset's."""
    details = {**res.details, "n_vertices": int(nv), "verification": res.details.get("verification", "")}
    details["verification"] += f"; checked at all {nv} vertices"
    return replace(res, check=check, details=details)


def _record(name, rounds, used, total, added=(), seconds=()):
    """The rounds of a selection; ``seconds``: each round's SDP time (all its formulations, as ``LMIResult.solve_time``)."""
    return {
        "selection": name,
        "rounds": int(rounds),
        "used": int(used),
        "total": int(total),
        "added": list(added),
        "seconds": [float(t) for t in seconds],
    }


def as_vertex_selection(value, name="vertices"):
    """``value`` if it is a :class:`VertexSelection`, else a one-line error naming the argument."""
    if not isinstance(value, VertexSelection):
        raise InputTypeError(
            f"{name}: expected a VertexSelection (e.g. mimopi.ActiveSet()), got {type(value).__name__}"
        )
    return value


__all__ = ["VertexSelection", "AllVertices", "ActiveSet", "AutoVertices", "as_vertex_selection"]
