"""Reachability: the planning model of the cell and inverse kinematics of the iiwa.

``PlanningModel`` is what the robot knows: the iiwa with the hand (the directives of the
scenario), the table, and the perceived object (convex pieces of the surface the loops stage
built from the camera's points) welded to the world, on a continuous MultibodyPlant +
SceneGraph. Hand-hand pairs are filtered (the fingers' self-contact is the hand pipeline's
concern). Two contexts: ``context`` checks every robot pair; ``grasp_context`` also filters
the hand against the perceived object (at the grasp the fingers are meant to touch it).

``solve_ik`` is Drake's ``InverseKinematics`` for a palm pose: joint limits, a position and an
orientation constraint on the palm frame, ``MinimumDistanceLowerBoundConstraint`` against
the table and the object, the hand joints held at a given pre-shape, a small cost towards
the home configuration, solved from several initial guesses (home first, then seeded random
configurations within the joint limits).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, Convex, GeometrySet, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import SnoptSolver, SolverOptions
from pydrake.systems.framework import DiagramBuilder

from topo_drake.cell.station import add_cell_models
from topo_drake.hands import get_hand
from topo_drake.packages import configure_package_map

#: The iiwa body whose origin lies on the axes of joints 1 and 2 (the shoulder).
SHOULDER = "iiwa_link_2"


class PlanningModel:
    """The robot, the table and the perceived object for IK and collision checking.

    Args:
        scenario: CellScenario. pieces: convex pieces (list of (n,3) vertex arrays, world
        frame, m) of the perceived object, or empty.

    Attributes: plant, scene_graph, diagram, instances; hand (topo_drake Hand); palm (body);
    q_lower, q_upper (7,) iiwa joint limits (rad); v_max (7,) velocity limits (rad/s);
    a_max (7,) acceleration limits (rad/s^2); home (7,).
    """

    def __init__(self, scenario, pieces=()):
        self.scenario = scenario
        builder = DiagramBuilder()
        plant, sg = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        self.instances = add_cell_models(plant, scenario, sg)
        world = plant.world_body()
        self.object_ids = [
            plant.RegisterCollisionGeometry(
                world,
                RigidTransform(),
                Convex(np.ascontiguousarray(np.asarray(p).T), f"seen_{i}"),
                f"seen_{i}",
                ProximityProperties(),
            )
            for i, p in enumerate(pieces)
        ]
        plant.Finalize()
        self.plant, self.scene_graph = plant, sg
        self.diagram = builder.Build()
        self.hand = get_hand(scenario.hand)
        self.palm = plant.GetBodyByName(self.hand.palm_body, self.instances["hand"])
        robot = self.instances["robot"]
        self.robot_q = np.array(
            [
                plant.get_joint(j).position_start()
                for j in plant.GetJointIndices(robot)
                if plant.get_joint(j).num_positions() == 1
            ]
        )
        self.hand_q = np.array(
            [plant.GetJointByName(n, self.instances["hand"]).position_start() for n in self.hand.joint_names]
        )
        self.q_lower = plant.GetPositionLowerLimits()[self.robot_q]
        self.q_upper = plant.GetPositionUpperLimits()[self.robot_q]
        self.v_max = plant.GetVelocityUpperLimits()[self.robot_q]
        self.a_max = plant.GetAccelerationUpperLimits()[self.robot_q]
        self.home = np.asarray(scenario.home, float)
        self.arm_plant = _arm_plant(scenario)
        hand_ids = []
        for b in plant.GetBodyIndices(self.instances["hand"]):
            hand_ids += plant.GetCollisionGeometriesForBody(plant.get_body(b))
        self.hand_ids = hand_ids
        self.context = self.diagram.CreateDefaultContext()
        self.grasp_context = self.diagram.CreateDefaultContext()
        for ctx in (self.context, self.grasp_context):
            sg.collision_filter_manager(sg.GetMyMutableContextFromRoot(ctx)).Apply(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(hand_ids))
            )
        if self.object_ids:
            sg.collision_filter_manager(sg.GetMyMutableContextFromRoot(self.grasp_context)).Apply(
                CollisionFilterDeclaration().ExcludeBetween(
                    GeometrySet(hand_ids), GeometrySet(self.object_ids)
                )
            )

    # ------------------------------------------------------------------ coordinates
    def full_q(self, q7, u) -> np.ndarray:
        """Plant positions (nq,) from iiwa joints q7 (7,) and the hand's u (nu,) (rad)."""
        q = np.zeros(self.plant.num_positions())
        q[self.robot_q] = q7
        q[self.hand_q] = self.hand.joint_positions(u)
        return q

    def plant_context(self, grasp: bool = False):
        return self.plant.GetMyMutableContextFromRoot(self.grasp_context if grasp else self.context)

    def palm_pose(self, q7, u=None) -> RigidTransform:
        """X_WP of the palm at iiwa joints q7."""
        ctx = self.plant_context()
        self.plant.SetPositions(ctx, self.full_q(q7, self.hand.open_u if u is None else u))
        return self.plant.EvalBodyPoseInWorld(ctx, self.palm)

    def min_distance(self, q7, u, grasp: bool = False, cap: float = 0.1) -> float:
        """Smallest signed distance (m) between unfiltered pairs at (q7, u), capped at ``cap``."""
        root = self.grasp_context if grasp else self.context
        self.plant.SetPositions(self.plant.GetMyMutableContextFromRoot(root), self.full_q(q7, u))
        qo = self.scene_graph.get_query_output_port().Eval(self.scene_graph.GetMyContextFromRoot(root))
        d = [p.distance for p in qo.ComputeSignedDistancePairwiseClosestPoints(cap)]
        return float(min(d)) if d else float(cap)

    def workspace(self) -> tuple[np.ndarray, float]:
        """``workspace`` of this model's plant."""
        return workspace(self.plant, self.plant_context(), self.instances, self.hand)

    def seeds(self, n: int, rng) -> list[np.ndarray]:
        """The home configuration, then n - 1 random configurations within the joint limits."""
        out = [self.home.copy()]
        for _ in range(max(0, n - 1)):
            out.append(rng.uniform(self.q_lower, self.q_upper))
        return out


