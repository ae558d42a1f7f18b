"""mimopi: certified γ-dissipativity and tuning of coupled MIMO-PI controllers.

Data flows one way: plant -> closed loop -> bounds -> levels -> certificate ->
batch -> tuning, with simulation and falsification beside it and the CLI and
the report on top. Every public name is re-exported here; the modules behind
them are private (their layout may change), except the namespaces
:mod:`mimopi.examples`, :mod:`mimopi.disturbances`, :mod:`mimopi.plots` and
:mod:`mimopi.exceptions`.
"""

from . import disturbances, examples, exceptions, plots
from ._batch import BatchCertifier, CertificateBatch, certify_many

# levels area: the interchangeable parts of the sound levels (range methods, polytopes) and of batches (kernels)
# polytopes that keep the coupling of the Jacobian entries (issue 13): parameters declared, symbolic or found
from ._bounds import (
    AutoBounds,
    AutoPolytope,
    BoundMethod,
    BoxPolytope,
    GridBounds,
    IntervalBounds,
    JacobianBounds,
    ParameterisedPolytope,
    ParameterPolytope,
    Polytope,
    PolytopeMethod,
    SampledBounds,
    jacobian_bounds,
)
from ._certificate import Certificate
from ._certify import certify
from ._closedloop import closed_loop_matrix, disturbance_matrix, velocity_form

# plant scope: the input and state box a certificate implies through the plant equation
from ._closure import InputClosure, close_inputs
from ._falsification import (
    ChirpFamily,
    FalsificationCandidates,
    FalsificationFamily,
    FalsificationResult,
    FalsificationRun,
    HinfSinusoidFamily,
    InitialStateFamily,
    LinearWorstCaseFamily,
    MultisineFamily,
    PulsesFamily,
    falsify,
)
from ._gains import PIGains
from ._indices import Field, attractor_index, dissipativity_width, pointwise_index, robust_rate
from ._jacobian_parameters import JacobianParameters
from ._levels import (
    BatchColumns,
    BatchKernel,
    CertificateLevel,
    LMILevel,
    LMIPDLevel,
    LyapunovLevel,
    PaperLevel,
    RefinedPartition,
)
from ._limits import Limits
from ._linalg import get_kernels, set_kernels, spectral_abscissa, transient_constant
from ._plant import Plant
from ._region import Box
from ._report import reproduce

# the lmi level's vertex selection (issue 16): every vertex LMI in one solve, or an active set grown to all that bind
from ._sdp._vertices import ActiveSet, AllVertices, AutoVertices, VertexSelection

# simulation and falsification: integrators (batched ones too), anti-windup schemes, falsification families
from ._simulation import (
    RK4,
    AntiWindup,
    BackCalculation,
    BatchIntegrator,
    BatchRK,
    BatchRK4,
    DissipationCheck,
    Integrator,
    Metrics,
    NoAntiWindup,
    Segment,
    SegmentSolution,
    SolveIVP,
    Trajectory,
    TrajectoryBatch,
    check_dissipation,
    metrics,
    simulate,
    simulate_many,
)
from ._to_control import closed_loop_system

# tuning: the method and objective objects of tune()
from ._tuning import (
    DESearch,
    GridSearch,
    IteratedLMI,
    LMISynthesis,
    MaxDisturbanceBudget,
    MaxRobustRate,
    MinAttractorIndex,
    MinGamma,
    MinPlantGamma,
    MultiStart,
    NelderMead,
    ParetoSweep,
    PlantFront,
    TuneResult,
    TuningMethod,
    TuningObjective,
    pareto_sweep,
    plant_scope_front,
    tune,
)
from ._validity import ValidityRegion, validity_region
from ._verify_certificate import CertificateVerification, verify_certificate  # reliability (issue 18)
from ._version import __version__  # noqa: E402
from ._weights import Weights
from .exceptions import (
    ComputationError,
    InputError,
    InputTypeError,
    IntegrationError,
    MimopiError,
    PlantCodeError,
    SolverError,
)

__all__ = [
    # plant and its parts
    "Plant",
    "PIGains",
    "Limits",
    "Box",
    # closed loop and the paper's indices
    "velocity_form",
    "closed_loop_matrix",
    "disturbance_matrix",
    "closed_loop_system",
    "spectral_abscissa",
    "transient_constant",
    "pointwise_index",
    "Field",
    "dissipativity_width",
    "robust_rate",
    "attractor_index",
    # bounds, levels, certificates
    "JacobianBounds",
    "jacobian_bounds",
    "CertificateLevel",
    "PaperLevel",
    "LyapunovLevel",
    "LMILevel",
    "LMIPDLevel",
    "RefinedPartition",
    "certify",
    "Certificate",
    "Weights",
    "ValidityRegion",
    "validity_region",
    # plant scope: the input and state box a certificate implies
    "InputClosure",
    "close_inputs",
    # levels area: range methods, polytopes, batched kernels
    "BoundMethod",
    "AutoBounds",
    "IntervalBounds",
    "SampledBounds",
    "GridBounds",
    "PolytopeMethod",
    "BoxPolytope",
    "Polytope",
    "BatchKernel",
    "BatchColumns",
    "VertexSelection",
    "AllVertices",
    "ActiveSet",
    "AutoVertices",
    # polytopes that keep the coupling of the Jacobian entries (issue 13)
    "AutoPolytope",
    "ParameterPolytope",
    "ParameterisedPolytope",
    "JacobianParameters",
    # many gains, tuning
    "certify_many",
    "BatchCertifier",
    "CertificateBatch",
    "tune",
    "TuneResult",
    "pareto_sweep",
    "ParetoSweep",
    # tuning: the method and objective objects of tune()
    "TuningMethod",
    "DESearch",
    "MultiStart",
    "GridSearch",
    "NelderMead",
    "LMISynthesis",
    "IteratedLMI",
    "TuningObjective",
    "MinGamma",
    "MaxRobustRate",
    "MinAttractorIndex",
    "MaxDisturbanceBudget",
    "MinPlantGamma",
    "PlantFront",
    "plant_scope_front",
    # simulation and falsification
    "simulate",
    "Trajectory",
    "metrics",
    "Metrics",
    "check_dissipation",
    "DissipationCheck",
    "falsify",
    "FalsificationResult",
    "FalsificationRun",
    # simulation and falsification (area sim): integrators, anti-windup schemes, falsification families
    "Integrator",
    "Segment",
    "SegmentSolution",
    "SolveIVP",
    "RK4",
    "AntiWindup",
    "BackCalculation",
    "NoAntiWindup",
    "FalsificationFamily",
    "FalsificationCandidates",
    "LinearWorstCaseFamily",
    "HinfSinusoidFamily",
    "MultisineFamily",
    "PulsesFamily",
    "ChirpFamily",
    "InitialStateFamily",
    # batched simulation
    "simulate_many",
    "TrajectoryBatch",
    "BatchIntegrator",
    "BatchRK",
    "BatchRK4",
    # reliability (issue 18): re-verifying a certificate read from outside
    "verify_certificate",
    "CertificateVerification",
    # the report
    "reproduce",
    # kernels
    "get_kernels",
    "set_kernels",
    # exceptions
    "MimopiError",
    "InputError",
    "InputTypeError",
    "PlantCodeError",
    "ComputationError",
    "SolverError",
    "IntegrationError",
    # namespaces
    "disturbances",
    "examples",
    "exceptions",
    "plots",
    "__version__",
]
