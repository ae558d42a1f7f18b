"""Tuning: the gains with the smallest certified gamma (a driver, one module per method)."""

from ._driver import METHODS, STRATEGIES, make_method, tune
from ._method import TuningMethod, TuningProblem
from ._objectives import (
    OBJECTIVES,
    PENALTY_UNCERTIFIED,
    PENALTY_UNSTABLE,
    PLANT_OBJECTIVES,
    MaxDisturbanceBudget,
    MaxRobustRate,
    MinAttractorIndex,
    MinGamma,
    MinPlantGamma,
    PlantScopeObjective,
    TuningObjective,
    make_objective,
    penalized_objective,
)
from ._pareto import ParetoSweep, pareto_front, pareto_sweep, widths
from ._plant_scope import PlantFront, PlantScopeBatch, PlantScopeCertifier, plant_scope_front
from ._rates import rate_limit_check
from ._result import TuneResult
from ._search import SearchMethod, default_bounds, ray_test
from ._space import SearchSpace
from ._structures import GainStructure, make_structure
from ._vertices import JacobianVertices, cell_vertices, jacobian_vertices, sound_jacobian_vertices, vertex_gamma
from .de import DESearch
from .grid import MAX_GRID, GridSearch
from .iterated_lmi import IteratedLMI
from .lmi_synthesis import LMISolution, LMISynthesis
from .multistart import MultiStart
from .nelder_mead import NelderMead

__all__ = [
    "tune",
    "TuneResult",
    "make_method",
    "METHODS",
    "STRATEGIES",
    "TuningMethod",
    "TuningProblem",
    "SearchMethod",
    "DESearch",
    "MultiStart",
    "GridSearch",
    "MAX_GRID",
    "NelderMead",
    "LMISynthesis",
    "LMISolution",
    "IteratedLMI",
    "SearchSpace",
    "ray_test",
    "cell_vertices",
    "TuningObjective",
    "MinGamma",
    "MaxRobustRate",
    "MinAttractorIndex",
    "PlantScopeObjective",
    "MaxDisturbanceBudget",
    "MinPlantGamma",
    "PLANT_OBJECTIVES",
    "PlantScopeBatch",
    "PlantScopeCertifier",
    "PlantFront",
    "plant_scope_front",
    "OBJECTIVES",
    "make_objective",
    "penalized_objective",
    "PENALTY_UNCERTIFIED",
    "PENALTY_UNSTABLE",
    "default_bounds",
    "rate_limit_check",
    "JacobianVertices",
    "jacobian_vertices",
    "sound_jacobian_vertices",
    "vertex_gamma",
    "ParetoSweep",
    "pareto_front",
    "pareto_sweep",
    "widths",
    "GainStructure",
    "make_structure",
]
