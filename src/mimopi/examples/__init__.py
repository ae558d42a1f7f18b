"""Plants that ship with mimopi: the paper's UAV, a linear plant, rigid-body attitude, two MIMO
benchmarks from the literature (the quadruple-tank process, a two-link robot arm), and a nonlinear
test family of any size (for the benchmarks)."""

from . import uav
from .attitude import lqr_gains, rigid_body_attitude
from .linear import linear_plant
from .quadruple_tank import quadruple_tank
from .scalable import scalable_plant
from .two_link_arm import two_link_arm
from .uav import K0, K_STAR, REGIONS, TABLE1_LIMITS, uav_guidance

#: Built-in plants by CLI name.
BUILTIN_PLANTS = {
    "uav": uav_guidance,
    "attitude": rigid_body_attitude,
    "quadruple-tank": quadruple_tank,
    "two-link-arm": two_link_arm,
}

__all__ = [
    "uav",
    "uav_guidance",
    "K_STAR",
    "K0",
    "REGIONS",
    "TABLE1_LIMITS",
    "linear_plant",
    "rigid_body_attitude",
    "lqr_gains",
    "scalable_plant",
    "quadruple_tank",
    "two_link_arm",
    "BUILTIN_PLANTS",
]
