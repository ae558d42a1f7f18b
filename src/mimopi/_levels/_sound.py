"""The machinery the sound levels share: bounds, polytope, storage check, validity, and their batched kernel's data."""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .._bounds import (
    DEFAULT_INTERVAL_BUDGET,
    DEFAULT_MAX_PARAMETER_VERTICES,
    DEFAULT_MAX_VERTICES,
    DEFAULT_U_SAMPLES,
    AutoPolytope,
    JacobianBounds,
    Polytope,
    PolytopeMethod,
    as_bound_method,
    check_bound_options,
    check_partition,
    jacobian_bounds,
)
from .._certificate import Certificate
from .._closedloop import closed_loop_at_origin, compose, disturbance_matrix
from .._distinct import distinct
from .._linalg import spectral_abscissa
from .._sdp import verified_gamma
from .._validation import as_bool, as_positive_int
from .._validity import validity_region
from ..exceptions import InputError, InputTypeError
from ._base import CertificateLevel
from ._batched import OriginJacobians
from ._common import _check_failed_reason, _je_note, _ju_varies_with_u, _per_plant_cached, _sampled_caveat


@dataclass(frozen=True, eq=False)
class SoundSetup:
    """What a sound level's ``certify`` computes before its condition, for one gain.

    ``bounds`` (the :class:`JacobianBounds`), ``polytope`` (its
    :class:`Polytope` for the gain), ``A_grid`` (``A_K`` at the samples of the
    bounding grid, then the origin), ``alpha_grid`` (their spectral
    abscissae), ``A0``, ``alpha0``, ``G``, the ``region`` and ``t0`` (when the work began).
    """

    bounds: JacobianBounds
    polytope: Polytope
    A_grid: np.ndarray
    alpha_grid: np.ndarray
    A0: np.ndarray
    alpha0: float
    G: np.ndarray
    region: object
    t0: float

    @property
    def n_points(self):
        return int(self.A_grid.shape[0])


