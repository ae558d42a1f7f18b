"""Certificate levels: each a small object with ``certify`` (one gain) and ``batch_kernel`` (many)."""

from ._base import CertificateLevel, LoopKernel
from ._kernel import ARRAY_FIELDS, BatchColumns, BatchKernel
from ._registry import LEVELS, make_level, register_level
from .lmi import LMILevel
from .lmi_pd import LMIPDLevel
from .lyapunov import LyapunovLevel
from .paper import PaperLevel
from .refined import RefinedPartition

__all__ = [
    "CertificateLevel",
    "PaperLevel",
    "LyapunovLevel",
    "LMILevel",
    "LMIPDLevel",
    "RefinedPartition",
    "LEVELS",
    "make_level",
    "register_level",
    "ARRAY_FIELDS",
    "BatchColumns",
    "BatchKernel",
    "LoopKernel",
]
