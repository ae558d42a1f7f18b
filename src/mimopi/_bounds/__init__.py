"""Jacobian bounds over a region and the polytopes of closed-loop matrices they span.

``_ranges/``: how the entry ranges are bounded (one class per method);
``_polytope`` and ``_parameter_polytope``: how a polytope is built from them (the box of the
entry ranges, or the corners of boxes of a few parameters found by ``_parameterisation``
with affine arithmetic, ``_forms``); ``_jacobian``: the driver
:func:`jacobian_bounds` and its result :class:`JacobianBounds`.
"""

from ._jacobian import BOUND_METHODS, EntryBound, JacobianBounds, jacobian_bounds
from ._options import (
    DEFAULT_INTERVAL_BUDGET,
    DEFAULT_MAX_PARAMETER_VERTICES,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MAX_VERTICES,
    DEFAULT_U_SAMPLES,
    BoundOptions,
    check_bound_options,
    check_partition,
)
from ._parameter_polytope import AutoPolytope, ParameterisedPolytope, ParameterPolytope, PreparedParameters
from ._polytope import BoxPolytope, CellBoxes, Polytope, PolytopeGroup, PolytopeMethod, PreparedPolytope
from ._ranges import AutoBounds, BoundMethod, EntryRanges, GridBounds, IntervalBounds, SampledBounds, as_bound_method

__all__ = [
    "BOUND_METHODS",
    "EntryBound",
    "JacobianBounds",
    "jacobian_bounds",
    "DEFAULT_INTERVAL_BUDGET",
    "DEFAULT_MAX_PARAMETER_VERTICES",
    "DEFAULT_MAX_SAMPLES",
    "DEFAULT_MAX_VERTICES",
    "DEFAULT_U_SAMPLES",
    "BoundOptions",
    "check_bound_options",
    "check_partition",
    "BoxPolytope",
    "AutoPolytope",
    "ParameterPolytope",
    "ParameterisedPolytope",
    "PreparedParameters",
    "CellBoxes",
    "Polytope",
    "PolytopeGroup",
    "PolytopeMethod",
    "PreparedPolytope",
    "AutoBounds",
    "BoundMethod",
    "EntryRanges",
    "GridBounds",
    "IntervalBounds",
    "SampledBounds",
    "as_bound_method",
]
