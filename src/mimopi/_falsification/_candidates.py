"""Candidate runs: their disturbances, how each is scaled to its level, and the initial states that realise it."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..disturbances import ChirpSumBatch
from ..exceptions import InputError


def rate_phasor(v, w):
    """ChirpSum amplitude and phase of the sinusoid whose ``dw/dt = Re(v e^{j w t})``."""
    return np.abs(v) / w, np.angle(v)


@dataclass(frozen=True, eq=False)
class FalsificationCandidates:
    """N candidate runs of one family, as :meth:`FalsificationFamily.candidates` returns them (before scaling).

    Attributes
    ----------
    family, phase : str
        The family's name and the search phase (passed on from ``candidates``).
    s0_raw : ndarray (N, q)
        The direction of each initial state.
    atoms : ChirpSumBatch
        The unscaled disturbances.
    level : ndarray (N,)
        The levels: each run is scaled so that ``s0^T P s0 + gamma^2 int ||dw/dt||^2 = level * rho``.
    beta : ndarray (N,) or None
        The share of the level spent on ``s0^T P s0``; None: s0 and the disturbance are scaled together.
    info : tuple of dict
        The decoded parameters of each run (they end up in ``FalsificationRun.params``).
    xs, u_op, w_op
        Set by :meth:`FalsificationFamily.decode`: the unit-box rows, and the searched operating point
        (N, m) or None; for a plant-scope certificate instead ``w_op`` (N, l) in [0, 1]: where the constant
        part of w sits in the room its w_box leaves (0.5: centred).

    Examples
    --------
    >>> import numpy as np
    >>> import mimopi as mp
    >>> from mimopi.disturbances import ChirpSumBatch
    >>> c = mp.FalsificationCandidates("tone", "screen", np.zeros((3, 4)), ChirpSumBatch.zeros(3, 1, 2),
    ...                                level=np.full(3, 0.5))
    >>> c.N, c.beta is None
    (3, True)
    """

    family: str
    phase: str
    s0_raw: np.ndarray
    atoms: ChirpSumBatch
    level: np.ndarray
    beta: np.ndarray | None = None
    info: tuple = ()
    xs: tuple = ()
    u_op: np.ndarray | None = None
    w_op: np.ndarray | None = None

    def __post_init__(self):
        N = np.shape(self.s0_raw)[0] if np.ndim(self.s0_raw) == 2 else -1
        if N < 0 or not isinstance(self.atoms, ChirpSumBatch) or self.atoms.N != N or np.shape(self.level) != (N,):
            raise InputError(
                "candidates: s0_raw (N, q), atoms (a ChirpSumBatch of N signals) and level (N,) must "
                "describe the same N runs"
            )
        if self.beta is not None and np.shape(self.beta) != (N,):
            raise InputError(f"candidates: beta must have {N} entries, got shape {np.shape(self.beta)}")

    @property
    def N(self):
        """Number of candidate runs."""
        return self.s0_raw.shape[0]


@dataclass(frozen=True, eq=False)
class Batch:
    """Candidate runs ready to simulate: scaled disturbances and the initial conditions that realise them.

    ``order`` is each run's position in the caller's list (kept through merges and slices); ``excluded``
    says, per run, why it is excluded before it is simulated ("" when it is not): its initial state could not
    be set up, or (plant scope) the certificate does not speak about it. Such a run is reported with that
    reason, never simulated.
    """

    families: tuple
    phases: tuple
    xs: tuple
    info: tuple
    level: np.ndarray
    atoms: ChirpSumBatch
    s0_target: np.ndarray
    e0: np.ndarray
    u0: np.ndarray
    u_int0: np.ndarray
    order: np.ndarray
    excluded: tuple = None

    def __post_init__(self):
        if self.excluded is None:
            object.__setattr__(self, "excluded", ("",) * self.N)

    @property
    def N(self):
        return self.s0_target.shape[0]

    def pick(self, idx):
        """The runs at the indices ``idx`` (a list of ints), in that order."""
        idx = list(idx)
        arr = np.asarray(idx, dtype=int)

        def sub(t):
            return tuple(t[i] for i in idx)

        return Batch(
            sub(self.families), sub(self.phases), sub(self.xs), sub(self.info), self.level[arr],
            self.atoms.take(arr), self.s0_target[arr], self.e0[arr], self.u0[arr], self.u_int0[arr],
            self.order[arr], sub(self.excluded),
        )  # fmt: skip

    def take(self, sl):
        """The runs of the slice ``sl``."""
        return Batch(
            self.families[sl],
            self.phases[sl],
            self.xs[sl],
            self.info[sl],
            self.level[sl],
            self.atoms.take(sl),
            self.s0_target[sl],
            self.e0[sl],
            self.u0[sl],
            self.u_int0[sl],
            self.order[sl],
            self.excluded[sl],
        )

    def numbered(self, offset):
        """The batch with its runs numbered from ``offset`` on."""
        return replace(self, order=offset + np.arange(self.N))

    @staticmethod
    def merge(batches):
        """One batch from several (atoms padded to a common count)."""
        batches = [b for b in batches if b.N]
        if len(batches) == 1:
            return batches[0]
        cat = np.concatenate
        return Batch(
            sum((b.families for b in batches), ()),
            sum((b.phases for b in batches), ()),
            sum((b.xs for b in batches), ()),
            sum((b.info for b in batches), ()),
            cat([b.level for b in batches]),
            ChirpSumBatch.concatenate([b.atoms for b in batches]),
            cat([b.s0_target for b in batches]),
            cat([b.e0 for b in batches]),
            cat([b.u0 for b in batches]),
            cat([b.u_int0 for b in batches]),
            cat([b.order for b in batches]),
            sum((b.excluded for b in batches), ()),
        )


def prepare(prob, candidates):
    """The :class:`Batch` of decoded candidates: scaled to their levels, with their initial conditions."""
    atoms, s0, excluded = _scaled(prob, candidates)
    atoms, e0, u0, unreachable = _initial_conditions(prob, atoms, s0, candidates.u_op)
    excluded = tuple(a or b for a, b in zip(unreachable, excluded))
    if prob.w_box is not None:
        excluded = _outside_start_box(prob, e0, u0, excluded)
    N = candidates.N
    return Batch(
        (candidates.family,) * N,
        (candidates.phase,) * N,
        tuple(candidates.xs),
        tuple(candidates.info),
        candidates.level,
        atoms,
        s0,
        e0,
        u0,
        u0 - e0 @ prob.KP.T,
        np.arange(N),
        excluded,
    )


def _scaled(prob, c):
    """(atoms, s0): each candidate scaled so that ``s0^T P s0 + gamma^2 E = level * rho`` (E for the horizon)."""
    E_raw, mean_raw = prob.energy(c.atoms)
    budget = c.level * prob.rho
    g2 = prob.gamma**2
    if c.beta is None:
        tot = g2 * E_raw + prob.storage(c.s0_raw)
        a = np.sqrt(np.divide(budget, tot, out=np.zeros_like(tot), where=tot > 0))
        s0 = c.s0_raw * a[:, None]
    else:
        s0 = c.s0_raw * np.sqrt(c.beta * budget / np.maximum(prob.storage(c.s0_raw), 1e-300))[:, None]
        a = np.sqrt(np.divide((1.0 - c.beta) * budget, g2 * E_raw, out=np.zeros_like(E_raw), where=E_raw > 0))
    # w(0) is free (a constant costs no energy): centre w on the horizon, so the input the integrator
    # needs to cancel it stays as close to u_ref as the disturbance allows
    offset = c.atoms.offset - a[:, None] * mean_raw
    if c.u_op is not None:  # the constant that makes u_op the equilibrium input: -Gamma^+ f(0, u_op)
        f0 = prob.sim_plant.f(np.zeros((c.N, prob.n)), c.u_op)
        offset = offset - f0 @ prob.Gamma_pinv.T
    atoms = replace(c.atoms, amplitude=c.atoms.amplitude * a[:, None, None], offset=offset)
    excluded = ("",) * c.N
    if c.w_op is not None:
        atoms, excluded = _in_w_box(prob, atoms, c.w_op)
    return atoms, s0, excluded


def _in_w_box(prob, atoms, w_op):
    """The disturbances shifted by a constant so that w(t) stays in the w_box (``w_op`` places the constant in
    the room left); a run whose varying part alone is wider than the box is excluded."""
    w_lo, w_hi = prob.w_box
    lo, hi = prob.w_range(atoms)
    room_lo, room_hi = w_lo - lo, w_hi - hi  # the shifts that keep w inside
    fits = np.all(room_lo <= room_hi, axis=1)
    shift = np.where(room_lo <= room_hi, room_lo + np.clip(w_op, 0.0, 1.0) * (room_hi - room_lo), 0.0)
    excluded = tuple(
        "" if ok else "the disturbance's varying part is wider than the certificate's w_box at this level"
        for ok in fits
    )
    return replace(atoms, offset=atoms.offset + shift), excluded


def _outside_start_box(prob, e0, u0, excluded):
    """Plant scope: runs whose (e(0), u(0)) lies outside the closure's start box are excluded (it speaks of none)."""
    e_lo, e_hi, u_lo, u_hi = prob.start_box
    inside = np.all((e0 >= e_lo) & (e0 <= e_hi), axis=1) & np.all((u0 >= u_lo) & (u0 <= u_hi), axis=1)
    return tuple(
        r or ("" if ok else "(e(0), u(0)) lies outside the certificate's closure start box")
        for r, ok in zip(excluded, inside)
    )


