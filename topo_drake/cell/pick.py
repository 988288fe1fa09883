"""The pick pipeline: camera -> loops -> hand hypotheses -> reachability -> plan -> execute.

1. The object rests in a seeded stable pose on the table (``station.place_object``); the
   station renders depth from the first ``views`` cameras (``perception``).
2. The loops stage (``topo_drake.topology.find_loops``) runs on the segmented points; a loop
   that no camera sees through (``see_through``: the rim of a cavity, not a hole) is marked
   not graspable. The hand-only grasp pipeline (``topo_drake.grasp.generate_grasp_hypotheses``)
   runs on the same points, with the table (a slab under the object, its top the arm's
   minimum distance above the fitted table plane) added to the collision geometry of the
   approach planner and the controller.
3. The hypotheses, best Gauss linking first (``reach.rank_for_arm``), are taken in turn
   until one lifts the object or ``attempts`` have been executed. Each gets inverse
   kinematics to its pre-grasp (the grasp pose moved back ``standoff`` along the approach
   axis, hand open with the hypothesis' pre-shape) and its grasp (``reach.reach_one``);
   an unreachable one keeps the reason. A reachable one is planned (``attempt``: OMPL from
   home to the pre-grasp, the straight final approach, the straight lift, timed by Toppra),
   then executed in physics (``execute``). A hypothesis whose palm pose is that of one
   already executed and failed (``grasps.same_grasp``) is skipped: the hand would meet the
   object as it did there. The hypotheses after the last one taken are recorded as not
   reached (no IK is spent on them); the IK seeds come from one seeded generator in rank
   order, so the ones taken get the seeds they would get if every hypothesis were reached.
"""

from __future__ import annotations

import numpy as np

from topo_drake.cell.attempt import plan_attempt
from topo_drake.cell.execute import PickPlan, execute_pick, hand_permutation
from topo_drake.cell.grasps import load_object_mesh, physics_pieces, same_grasp, slab_mesh, table_slab
from topo_drake.cell.perception import perceive
from topo_drake.cell.reach import PlanningModel, not_reached, rank_for_arm, reach_one, workspace
from topo_drake.cell.results import PickResult, StageClock
from topo_drake.cell.scenario import load_cell_scenario
from topo_drake.cell.see_through import mark_seen_through
from topo_drake.cell.station import CellPhysics, build_station, place_object
from topo_drake.collision import ConvexDecomposition, convex_decomposition
from topo_drake.constants import PENETRATION_TOLERANCE
from topo_drake.errors import NoLoopsError, ParameterError, TopoDrakeError
from topo_drake.grasp import generate_grasp_hypotheses
from topo_drake.hands import get_hand
from topo_drake.planning import configure_ompl_output
from topo_drake.planning.start import orient_loops
from topo_drake.poses import as_pose, pose_to_list
from topo_drake.scenario import load_scenario
from topo_drake.topology import find_loops

#: Where the recording's viewer looks from and at (m, world): the table in front of the iiwa.
VIEWER_CAMERA = np.array([1.25, -0.95, 0.75])
VIEWER_TARGET = np.array([0.5, 0.0, 0.2])


class UnreachableError(TopoDrakeError):
    """No grasp hypothesis is reachable by the arm (the object is outside its workspace)."""


