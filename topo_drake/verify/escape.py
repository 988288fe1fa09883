"""Escape search: can the object move 0.5 m away from the fixed hand without penetrating it?

Caging means the object cannot move arbitrarily far without penetrating the hand. The hand
is frozen at the hypothesis's final configuration (palm pose and closed joints after
auto-grasp); the object moves freely in SE(3); an OMPL planner (RRTConnect by default, BIT*
as an option) searches object poses, each checked by Drake (``QueryObject.HasCollisions``)
between the object's convex pieces and the hand's collision primitives. The search succeeds
(``found``: the object escaped) when the centroid reaches 0.5 m from where it started; it
gives up after the time budget (``no escape found``). The budget counts this process's CPU
time (``time.process_time``), so other jobs on a busy machine do not shorten the search.
The checks are ``verify.checker``'s (a bounding-sphere test first, then Drake).

Motion-validity resolution: OMPL's SE(3) distance here is |dx| + 2 r_obj d_SO3 (d_SO3 is the
half rotation angle, r_obj the object's radius about its centroid), which bounds how far any
point of the object moves along an interpolated motion. Motions are checked at poses
``RESOLUTION`` = 1.5 mm apart in that distance, so between two checks no point of the object
moves more than 1.5 mm: neither a 3 mm part of the hand nor one of the object can pass
through the other unseen.

Goal: the hand's sphere is the sphere about the hub (the mean of the primitives' origins)
that contains every primitive's circumsphere; the goal states are poses (seeded directions,
the start orientation) whose centroid lies 1 mm beyond that radius plus the object's radius,
so the object's sphere is clear of the hand's. From any such pose the straight line out from
the hub keeps it clear, so the search samples only a box around the hand's sphere, and a path
found is completed by that line to a centroid 0.5 m (``GOAL_DISTANCE``) from the start: the
escape the protocol asks for.

Start: where the final grasp penetrates the pieces (the controller allows 1 mm; a grasp
planned from a view may reach up to ``MAX_SHRINK`` into the true object), the object first
moves out of the hand by the smallest translation that frees it (``separating_shift``: the
contacts' normals and depths, linearised and re-checked, plus 0.1 mm), at most MAX_SHRINK; the
result says how far (``start_shift``). Where no such translation frees it (it is pressed from
opposite sides), every piece is eroded by the depth plus 0.1 mm instead (its faces moved
inwards; a piece thinner than that vanishes) and the result says by how much (``shrunk_by``).
The shift keeps the object's shape: erosion thins a bar pinched between two fingers by twice
the depth, which opens a gap between the bar and the far finger that the grasp does not leave.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.verify.checker import EscapeChecker, erode_piece

RESOLUTION = 0.0015  # m, largest motion of any object point between two collision checks
GOAL_DISTANCE = 0.5  # m
DEFAULT_BUDGET = 10.0  # s
PLANNERS = ("rrtconnect", "bitstar")
MAX_SHRINK = 0.002  # m, deeper start penetrations are reported, not eroded away
_SHRINK_MARGIN = 1e-4  # m
_GOAL_STATES = 16


@dataclass
class EscapeResult:
    """found: the object escaped; seconds: planning time (s); path_length: centroid path
    length (m) of the escape path (nan if none); path: object poses [x, y, z, qw, qx, qy, qz]
    (centroid, object frame) along it; shrunk_by: erosion of the pieces (m, 0 if none);
    start_shift: how far the object was moved out of the hand before the search (m, 0 if not);
    start_penetration: the deepest hand-piece penetration at the start (m); status: "escaped",
    "no escape found" or "start in collision"; planner; checks: collision checks made;
    cpu_seconds: the process's CPU time of the search (s), which other jobs on the machine
    do not inflate as they do ``seconds``."""

    found: bool
    seconds: float
    path_length: float
    path: list = field(default_factory=list)
    shrunk_by: float = 0.0
    start_penetration: float = 0.0
    start_shift: float = 0.0
    status: str = ""
    planner: str = "rrtconnect"
    checks: int = 0
    cpu_seconds: float = 0.0

    def to_dict(self, with_path: bool = False) -> dict:
        out = {
            "found": self.found,
            "seconds": self.seconds,
            "path_length": self.path_length,
            "status": self.status,
            "shrunk_by": self.shrunk_by,
            "start_penetration": self.start_penetration,
            "start_shift": self.start_shift,
            "planner": self.planner,
            "checks": self.checks,
            "cpu_seconds": self.cpu_seconds,
        }
        if with_path:
            out["path"] = self.path
        return out


def prepare_checker(hand_shapes, pieces, centroid) -> tuple[EscapeChecker, float, float, np.ndarray]:
    """(checker, start penetration (m), erosion (m), start shift (3,) m) when the start
    penetrates the hand by at most MAX_SHRINK: the object moved out of the hand
    (``EscapeChecker.separating_shift``), else its pieces eroded (see the module doc)."""
    checker = EscapeChecker(hand_shapes, pieces, centroid)
    depth = checker.penetration()
    none = np.zeros(3)
    if depth <= 0.0 or depth > MAX_SHRINK:
        return checker, depth, 0.0, none
    shift = checker.separating_shift(MAX_SHRINK, _SHRINK_MARGIN)
    if shift is not None:
        return checker, depth, 0.0, shift
    shrink = depth + _SHRINK_MARGIN
    eroded = [e for e in (erode_piece(p, shrink) for p in pieces) if e is not None]
    if not eroded:
        return checker, depth, 0.0, none
    return EscapeChecker(hand_shapes, eroded, centroid), depth, shrink, none


def check_escape_parameters(planner: str, budget: float) -> None:
    """ParameterError for an unknown planner or a non-positive budget."""
    if planner not in PLANNERS:
        raise ParameterError(f"unknown escape planner {planner!r}; choose one of: {', '.join(PLANNERS)}")
    if not (np.isfinite(budget) and budget > 0):
        raise ParameterError(f"escape budget must be a positive number of seconds, got {budget}")


def search_escape(
    hand_shapes,
    pieces,
    centroid,
    budget: float = DEFAULT_BUDGET,
    seed: int = 0,
    planner: str = "rrtconnect",
    resolution: float = RESOLUTION,
) -> EscapeResult:
    """OMPL escape search of the object from the frozen hand.

    Args:
        hand_shapes: [(shape, X_WG)] of the hand (``hand_shapes_at``), object frame W.
        pieces: the object's convex pieces, list of (n_i,3) vertex arrays in W (m).
        centroid: (3,) the object's centroid in W (m).
        budget: planning limit in CPU seconds of this process. seed: OMPL's seed.
        planner: "rrtconnect" or "bitstar".
        resolution: largest motion of any object point between two checks (m).
    """
    import ompl.base as ob
    import ompl.geometric as og

    from topo_drake.planning.ompl_solver import set_state, start_query, state_arrays

    check_escape_parameters(planner, budget)
    t0, cpu0 = time.perf_counter(), time.process_time()
    checker, depth, shrink, shift = prepare_checker(
        hand_shapes, pieces, np.asarray(centroid, dtype=np.float64)
    )
    c = checker.centroid + shift  # the start: the centroid, moved out of the hand if it was in it
    q0 = np.array([1.0, 0.0, 0.0, 0.0])

    def result(found, status, path=()):
        length = (
            float(sum(np.linalg.norm(b[0] - a[0]) for a, b in itertools.pairwise(path)))
            if found
            else float("nan")
        )
        return EscapeResult(
            found,
            time.perf_counter() - t0,
            length,
            [[*map(float, x), *map(float, q)] for x, q in path],
            shrunk_by=shrink,
            start_penetration=depth,
            start_shift=float(np.linalg.norm(shift)),
            status=status,
            planner=planner,
            checks=checker.checks,
            cpu_seconds=time.process_time() - cpu0,
        )

    if not checker.valid(c, q0):
        return result(False, "start in collision")
    hub = checker._hub.copy()
    r_goal = checker.hub_reach + 0.001  # from the hub: the object's sphere clear of the hand's
    start_query(seed)  # before any OMPL object that owns a generator
    space = ob.SE3StateSpace()
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(min(hub[k] - r_goal, c[k]) - 0.05))
        bounds.setHigh(k, float(max(hub[k] + r_goal, c[k]) + 0.05))
    space.setBounds(bounds)
    space.setSubspaceWeight(1, 2.0 * checker.radius)  # SO(3) distance is the half angle
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(checker.valid_state)
    si.setStateValidityCheckingResolution(resolution / space.getMaximumExtent())
    si.setup()
    pdef = ob.ProblemDefinition(si)
    start = space.allocState()
    set_state(start, c, q0)
    pdef.addStartState(start)
    goals = ob.GoalStates(si)
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(_GOAL_STATES, 3))
    for d in dirs / np.linalg.norm(dirs, axis=1, keepdims=True):
        g = space.allocState()
        set_state(g, hub + r_goal * d, q0)
        goals.addState(g)
    pdef.setGoal(goals)
    if planner == "bitstar":
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(ob.Cost(float("inf")))  # the first path will do
        pdef.setOptimizationObjective(objective)
        algo = og.BITstar(si)
        algo.setStopOnSolnImprovement(True)
    else:
        algo = og.RRTConnect(si)
    algo.setProblemDefinition(pdef)
    algo.setup()
    deadline = cpu0 + budget
    algo.solve(ob.PlannerTerminationCondition(lambda: time.process_time() >= deadline))
    if not pdef.hasExactSolution():
        algo.clear()
        return result(False, "no escape found")
    path = pdef.getSolutionPath()
    states = [state_arrays(path.getState(k)) for k in range(path.getStateCount())]
    algo.clear()
    # clear of the hand's sphere: straight out from the hub to GOAL_DISTANCE from the start
    x_end, q_end = states[-1]
    out = (x_end - hub) / np.linalg.norm(x_end - hub)
    states.append((hub + out * (GOAL_DISTANCE + np.linalg.norm(hub - c) + 0.001), q_end))
    return result(True, "escaped", states)