def workspace(plant, context, instances, hand) -> tuple[np.ndarray, float]:
    """(shoulder (3,), radius): every point the hand can touch lies within radius (m) of the
    shoulder (the origin of iiwa link 2): the distance from it to the farthest fingertip frame
    with the arm straight up and the fingers straight. Any plant of the cell's directives
    (``instances``: robot and hand model instances) and a context of it (its positions are
    changed)."""
    robot = instances["robot"]
    q = plant.GetPositions(context)
    for j in plant.GetJointIndices(robot):
        joint = plant.get_joint(j)
        q[joint.position_start() : joint.position_start() + joint.num_positions()] = 0.0
    for name, value in zip(hand.joint_names, hand.joint_positions(np.asarray(hand.u_lower, float))):
        q[plant.GetJointByName(name, instances["hand"]).position_start()] = value
    plant.SetPositions(context, q)
    shoulder = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(SHOULDER, robot)).translation()
    tips = [f for c in hand.control_curves for f in (c[0], c[-1])]
    radius = max(
        np.linalg.norm(
            plant.CalcPointsPositions(
                context,
                plant.GetFrameByName(f, instances["hand"]),
                np.zeros((3, 1)),
                plant.world_frame(),
            ).ravel()
            - shoulder
        )
        for f in tips
    )
    return shoulder, float(radius)


def _arm_plant(scenario):
    """The iiwa alone (the directives that add and weld the robot): Toppra's model, whose
    positions are the 7 joints."""
    from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
    from pydrake.multibody.plant import MultibodyPlant

    robot = scenario.robot
    mine = [
        d
        for d in scenario.directives
        if (d.add_model is not None and d.add_model.name == robot)
        or (d.add_weld is not None and d.add_weld.child.startswith(robot + "::"))
    ]
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    configure_package_map(parser.package_map())
    ProcessModelDirectives(ModelDirectives(directives=mine), plant, parser)
    plant.Finalize()
    return plant


