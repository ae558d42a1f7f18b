"""Everything fixed during one falsification: the model, the certificate, the horizon and the linearisation,
and the maps from the unit box to levels, frequencies and initial-state directions."""

from __future__ import annotations

import math

import numpy as np

from .._executor import Workers
from .._region import Box
from .._simulation import BatchRK
from ..exceptions import InputError
from ._linear import hinf_peak, linear_worst_case, simpson_weights
from ._model import operating_box, simulation_model

_LEVEL_DECADES = 3.0  # the searched level spans max_level * [1e-3, 1]
_FREEZE_MARGIN = 0.05  # a screened run stops (is frozen) this fraction of a width outside its box
_PLANT_LEVEL_MARGIN = 1e-4  # plant scope: the searched levels stay this fraction below max_level


#: Longest default horizon of a falsification run (s).
MAX_HORIZON = 2000.0


class Problem:
    """One falsification's fixed data (see :func:`mimopi.falsify` for the arguments)."""

    def __init__(self, plant, gains, cert, model, limits, t_end, n_out, max_level, integrator, screen_rtol):
        self.cert = cert
        self.gains = gains
        self.region = cert.region
        self.u_box = self.region.u_box
        self.sim_plant, self.model, self.notes = simulation_model(plant, cert, model)
        sp = self.sim_plant
        self.n, self.m, self.p, self.q, self.l = sp.n, sp.m, sp.p, sp.q, sp.l
        self.KP, self.KI, self.Kst = gains.KP, gains.KI, gains.K
        self.C, self.Gamma = sp.integral_outputs, sp.Gamma
        self.limits = limits
        self.max_level = max_level
        self.integrator, self.screen_rtol = integrator, screen_rtol
        self.screen_integrator = BatchRK("RK45", rtol=screen_rtol, atol=1e-12)
        self.workers = Workers(None)  # where the screening runs (falsify sets its workers for the search)
        self._certificate(plant, gains, cert)
        self._linearisation(t_end, n_out)
        # The model's null space of C (free error directions not in s).
        _, sv, Vt = np.linalg.svd(self.C)
        rank = int(np.sum(sv > 1e-12 * max(1.0, sv.max() if sv.size else 1.0)))
        self.C_pinv = np.linalg.pinv(self.C)
        self.C_null = Vt[rank:].T  # (n, n - rank)
        self.Gamma_pinv = np.linalg.pinv(self.Gamma)
        self.op_box = operating_box(self.sim_plant, self.region, limits)
        # A plant-scope certificate: the operating point is searched through constant offsets of w inside its
        # w_box (one coordinate per channel), which is what moves the equilibrium input for the plant.
        self.w_box = self.region.w_box if cert.scope == "plant" else None
        if self.w_box is not None:
            self.n_op = self.l
            self.start_box = cert.closure.start_box
            self.input_box, self.state_box = cert.input_box, cert.state_box
            self.box_ref = np.asarray(cert.closure.details["z_ref"], dtype=float)
        else:
            self.n_op = 0 if self.op_box is None else self.m
        self._freeze_boxes(limits)

    def _certificate(self, plant, gains, cert):
        from .._validity import validity_region

        self.P = 0.5 * (np.asarray(cert.P, dtype=float) + np.asarray(cert.P, dtype=float).T)
        self.Lchol = np.linalg.cholesky(self.P)
        self.gamma = float(cert.gamma)
        validity = cert.validity
        if validity is None:  # e.g. convention paper-code: the level set from (P, gamma) all the same
            validity = validity_region(plant, gains, self.region, self.P, self.gamma)
        self.rho = float(validity.rho)
        if not (np.isfinite(self.rho) and self.rho > 0):
            raise InputError(f"certificate: its validity level rho = {self.rho} gives no initial states to search")

    def _linearisation(self, t_end, n_out):
        """The loop at ``A_K(0)``: horizon, output grid, H-infinity peak, searched frequencies, worst case."""
        from .._closedloop import closed_loop_at_origin, disturbance_matrix

        self.A0 = closed_loop_at_origin(self.sim_plant, self.Kst)
        self.G = disturbance_matrix(self.sim_plant)
        lam = np.linalg.eigvals(self.A0)
        alpha0 = float(lam.real.max())
        mags = np.abs(lam)
        mags = mags[mags > 0] if np.any(mags > 0) else np.array([1.0])
        peak = hinf_peak(self.A0, self.G, mags.min(), mags.max())
        if t_end is None:
            # Long enough for the slowest mode to settle and, when the gain peaks at a resonance (above
            # its low-frequency value: not a flat low-pass response, whose worst input is a slow one the
            # settling time already covers), for one period of the peak's frequency; up to MAX_HORIZON.
            resonant = peak.frequency > 0 and peak.norm > 1.01 * float(peak.sigma[0])
            period = 2.0 * np.pi / peak.frequency if resonant else 0.0
            t_end = float(np.clip(max(10.0 / abs(alpha0), period), 5.0, MAX_HORIZON)) if alpha0 < 0 else 20.0
        self.T = float(t_end)
        self.n_out = int(n_out)
        self.t = np.linspace(0.0, self.T, self.n_out + 1)
        # the disturbance energy's quadrature (twice as fine as the output grid): fixed per problem
        self.t_energy = np.linspace(0.0, self.T, 2 * self.n_out + 1)
        self.w_energy = simpson_weights(self.t_energy)
        self.hinf_norm, self.hinf_frequency = peak.norm, peak.frequency
        # searched frequencies: from one period per horizon up to 1.5 times where the loop's gain has fallen
        # to 30 % of its peak (energy above that earns at most 9 % of the peak ratio)
        self.w_lo = 2.0 * np.pi / self.T
        strong = peak.grid[(peak.grid >= self.hinf_frequency) & (peak.sigma >= 0.3 * self.hinf_norm)]
        w_cut = float(strong.max()) if strong.size else self.hinf_frequency
        self.w_hi = max(1.5 * w_cut, 2.0 * self.hinf_frequency, 4.0 * self.w_lo)
        self.n_freq = int(np.clip(math.ceil(self.w_hi * self.T / np.pi), 4, 60))
        self.lwc = linear_worst_case(self.A0, self.G, self.P, self.gamma, self.T, self.n_freq)

    def _freeze_boxes(self, limits):
        """Where a screened run stops: a margin outside the region, the input box and the magnitude limits."""
        lo, hi = self.region.lo, self.region.hi
        self.e_freeze = (lo - _FREEZE_MARGIN * (hi - lo), hi + _FREEZE_MARGIN * (hi - lo))
        self.u_freeze = None
        if self.u_box is not None:
            ulo, uhi = self.u_box
            width = np.maximum(uhi - ulo, 1e-6)
            self.u_freeze = (ulo - _FREEZE_MARGIN * width, uhi + _FREEZE_MARGIN * width)
        if limits is not None and limits.has_magnitude:
            width = np.where(np.isfinite(limits.u_max - limits.u_min), limits.u_max - limits.u_min, 1.0)
            lo_l, hi_l = limits.u_min - _FREEZE_MARGIN * width, limits.u_max + _FREEZE_MARGIN * width
            self.u_freeze = (
                (lo_l, hi_l)
                if self.u_freeze is None
                else (np.maximum(self.u_freeze[0], lo_l), np.minimum(self.u_freeze[1], hi_l))
            )
        self.freeze_box = Box(*self.e_freeze, samples=2, u_box=self.u_freeze, name="freeze box")

    def __getstate__(self):  # what a worker receives: the problem without the workers it is sent to
        state = dict(self.__dict__)
        state["workers"] = Workers(None)
        return state

    # ------------------------------------------------------------ unit box maps
    def op_from_unit(self, X):
        """Unit box -> equilibrium input: 0.5 is u_ref, 0 and 1 the ends of the operating box."""
        lo, hi = self.op_box
        ref = np.asarray(self.sim_plant.u_ref, dtype=float)
        X = np.clip(X, 0.0, 1.0)
        return np.where(X < 0.5, ref + (lo - ref) * (1.0 - 2.0 * X), ref + (hi - ref) * (2.0 * X - 1.0))

    @property
    def top_level(self):
        """The largest searched level: ``max_level``, strictly inside it for a plant-scope certificate (whose
        promise is for levels below rho; the energy quadrature is not exact)."""
        return self.max_level * (1.0 - _PLANT_LEVEL_MARGIN) if self.w_box is not None else self.max_level

    def level_from_unit(self, x):
        return self.top_level * 10.0 ** (-_LEVEL_DECADES * (1.0 - np.clip(x, 0.0, 1.0)))

    def unit_from_level(self, f):
        return 1.0 + np.log10(f / self.top_level) / _LEVEL_DECADES

    def freq_from_unit(self, x, lo=None, hi=None):
        lo = self.w_lo if lo is None else lo
        hi = self.w_hi if hi is None else hi
        return lo * (hi / lo) ** np.clip(x, 0.0, 1.0)

    def unit_from_freq(self, w):
        return float(np.log(w / self.w_lo) / np.log(self.w_hi / self.w_lo))

    def directions(self, X):
        """Unit-box rows (N, q) -> states with ``s^T P s = 1`` (uniform-ish directions in the P metric)."""
        from scipy.linalg import solve_triangular

        z = 2.0 * np.asarray(X, dtype=float) - 1.0
        nrm = np.linalg.norm(z, axis=1, keepdims=True)
        z = np.where(nrm > 1e-12, z / np.where(nrm > 1e-12, nrm, 1.0), np.eye(self.q)[:1])
        return solve_triangular(self.Lchol.T, z.T, lower=False).T

    # ------------------------------------------------------------ energies
    def storage(self, S):
        return np.einsum("...i,ij,...j->...", S, self.P, S)

    def energy(self, atoms):
        """``int_0^T ||dw/dt||^2`` and the time average of ``w`` per candidate (Simpson, chunked)."""
        energy, mean = np.empty(atoms.N), np.empty((atoms.N, self.l))
        wts = self.w_energy
        for sl, (w, wd) in atoms.chunks(self.t_energy):
            energy[sl] = np.einsum("t,ntl->n", wts, wd * wd)
            mean[sl] = np.einsum("t,ntl->nl", wts, w) / self.T
        return energy, mean

    def w_range(self, atoms):
        """Per candidate and channel, the min and max of ``w`` over the horizon (on the energy grid), (N, l) each."""
        lo, hi = np.empty((atoms.N, self.l)), np.empty((atoms.N, self.l))
        for sl, (w, _) in atoms.chunks(self.t_energy):
            lo[sl], hi[sl] = w.min(axis=1), w.max(axis=1)
        return lo, hi