class _Bar:
    """A tqdm bar over the stages (no-op when disabled)."""

    def __init__(self, enabled: bool, total: int):
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="stage", desc="pick", leave=False)

    def stage(self, name: str):
        if self.bar is not None:
            self.bar.set_description(f"pick: {name}")

    def step(self, n: float = 1.0):
        if self.bar is not None:
            self.bar.update(n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def pick(
    object_name: str,
    *,
    scenario="cell",
    seed: int = 0,
    views: int = 1,
    attempts: int = 3,
    scale: float = 1.0,
    physics=None,
    meshcat=None,
    progress: bool = False,
    workers: int | None = None,
    html_path=None,
    verbose: bool = False,
) -> PickResult:
    """Run the pick of a built-in object (or a mesh file) in the cell; see the module doc.

    Args:
        object_name: a built-in object or a mesh file. scenario: cell scenario name or path.
        seed: placement, perception subsample, hypotheses and planners. views: cameras fused
        (1 to the scenario's count). attempts: executions at most. scale: scale of the mesh.
        physics: ``station.CellPhysics``. meshcat: a Meshcat to record the executions in;
        with ``html_path`` the recording of the successful pick (else of the last executed
        attempt) is kept in ``result.html``. verbose: let OMPL's log lines through.

    Raises:
        UnreachableError: no hypothesis is reachable. NoLoopsError: nothing to grasp.
        ParameterError: bad views/attempts.
    """
    configure_ompl_output(verbose)
    sc = load_cell_scenario(scenario)
    if not 1 <= int(views) <= len(sc.cameras):
        raise ParameterError(f"--views must be 1 to {len(sc.cameras)} (the scenario's cameras), got {views}")
    if int(attempts) < 1:
        raise ParameterError(f"--attempts must be at least 1, got {attempts}")
    physics = physics or CellPhysics()
    hand = get_hand(sc.hand)
    clock = StageClock()
    bar = _Bar(progress, 2 + int(attempts))  # perception, hypotheses, each execution
    bar.stage("scene")
    name, mesh = load_object_mesh(object_name, scale)
    vhacd = load_scenario(sc.hand_scenario).object.vhacd.to_kwargs()
    true_pieces = physics_pieces(mesh, vhacd, physics.object_hulls)
    X_WO = place_object(mesh, seed, sc.placement)
    station = build_station(sc, mesh, true_pieces, X_WO, physics, cameras=int(views))
    context = station.diagram.CreateDefaultContext()
    clock.lap("scene")
    bar.stage("perception")
    rendered, seen, points = perceive(station, context, sc.perception, int(views), seed)
    clock.lap("perception")
    bar.step()
    shoulder, radius = workspace(
        station.plant, station.plant.GetMyMutableContextFromRoot(context), station.instances, hand
    )
    nearest = float(np.linalg.norm(points - shoulder, axis=1).min())
    if nearest > radius:
        bar.close()
        raise UnreachableError(
            f"{name} is outside the arm's workspace: its nearest seen point is {nearest:.2f} m from "
            f"the iiwa's shoulder, the hand reaches {radius:.2f} m"
        )
    bar.stage("loops")
    loops = find_loops(points, seed=seed, hand_min_diameter=hand.min_loop_diameter)
    loops = orient_loops(loops, hand, points.mean(axis=0) - shoulder)
    loops, seen_through = mark_seen_through(loops, rendered, seen.points)
    rims = [lp for lp, test in zip(loops.loops, seen_through) if test["hole"] is False]
    if rims and not any(lp.graspable for lp in loops.loops):
        bar.close()
        cameras = "the camera sees" if int(views) == 1 else f"the {int(views)} cameras see"
        more = f"; try --views {len(sc.cameras)}" if int(views) < len(sc.cameras) else ""
        raise NoLoopsError(
            f"no graspable loop: {cameras} {len(rims)} loop(s) of {name} but through none of "
            f"them (the rim of a cavity, not a hole){more}"
        )
    clock.lap("loops")
    bar.stage("hypotheses")
    surface = loops.complex.boundary_surface()
    slab = table_slab(points, seen.plane, raise_by=sc.reach.min_distance + PENETRATION_TOLERANCE)
    seen_pieces = convex_decomposition(surface, vhacd)
    import trimesh

    combined = trimesh.util.concatenate([surface, slab_mesh(slab)])
    decomposition = ConvexDecomposition(
        pieces=list(seen_pieces.pieces) + [slab],
        key=seen_pieces.key + "+table",
        params=seen_pieces.params,
        seconds=seen_pieces.seconds,
    )
    grasps = generate_grasp_hypotheses(
        points,
        loops,
        mesh=combined,
        decomposition=decomposition,
        seed=seed,
        workers=workers,
        scenario=sc.hand_scenario,
        verbose=verbose,
    )
    clock.lap("hypotheses")
    bar.step()
    bar.stage("reachability")
    model = PlanningModel(sc, list(seen_pieces.pieces))
    ranked = rank_for_arm(grasps.hypotheses)
    rng = np.random.default_rng(seed)
    perm = hand_permutation(model.plant, model.instances["hand"], hand)
    executed = 0
    picked = None
    html = None
    found = []
    failed = []  # palm poses (RigidTransform) of the executed hypotheses that failed
    ex_settings = sc.execution
    for r, h in enumerate(ranked):
        if picked is not None or executed >= attempts:
            break
        a = reach_one(model, h, r, hand, sc.reach, rng)
        found.append(a)
        clock.lap("reachability")
        if not a.reachable:
            continue
        like = next(
            (
                k
                for k, X in failed
                if same_grasp(X, as_pose(a.pose), ex_settings.same_distance, ex_settings.same_angle)
            ),
            None,
        )
        if like is not None:
            a.reason = f"the same grasp as hypothesis {like}, which was executed and failed"
            continue
        bar.stage(f"plan {a.rank}")
        segments = plan_attempt(model, a, sc, hand, seed + a.rank)
        clock.lap("planning")
        if segments is None:
            continue
        bar.stage(f"execute {a.rank}")
        plan = PickPlan(
            segments,
            a._u_open,
            np.asarray(a.u),
            hand.squeezed(a.u, physics.contact.squeeze, physics.contact.squeeze_length, clip=False),
            1,
            sc.execution.close_seconds,
            sc.execution.squeeze_seconds,
            sc.execution.hold,
        )
        if meshcat is not None:
            meshcat.Delete()
            meshcat.DeleteRecording()
        ex = execute_pick(sc, mesh, true_pieces, X_WO, plan, physics, hand, perm, meshcat=meshcat)
        executed += 1
        a.executed = True
        a.execution = ex.to_dict()
        a.lifted = ex.success
        if not ex.success:
            a.reason = ex.reason
            failed.append((a.rank, as_pose(a.pose)))
        if meshcat is not None and html_path is not None:
            ex.station.meshcat_visualizer.PublishRecording()
            meshcat.SetCameraPose(VIEWER_CAMERA, VIEWER_TARGET)
            html = meshcat.StaticHtml()
        clock.lap("execution")
        bar.step()
        if ex.success:
            picked = a.rank
    if not any(a.reachable for a in found):
        bar.close()
        why = found[0].reason if found else "no hypotheses"
        raise UnreachableError(
            f"no grasp hypothesis of {name} is reachable by the arm ({len(found)} hypotheses; best: {why})"
        )
    why_not = (
        f"not reached: hypothesis {picked} lifted the object"
        if picked is not None
        else f"not reached: the {attempts} attempt(s) were executed"
    )
    found += [not_reached(h, r, why_not) for r, h in list(enumerate(ranked))[len(found) :]]
    bar.close()
    for a in found:
        for k in ("_pre_q", "_grasp_q", "_u_open"):
            a.__dict__.pop(k, None)
    clock.stop()
    from pydrake.common.yaml import yaml_dump_typed

    scenario_record = {
        "name": sc.name,
        "path": sc.path,
        "yaml": yaml_dump_typed(sc),
        "physics": physics.to_dict(),
    }
    result = PickResult(
        name,
        scenario_record,
        int(seed),
        seen.views,
        pose_to_list(X_WO),
        seen.to_dict(),
        [
            {
                "vertices": lp.vertices.tolist(),
                "graspable": bool(lp.graspable),
                "reason": lp.reason,
                "length": float(lp.length),
                "seen_through": test,
            }
            for lp, test in zip(loops.loops, seen_through)
        ],
        found,
        picked is not None,
        clock.wall,
        picked,
        clock.cpu,
    )
    result.html = html
    return result
