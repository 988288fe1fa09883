"""The robot cell (topo_drake.cell): scenario, perception, IK, arm planning, and one pick.

Truths from outside the code under test: the cloud against the true mesh placed where the
station put it (trimesh distances), the table plane against the scenario's table top (z = 0),
IK solutions re-checked by forward kinematics on a fresh context and by trimesh distances to
the obstacle box, joint-path clearances from SceneGraph on a fresh planning model, the timed
trajectory's velocities by finite differences against the URDF's limits, and the pick's lift
from the simulated object's pose.
"""

import json
import os

import numpy as np
import pytest

pytest.importorskip("pydrake")

from chromium import dump_dom  # noqa: E402

from topo_drake.cell.scenario import load_cell_scenario  # noqa: E402
from topo_drake.errors import InputError  # noqa: E402

pytestmark = pytest.mark.xdist_group("drake_cell")


@pytest.fixture(scope="module")
def scenario():
    return load_cell_scenario()


def test_scenario_is_typed_and_complete(scenario):
    from pydrake.multibody.parsing import ModelDirective
    from pydrake.systems.sensors import CameraConfig

    directives = scenario.directives + scenario.hand_mount
    assert all(isinstance(d, ModelDirective) for d in directives)
    files = [d.add_model.file for d in directives if d.add_model is not None]
    assert any(f.startswith("package://drake_models/iiwa_description/") for f in files)
    assert any("barrett_hand" in f for f in files)
    assert len(scenario.cameras) == 3 and all(
        isinstance(c, CameraConfig) and c.depth for c in scenario.cameras
    )
    assert scenario.plant_config.discrete_contact_approximation == "sap"
    assert len(scenario.home) == 7


def test_the_wsg_cell_is_read_over_the_default_and_mounts_the_gripper(scenario):
    """cell_wsg.yaml states only the hand: cameras, cell directives and settings are the
    default cell's; the WSG's palm frame (its ``body``) sits 9.6 cm along link 7's z axis,
    its approach axis (+y) along the flange's and its fingers (x) along link 7's y axis."""
    from topo_drake.cell.reach import PlanningModel

    wsg = load_cell_scenario("cell_wsg")
    assert wsg.hand == "wsg" and wsg.hand_scenario == "wsg" and scenario.hand == "barrett"
    assert [c.name for c in wsg.cameras] == [c.name for c in scenario.cameras]
    assert [d.add_model.file for d in wsg.directives if d.add_model] == [
        d.add_model.file for d in scenario.directives if d.add_model
    ]
    assert wsg.home == scenario.home and wsg.placement == scenario.placement
    model = PlanningModel(wsg)
    ctx = model.plant_context()
    model.plant.SetPositions(ctx, model.full_q(model.home, model.hand.open_u))
    X7 = model.plant.EvalBodyPoseInWorld(ctx, model.plant.GetBodyByName("iiwa_link_7"))
    XP = model.plant.EvalBodyPoseInWorld(ctx, model.palm)
    X7P = X7.inverse() @ XP
    np.testing.assert_allclose(X7P.translation(), [0, 0, 0.096], atol=1e-12)
    R = X7P.rotation().matrix()
    np.testing.assert_allclose(R @ model.hand.approach_axis_P, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-12)  # the fingers slide along link 7's y