def _initial_conditions(prob, atoms, s0, u_op):
    """(atoms, e0, u0) that start the runs in the target states ``s0 = [d; c]`` (see docs/falsify.md)."""
    sp = prob.sim_plant
    n, m, N = prob.n, prob.m, s0.shape[0]
    d, c = s0[:, :n], s0[:, n:]
    w0 = atoms.evaluate([0.0])[0][:, 0, :]  # (N, l), with the centring offset
    target = d - w0 @ prob.Gamma.T
    e_base = c @ prob.C_pinv.T
    Nc = prob.C_null
    k = Nc.shape[1]
    u = np.broadcast_to(np.asarray(sp.u_ref, dtype=float), (N, m)).copy() if u_op is None else u_op.copy()
    z = np.zeros((N, k))
    scale = max(1.0, float(np.abs(target).max()))
    why = [""] * N  # a run whose solve leaves the plant's domain is dropped from the solve, with the reason
    for _ in range(30):
        e0 = e_base + z @ Nc.T
        r = target - _rows(sp.f, e0, u, why)
        live = np.array([not w for w in why])
        if not live.any() or np.abs(r[live]).max() <= 1e-14 * scale:
            break
        idx = np.nonzero(live)[0]
        jac = _jacobians_or_none(sp, e0, u, idx, why)
        if jac is None:
            continue
        Je, Ju = jac
        J = np.concatenate([Ju, Je @ Nc], axis=2) if k else Ju
        step = np.einsum("nij,nj->ni", np.linalg.pinv(J), r[idx])
        u[idx] = u[idx] + step[:, :m]
        if k:
            z[idx] = z[idx] + step[:, m:]
    e0 = e_base + z @ Nc.T
    r = np.nan_to_num(target - _rows(sp.f, e0, u, why))
    return replace(atoms, offset=atoms.offset + r @ prob.Gamma_pinv.T), e0, u, tuple(why)  # what u(0) cannot reach


def _rows(fn, e, u, why):
    """``fn(e, u)`` row by row where the batch fails: a row that fails is NaN, and ``why`` records its reason."""
    try:
        return fn(e, u)
    except ValueError:
        out = np.full(e.shape, np.nan)
        for i in range(e.shape[0]):
            if why[i]:
                continue
            try:
                out[i] = fn(e[i : i + 1], u[i : i + 1])[0]
            except ValueError as exc:
                why[i] = f"its initial state leaves the plant's domain ({str(exc).splitlines()[0]})"
        return out


def _jacobians_or_none(sp, e, u, idx, why):
    """The Jacobians at the rows ``idx``, or None: then the rows where they do not exist have their reason in ``why``."""
    try:
        return sp.jacobians(e[idx], u[idx])
    except ValueError:
        for i in idx:
            try:
                sp.jacobians(e[i : i + 1], u[i : i + 1])
            except ValueError as exc:
                why[i] = f"its initial state leaves the plant's domain ({str(exc).splitlines()[0]})"
        return None
