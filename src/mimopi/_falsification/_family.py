"""The interface every falsification family implements."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ._candidates import FalsificationCandidates


@dataclass(frozen=True, eq=False)
class Start:
    """A deterministic start point of a family.

    Attributes
    ----------
    rank : int
        Its place among the starts of all families (lower first; a small budget keeps the first ones).
    x : array_like
        The family's own parameters in the unit box (without the level and the operating point).
    level : float
        The level as a fraction of ``max_level`` (at most 1).
    """

    rank: int
    x: tuple
    level: float


class FalsificationFamily:
    """Base class of the run families :func:`mimopi.falsify` searches (strategy objects).

    A run of a family is a point of the unit box ``[0, 1]^d``: the family's own parameters, then the
    operating point (m coordinates, when the loop's Jacobians depend on u; for a plant-scope
    certificate l coordinates: the constant part of w inside its w_box), then the level (always last).
    A subclass sets ``name`` and implements :meth:`parameter_count` and :meth:`candidates` (its
    parameters -> initial-state directions and disturbances); it may give :meth:`starts`.

    The methods get the falsification problem ``prob``; a family uses its sizes ``q``, ``l``, ``m``,
    horizon ``T``, searched band ``w_lo``..``w_hi``, linearisation ``A0``, ``G``, ``P``, ``gamma`` (with
    the H-infinity peak at ``hinf_frequency``) and
    the maps ``freq_from_unit`` (log scale over the band) and ``directions`` (unit-box rows to states
    with ``s^T P s = 1``). docs/falsify.md describes the built-in families.

    See Also
    --------
    falsify, FalsificationCandidates, LinearWorstCaseFamily, HinfSinusoidFamily, MultisineFamily,
    PulsesFamily, ChirpFamily, InitialStateFamily

    Examples
    --------
    A tone on the first disturbance channel at a searched frequency near the linearisation's H-infinity
    peak, from the origin:

    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.disturbances import ChirpSumBatch
    >>> class Tone(mp.FalsificationFamily):
    ...     name = "tone"
    ...     def parameter_count(self, prob):
    ...         return 1
    ...     def candidates(self, prob, X, level, phase):
    ...         tones = ChirpSumBatch.zeros(len(X), 1, prob.l)
    ...         tones.frequency[:, 0] = prob.hinf_frequency * (0.5 + X[:, 0])
    ...         tones.amplitude[:, 0, 0] = 1.0
    ...         return mp.FalsificationCandidates(self.name, phase, np.zeros((len(X), prob.q)), tones, level)
    >>> from mimopi.examples import linear_plant, lqr_gains
    >>> plant = linear_plant([[-1.0, 0.5], [0.0, -2.0]], np.eye(2))
    >>> K = lqr_gains(plant)
    >>> cert = mp.certify(plant, K, mp.Box([-1, -1], [1, 1]), level="lyapunov")
    >>> res = mp.falsify(plant, K, cert, budget=3, t_end=3.0, n_out=60, verify=1, families=[Tone()])
    >>> print(res.violated, sorted({r.family for r in res.history}))
    False ['tone']
    """

    name = "base"

    def parameter_count(self, prob):  # pragma: no cover - interface
        """The number of the family's own parameters (coordinates of the unit box before the operating point).

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).

        Returns
        -------
        int
        """
        raise NotImplementedError

    def candidates(self, prob, X, level, phase):  # pragma: no cover - interface
        """The runs of the family's parameters: initial-state directions and unscaled disturbances.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).
        X : ndarray (N, parameter_count)
            The family's own parameters, in the unit box.
        level : ndarray (N,)
            Each run's level: it is scaled so that ``s0^T P s0 + gamma^2 int ||dw/dt||^2 = level * rho``.
        phase : str
            The search phase, passed on to the candidates.

        Returns
        -------
        FalsificationCandidates
            N runs, before their scaling to ``level``.
        """
        raise NotImplementedError

    def starts(self, prob):
        """Deterministic start points of the search (e.g. the linearisation's worst case); none by default.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).

        Returns
        -------
        list of Start
            Each with its rank among all families' starts, its own parameters and its level.
        """
        return []

    # ------------------------------------------------------------ what the search uses
    def dimension(self, prob):
        """The search dimension: own parameters, operating point (when searched) and level.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).

        Returns
        -------
        int
        """
        return self.parameter_count(prob) + prob.n_op + 1

    def decode(self, prob, X, phase):
        """The candidates of points of the search's unit box.

        The last coordinate is the level (log scale over three decades below ``max_level``), the ``n_op``
        before it the operating point; the rest go to :meth:`candidates`.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).
        X : array_like (N, dimension)
            Points of the unit box (coordinates outside [0, 1] are clipped).
        phase : str
            The search phase.

        Returns
        -------
        FalsificationCandidates
            With ``xs`` (the clipped rows) and, when searched, ``u_op`` (or, for a plant-scope certificate,
            ``w_op``) set.
        """
        X_full = np.atleast_2d(np.clip(np.asarray(X, dtype=float), 0.0, 1.0))
        d = self.parameter_count(prob)
        c = self.candidates(prob, X_full[:, :d], prob.level_from_unit(X_full[:, -1]), phase)
        info = tuple(c.info) if c.info else tuple({} for _ in range(c.N))
        c = replace(c, info=info, xs=tuple(X_full))
        if not prob.n_op:
            return c
        op = X_full[:, d : d + prob.n_op]
        if prob.w_box is not None:  # plant scope: where the constant part of w sits in the room the w_box leaves
            info = tuple(dict(row, w_offset_unit=x.tolist()) for row, x in zip(c.info, op))
            return replace(c, info=info, w_op=op)
        u_op = prob.op_from_unit(op)
        info = tuple(dict(row, operating_point=u.tolist()) for row, u in zip(c.info, u_op))
        return replace(c, info=info, u_op=u_op)

    def start_points(self, prob):
        """The :meth:`starts` as points of the search's unit box.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).

        Returns
        -------
        list of (int, ndarray (dimension,))
            ``(rank, row)`` per start: the level mapped to its coordinate, the operating point at ``u_ref``
            (coordinate 0.5).
        """
        out = []
        for s in self.starts(prob):
            x = np.append(np.asarray(s.x, dtype=float), prob.unit_from_level(min(s.level, 1.0) * prob.max_level))
            if prob.n_op:
                x = np.insert(x, x.size - 1, np.full(prob.n_op, 0.5))
            out.append((s.rank, x))
        return out

    def __repr__(self):
        return f"{type(self).__name__}()"


class WithInitialState(FalsificationFamily):
    """A disturbance family that searches the initial state too: its parameters are the disturbance's,
    then ``beta`` (the share of the level spent on ``s0^T P s0``) and a direction of s(0) (q)."""

    def disturbance_parameter_count(self, prob):  # pragma: no cover - interface
        """The number of the disturbance's parameters (the family's others are ``beta`` and s(0)'s direction).

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).

        Returns
        -------
        int
        """
        raise NotImplementedError

    def disturbance(self, prob, A):  # pragma: no cover - interface
        """The unscaled disturbances of the disturbance parameters.

        Parameters
        ----------
        prob : Problem
            The falsification's fixed data (sizes, horizon, linearisation, certificate; see the class).
        A : ndarray (N, disturbance_parameter_count)
            The disturbance parameters, in the unit box.

        Returns
        -------
        ChirpSumBatch
            N disturbances (``candidates`` scales them to their share of the level).
        """
        raise NotImplementedError

    def parameter_count(self, prob):
        return self.disturbance_parameter_count(prob) + prob.q + 1

    def candidates(self, prob, X, level, phase):
        q = prob.q
        return FalsificationCandidates(
            self.name,
            phase,
            prob.directions(X[:, -q:]),
            self.disturbance(prob, X[:, : -(q + 1)]),
            level,
            beta=X[:, -(q + 1)],
        )
