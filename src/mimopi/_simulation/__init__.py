"""Simulation of the MIMO-PI loop with its actuators, and the dissipation check along a run."""

from ._batch_integrator import BatchIntegrator, BatchProblem
from ._dissipation import DissipationCheck, check_dissipation
from ._driver import simulate
from ._integrator import Integrator, Segment, SegmentSolution
from ._many import simulate_many
from ._metrics import Metrics
from ._options import DEFAULTS, METHODS, PRESETS, SOLVE_IVP_METHODS, as_integrator
from ._trajectory import Trajectory, metrics
from ._trajectory_batch import TrajectoryBatch
from .antiwindup import AntiWindup, BackCalculation, NoAntiWindup
from .batch_rk import BatchRK
from .batch_rk4 import BatchRK4
from .rk4 import RK4
from .solve_ivp import SolveIVP

__all__ = [
    "simulate",
    "simulate_many",
    "TrajectoryBatch",
    "BatchIntegrator",
    "BatchProblem",
    "BatchRK",
    "BatchRK4",
    "Trajectory",
    "metrics",
    "Metrics",
    "check_dissipation",
    "DissipationCheck",
    "Integrator",
    "Segment",
    "SegmentSolution",
    "SolveIVP",
    "RK4",
    "AntiWindup",
    "BackCalculation",
    "NoAntiWindup",
    "PRESETS",
    "METHODS",
    "SOLVE_IVP_METHODS",
    "DEFAULTS",
    "as_integrator",
]