class _SoundLevel(CertificateLevel):
    """Shared machinery of the sound levels: bounds, polytope, storage check, validity.

    The options are documented in :class:`LyapunovLevel`.
    """

    convention = "theorem"

    def __init__(
        self,
        bounds="auto",
        max_vertices=DEFAULT_MAX_VERTICES,
        include_rates=True,
        partition=1,
        u_samples=DEFAULT_U_SAMPLES,
        safety=2.0,
        interval_budget=DEFAULT_INTERVAL_BUDGET,
        polytope=None,
    ):
        if not isinstance(bounds, JacobianBounds):
            as_bound_method(bounds, "bounds")
        self.bounds = bounds
        self.max_vertices = as_positive_int(max_vertices, "max_vertices")
        self.include_rates = as_bool(include_rates, "include_rates")
        # Validated here (one-line errors before any work); the bounds cache keys on them.
        self.bound_options = check_bound_options(partition, u_samples, safety, interval_budget)
        if polytope is None:
            # A cap given explicitly caps both kinds of the default polytope; by default the parameterised one
            # keeps every cell's corners (they are solved on an active set).
            explicit = self.max_vertices != DEFAULT_MAX_VERTICES
            cap = self.max_vertices if explicit else DEFAULT_MAX_PARAMETER_VERTICES
            polytope = AutoPolytope(self.max_vertices, max_parameter_vertices=cap)
        elif not isinstance(polytope, PolytopeMethod):
            raise InputTypeError(
                f"polytope: expected a PolytopeMethod (e.g. mimopi.BoxPolytope), got {type(polytope).__name__}"
            )
        elif self.max_vertices != DEFAULT_MAX_VERTICES:
            raise InputError("max_vertices: it is the default polytope's cap; give it to the polytope instead")
        self.polytope = polytope

    def __repr__(self):
        return f"{type(self).__name__}(bounds={self.bound_method!r}, max_vertices={self.max_vertices})"

    def with_partition(self, partition):
        """This level with another partition of the (e, u) box, every other option the same.

        Parameters
        ----------
        partition : int or tuple of int
            Cells per axis (one int: along every axis the Jacobians depend on).

        Returns
        -------
        CertificateLevel
            A copy of this level.
        """
        out = copy.copy(self)
        out.bound_options = dataclasses.replace(self.bound_options, partition=check_partition(partition))
        return out

    @property
    def bound_method(self):
        """The name of the range method ("auto", "interval", "sampled", "grid", or a BoundMethod's name)."""
        if isinstance(self.bounds, JacobianBounds):
            return self.bounds.method
        return as_bound_method(self.bounds, "bounds").name

    def _bounds(self, plant, region):
        if isinstance(self.bounds, JacobianBounds):
            jb = self.bounds
            same = (
                np.array_equal(jb.region.lo, region.lo)
                and np.array_equal(jb.region.hi, region.hi)
                and (jb.u_box is None) == (region.u_box is None)
                and (jb.u_box is None or all(np.array_equal(a, b) for a, b in zip(jb.u_box, region.u_box)))
                and np.array_equal(jb.u_ref, plant.u_ref)
                # the polytope is composed with the bounds' own C (as in the cache key)
                and np.array_equal(jb.integral_outputs, plant.integral_outputs)
            )
            if not same:
                raise InputError(
                    "bounds: the JacobianBounds were computed for another region, input box, u_ref or integral_outputs"
                )
            return jb
        return _cached_bounds(plant, region, as_bound_method(self.bounds, "bounds"), self.bound_options)

    def _prepare(self, plant, gains, region):
        t0 = time.perf_counter()
        jb = self._bounds(plant, region)
        Je, Ju = _sample_jacobians(jb, plant)
        A0 = closed_loop_at_origin(plant, gains.K)
        # The origin (e = 0, u = u_ref) is always a sample: sup alpha >= alpha(A_K(0)).
        A_grid = np.concatenate([compose(Je, Ju, plant.integral_outputs, gains.K), A0[None]], axis=0)
        poly = Polytope.of_samples(A_grid) if not jb.between_samples else self.polytope.build(jb, gains.K, plant)
        return SoundSetup(
            bounds=jb,
            polytope=poly,
            A_grid=A_grid,
            alpha_grid=spectral_abscissa(A_grid),
            A0=A0,
            alpha0=float(spectral_abscissa(A0)),
            G=disturbance_matrix(plant),
            region=region,
            t0=t0,
        )

    def _sound_kernel(self, kernel_class, plant, region, **level_data):
        """``kernel_class`` (a :class:`SoundKernel`) with this level's K-independent data on ``region``."""
        jb = self._bounds(plant, region)
        vals = jb.samples["values"]
        first, _ = distinct(vals)
        Je, Ju = _sample_jacobians(jb, plant, first)
        prepared = self.polytope.prepare(jb, plant) if jb.between_samples else None
        return kernel_class(
            origin=OriginJacobians.of(plant),
            G=disturbance_matrix(plant),
            Je=Je,
            Ju=Ju,
            C=np.array(plant.integral_outputs, dtype=float),
            polytope=prepared,
            failed=bool(jb.failed),
            # n_points as certify counts them: the bounding grid plus the origin.
            n_points=vals.shape[0] + 1,
            n_distinct=Je.shape[0] + 1,
            n_vertices=Je.shape[0] + 1 if prepared is None else prepared.n_vertices,
            **level_data,
        )

    def _assumptions(self, plant, setup, validity):
        jb = setup.bounds
        out = []
        lim = plant.limits
        inside = (
            jb.u_box is not None
            and lim is not None
            and bool(np.all(jb.u_box[0] >= lim.u_min))
            and bool(np.all(jb.u_box[1] <= lim.u_max))
        )
        if jb.u_box is None:
            note = (
                f"J_u is frozen at u_ref = {np.round(plant.u_ref, 6).tolist()} while u moves "
                "(no input box: region.u_box is None)"
            )
            if _ju_varies_with_u(plant, setup.region):
                note += (
                    "; J_u of this plant varies with u, so this certifies the frozen-J_u model "
                    "f(e, u_ref) + J_u(u_ref)(u - u_ref), not the plant itself: give an input box (u_box) "
                    "to cover the plant"
                )
            note += _je_note(plant, setup.region)
            out.append(note)
        else:
            ub = " x ".join(f"[{a:.6g}, {b:.6g}]" for a, b in zip(*jb.u_box))
            out.append(
                f"u(t) stays in the input box {ub} over which J_u is covered (not implied by the certificate: u is the "
                "integral of K s)"
                + ("; the box lies inside the magnitude limits, so no magnitude limit is active" if inside else "")
            )
        out.extend(jb.assumptions)
        out.extend(setup.polytope.assumptions)
        if validity is None:
            out.append("the trajectory stays in the region")
        else:
            out.append(
                "the trajectory stays in the region: guaranteed while s(0)^T P s(0) + gamma^2 int||dw/dt||^2 < "
                f"rho = {validity.rho:.6g} (validity region)"
            )
            if validity.uncovered_axes:
                out.append(
                    f"the error axes {', '.join(validity.uncovered_axes)} (not determined by s) stay in the region"
                )
        if not inside:
            out.append("no actuator magnitude limit is active")
        if validity is None or not validity.rates_covered:
            out.append("no actuator rate limit is active")
        return tuple(out)

    def _result(self, plant, gains, region, setup, *, feasible, reason, P=None, gamma=None, validity=None, **fields):
        details = dict(fields.pop("details", {}))
        details["bounds"] = setup.bounds.to_dict()
        poly = setup.polytope
        details["polytope"] = poly.to_dict()
        details["seconds"] = time.perf_counter() - setup.t0
        if validity is not None:
            details["validity"] = validity.to_dict()
        base = dict(
            L=np.nan,
            S=np.nan,
            M=np.nan,
            R=np.nan,
            level=self.name,
            convention="theorem",
            alpha0=setup.alpha0,
            alpha_sup=float(setup.alpha_grid.max()),
            M_method="",
            K=gains,
            region=region,
            plant=plant.name,
            u_ref=tuple(plant.u_ref.tolist()),
            n_points=setup.n_points,
            vertices=None if poly.sampled else poly.vertices,
        )
        base.update(fields)
        eps = base.pop("eps", None)
        return Certificate(
            feasible=feasible,
            gamma=gamma if feasible else None,
            P=P if feasible else None,
            eps=eps if feasible else None,
            reason=reason + poly.norm_note(),
            assumptions=self._assumptions(plant, setup, validity),
            validity=validity,
            details=details,
            caveat=_sampled_caveat(setup.bounds),
            **base,
        )

    def _checked_result(self, plant, gains, region, setup, P, gamma, *, what, reason, **fields):
        """The certificate of a closed-form storage: ``(P, gamma)`` verified on the polytope, with its validity region.

        ``what`` names P in the failure reason; ``reason`` is the success reason; ``fields``
        (with ``details`` and ``P_tilde``) go to :meth:`_result` either way.
        """
        poly = setup.polytope
        g, chk = verified_gamma(P, gamma, poly.vertices, setup.G, poly.residual, residual_matrix=poly.residual_matrix)
        check = {"ok": bool(chk.ok), "worst_eig": chk.worst_eig, "tolerance": chk.tolerance, "p_min_eig": chk.p_min_eig}
        fields["details"]["storage_check"] = check
        if g is None:
            return self._result(
                plant,
                gains,
                region,
                setup,
                feasible=False,
                reason=_check_failed_reason(what, check, fields["P_tilde"]),
                **fields,
            )
        check["gamma_bump"] = g / gamma - 1.0
        validity = validity_region(plant, gains, region, P, g, include_rates=self.include_rates)
        return self._result(
            plant,
            gains,
            region,
            setup,
            feasible=True,
            P=P,
            gamma=g,
            validity=validity,
            eps=2.0,
            reason=reason,
            **fields,
        )