@dataclass
class IkResult:
    """ok; q (7,) iiwa joints (rad) when ok; reason when not; the palm position error (m),
    orientation error (rad) and minimum distance (m) of the solution; seeds tried; seconds."""

    ok: bool
    q: np.ndarray | None = None
    reason: str = ""
    position_error: float = float("nan")
    orientation_error: float = float("nan")
    min_distance: float = float("nan")
    seeds_tried: int = 0
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "q": None if self.q is None else [float(x) for x in self.q],
            "reason": self.reason,
            "position_error": self.position_error,
            "orientation_error": self.orientation_error,
            "min_distance": self.min_distance,
            "seeds_tried": self.seeds_tried,
            "seconds": self.seconds,
        }


def _ik_program(model, ctx, X_WP, hand_values, settings, collision: bool):
    plant = model.plant
    ik = InverseKinematics(plant, ctx, with_joint_limits=True)
    q = ik.q()
    prog = ik.get_mutable_prog()
    prog.AddBoundingBoxConstraint(hand_values, hand_values, q[model.hand_q])
    tol = settings.position_tolerance
    p = X_WP.translation()
    ik.AddPositionConstraint(model.palm.body_frame(), np.zeros(3), plant.world_frame(), p - tol, p + tol)
    ik.AddOrientationConstraint(
        model.palm.body_frame(),
        RotationMatrix(),
        plant.world_frame(),
        X_WP.rotation(),
        settings.orientation_tolerance,
    )
    if collision:
        ik.AddMinimumDistanceLowerBoundConstraint(settings.min_distance, 0.05)
    prog.AddQuadraticErrorCost(0.01 * np.eye(len(model.robot_q)), model.home, q[model.robot_q])
    return prog, q


def solve_ik(model: PlanningModel, X_WP, u, settings, seeds, *, grasp: bool = False) -> IkResult:
    """The iiwa joints putting the palm at X_WP with the hand at pre-shape u (nu,).

    settings: scenario ``Reach`` (tolerances, min_distance). grasp: use the context in which
    the hand may touch the perceived object. seeds: initial guesses (list of (7,)). From each
    seed SNOPT first solves the pose and joint limits alone (cheap; a pose no seed reaches
    is out of the arm's workspace), then the full problem with the minimum-distance
    constraint from that solution; the first solution whose constraints hold when re-checked
    is returned.
    """
    t0 = time.perf_counter()
    plant = model.plant
    ctx = model.plant_context(grasp)
    X_WP = RigidTransform(X_WP)
    hand_values = model.hand.joint_positions(u)
    pose_prog, q = _ik_program(model, ctx, X_WP, hand_values, settings, False)
    full_prog, q_full = _ik_program(model, ctx, X_WP, hand_values, settings, True)
    solver = SnoptSolver()
    options = SolverOptions()
    options.SetOption(solver.solver_id(), "Major iterations limit", 200)
    reason = "the palm pose is out of the arm's reach (no IK solution within the joint limits)"
    tol = settings.position_tolerance
    for k, seed in enumerate(seeds):
        pose_prog.SetInitialGuess(q, model.full_q(seed, u))
        result = solver.Solve(pose_prog, None, options)
        if not result.is_success():
            continue
        full_prog.SetInitialGuess(q_full, result.GetSolution(q))
        result = solver.Solve(full_prog, None, options)
        if not result.is_success():
            reason = f"no collision-free IK solution ({result.get_solution_result().name} from {k + 1} seeds)"
            continue
        q7 = result.GetSolution(q_full)[model.robot_q]
        plant.SetPositions(ctx, model.full_q(q7, u))
        X = plant.EvalBodyPoseInWorld(ctx, model.palm)
        pos_err = float(np.linalg.norm(X.translation() - X_WP.translation()))
        rot_err = float(X.rotation().InvertAndCompose(X_WP.rotation()).ToAngleAxis().angle())
        dmin = model.min_distance(q7, u, grasp)
        in_limits = bool(np.all(q7 >= model.q_lower - 1e-6) and np.all(q7 <= model.q_upper + 1e-6))
        if (
            pos_err <= np.sqrt(3) * tol + 1e-6
            and rot_err <= settings.orientation_tolerance + 1e-6
            and dmin >= settings.min_distance - 1e-4
            and in_limits
        ):
            return IkResult(True, q7, "", pos_err, rot_err, dmin, k + 1, time.perf_counter() - t0)
        reason = "IK solution violates its constraints"
    return IkResult(False, None, reason, seeds_tried=len(seeds), seconds=time.perf_counter() - t0)


