"""Levels by name: what ``certify(..., level="lmi")`` looks up."""

from __future__ import annotations

from ..exceptions import InputError, InputTypeError
from ._base import CertificateLevel
from .lmi import LMILevel
from .lmi_pd import LMIPDLevel
from .lyapunov import LyapunovLevel
from .paper import PaperLevel

LEVELS = {"paper": PaperLevel, "lyapunov": LyapunovLevel, "lmi": LMILevel, "lmi-pd": LMIPDLevel}


def register_level(name, cls):
    """Make a level class (a :class:`CertificateLevel` subclass) available to :func:`certify` by name."""
    if not isinstance(name, str) or not name:
        raise InputTypeError(f"name: expected a non-empty string, got {name!r}")
    if not (isinstance(cls, type) and issubclass(cls, CertificateLevel)):
        raise InputTypeError(f"cls: expected a CertificateLevel subclass, got {cls!r}")
    LEVELS[name] = cls


def make_level(level="paper", convention="theorem", **options):
    """A level object from a name (or pass an existing level through).

    ``convention`` is passed to levels that have several (``cls.conventions``);
    the others take only ``"theorem"``.
    """
    if isinstance(level, CertificateLevel):
        return level
    if not isinstance(level, str) or level not in LEVELS:
        raise InputError(f"level: must be one of {', '.join(map(repr, LEVELS))}; got {level!r}")
    cls = LEVELS[level]
    several = len(cls.conventions) > 1
    if not several and convention != cls.conventions[0]:
        raise InputError(
            f"convention: level {level!r} has only the {cls.conventions[0]!r} convention, got {convention!r}"
        )
    try:
        return cls(convention=convention, **options) if several else cls(**options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise InputTypeError(
                f"options: level {level!r} does not take {str(exc).split('argument')[-1].strip()}"
            ) from None
        raise
