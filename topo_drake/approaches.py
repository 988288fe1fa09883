"""Approach modes: how the hand reaches segment i before the controller runs.

Each mode is a function ``fn(system, target, surface, q0, seed, hyp, blocked)`` registered in
``APPROACHES`` (the first is the default): it returns where the controller starts (plant
positions q (nq,)), or None with ``hyp.reason`` set when the start is rejected, and records
its path on the ``GraspHypothesis`` ``hyp``; ``blocked`` is the paper's straight-line test
at the heuristic start q0, with the fingers' own lines for a gripper that straddles the bar
(``planning.straight_line.approach_obstructions``: a tuple of ``Obstruction``, one per
blocked line; empty: free).

- ``rrt``: an OMPL path of the open hand to a pre-grasp pose (``planning.rrt_approach``);
- ``straight``: the paper's start pose, rejected when its straight line is blocked.

The planning modules (pydrake, OMPL) are imported when a mode runs, so that the command line
lists the names without loading them.
"""

from __future__ import annotations

from topo_drake.registry import Registry

APPROACHES = Registry("approach")


@APPROACHES.register("rrt")
def rrt_start(system, target, surface, q0, seed: int, hyp, blocked):
    """OMPL path of the open hand to a pre-grasp pose (``planning.rrt_approach``); the
    controller starts at its end."""
    from topo_drake.planning import rrt_approach  # pydrake, OMPL: heavy

    plan = rrt_approach(system, target, surface, seed=seed, **system.planner_options)
    hyp.approach_path = plan.path_poses
    hyp.planning_seconds = float(plan.planning_seconds)
    hyp.start_kind = plan.start_kind
    if not plan.ok:
        hyp.reason = f"no approach path: {plan.reason}"
        return None
    hyp.start_pose = list(plan.path_poses[0])
    return plan.goal_q


@APPROACHES.register("straight")
def straight_start(system, target, surface, q0, seed: int, hyp, blocked):
    """The paper's test: the controller starts at q0 unless the straight line is blocked or q0
    is in collision."""
    if blocked:
        from topo_drake.planning.straight_line import blocked_reason

        hyp.reason = blocked_reason(blocked)
        return None
    sd0 = system.signed_distance(q0, 0.0)
    if len(sd0.distances) and sd0.min_distance < 0:
        hyp.reason = "start pose in collision"
        return None
    return q0


def approach_start(system, target, surface, approach: str, q0, seed: int, hyp):
    """Where the controller starts (q (nq,)), or None with ``hyp.reason`` set (start rejected);
    the straight-line test is recorded for every approach mode."""
    from topo_drake.planning.straight_line import approach_obstructions  # pydrake: heavy

    x_start = system.scene.pose_u_from(q0)[0].translation()
    blocked = approach_obstructions(surface, x_start, target, system.hand)
    hyp.straight_line_accepted = not blocked
    return APPROACHES.get(approach)(system, target, surface, q0, seed, hyp, blocked)
