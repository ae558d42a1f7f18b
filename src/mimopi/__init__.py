"""mimopi: certified γ-dissipativity and tuning of coupled MIMO-PI controllers.

Data flows one way: plant -> closed loop -> indices -> certificate -> tuner.
"""

from .certify import Certificate, CertificateLevel, LyapunovLevel, PaperLevel, certify
from .closedloop import closed_loop_matrix, disturbance_matrix, velocity_form
from .gains import PIGains
from .indices import Field, attractor_index, dissipativity_width, pointwise_index, robust_rate
from .limits import Limits
from .linalg import spectral_abscissa, transient_constant
from .plant import Plant
from .region import Box
from . import disturbances
from .simulate import DissipationCheck, Metrics, Trajectory, check_dissipation, metrics, simulate

from .batch import BatchCertifier, CertificateBatch, certify_many
from .pareto import ParetoSweep, pareto_sweep
from .tune import TuneResult, tune
from .certify import LMILevel
from .bounds import JacobianBounds, jacobian_bounds
from .validity import ValidityRegion, validity_region
from .falsify import FalsificationResult, FalsificationRun, falsify

__version__ = "0.1.0"

__all__ = [
    "Plant",
    "PIGains",
    "Limits",
    "Box",
    "closed_loop_matrix",
    "velocity_form",
    "disturbance_matrix",
    "spectral_abscissa",
    "transient_constant",
    "pointwise_index",
    "Field",
    "dissipativity_width",
    "robust_rate",
    "attractor_index",
    "certify",
    "Certificate",
    "CertificateLevel",
    "PaperLevel",
    "LyapunovLevel",
    "__version__",
    "simulate",
    "Trajectory",
    "metrics",
    "Metrics",
    "check_dissipation",
    "DissipationCheck",
    "disturbances",
    "LMILevel",
    "JacobianBounds",
    "jacobian_bounds",
    "ValidityRegion",
    "validity_region",
]
__all__ += ["certify_many", "BatchCertifier", "CertificateBatch", "tune", "TuneResult", "pareto_sweep", "ParetoSweep"]
__all__ += ["falsify", "FalsificationResult", "FalsificationRun"]
