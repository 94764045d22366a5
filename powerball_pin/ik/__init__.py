"""Analytic inverse kinematics of the Powerball LWA 4P and its calibrated variants (thesis section 4.2).

``solve_ik(model, T)`` -> :class:`IKResult` (single pose, up to eight
solutions with topology codes of Table 4.3); ``solve_ik_batch(model, Ts)`` ->
:class:`BatchIKResult` ((N, 8, 6) joint angles with masks, vectorised).
"""

from .batch import BatchIKResult, analytic_batch
from .geometry import NominalGeometry, geometry_deviation, nearest_nominal_geometry, nominal_geometry
from .refine import POSITION_TOLERANCE, ROTATION_TOLERANCE
from .solver import IKResult, IKSolution, IKSolver, solve_ik, solve_ik_batch, solver_for
from .topology import TOPOLOGIES, branch_index, describe, topology_code

__all__ = [
    "POSITION_TOLERANCE",
    "ROTATION_TOLERANCE",
    "TOPOLOGIES",
    "BatchIKResult",
    "IKResult",
    "IKSolution",
    "IKSolver",
    "NominalGeometry",
    "analytic_batch",
    "branch_index",
    "describe",
    "geometry_deviation",
    "nearest_nominal_geometry",
    "nominal_geometry",
    "solve_ik",
    "solve_ik_batch",
    "solver_for",
    "topology_code",
]