def test_pick_hand_chooses_the_cell_and_errors_are_one_line(capsys):
    from topo_drake.cell.scenario import cell_scenario_for
    from topo_drake.cli import main

    assert cell_scenario_for(None, None) == "cell" and cell_scenario_for("wsg", None) == "cell_wsg"
    assert cell_scenario_for("barrett", None) == "cell" and cell_scenario_for("wsg", "cell_wsg") == "cell_wsg"
    assert main(["pick", "cup", "--hand", "nope"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "topo-drake: error: unknown hand 'nope'; available: barrett, wsg"
    ]
    assert main(["pick", "cup", "--hand", "wsg", "--scenario", "cell"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "topo-drake: error: cell scenario cell mounts the barrett hand, not wsg; give one of --hand and --scenario"
    ]


def test_squeeze_presses_towards_closed_in_each_hands_units():
    """Barrett: + angle (rad) on the three flexions, spread unchanged; WSG: the opening (m)
    decreases by the length; both clipped to the limits."""
    from topo_drake.hands import get_hand

    barrett, wsg = get_hand("barrett"), get_hand("wsg")
    u = barrett.open_u.copy()
    s = barrett.squeezed(u, 0.3, 0.005)
    d = s - u
    assert np.allclose(d[list(barrett.closing_u)], 0.3)
    assert np.allclose(np.delete(d, list(barrett.closing_u)), 0.0)
    np.testing.assert_allclose(wsg.squeezed([0.02], 0.3, 0.005), [0.015])
    np.testing.assert_allclose(wsg.squeezed([0.002], 0.3, 0.005), wsg.u_lower)
    np.testing.assert_allclose(barrett.squeezed(barrett.u_upper, 0.3, 0.005), barrett.u_upper)


def test_gripper_set_points_stay_past_the_stop_and_the_barrett_is_clipped():
    """The WSG squeezed 50 mm past a 10 mm grasp: each finger's set-point lies 20 mm past its
    closed stop (left +20 mm, right -20 mm: the joints' own signs), so that PD x travel left
    presses on a thin bar (up to the effort limit); at u within the limits it is the joint
    positions. The Barrett's set-points are its joint positions clipped as before."""
    from topo_drake.cell.execute import set_points
    from topo_drake.hands import get_hand

    barrett, wsg = get_hand("barrett"), get_hand("wsg")
    u = wsg.squeezed([0.01], 0.3, 0.05, clip=False)
    np.testing.assert_allclose(u, [-0.04])
    q = dict(zip(wsg.joint_names, set_points(wsg, u)))
    assert q == {
        "left_finger_sliding_joint": pytest.approx(0.02),
        "right_finger_sliding_joint": pytest.approx(-0.02),
    }
    np.testing.assert_allclose(set_points(wsg, [0.03]), wsg.joint_positions([0.03]))
    over = barrett.squeezed(barrett.u_upper, 0.3, 0.005, clip=False)
    assert np.all(over[list(barrett.closing_u)] > barrett.u_upper[list(barrett.closing_u)])
    np.testing.assert_allclose(set_points(barrett, over), barrett.joint_positions(barrett.u_upper))


def _close_on_a_free_cylinder(scenario, close_effort):
    """The Barrett, palm down 10 cm above a free solid cylinder (3.5 cm radius, 12 cm tall,
    0.46 kg) standing on the table 2 cm off the palm's centre towards the thumb, closes with
    the pick's command (the arm held at its IK solution). Returns the command and, every 10 ms
    from the close on: the time (s), the cylinder's horizontal displacement (m), the closing
    joints' actuation (N m, the plant's net actuation) and whether each finger touches it."""
    import dataclasses

    import trimesh
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve
    from pydrake.systems.analysis import Simulator
    from pydrake.trajectories import PiecewisePolynomial

    from topo_drake.cell.execute import PickCommand, PickPlan, hand_permutation
    from topo_drake.cell.station import CellPhysics, build_station
    from topo_drake.hands import get_hand

    hand = get_hand("barrett")
    mesh = trimesh.creation.cylinder(radius=0.035, height=0.12)
    mesh.apply_translation([0, 0, 0.06])
    pieces = [np.asarray(mesh.convex_hull.vertices)]
    X_WO = RigidTransform([0.6, -0.02, 0.0005])  # the palm's y axis is the world's -y below
    physics = dataclasses.replace(CellPhysics(), close_effort=close_effort)
    plant = build_station(scenario, mesh, pieces, X_WO, physics).plant
    ik = InverseKinematics(plant)
    palm = plant.GetFrameByName("palm")
    target = np.array([0.6, 0.0, 0.22])
    ik.AddPositionConstraint(palm, np.zeros(3), plant.world_frame(), target - 1e-4, target + 1e-4)
    down = RotationMatrix.MakeXRotation(np.pi)
    ik.AddOrientationConstraint(palm, RotationMatrix(), plant.world_frame(), down, 1e-3)
    robot = plant.GetModelInstanceByName(scenario.robot)
    iq = plant.GetPositionsFromArray(robot, np.arange(plant.num_positions(), dtype=float)).astype(int)
    q0 = plant.GetPositions(plant.CreateDefaultContext())
    q0[iq] = [0, 0.6, 0, -1.4, 0, 1.1, 0]
    result = Solve(ik.prog(), q0)
    assert result.is_success()
    q_arm = result.GetSolution(ik.q())[iq]
    hold = PiecewisePolynomial.ZeroOrderHold([0.0, 0.5], np.stack([q_arm, q_arm], 1))
    u_open, u_grasp = np.zeros(4), np.array([0.0, 1.0, 1.0, 1.0])
    u_squeeze = hand.squeezed(u_grasp, physics.contact.squeeze, physics.contact.squeeze_length, clip=False)
    plan = PickPlan([hold, hold], u_open, u_grasp, u_squeeze, 0, 1.0, 0.5, 0.5)
    command = PickCommand(plan, hand, hand_permutation(plant, plant.GetModelInstanceByName("hand"), hand))
    station = build_station(scenario, mesh, pieces, X_WO, physics, command=command)
    plant, hand_instance = station.plant, station.instances["hand"]
    if close_effort is not None:
        command.bind(plant, hand_instance, physics.close_effort, physics.close_force)
    simulator = Simulator(station.diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, station.instances["robot"], q_arm)
    p0 = plant.EvalBodyPoseInWorld(context, station.object_body).translation()
    closing = command.direction != 0
    fingers = {
        "f1": ("f1_proximal", "f1_distal"),
        "f2": ("f2_proximal", "f2_distal"),
        "f3": ("f3_proximal", "f3_distal"),
    }
    bodies = {int(plant.GetBodyByName(b, hand_instance).index()): f for f, bs in fingers.items() for b in bs}
    samples = []
    for t in np.arange(command.t_close, command.starts[-1], 0.01):
        simulator.AdvanceTo(t)
        p = plant.EvalBodyPoseInWorld(context, station.object_body).translation()
        tau = plant.get_net_actuation_output_port(hand_instance).Eval(context)[closing]
        results = plant.get_contact_results_output_port().Eval(context)
        touching = set()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            pair = {int(info.bodyA_index()), int(info.bodyB_index())}
            if int(station.object_body.index()) in pair:
                touching |= {bodies[b] for b in pair if b in bodies}
        samples.append((t, float(np.linalg.norm((p - p0)[:2])), tau, touching))
    return command, samples


def test_the_effort_limited_close_does_not_shove_a_free_cylinder(scenario):
    """The thumb meets the cylinder first. Closed to the auto-grasp configuration and then
    squeezed without a limit, it shoves the cylinder more than 1.5 cm before the fingers
    arrive. With the effort-limited close, every closing joint's actuation stays within 2.5x
    the close effort until the squeeze (2x: a stalled finger's implicit PD over one step), the
    cylinder moves under 2 mm in the close while all three fingers reach it, and after the
    squeeze the fingers still press with the actuator's effort limit (5 N m proximal)."""
    from topo_drake.cell.station import CLOSE_EFFORT

    command, free = _close_on_a_free_cylinder(scenario, None)
    assert max(d for _, d, _, _ in free) > 0.015
    command, limited = _close_on_a_free_cylinder(scenario, CLOSE_EFFORT)
    t_squeeze = command.t_close + command.plan.close_seconds
    close = [s for s in limited if s[0] <= t_squeeze]
    assert max(np.abs(tau).max() for _, _, tau, _ in close) <= 2.5 * CLOSE_EFFORT
    assert close[-1][1] < 0.002 and close[-1][3] == {"f1", "f2", "f3"}
    t, _, tau, touching = limited[-1]
    assert touching == {"f1", "f2", "f3"} and np.abs(tau).max() == pytest.approx(5.0, rel=0.01)


@pytest.mark.parametrize("reach", [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
def test_loops_are_oriented_so_the_gripper_starts_on_the_arms_side(reach):
    """A circle in the x-z plane (normal +-y): for the WSG (start axis V2 = T x V1, the
    loop's normal) the loop runs the way that puts V2 along the reach, whichever way it came;
    the Barrett starts along V1 (towards the centre, the same both ways): its loop is kept."""
    from topo_drake.hands import get_hand
    from topo_drake.planning.start import orient_loops
    from topo_drake.topology.basis import Loop
    from topo_drake.topology.frames import segment_frames
    from topo_drake.topology.loops import LoopsResult

    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.stack([0.03 * np.cos(a), np.zeros_like(a), 0.03 * np.sin(a)], axis=1) + [0.6, 0.0, 0.1]
    for vertices in (ring, ring[::-1].copy()):
        loop = Loop(vertices=vertices, indices=np.arange(24), length=0.19)
        loops = LoopsResult(
            n_points=24, epsilon=0.01, epsilon_mode="fixed", betti=(1, 1, 0), loops=[loop], seconds={}
        )
        wsg = orient_loops(loops, get_hand("wsg"), reach).loops[0]
        assert np.all(segment_frames(wsg.vertices).V2 @ np.asarray(reach) > 0.99)
        kept = orient_loops(loops, get_hand("barrett"), reach).loops[0]
        assert np.array_equal(kept.vertices, vertices)


def test_approach_preshape_opens_each_hand_as_its_description_says():
    """Barrett: flexions fully open (0 rad), spread kept; WSG: its 40 mm pre-shape, and a grasp
    already more open than that keeps its opening."""
    from topo_drake.cell.grasps import open_preshape
    from topo_drake.hands import get_hand

    barrett, wsg = get_hand("barrett"), get_hand("wsg")
    np.testing.assert_allclose(open_preshape(barrett, [0.3, 1.2, 1.1, 0.9]), [0.3, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(open_preshape(wsg, [0.012]), [0.04])
    np.testing.assert_allclose(open_preshape(wsg, [0.06]), [0.06])


def test_same_grasp_is_the_palm_pose_within_the_distance_and_angle(scenario):
    """Constructed palm poses: moved 2 cm and turned 15 degrees about any axis is the same
    grasp as the default tolerances (3 cm, 0.35 rad) count it; 4 cm away, or turned 180
    degrees about the approach axis (the Barrett's thumb where its two fingers were), is not."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    from topo_drake.cell.grasps import same_grasp

    ex = scenario.execution
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.6, -0.1, 0.2])

    def moved(axis, deg, shift):
        turn = RotationMatrix(AngleAxis(np.radians(deg), np.asarray(axis, float) / np.linalg.norm(axis)))
        return RigidTransform(X.rotation().multiply(turn), X.translation() + np.asarray(shift))

    for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]):
        assert same_grasp(X, moved(axis, 15, [0.02, 0, 0]), ex.same_distance, ex.same_angle)
        assert same_grasp(moved(axis, 15, [0, 0.02, 0]), X, ex.same_distance, ex.same_angle)
        assert not same_grasp(X, moved(axis, 25, [0, 0, 0]), ex.same_distance, ex.same_angle)
    assert not same_grasp(X, moved([0, 0, 1], 0, [0, 0.04, 0]), ex.same_distance, ex.same_angle)
    assert not same_grasp(X, moved([0, 0, 1], 180, [0, 0, 0]), ex.same_distance, ex.same_angle)


def test_scenario_errors_are_one_line(tmp_path):
    with pytest.raises(InputError, match="unknown cell scenario 'nope'"):
        load_cell_scenario("nope")
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario:\n  reach: {standoff: [1, 2]}\n")
    with pytest.raises(InputError, match="malformed") as err:
        load_cell_scenario(bad)
    assert "\n" not in str(err.value)


def test_hand_adapter_and_workspace(scenario):
    """The palm sits 6 cm along link 7's z axis, its approach axis along the flange's."""
    from topo_drake.cell.reach import PlanningModel

    model = PlanningModel(scenario)
    ctx = model.plant_context()
    model.plant.SetPositions(ctx, model.full_q(model.home, model.hand.open_u))
    X7 = model.plant.EvalBodyPoseInWorld(ctx, model.plant.GetBodyByName("iiwa_link_7"))
    XP = model.plant.EvalBodyPoseInWorld(ctx, model.palm)
    X7P = X7.inverse() @ XP
    np.testing.assert_allclose(X7P.translation(), [0, 0, 0.06], atol=1e-12)
    np.testing.assert_allclose(X7P.rotation().matrix()[:, 2], [0, 0, 1], atol=1e-12)
    shoulder, radius = model.workspace()
    # iiwa 14: 0.36 m base to shoulder, 0.42 + 0.40 + 0.126 m to the flange; then the adapter
    # and a straight Barrett finger (palm 84 mm + 50 + 70 + 50 mm of the D-H table)
    np.testing.assert_allclose(shoulder, [0, 0, 0.36], atol=1e-9)
    assert 0.42 + 0.40 + 0.126 + 0.06 + 0.084 < radius < 0.42 + 0.40 + 0.126 + 0.06 + 0.084 + 0.2


@pytest.fixture(scope="module")
def seen_cup(scenario):
    from topo_drake.cell.perception import render_points, segment_object
    from topo_drake.cell.station import build_station, place_object
    from topo_drake.collision import convex_decomposition
    from topo_drake.objects import get_mesh

    mesh = get_mesh("cup")
    X_WO = place_object(mesh, 3, scenario.placement)
    station = build_station(scenario, mesh, convex_decomposition(mesh).pieces, X_WO, cameras=1)
    raw, names = render_points(station, station.diagram.CreateDefaultContext(), 1)
    world_mesh = mesh.copy()
    world_mesh.apply_transform(X_WO.GetAsMatrix4())
    return raw, segment_object(raw, scenario.perception, 0), world_mesh, station, X_WO


def test_perception_removes_the_table(seen_cup, scenario):
    raw, seen, world_mesh, *_ = seen_cup
    # the raw image sees the table: many points on z = 0
    assert np.sum(np.abs(raw[:, 2]) < 1e-3) > 10000
    # the fitted plane is the table top of the scenario (z = 0, normal up)
    np.testing.assert_allclose(seen.plane[:3], [0, 0, 1], atol=5e-3)
    assert abs(seen.plane[3]) < 2e-3
    # nothing of the table is left: every point above it, none outside the cup's footprint
    assert seen.points[:, 2].min() > scenario.perception.above_plane - 1e-3
    lo, hi = world_mesh.bounds
    assert np.all(seen.points[:, :2] >= lo[:2] - 2e-3) and np.all(seen.points[:, :2] <= hi[:2] + 2e-3)
    assert seen.counts["above_table"] < 0.2 * seen.counts["cropped"]


def test_perceived_cloud_is_on_the_mesh_in_the_world_frame(seen_cup):
    import trimesh

    _, seen, world_mesh, *_ = seen_cup
    assert len(seen.points) > 2000
    _, d, _ = trimesh.proximity.closest_point(world_mesh, seen.points[::3])
    assert d.max() < 0.002


def test_perceive_hands_the_loops_stage_a_seeded_subset_of_the_views_used(scenario):
    """The loops stage gets ``points``, a seeded subset of the segmented cloud fused from
    exactly the cameras used."""
    from scipy.spatial import cKDTree

    from topo_drake.cell.perception import perceive
    from topo_drake.cell.station import build_station, place_object
    from topo_drake.collision import convex_decomposition
    from topo_drake.objects import get_mesh

    mesh = get_mesh("cup")
    X_WO = place_object(mesh, 0, scenario.placement)
    station = build_station(scenario, mesh, convex_decomposition(mesh).pieces, X_WO, cameras=3)
    context = station.diagram.CreateDefaultContext()
    n = scenario.perception.points
    for views in (1, 3):
        rendered, seen, points = perceive(station, context, scenario.perception, views, seed=0)
        assert seen.views == [c.name for c in scenario.cameras[:views]] == [v.name for v in rendered]
        assert len(seen.points) > n * views and len(points) == n
        assert cKDTree(seen.points).query(points)[0].max() == 0.0  # every point is a seen one
    again = perceive(station, context, scenario.perception, 3, seed=0)[2]
    np.testing.assert_array_equal(again, points)


def test_the_cups_rim_seen_from_one_side_is_set_aside_and_its_handle_kept(seen_cup, scenario):
    """Seed 3's view looks into the cup's mouth: the loops stage finds the rim (a persistent loop
    of the seen surface, which the threading-curve oracle says links no hole of the cup), and
    the depth image behind it shows the cup's own inside, so it is set aside. A loop round the
    handle, taken from the oracle's own hole, is seen through."""
    from scipy.spatial import cKDTree

    from topo_drake.cell.perception import render_views
    from topo_drake.cell.see_through import mark_seen_through, see_through
    from topo_drake.holes import hole_curves, linking_numbers
    from topo_drake.topology import find_loops

    _, seen, _, station, X_WO = seen_cup
    views = render_views(station, station.diagram.CreateDefaultContext(), 1)
    loops = find_loops(seen.points[:: max(1, len(seen.points) // 2100)], seed=0)
    assert loops.loops, "the view's loops"
    X_OW = X_WO.inverse().GetAsMatrix4()
    handle = hole_curves("cup")[0]
    for lp in loops.loops:
        assert linking_numbers(lp.vertices @ X_OW[:3, :3].T + X_OW[:3, 3], [handle]) == [0]
    marked, tests = mark_seen_through(loops, views, seen.points)
    assert all(t["hole"] is False for t in tests)
    assert not any(lp.graspable for lp in marked.loops)
    # the handle's opening, in the world: the mid-line of the oracle's rectangle, where it
    # crosses the handle's plane, ringed by a loop just inside the handle's bar
    from topo_drake.objects.shapes import CUP, CUP_HANDLE_LIFT

    x0 = CUP["radius"] + 0.004
    x1 = CUP["radius"] + CUP["handle_free_depth"] - 0.004
    zc = 0.5 * CUP["height"] + CUP_HANDLE_LIFT
    z0, z1 = zc - 0.5 * CUP["handle_free_height"] + 0.004, zc + 0.5 * CUP["handle_free_height"] - 0.004
    ring_O = np.array([[x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1]])
    X = X_WO.GetAsMatrix4()
    ring_W = ring_O @ X[:3, :3].T + X[:3, 3]
    assert linking_numbers(ring_O, [handle]) in ([1], [-1])
    test = see_through(ring_W, views, cKDTree(seen.points))
    assert test["hole"] is True


def test_depth_to_points_is_the_pinhole_model():
    """A pixel's point projects back to that pixel (the camera's intrinsics, independently)."""
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.systems.sensors import CameraInfo

    from topo_drake.cell.perception import depth_to_points

    info = CameraInfo(8, 6, 10.0, 12.0, 3.5, 2.5)
    depth = np.full((6, 8), np.inf)
    depth[1, 5] = 2.0
    X = RigidTransform(RotationMatrix.MakeZRotation(0.3), [1.0, 2.0, 3.0])
    p = depth_to_points(depth, info, X)
    assert p.shape == (1, 3)
    p_C = X.inverse() @ p[0]
    assert p_C[2] == pytest.approx(2.0)
    assert 10.0 * p_C[0] / p_C[2] + 3.5 == pytest.approx(5)
    assert 12.0 * p_C[1] / p_C[2] + 2.5 == pytest.approx(1)


@pytest.fixture(scope="module")
def box_model(scenario):
    """The planning model with a 10 x 30 x 35 cm box on the table at x = 0.6 m."""
    import trimesh

    from topo_drake.cell.reach import PlanningModel

    box = trimesh.creation.box(extents=[0.1, 0.3, 0.35])
    box.apply_translation([0.6, 0.0, 0.175])
    return PlanningModel(scenario, [np.asarray(box.vertices)]), box


def _palm_down(y):
    from pydrake.math import RigidTransform, RotationMatrix

    return RigidTransform(RotationMatrix.MakeXRotation(np.pi), [0.6, y, 0.25])


def test_ik_constraints_hold(box_model, scenario):
    import trimesh

    from topo_drake.cell.reach import solve_ik

    model, box = box_model
    X = _palm_down(0.33)
    res = solve_ik(model, X, model.hand.open_u, scenario.reach, model.seeds(4, np.random.default_rng(0)))
    assert res.ok, res.reason
    # forward kinematics on a fresh context of the plant
    ctx = model.plant.CreateDefaultContext()
    model.plant.SetPositions(ctx, model.full_q(res.q, model.hand.open_u))
    XP = model.plant.EvalBodyPoseInWorld(ctx, model.palm)
    tol = scenario.reach.position_tolerance
    assert np.abs(XP.translation() - X.translation()).max() <= tol + 1e-6
    angle = XP.rotation().InvertAndCompose(X.rotation()).ToAngleAxis().angle()
    assert angle <= scenario.reach.orientation_tolerance + 1e-6
    # joint limits of the URDF
    assert np.all(res.q >= model.q_lower) and np.all(res.q <= model.q_upper)
    # minimum distance: every hand link origin and the palm outside the box by more than the
    # bound (trimesh, independent of SceneGraph), and SceneGraph's own minimum
    origins = [
        model.plant.EvalBodyPoseInWorld(ctx, model.plant.get_body(b)).translation()
        for b in model.plant.GetBodyIndices(model.instances["hand"])
    ]
    assert np.all(trimesh.proximity.signed_distance(box, np.array(origins)) < -scenario.reach.min_distance)
    assert model.min_distance(res.q, model.hand.open_u) >= scenario.reach.min_distance - 1e-4
    # a pose 2 m away: no solution, with the reason
    far = solve_ik(
        model, _palm_down(2.0), model.hand.open_u, scenario.reach, model.seeds(2, np.random.default_rng(0))
    )
    assert not far.ok and "out of the arm's reach" in far.reason


def test_joint_path_avoids_a_box_in_the_way(box_model, scenario):
    from topo_drake.cell.motion import Clearance, plan_joint_path, time_parametrize
    from topo_drake.cell.reach import PlanningModel, solve_ik

    model, box = box_model
    u = model.hand.open_u
    rng = np.random.default_rng(1)
    a = solve_ik(model, _palm_down(0.33), u, scenario.reach, model.seeds(4, rng))
    b = solve_ik(model, _palm_down(-0.33), u, scenario.reach, model.seeds(4, rng))
    assert a.ok and b.ok
    checker = Clearance(model, u, scenario.planner.clearance, scenario.planner.resolution)
    assert not checker.motion_free(a.q, b.q)  # the straight joint motion hits the box
    path = plan_joint_path(model, a.q, b.q, u, scenario.planner, seed=0)
    assert path.ok, path.reason
    np.testing.assert_allclose(path.waypoints[0], a.q)
    np.testing.assert_allclose(path.waypoints[-1], b.q)
    traj = time_parametrize(model, path.waypoints, 0.6, 0.4, checker=checker)
    t = np.linspace(0, traj.end_time(), 400)
    Q = traj.vector_values(t).T
    np.testing.assert_allclose(Q[0], a.q, atol=1e-6)
    np.testing.assert_allclose(Q[-1], b.q, atol=1e-6)
    # clearance re-checked on a fresh planning model with the same box (SceneGraph)
    fresh = PlanningModel(scenario, [np.asarray(box.vertices)])
    assert min(fresh.min_distance(q, u) for q in Q) > 0.0
    # velocities by finite differences within the scaled URDF limits
    V = np.diff(Q, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(V) <= 0.6 * model.v_max * 1.02 + 1e-6)


def test_reaching_in_rank_order_gives_each_hypothesis_the_seeds_of_reaching_all(box_model, scenario):
    """The pick reaches hypotheses one at a time, best Gauss linking first, from one seeded
    generator: the first k get the IK solutions they get when every hypothesis is reached,
    and a pose 2 m away is unreachable with the reason."""
    from topo_drake.cell.reach import rank_for_arm, reach_hypotheses, reach_one
    from topo_drake.hypotheses import GraspHypothesis
    from topo_drake.poses import pose_to_list

    model, _ = box_model
    u = list(model.hand.open_u)
    hyps = [
        GraspHypothesis(0, k, "rrt", True, pose=pose_to_list(_palm_down(y)), u=u, max_gauss_linking=g)
        for k, (y, g) in enumerate([(0.33, 0.5), (2.0, 0.9), (-0.33, 0.7)])
    ]
    every = reach_hypotheses(model, hyps, model.hand, scenario.reach, np.random.default_rng(3))
    assert [a.segment for a in every] == [1, 2, 0] == [h.segment for h in rank_for_arm(hyps)]
    assert [a.reachable for a in every] == [False, True, True] and all(a.reached for a in every)
    assert "out of the arm's reach" in every[0].reason
    rng = np.random.default_rng(3)
    first = [
        reach_one(model, h, r, model.hand, scenario.reach, rng) for r, h in enumerate(rank_for_arm(hyps)[:2])
    ]
    for lazy, full in zip(first, every):
        assert (lazy.rank, lazy.segment, lazy.reachable, lazy.reason) == (
            full.rank,
            full.segment,
            full.reachable,
            full.reason,
        )
        for ik in ("ik_pregrasp", "ik_grasp"):
            a, b = getattr(lazy, ik), getattr(full, ik)
            assert a.get("q") == b.get("q") and a.get("seeds_tried") == b.get("seeds_tried")


def _burn(seconds: float) -> None:
    import time

    t0 = time.process_time()
    while time.process_time() - t0 < seconds:
        pass


def test_stage_clock_counts_this_process_and_its_joined_workers():
    """CPU of a stage: this process's own (time.process_time) and a child's that has been
    joined (a fork pool's workers are joined when the hypotheses stage ends)."""
    import multiprocessing as mp

    from topo_drake.cell.results import STAGES, StageClock

    clock = StageClock()
    _burn(0.2)
    clock.lap("scene")
    with mp.get_context("fork").Pool(1) as pool:
        pool.apply(_burn, (0.3,))
        pool.close()
        pool.join()
    clock.lap("hypotheses")
    clock.stop()
    assert set(clock.wall) == set(clock.cpu) == {*STAGES, "total"}
    assert clock.cpu["scene"] >= 0.2 and clock.wall["scene"] >= clock.cpu["scene"] - 0.02
    assert clock.cpu["hypotheses"] >= 0.3
    assert clock.cpu["total"] >= clock.cpu["scene"] + clock.cpu["hypotheses"] - 1e-6


def test_unreachable_object_is_one_line_exit_2(tmp_path, capsys):
    from topo_drake.cli import main

    far = tmp_path / "far.yaml"
    text = open(load_cell_scenario().path).read()
    table = "      X_PC:\n        translation: [0.65, 0.0, 0.0]"
    assert table in text
    text = text.replace(table, "      X_PC:\n        translation: [1.45, 0.0, 0.0]")  # the table moves away
    camera = "translation: [1.15, 0.0, 0.55]"
    assert camera in text
    text = text.replace(camera, "translation: [2.0, 0.0, 0.55]")  # and the camera with it
    text += (
        "  placement: {region_lo: [1.45, -0.05], region_hi: [1.5, 0.05]}\n"
        "  perception: {crop_lo: [0.4, -0.4, -0.01], crop_hi: [1.8, 0.4, 0.3]}\n"
    )
    far.write_text(text)
    assert main(["pick", "cup", "--scenario", str(far)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("topo-drake: error: cup is outside the arm's workspace")


def test_a_rim_seen_by_every_camera_is_one_line_without_a_views_hint(capsys):
    """Seed 8: the cup lies on its side, its mouth towards a flank camera and its handle
    towards the robot, where no camera looks; the one loop the three views give is the rim
    (it does not thread the handle by the oracle), so the pick stops with one line, exit 2,
    and suggests no more views than the scenario has."""
    import topo_drake.cell.pick as pick_module
    from topo_drake.cli import main
    from topo_drake.holes import hole_curves, linking_numbers
    from topo_drake.poses import as_pose

    seen = []
    marked = pick_module.mark_seen_through

    def record(loops, views, points):
        seen.extend(lp.vertices for lp in loops.loops)
        return marked(loops, views, points)

    pick_module.mark_seen_through = record
    try:
        status = main(["pick", "cup", "--seed", "8", "--views", "3"])
    finally:
        pick_module.mark_seen_through = marked
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no graspable loop: the 3 cameras see" in err[0], err
    assert "--views" not in err[0]
    from topo_drake.cell.grasps import load_object_mesh
    from topo_drake.cell.scenario import load_cell_scenario
    from topo_drake.cell.station import place_object

    _, mesh = load_object_mesh("cup")
    X_OW = as_pose(place_object(mesh, 8, load_cell_scenario().placement)).inverse().GetAsMatrix4()
    assert seen and all(
        linking_numbers(v @ X_OW[:3, :3].T + X_OW[:3, 3], hole_curves("cup")) == [0] for v in seen
    )


def test_pick_usage_errors_are_one_line(capsys):
    from topo_drake.cli import main

    assert main(["pick", "cup", "--views", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["topo-drake: error: --views must be 1 to 3 (the scenario's cameras), got 4"]
    assert main(["pick", "no_such_object"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "neither a mesh file nor a built-in object" in err[0]
    for option, value, message in (
        ("--seed", "-1", "the seed must be a whole number from 0 to 2^63 - 1, got -1"),
        ("--workers", "0", "expected a positive whole number, got 0"),
    ):
        with pytest.raises(SystemExit) as stop:
            main(["pick", "cup", option, value])
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"topo-drake: error: argument {option}: {message} (see topo-drake pick --help)"]


# ----------------------------------------------------------------------------- one full pick
PICK_SEED = int(os.environ.get("TOPO_DRAKE_PICK_SEED", "9"))


@pytest.fixture(scope="module")
def cup_pick(tmp_path_factory):
    """The full pipeline once: `topo-drake pick cup` with JSON and HTML (several minutes on a
    loaded machine; every pick test below reads this one run)."""
    from topo_drake.cli import main

    out = tmp_path_factory.mktemp("pick")
    status = main(
        [
            "pick",
            "cup",
            "--seed",
            str(PICK_SEED),
            "--json",
            str(out / "pick.json"),
            "--html",
            str(out / "pick.html"),
        ]
    )
    return status, json.loads((out / "pick.json").read_text()), out / "pick.html"


def test_pick_lifts_the_cup(cup_pick):
    status, data, _ = cup_pick
    assert status == 0 and data["success"]
    best = data["attempts"][data["picked"]]
    assert best["reachable"] and best["planned"] and best["executed"] and best["lifted"]
    assert best["execution"]["lift"] >= 0.15 and best["execution"]["in_hand"]
    # the JSON records the scenario, seed, object pose, cloud size and every attempt
    assert data["scenario"]["name"] == "cell" and "directives" in data["scenario"]["yaml"]
    assert data["seed"] == PICK_SEED and len(data["object_pose"]) == 7
    assert data["cloud"]["points"] > 1000
    assert data["summary"]["hypotheses"] == len(data["attempts"]) > 0
    for a in data["attempts"]:
        assert a["reachable"] or a["reason"]
    # the hypotheses are reached in rank order up to the one that lifted the cup, no further
    assert [a["reached"] for a in data["attempts"]] == [a["rank"] <= data["picked"] for a in data["attempts"]]
    assert all(a["reason"].startswith("not reached") for a in data["attempts"] if not a["reached"])
    # by its handle: the grasped loop, in the cup's frame, threads the handle by the oracle
    from topo_drake.holes import hole_curves, linking_numbers
    from topo_drake.poses import as_pose

    X_OW = as_pose(data["object_pose"]).inverse().GetAsMatrix4()
    loop = np.asarray(data["loops"][best["loop"]]["vertices"])
    assert linking_numbers(loop @ X_OW[:3, :3].T + X_OW[:3, 3], hole_curves("cup")) in ([1], [-1])
    assert data["loops"][best["loop"]]["seen_through"]["hole"] is True


def test_pick_recording_opens_in_chromium(cup_pick):
    """The recording is a real Meshcat scene once the viewer's JavaScript runs (headless
    Chromium's DOM): the robot, the hand, the table and the object, with playback controls."""
    _, _, html = cup_pick
    dom, text = dump_dom(html, timeout=300), html.read_text()
    checkbox = 'class="meshcat-visibility-checkbox"'
    assert checkbox not in text and dom.count(checkbox) > 20
    names = ["iiwa", "iiwa_link_7", "hand", "palm", "f3_distal", "table", "object"]
    missing = [n for n in names if f">{n}<" not in dom]
    assert not missing, missing
    assert ">play<" in dom and ">pause<" in dom and ">play<" not in text


# ----------------------------------------------------------------------------- a WSG pick
#: The WSG pick's seed: its cup lies on its side with the handle flat on the table, and the
#: first planned hypothesis lifts it (one execution in physics).
WSG_PICK_SEED = 1


def test_wsg_pick_lifts_the_cup_with_the_planned_pinch(tmp_path):
    """`topo-drake pick cup --hand wsg --views 3 --attempts 1`: the simulated cup ends at least
    15 cm above its start and touching the gripper; the executed hypothesis is a pinch that
    auto-grasp closed onto the handle (the opening below the 40 mm approach pre-shape) and
    that links it."""
    from topo_drake.cli import main
    from topo_drake.hands import get_hand

    out = tmp_path / "pick_wsg.json"
    argv = ["pick", "cup", "--hand", "wsg", "--views", "3", "--attempts", "1", "--seed", str(WSG_PICK_SEED)]
    status = main(argv + ["--json", str(out)])
    data = json.loads(out.read_text())
    assert data["scenario"]["name"] == "cell_wsg"
    assert status == 0 and data["success"] and data["summary"]["executed"] == 1
    best = data["attempts"][data["picked"]]
    assert best["lifted"] and best["execution"]["lift"] >= 0.15 and best["execution"]["in_hand"]
    assert best["max_gauss_linking"] == 1.0
    assert 0.0 < best["u"][0] < get_hand("wsg").approach_open[0] - 0.005
    # ties on GLI go to the bar deeper between the fingers: among equal GLIs the recorded
    # open-curve GLI never rises down the arm's ranking
    ranked = sorted(data["attempts"], key=lambda a: a["rank"])
    assert all(len(a["gauss_linking_open"]) == 1 for a in ranked)
    for a, b in zip(ranked, ranked[1:]):
        if a["max_gauss_linking"] == b["max_gauss_linking"]:
            assert a["gauss_linking_open"][0] >= b["gauss_linking_open"][0]
