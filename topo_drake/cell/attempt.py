"""The arm's plan of one reachable hypothesis: an OMPL joint path from home to its pre-grasp,
the straight final approach to the grasp, the straight lift, each timed by Toppra.

``plan_attempt`` records on the ``results.Attempt`` what each step found (``plan``,
``planned``, ``reason``) and returns the timed segments, or None when a step fails: no joint
path, a straight line without IK solutions, or a final approach on which the open hand meets
the seen object before the last ``grasps.FREE_END`` of the line.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform

from topo_drake.cell.grasps import FREE_END, approach_blocked, pregrasp_pose
from topo_drake.cell.motion import Clearance, cartesian_path, plan_joint_path, time_parametrize
from topo_drake.poses import as_pose


def plan_attempt(model, a, scenario, hand, seed: int):
    """Plan the reachable attempt ``a`` (its IK solutions ``a._pre_q``, ``a._u_open``) in the
    planning model ``model`` with the cell scenario's planner, reach and timing settings.

    seed: OMPL's seed (the pick passes its seed plus the attempt's rank). Returns the three
    timed segments (Drake trajectories of the 7 iiwa joints: to the pre-grasp, the final
    approach, the lift) or None; ``a.plan`` holds the joint path, the straight lines and the
    segment durations (s), ``a.reason`` why planning failed.
    """
    sc = scenario
    X_grasp = as_pose(a.pose)
    u_open = a._u_open
    path = plan_joint_path(model, model.home, a._pre_q, u_open, sc.planner, seed)
    a.plan = {
        "joint_path": {
            "ok": path.ok,
            "reason": path.reason,
            "waypoints": path.waypoints.tolist(),
            "seconds": path.seconds,
            "checks": path.checks,
        }
    }
    segments = None
    if not path.ok:
        a.plan["reason"] = f"joint path: {path.reason}"
    else:
        segments = _straight_and_timed(model, a, sc, hand, path, X_grasp, u_open)
    a.planned = segments is not None
    if not a.planned:
        a.reason = a.plan["reason"]
    return segments


def _straight_and_timed(model, a, sc, hand, path, X_grasp, u_open):
    approach, why = cartesian_path(
        model,
        a._pre_q,
        pregrasp_pose(X_grasp, hand, sc.reach.standoff),
        X_grasp,
        u_open,
        sc.reach,
        sc.reach.approach_steps,
        grasp=True,
    )
    if approach is None:
        a.plan["reason"] = f"final approach: {why}"
        return None
    X_lift = RigidTransform(X_grasp.rotation(), X_grasp.translation() + [0, 0, sc.execution.lift])
    lift, why_lift = cartesian_path(
        model,
        approach[-1],
        X_grasp,
        X_lift,
        np.asarray(a.u),
        sc.reach,
        sc.reach.approach_steps,
        grasp=True,
    )
    blocked = approach_blocked(
        model, approach, u_open, sc.planner.clearance, sc.planner.resolution, FREE_END / sc.reach.standoff
    )
    if blocked is not None:
        a.plan["reason"] = f"final approach: the open hand meets the seen object at {blocked:.2f} of the line"
        return None
    if lift is None:
        a.plan["reason"] = f"lift: {why_lift}"
        return None
    tm = sc.timing
    checker = Clearance(model, u_open, sc.planner.clearance, sc.planner.resolution)
    segments = [
        time_parametrize(
            model, path.waypoints, tm.velocity_scale, tm.acceleration_scale, tm.gridpoints, checker
        ),
        time_parametrize(model, approach, tm.approach_velocity_scale, tm.acceleration_scale, tm.gridpoints),
        time_parametrize(model, lift, tm.lift_velocity_scale, tm.acceleration_scale, tm.gridpoints),
    ]
    a.plan.update(
        {
            "approach": approach.tolist(),
            "lift": lift.tolist(),
            "durations": [s.end_time() for s in segments],
        }
    )
    return segments
