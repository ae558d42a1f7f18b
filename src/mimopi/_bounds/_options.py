"""The options of a bounding run (grid, cells, sampled-curvature safety, interval budget), validated once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_positive_float, as_positive_int
from ..exceptions import InputError, InputTypeError

#: Default points per input axis of the bounding grid (odd: the midpoint is a sample).
DEFAULT_U_SAMPLES = 11

#: Default number of sub-boxes of the interval evaluation.
DEFAULT_INTERVAL_BUDGET = 1024

#: Default cap on the vertices of the polytope (2**10).
DEFAULT_MAX_VERTICES = 1024

#: Cap on the parameterised polytope's vertices over all cells, by default: every cell of a partition keeps its
#: 2^r corners (the lmi level solves on an active set of them and checks all in numpy; 2^17 matrices of
#: order 6 are 38 MB), so a finer partition never loses parameters to the residual (partition=3 at r = 10:
#: 82 944 corners).
DEFAULT_MAX_PARAMETER_VERTICES = 2**17

#: Default size cap of the bounding grid.
DEFAULT_MAX_SAMPLES = 200_000


@dataclass(frozen=True)
class BoundOptions:
    """Validated options of :func:`mimopi.jacobian_bounds` (see there); hashable, so bounds can be cached on them."""

    partition: int | tuple = 1
    u_samples: int = DEFAULT_U_SAMPLES
    safety: float = 2.0
    interval_budget: int = DEFAULT_INTERVAL_BUDGET


def check_partition(partition):
    """``partition`` as an int >= 1 or a tuple of ints >= 1 (one per axis; the length is checked later)."""
    if isinstance(partition, bool):
        raise InputTypeError(f"partition: expected an int or one int per axis, got {partition!r}")
    if isinstance(partition, (int, np.integer)):
        return as_positive_int(int(partition), "partition")
    if isinstance(partition, (str, bytes)) or not hasattr(partition, "__iter__"):
        raise InputTypeError(f"partition: expected an int or one int per axis, got {partition!r}")
    out = []
    for x in partition:
        if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
            raise InputTypeError(f"partition: expected integers (cells per axis), got {x!r}")
        out.append(as_positive_int(int(x), "partition"))
    if not out:
        raise InputError("partition: expected at least one count")
    return tuple(out)


def check_bound_options(partition=1, u_samples=DEFAULT_U_SAMPLES, safety=2.0, interval_budget=DEFAULT_INTERVAL_BUDGET):
    """The options of :func:`mimopi.jacobian_bounds` as :class:`BoundOptions` (one-line errors naming the option)."""
    partition = check_partition(partition)
    u_samples = as_positive_int(u_samples, "u_samples", minimum=2)
    safety = as_positive_float(safety, "safety")
    if safety < 1:
        raise InputError(f"safety: must be >= 1, got {safety}")
    interval_budget = as_positive_int(interval_budget, "interval_budget")
    return BoundOptions(partition, u_samples, safety, interval_budget)