def rank_for_arm(hypotheses) -> list:
    """The hand hypotheses best Gauss linking first (stable: ties keep the hand pipeline's
    ranking)."""
    return sorted(hypotheses, key=lambda h: -h.max_gauss_linking)


def reach_one(model: PlanningModel, h, rank: int, hand, settings, rng):
    """One hand hypothesis as a ``results.Attempt`` of rank ``rank``, with inverse kinematics
    to its pre-grasp (the grasp pose moved back ``settings.standoff`` along the approach axis,
    the hand open with the hypothesis' pre-shape) and, when that is reachable, to its grasp,
    seeded from the pre-grasp solution. An unreachable hypothesis keeps ``reachable`` False
    and the reason; a reachable one carries its joint solutions.

    Args:
        model: ``PlanningModel`` of the cell. h: a ``GraspHypothesis``. hand: the ``Hand``.
            settings: the cell scenario's reach settings. rng: numpy Generator for the IK
            seeds (hypotheses reached in rank order from one Generator get the same seeds
            whichever of them are reached).
    """
    from topo_drake.cell.grasps import open_preshape, pregrasp_pose
    from topo_drake.poses import as_pose

    a = _attempt(h, rank)
    a.reached = True
    X_grasp = as_pose(h.pose)
    u_open = open_preshape(hand, h.u, h.target.get("pre_shape"))
    a._u_open = u_open
    pre = solve_ik(
        model,
        pregrasp_pose(X_grasp, hand, settings.standoff),
        u_open,
        settings,
        model.seeds(settings.seeds, rng),
    )
    a.ik_pregrasp = pre.to_dict()
    if not pre.ok:
        a.reason = f"pre-grasp: {pre.reason}"
        return a
    grasp = solve_ik(model, X_grasp, u_open, settings, [pre.q] + model.seeds(2, rng), grasp=True)
    a.ik_grasp = grasp.to_dict()
    a.reachable = grasp.ok
    a.reason = "" if grasp.ok else f"grasp: {grasp.reason}"
    if grasp.ok:
        a._pre_q, a._grasp_q = pre.q, grasp.q
    return a


def _attempt(h, rank: int):
    """The ``results.Attempt`` of hypothesis h at ``rank``, before any stage ran."""
    from topo_drake.cell.results import Attempt

    return Attempt(
        rank,
        h.loop,
        h.segment,
        float(h.max_gauss_linking),
        list(h.pose),
        list(h.u),
        gauss_linking_open=list(h.gauss_linking_open),
    )


def not_reached(h, rank: int, reason: str):
    """A hypothesis the pick did not need, as a ``results.Attempt`` with no IK (``reason``)."""
    a = _attempt(h, rank)
    a.reason = reason
    return a


def reach_hypotheses(model: PlanningModel, hypotheses, hand, settings, rng) -> list:
    """Every hand hypothesis, best Gauss linking first (``rank_for_arm``), reached by
    ``reach_one``: a list of ``results.Attempt``."""
    return [reach_one(model, h, r, hand, settings, rng) for r, h in enumerate(rank_for_arm(hypotheses))]
