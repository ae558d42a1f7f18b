"""Range-bounding methods: interchangeable objects with one method, ``bound``; strings are aliases."""

from ..._validation import check_choice
from ...exceptions import InputTypeError
from ._base import SAMPLED_WAYS, BoundMethod, EntryRanges
from .auto import AutoBounds
from .grid import GridBounds
from .interval import IntervalBounds
from .sampled import SampledBounds

#: The string aliases of the range methods (``method="auto"`` is ``AutoBounds()``).
ALIASES = {"auto": AutoBounds, "interval": IntervalBounds, "sampled": SampledBounds, "grid": GridBounds}

#: Range-bounding methods by name.
BOUND_METHODS = tuple(ALIASES)


def as_bound_method(method, name="method"):
    """A :class:`BoundMethod` from a method object or its string alias (one-line errors naming ``name``)."""
    if isinstance(method, BoundMethod):
        return method
    if not isinstance(method, str):
        raise InputTypeError(
            f"{name}: expected one of {', '.join(map(repr, BOUND_METHODS))} or a BoundMethod, "
            f"got {type(method).__name__}"
        )
    return ALIASES[check_choice(method, name, BOUND_METHODS)]()


__all__ = [
    "BoundMethod",
    "EntryRanges",
    "SAMPLED_WAYS",
    "AutoBounds",
    "IntervalBounds",
    "SampledBounds",
    "GridBounds",
    "ALIASES",
    "BOUND_METHODS",
    "as_bound_method",
]
