"""Arm motion: an OMPL path in the iiwa's joint space, straight Cartesian segments and
Toppra time parametrisation.

``plan_joint_path``: OMPL (RRT-Connect by default) in a 7-D ``RealVectorStateSpace`` bounded
by the joint limits; a configuration is valid when every unfiltered robot pair of the planning
model (the robot against itself, the table and the perceived object) keeps ``clearance``
(Drake's SceneGraph signed distances); motions are checked every ``resolution`` rad (the
largest joint step). The path is shortcut by OMPL's simplifier and re-checked.

``cartesian_path``: the palm moves on a straight line between two poses (orientation by
slerp) through IK waypoints, each solved from the previous one.

``time_parametrize``: a cubic spline through the joint waypoints (densified so that it stays
close to the checked segments, then re-checked at the resolution), timed by Drake's
``Toppra`` within fractions of the iiwa's velocity and acceleration limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.optimization import Toppra
from pydrake.trajectories import PathParameterizedTrajectory, PiecewisePolynomial

from topo_drake.cell.reach import solve_ik
from topo_drake.planning.ompl_solver import start_query


@dataclass
class JointPath:
    """ok; waypoints (k,7) rad; reason; seconds; collision checks made."""

    ok: bool
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    reason: str = ""
    seconds: float = 0.0
    checks: int = 0


class Clearance:
    """Collision checks of the robot at joint configurations (counts its queries)."""

    def __init__(self, model, u, clearance: float, resolution: float, grasp: bool = False):
        self.model, self.u, self.clearance, self.resolution = (
            model,
            np.asarray(u, float),
            clearance,
            resolution,
        )
        self.grasp = grasp
        self.checks = 0

    def valid(self, q7) -> bool:
        self.checks += 1
        return self.model.min_distance(q7, self.u, self.grasp, cap=self.clearance) >= self.clearance

    def motion_free(self, qa, qb) -> bool:
        """Every configuration on the segment qa -> qb, spaced at most ``resolution`` rad in
        each joint, valid (qa excluded)."""
        qa, qb = np.asarray(qa, float), np.asarray(qb, float)
        n = max(1, int(np.ceil(np.abs(qb - qa).max() / self.resolution)))
        return all(self.valid(qa + (qb - qa) * t) for t in np.arange(1, n + 1) / n)

    def path_free(self, waypoints) -> bool:
        return all(self.motion_free(a, b) for a, b in zip(waypoints[:-1], waypoints[1:]))


def plan_joint_path(model, q_start, q_goal, u, settings, seed: int) -> JointPath:
    """A collision-free joint path q_start -> q_goal (7,) with the hand at pre-shape u.

    settings: scenario ``ArmPlanner``. seed: OMPL's random seed.
    """
    import ompl.base as ob
    import ompl.geometric as og

    t0 = time.perf_counter()
    checker = Clearance(model, u, settings.clearance, settings.resolution)
    if not checker.valid(q_start):
        return JointPath(False, reason="start configuration in collision", seconds=time.perf_counter() - t0)
    if not checker.valid(q_goal):
        return JointPath(False, reason="goal configuration in collision", seconds=time.perf_counter() - t0)
    if checker.motion_free(q_start, q_goal):
        return JointPath(True, np.array([q_start, q_goal]), "", time.perf_counter() - t0, checker.checks)
    start_query(seed)
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    for k in range(7):
        bounds.setLow(k, float(model.q_lower[k]))
        bounds.setHigh(k, float(model.q_upper[k]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    def as_array(s):
        return np.array([s[k] for k in range(7)])

    si.setStateValidityChecker(lambda s: checker.valid(as_array(s)))
    extent = space.getMaximumExtent()
    si.setStateValidityCheckingResolution(settings.resolution / extent)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    start, goal = space.allocState(), space.allocState()
    for k in range(7):
        start[k], goal[k] = float(q_start[k]), float(q_goal[k])
    pdef.setStartAndGoalStates(start, goal)
    planners = {"rrtconnect": og.RRTConnect, "rrt": og.RRT, "prm": og.PRM}
    algo = planners[settings.planner](si)
    algo.setProblemDefinition(pdef)
    algo.setup()
    deadline = time.perf_counter() + settings.time_budget
    algo.solve(ob.PlannerTerminationCondition(lambda: time.perf_counter() >= deadline))
    if not pdef.hasExactSolution():
        algo.clear()
        return JointPath(
            False,
            reason=f"OMPL found no path in {settings.time_budget:g} s",
            seconds=time.perf_counter() - t0,
            checks=checker.checks,
        )
    path = pdef.getSolutionPath()
    simplifier = og.PathSimplifier(si)
    simplifier.reduceVertices(path)
    simplifier.ropeShortcutPath(path)
    waypoints = np.array([as_array(path.getState(k)) for k in range(path.getStateCount())])
    algo.clear()
    if not checker.path_free(waypoints):
        return JointPath(
            False,
            waypoints,
            "the simplified path failed the re-check",
            time.perf_counter() - t0,
            checker.checks,
        )
    return JointPath(True, waypoints, "", time.perf_counter() - t0, checker.checks)


def cartesian_path(model, q_start, X_start, X_end, u, settings, steps: int, grasp: bool = False):
    """IK waypoints (steps+1, 7) of the palm moving on the straight line X_start -> X_end
    (orientation by slerp), each solved from the previous; (waypoints, reason) with waypoints
    None when a waypoint has no solution."""
    X_start, X_end = RigidTransform(X_start), RigidTransform(X_end)
    qa = X_start.rotation().ToQuaternion()
    qb = X_end.rotation().ToQuaternion()
    out = [np.asarray(q_start, float)]
    for t in np.arange(1, steps + 1) / steps:
        p = (1 - t) * X_start.translation() + t * X_end.translation()
        X = RigidTransform(qa.slerp(t, qb), p)
        res = solve_ik(model, X, u, settings, [out[-1]], grasp=grasp)
        if not res.ok:
            return None, f"straight line at {t:.2f}: {res.reason}"
        out.append(res.q)
    return np.array(out), ""


def _densify(waypoints: np.ndarray, max_step: float) -> np.ndarray:
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        out += [a + (b - a) * t for t in np.arange(1, n + 1) / n]
    return np.array(out)


def time_parametrize(
    model,
    waypoints,
    velocity_scale: float,
    acceleration_scale: float,
    gridpoints: int = 200,
    checker: Clearance | None = None,
    max_step: float = 0.15,
):
    """A trajectory (Drake Trajectory, 7 rows, rad) through joint waypoints (k,7), at rest at
    both ends, within velocity_scale * v_max and acceleration_scale * a_max of the iiwa.

    The path is a cubic spline with zero end velocities through the waypoints densified to
    joint steps of at most ``max_step`` rad, in a path parameter s in [0, 1] proportional to
    the joint-space arc length; when ``checker`` is given and the spline leaves the checked
    segments' clearance, the piecewise-linear path is used instead. Toppra then finds the
    fastest s(t) within the limits.
    """
    W = _densify(np.asarray(waypoints, float), max_step)
    if len(W) < 2 or np.abs(W[-1] - W[0]).max() < 1e-9 and len(W) == 2:
        W = np.array([W[0], W[0] + 1e-6])
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    W = W[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
    s = s / s[-1]
    if len(W) >= 3:
        path = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(s, W.T, np.zeros(7), np.zeros(7))
        if checker is not None:
            samples = path.vector_values(np.linspace(0, 1, max(50, 8 * len(W)))).T
            if not checker.path_free(samples):
                path = PiecewisePolynomial.FirstOrderHold(s, W.T)
    else:
        path = PiecewisePolynomial.FirstOrderHold(s, W.T)
    grid = Toppra.CalcGridPoints(path, _grid_options(gridpoints))
    toppra = Toppra(path, model.arm_plant, grid)
    toppra.AddJointVelocityLimit(-velocity_scale * model.v_max, velocity_scale * model.v_max)
    toppra.AddJointAccelerationLimit(-acceleration_scale * model.a_max, acceleration_scale * model.a_max)
    s_of_t = toppra.SolvePathParameterization()
    if s_of_t is None:
        raise RuntimeError("Toppra found no time parametrisation")
    return PathParameterizedTrajectory(path, s_of_t)


def _grid_options(n: int):
    from pydrake.multibody.optimization import CalcGridPointsOptions

    opt = CalcGridPointsOptions()
    opt.min_points = int(n)
    return opt
