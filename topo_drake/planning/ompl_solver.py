"""OMPL in SE(3) for the open hand: output control, seeding, state glue, one planning query.

OMPL prints nothing unless ``configure_ompl_output(verbose=True)``. Every OMPL object of a
query is local to ``solve`` and freed on return, and OMPL's generator is seeded before the
first of them is created, so the same seed gives the same path.
"""

from __future__ import annotations

import atexit
import gc
import os
import sys
import time

import numpy as np

from topo_drake.poses import quaternion_angle
from topo_drake.registry import Registry

PLANNER_RANGE = 0.3  # m of hand displacement per tree extension (best of 0.08-1.0 on the chair)
BOUNDS_PAD = 0.1  # m, added around the object box and the poses for the palm-position bounds

#: OMPL geometric planners by the names the scenario and the API use (the first is the default).
PLANNERS = Registry("planner")
PLANNERS.register("rrtconnect", "ompl.geometric:RRTConnect")
PLANNERS.register("rrt", "ompl.geometric:RRT")
PLANNERS.register("rrtstar", "ompl.geometric:RRTstar")

_OMPL_STATE = {"verbose": False, "used": False, "guard": False}


def budget_clock() -> float:
    """The clock of the planners' time budgets: this process's CPU seconds, so that a busy
    machine (other processes on the cores) does not cut a search short."""
    return time.process_time()


def configure_ompl_output(verbose: bool = False) -> None:
    """OMPL's console output: its log lines and the bindings' exit-time leak warnings.

    Without ``verbose`` OMPL logs nothing (``LOG_NONE``) and, at interpreter exit, standard
    error is closed once OMPL has been used, so nanobind's leak report (printed during
    finalisation, after ``atexit``) never reaches the user; the planner frees its OMPL objects
    at the end of every query, so the report is normally empty anyway. With ``verbose`` OMPL
    logs at ``LOG_INFO`` and nothing is hidden.
    """
    import ompl.util as ou

    ou.setLogLevel(ou.LOG_INFO if verbose else ou.LOG_NONE)
    _OMPL_STATE["verbose"] = bool(verbose)
    if not _OMPL_STATE["guard"]:
        atexit.register(_hide_exit_leak_warnings)
        _OMPL_STATE["guard"] = True


