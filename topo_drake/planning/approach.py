"""Approach planning of the open hand to a pre-grasp pose facing segment i (OMPL, SE(3)).

Beyond the paper, which asks for "a planning framework such as rapidly exploring random
trees" in its conclusion: ``rrt_approach`` plans the open hand (a rigid body in the target's
pre-shape, ``start.start_u``) in SE(3) with OMPL from the heuristic start, or other starts on
the 50 cm sphere around M_i, to a pre-grasp pose facing the segment (12-20 cm from M_i for the
Barrett hand, the goal region ``start.pregrasp_poses``); the grasp controller then starts at
the path's end. Validity is Drake's signed distance with a clearance margin
(``HandClearance``), motions are checked at 5 mm / 2 degrees or finer with
clearance-certified skipping (``HandClearance.motion_free``), OMPL's generator is seeded from
the seed (same seed, same path), and each query has a time budget (CPU seconds of this
process) and a deterministic budget of distance checks.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.constants import PLANNING_CLEARANCE
from topo_drake.errors import ParameterError
from topo_drake.planning import ompl_solver
from topo_drake.planning.clearance import DEFAULT_RESOLUTION, HandClearance, checker_for
from topo_drake.planning.ompl_solver import PLANNERS
from topo_drake.planning.start import (
    goal_start_poses,
    initial_configuration,
    pregrasp_poses,
    sphere_start_poses,
    start_u,
)
from topo_drake.planning.straight_line import approach_obstruction
from topo_drake.poses import pose_arrays

DEFAULT_TIME_BUDGET = 2.0  # CPU s per approach query
MAX_GOALS = 8  # collision-free pre-grasp poses handed to the planner (in preference order)
MAX_SPHERE_STARTS = 6  # collision-free sphere starts handed to the planner
#: Signed-distance queries the planner may spend per second of budget: a deterministic limit that
#: binds before the wall clock on an unloaded machine (~0.3 ms a query), so that the same seed
#: gives the same outcome; the CPU-time budget (``ompl_solver.budget_clock``) stays as the hard limit.
CHECKS_PER_SECOND = 1500
HEURISTIC_BUDGET_SHARE = 0.5  # of the time budget for the heuristic start before sphere starts


@dataclass
class ApproachResult:
    """An approach path of the open hand, or why there is none.

    ok: a collision-free path was found. reason: "" or why not. start_q, goal_q: plant
    positions (nq,) of the chosen start and pre-grasp pose (None when not found);
    path: waypoints as plant positions, list of (nq,) arrays from start_q to goal_q, consecutive
    waypoints joined by linear translation + slerp rotation of the palm (``interpolate_poses``);
    path_poses: the same waypoints as palm poses [x, y, z, qw, qx, qy, qz] (m);
    planning_seconds: wall time of the query; start_kind: "heuristic" (the paper's start) or
    "sphere" (another start on the start sphere around M_i, ``Hand.start_distance``); method: "direct" (the
    straight motion was free) or the OMPL planner name; straight_line_blocked: the paper's
    straight-line test at the heuristic start (None = free, else the hit's distance from M_i, m);
    checks: poses near the object evaluated (Drake signed-distance queries or their cache hits;
    deterministic, unlike the query count); path_length: palm-origin travel (m).
    """

    ok: bool
    reason: str = ""
    start_q: np.ndarray | None = None
    goal_q: np.ndarray | None = None
    path: list = field(default_factory=list)
    path_poses: list = field(default_factory=list)
    planning_seconds: float = 0.0
    start_kind: str = "heuristic"
    method: str = ""
    straight_line_blocked: float | None = None
    checks: int = 0
    path_length: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready copy (arrays as lists)."""
        tolist = lambda a: None if a is None else [float(x) for x in a]  # noqa: E731
        return {
            "ok": self.ok,
            "reason": self.reason,
            "start_q": tolist(self.start_q),
            "goal_q": tolist(self.goal_q),
            "path": [tolist(q) for q in self.path],
            "path_poses": [list(map(float, p)) for p in self.path_poses],
            "planning_seconds": float(self.planning_seconds),
            "start_kind": self.start_kind,
            "method": self.method,
            "straight_line_blocked": self.straight_line_blocked,
            "checks": int(self.checks),
            "path_length": float(self.path_length),
        }


def check_planner_parameters(planner: str, time_budget: float, clearance: float, resolution) -> None:
    """Raise ParameterError for an unknown planner or a non-positive budget / resolution."""
    PLANNERS.check(planner)
    if not (np.isfinite(time_budget) and time_budget > 0):
        raise ParameterError(f"planning time budget must be a positive number of seconds, got {time_budget}")
    if not (np.isfinite(clearance) and clearance >= 0):
        raise ParameterError(f"clearance must be a finite non-negative distance in metres, got {clearance}")
    try:
        step, turn = (float(r) for r in resolution)
    except (TypeError, ValueError):
        raise ParameterError(f"resolution must be (metres, radians), got {resolution!r}") from None
    if not (np.isfinite(step) and step > 0 and np.isfinite(turn) and turn > 0):
        raise ParameterError(f"resolution must be two positive numbers (metres, radians), got {resolution!r}")


def _is_xq(p) -> bool:
    return isinstance(p, tuple) and len(p) == 2 and np.shape(p[0]) == (3,) and np.shape(p[1]) == (4,)


def _one_pose(p) -> tuple[np.ndarray, np.ndarray]:
    if _is_xq(p):
        x, q = np.asarray(p[0], float), np.asarray(p[1], float)
        return x, q / np.linalg.norm(q)
    return pose_arrays(p)


def _as_pose_list(poses) -> list:
    """A pose (RigidTransform, (4,4), 7-list, (x, quat) tuple) or a sequence of them -> list of
    (x (3,), quat wxyz (4,))."""
    from pydrake.math import RigidTransform

    single = isinstance(poses, RigidTransform) or _is_xq(poses)
    if not single and not isinstance(poses, (list, tuple)):
        single = True
    elif not single and poses and np.isscalar(poses[0]):
        single = True
    out = [_one_pose(p) for p in ([poses] if single else poses)]
    if not out:
        raise ParameterError("at least one start and one goal pose are needed")
    return out


def plan_approach(
    system,
    start,
    goal,
    *,
    planner: str = PLANNERS.default,
    time_budget: float = DEFAULT_TIME_BUDGET,
    clearance: float = PLANNING_CLEARANCE,
    resolution=DEFAULT_RESOLUTION,
    seed: int = 0,
    checker: HandClearance | None = None,
    start_kind: str = "heuristic",
    max_checks: int | None = None,
) -> ApproachResult:
    """A collision-free SE(3) path of the open hand from a start pose to a pre-grasp pose.

    The straight motion of each start-goal pair is tried first ("direct"); otherwise OMPL
    (RRTConnect by default; "rrt", "rrtstar") plans in SE(3) over palm positions inside
    ``ompl_solver.planning_bounds`` with all start poses as roots and the goal poses as a goal
    set, validity and motions from ``HandClearance`` (Drake signed distance with the clearance
    margin, motions at ``resolution``), OMPL's generator seeded from ``seed``, until
    ``max_checks`` signed-distance evaluations (default ``CHECKS_PER_SECOND * time_budget``) or
    ``time_budget`` seconds; the path is then simplified (OMPL's PathSimplifier: deterministic).
    The rotation subspace is weighted by 2 * hand radius so that SE(3) distances approximate
    the travel of the hand's farthest point (m).

    Args:
        system: ``GraspDiagram`` or ``HandScene`` with the object.
        start, goal: a pose (RigidTransform, (4,4), [x, y, z, qw, qx, qy, qz]) or a list.
        checker: reuse a ``HandClearance`` (its cache) across queries.

    Raises:
        ParameterError: unknown planner, non-positive budget or resolution, negative clearance.
    """
    check_planner_parameters(planner, time_budget, clearance, resolution)
    t0 = time.perf_counter()
    deadline = ompl_solver.budget_clock() + time_budget
    checker = checker or HandClearance(system, clearance, resolution)
    q_before = checker.evaluations
    starts, goals = _as_pose_list(start), _as_pose_list(goal)

    def result(ok, reason="", path=(), method="", s=None, g=None):
        path = list(path)
        length = float(sum(np.linalg.norm(b[0] - a[0]) for a, b in zip(path, path[1:])))
        return ApproachResult(
            ok=ok,
            reason=reason,
            start_q=None if s is None else checker.q(*s),
            goal_q=None if g is None else checker.q(*g),
            path=[checker.q(*p) for p in path],
            path_poses=[[*map(float, x), *map(float, q if q[0] >= 0 else -q)] for x, q in path],
            planning_seconds=time.perf_counter() - t0,
            start_kind=start_kind,
            method=method,
            checks=checker.evaluations - q_before,
            path_length=length,
        )

    starts = [s for s in starts if checker.valid(*s)]
    if not starts:
        return result(False, "start pose in collision")
    goals = [g for g in goals if checker.valid(*g)]
    if not goals:
        return result(False, "no collision-free pre-grasp pose")
    for s in starts:
        for g in goals:
            if checker.motion_free(*s, *g):
                return result(True, path=[s, g], method="direct", s=s, g=g)
            if ompl_solver.budget_clock() > deadline:
                return result(
                    False, f"the straight motions used up the {time_budget:g} s budget", method="direct"
                )
    if max_checks is None:
        max_checks = int(CHECKS_PER_SECOND * time_budget)
    path = ompl_solver.solve(
        checker, starts, goals, planner, deadline, checker.evaluations + max_checks, seed
    )
    if path is None:
        return result(
            False, f"{planner} found no path within {time_budget:g} s / {max_checks} checks", method=planner
        )
    return result(True, path=path, method=planner, s=path[0], g=path[-1])


def rrt_approach(
    system,
    target,
    surface,
    seed: int,
    planner: str = PLANNERS.default,
    time_budget: float = DEFAULT_TIME_BUDGET,
    clearance: float = PLANNING_CLEARANCE,
    resolution=DEFAULT_RESOLUTION,
) -> ApproachResult:
    """The approach of segment i: the paper's start, else other starts on the 50 cm sphere.

    1. The heuristic start (``start.initial_configuration``: 50 cm along -V_i1,
       facing M_i, the roll with positive windings) and the goal region ``pregrasp_poses``
       (the same orientation at 12-20 cm, turned in Pi_i about T_i), keeping the first ``MAX_GOALS``
       collision-free ones; ``plan_approach`` with half the budget.
    2. If that start is in collision or not connected: up to ``MAX_SPHERE_STARTS``
       collision-free starts on the 50 cm sphere as roots, with the rest of the budget: first
       those on the goals' own approach lines (``goal_start_poses``), then the seeded
       ``sphere_start_poses``.

    Args:
        system: ``GraspDiagram`` (its scene holds the object's collision geometry).
        target: ``SegmentTarget``. surface: trimesh of the filtered Delaunay boundary, for the
            paper's straight-line test recorded in ``straight_line_blocked``.
        seed: seeds OMPL (and the sphere directions). time_budget: s for the whole query.

    Returns:
        ApproachResult; the controller starts at ``goal_q``.
    """
    check_planner_parameters(planner, time_budget, clearance, resolution)
    t0 = time.perf_counter()
    c0 = ompl_solver.budget_clock()
    scene, hand = system.scene, system.scene.hand
    checker = checker_for(system, clearance, resolution, start_u(hand, target))
    queries0 = checker.evaluations
    q0, _ = initial_configuration(system, target)
    X0, _ = scene.pose_u_from(q0)
    R0 = X0.rotation().matrix()
    start = (np.asarray(X0.translation(), float), np.asarray(X0.rotation().ToQuaternion().wxyz(), float))
    blocked = approach_obstruction(surface, start[0], target, hand) if surface is not None else None
    goals = list(
        itertools.islice((g for g in pregrasp_poses(target, R0, hand) if checker.valid(*g)), MAX_GOALS)
    )
    kw = dict(planner=planner, clearance=clearance, resolution=resolution, checker=checker)

    def finish(res: ApproachResult) -> ApproachResult:
        res.planning_seconds = time.perf_counter() - t0
        res.straight_line_blocked = blocked
        res.checks = checker.evaluations - queries0
        return res

    if not goals:
        res = ApproachResult(ok=False, reason="no collision-free pre-grasp pose", start_q=q0)
        return finish(res)
    first = None
    if checker.valid(*start):
        first = plan_approach(
            system,
            [start],
            goals,
            time_budget=HEURISTIC_BUDGET_SHARE * time_budget,
            seed=seed,
            start_kind="heuristic",
            **kw,
        )
        if first.ok:
            return finish(first)
    remaining = time_budget - (ompl_solver.budget_clock() - c0)
    candidates = itertools.chain(
        goal_start_poses(target, goals, hand), sphere_start_poses(target, R0, hand, seed)
    )
    starts = list(itertools.islice((s for s in candidates if checker.valid(*s)), MAX_SPHERE_STARTS))
    if not starts or remaining <= 0:
        why = first.reason if first is not None else "start pose in collision"
        return finish(
            ApproachResult(
                ok=False,
                reason=f"{why}; no collision-free start on the sphere" if not starts else why,
                start_q=q0,
            )
        )
    second = plan_approach(
        system,
        starts,
        goals,
        time_budget=remaining,
        seed=seed + 1,
        start_kind="sphere",
        max_checks=int(CHECKS_PER_SECOND * (1.0 - HEURISTIC_BUDGET_SHARE) * time_budget),
        **kw,
    )
    if first is not None and not second.ok:
        second.reason = f"heuristic start: {first.reason}; sphere starts: {second.reason}"
    return finish(second)
