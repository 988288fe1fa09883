"""How the hand reaches segment i of a loop.

- ``start``: the paper's start pose (50 cm along -V_i1, facing M_i, fingers in Pi_i), other
  starts on the start sphere and the pre-grasp goal region;
- ``straight_line``: the paper's straight-line obstruction test (``--approach straight``);
- ``clearance``: the open hand's clearance from the object (valid poses, free motions);
- ``approach``: OMPL approach planning (``--approach rrt``), with ``ompl_solver`` its OMPL glue.
"""

from topo_drake.planning.approach import (
    DEFAULT_TIME_BUDGET,
    ApproachResult,
    check_planner_parameters,
    plan_approach,
    rrt_approach,
)
from topo_drake.planning.clearance import (
    DEFAULT_RESOLUTION,
    HandClearance,
    clear_planning_caches,
    hand_radius,
)
from topo_drake.planning.ompl_solver import PLANNERS, configure_ompl_output
from topo_drake.planning.start import (
    GOAL_TILTS,
    facing_rotation,
    goal_start_poses,
    initial_configuration,
    pregrasp_poses,
    sphere_start_poses,
    start_axis,
    start_position,
    start_rotation,
)
from topo_drake.planning.straight_line import OBSTRUCTION_DISTANCE, straight_line_obstruction

__all__ = [
    "DEFAULT_RESOLUTION",
    "DEFAULT_TIME_BUDGET",
    "GOAL_TILTS",
    "OBSTRUCTION_DISTANCE",
    "PLANNERS",
    "ApproachResult",
    "HandClearance",
    "check_planner_parameters",
    "clear_planning_caches",
    "configure_ompl_output",
    "goal_start_poses",
    "hand_radius",
    "initial_configuration",
    "plan_approach",
    "pregrasp_poses",
    "rrt_approach",
    "facing_rotation",
    "sphere_start_poses",
    "start_axis",
    "start_position",
    "start_rotation",
    "straight_line_obstruction",
]