def _hide_exit_leak_warnings() -> None:
    if _OMPL_STATE["verbose"] or not _OMPL_STATE["used"]:
        return
    gc.collect()
    try:
        sys.stderr.flush()
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 2)
        os.close(fd)
    except OSError:  # pragma: no cover - no stderr to hide
        pass


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's global generator (before any planner object is created).

    OMPL logs an error when reseeding after the first generator exists; the reseed still
    restarts the seed sequence, which is what makes the same seed give the same path.
    """
    import ompl.util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % 2_147_483_646 + 1)  # OMPL seeds are positive
    finally:
        ou.setLogLevel(level)


def start_query(seed: int) -> None:
    """Ready OMPL for one query: its output configured (once per process, see
    ``configure_ompl_output``), the process marked as an OMPL user (so that the exit-time
    leak warnings are hidden) and the global generator seeded with ``seed``."""
    _OMPL_STATE["used"] = True
    if not _OMPL_STATE["guard"]:
        configure_ompl_output(_OMPL_STATE["verbose"])
    _seed_ompl(seed)  # before any OMPL object that owns a generator


def state_arrays(state) -> tuple[np.ndarray, np.ndarray]:
    """(x (3,), quat wxyz (4,)) of an OMPL SE(3) state."""
    r = state.rotation()
    return (np.array([state.getX(), state.getY(), state.getZ()]), np.array([r.w, r.x, r.y, r.z]))


def set_state(state, x, quat) -> None:
    """Set an OMPL SE(3) state to the position x (3,) and quaternion quat (wxyz) (4,)."""
    state.setXYZ(float(x[0]), float(x[1]), float(x[2]))
    r = state.rotation()
    r.w, r.x, r.y, r.z = (float(c) for c in quat)


_MOTION_VALIDATOR_CLASS = None


def _motion_validator_class():
    """An ``ompl.base.MotionValidator`` subclass delegating to ``HandClearance.motion_free``
    (defined on first use, so that importing this module does not import OMPL)."""
    global _MOTION_VALIDATOR_CLASS
    if _MOTION_VALIDATOR_CLASS is None:
        import ompl.base as ob

        class ClearanceMotionValidator(ob.MotionValidator):
            def __init__(self, si, checker):
                super().__init__(si)
                self.checker = checker

            def checkMotion(self, s1, s2):  # noqa: N802 - OMPL API
                return self.checker.motion_free(*state_arrays(s1), *state_arrays(s2))

        _MOTION_VALIDATOR_CLASS = ClearanceMotionValidator
    return _MOTION_VALIDATOR_CLASS


def planning_bounds(checker, poses, pad: float = BOUNDS_PAD) -> tuple[np.ndarray, np.ndarray]:
    """Palm-position bounds (lo (3,), hi (3,)) m: the object box grown by the hand radius and
    all start/goal positions, padded by ``pad``."""
    P = np.array([x for x, _ in poses])
    lo = np.minimum(checker.box_lo - checker.radius, P.min(axis=0)) - pad
    hi = np.maximum(checker.box_hi + checker.radius, P.max(axis=0)) + pad
    return lo, hi


def solve(checker, starts, goals, planner: str, deadline: float, query_limit: int, seed: int):
    """Run the OMPL planner until a path, ``budget_clock() > deadline`` or
    ``checker.evaluations >= query_limit`` (cache hits count: the outcome does not depend on
    what earlier queries cached).

    Args:
        checker: ``HandClearance`` (validity, motions, hand radius, object box).
        starts, goals: lists of (x (3,), quat wxyz (4,)); all starts are roots, the goals a goal set.
        planner: a name of ``PLANNERS``. The palm positions stay inside ``planning_bounds``.

    Returns:
        The waypoint list [(x, quat), ...] or None.
    """
    import ompl.base as ob
    import ompl.geometric as og

    if budget_clock() >= deadline or checker.evaluations >= query_limit:
        return None
    start_query(seed)
    lo, hi = planning_bounds(checker, starts + goals)
    space = ob.SE3StateSpace()
    rb = ob.RealVectorBounds(3)
    for k in range(3):
        rb.setLow(k, float(lo[k]))
        rb.setHigh(k, float(hi[k]))
    space.setBounds(rb)
    space.setSubspaceWeight(1, 2.0 * checker.radius)  # SO(3) distance is the half angle
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.valid(*state_arrays(s)))
    validator = _motion_validator_class()(si, checker)
    si.setMotionValidator(validator)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    for x, q in starts:
        s = space.allocState()
        set_state(s, x, q)
        pdef.addStartState(s)
    goal_set = ob.GoalStates(si)
    for x, q in goals:
        g = space.allocState()
        set_state(g, x, q)
        goal_set.addState(g)
    pdef.setGoal(goal_set)
    if planner == "rrtstar":  # stop at the first path within 1.5x the straight distance
        objective = ob.PathLengthOptimizationObjective(si)
        d0 = min(
            np.linalg.norm(s[0] - g[0]) + 2 * checker.radius * quaternion_angle(s[1], g[1]) / 2
            for s in starts
            for g in goals
        )
        objective.setCostThreshold(ob.Cost(1.5 * float(d0)))
        pdef.setOptimizationObjective(objective)
    algo = PLANNERS.get(planner)(si)
    algo.setRange(PLANNER_RANGE)
    algo.setProblemDefinition(pdef)
    algo.setup()
    stop = ob.PlannerTerminationCondition(
        lambda: checker.evaluations >= query_limit or budget_clock() >= deadline
    )
    algo.solve(stop)
    if not pdef.hasExactSolution():
        return None
    path = pdef.getSolutionPath()
    # bounded, deterministic shortcutting (OMPL's simplifyMax costs 2-3x the planning)
    simplifier = og.PathSimplifier(si)
    simplifier.reduceVertices(path)
    simplifier.collapseCloseVertices(path)
    out = [state_arrays(path.getState(k)) for k in range(path.getStateCount())]
    algo.clear()
    return out