def _sample_jacobians(jb, plant, rows=slice(None)):
    """``J_e``, ``J_u`` at the bounding grid's samples ``rows`` (all by default)."""
    n, m = plant.n, plant.m
    vals = jb.samples["values"][rows]
    return vals[:, : n * n].reshape(-1, n, n), vals[:, n * n :].reshape(-1, n, m)


# JacobianBounds depend only on the plant, the region (with its input box and samples), u_ref and
# the bound options, not on K, and so does the J_u probe: certifying many gains on one region reuses
# them. Keyed weakly on the plant object, so a plant that is garbage-collected takes its entries with it.
def _bounds_key(plant, region, method, options):
    ub = None if region.u_box is None else (region.u_box[0].tobytes(), region.u_box[1].tobytes())
    return (
        region.lo.tobytes(),
        region.hi.tobytes(),
        tuple(region.samples),
        ub,
        plant.u_ref.tobytes(),
        plant.integral_outputs.tobytes(),
        method,
        options,
    )


def _cached_bounds(plant, region, method, options):
    return _per_plant_cached(
        plant,
        "bounds",
        _bounds_key(plant, region, method, options),
        lambda: jacobian_bounds(
            plant,
            region,
            method=method,
            partition=options.partition,
            u_samples=options.u_samples,
            safety=options.safety,
            interval_budget=options.interval_budget,
        ),
    )
