"""OMPL approach planning: collision-free paths (independent re-check), seeds, detours, errors."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("pydrake")
pytest.importorskip("ompl")

import trimesh
from pydrake.math import RigidTransform, RotationMatrix
from scipy.spatial import cKDTree

from topo_drake import planning
from topo_drake.errors import ParameterError
from topo_drake.planning import (
    PLANNERS,
    HandClearance,
    initial_configuration,
    plan_approach,
    rrt_approach,
)
from topo_drake.poses import interpolate_poses, pose_arrays, pose_to_list, quaternion_angle

pytestmark = pytest.mark.xdist_group("drake_planning")

CHECK_STEP = 0.002  # m, the independent re-check moves no hand point more than this


# ----------------------------------------------------------------------------- independent check
class IndependentCollisionCheck:
    """Hand-object collision test that shares nothing with the planner's Drake/V-HACD query.

    The hand's collision primitives (boxes, cylinders, capsules) as trimesh convex meshes in the
    palm frame (open pre-shape), and the original object mesh (not its convex decomposition),
    sampled every ~``spacing`` metres. A pose collides when an object sample lies inside a hand
    primitive (half-space test), or closer than ``contact`` to a hand sample (a shallow
    penetration between samples).
    """

    def __init__(self, scene, object_mesh, u, spacing=0.0015, contact=0.001):
        ctx = scene.plant.CreateDefaultContext()
        scene.plant.SetPositions(ctx, scene.q_from(RigidTransform(), u))
        meshes = list(scene.hand_meshes(plant_context=ctx).values())
        self.pieces = []
        for m in meshes:
            for part in m.split(only_watertight=False):
                hull = part.convex_hull
                c = hull.vertices.mean(axis=0)
                self.pieces.append(
                    (
                        hull.face_normals.copy(),
                        np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0]),
                        c,
                        float(np.linalg.norm(hull.vertices - c, axis=1).max()),
                    )
                )
        hand_all = trimesh.util.concatenate(meshes)
        hand_points = trimesh.sample.sample_surface(hand_all, int(hand_all.area / spacing**2), seed=1)[0]
        self.hand_tree = cKDTree(hand_points)
        self.radius = float(np.linalg.norm(hand_all.vertices, axis=1).max()) + 0.005
        self.contact = contact
        n_obj = int(object_mesh.area / spacing**2)
        self.object_points = np.vstack(
            [trimesh.sample.sample_surface(object_mesh, n_obj, seed=2)[0], object_mesh.vertices]
        )
        self.tree = cKDTree(self.object_points)

    def collides(self, x, quat) -> bool:
        R = RotationMatrix(_quat(quat)).matrix()
        for normals, offsets, c, r in self.pieces:
            near = self.tree.query_ball_point(x + R @ c, r + self.contact)
            if not near:
                continue
            P = (self.object_points[near] - x) @ R  # object samples in the palm frame
            if np.any(np.all(P @ normals.T <= offsets + 1e-9, axis=1)):
                return True
            d, _ = self.hand_tree.query(P, distance_upper_bound=self.contact)
            if np.isfinite(d).any():
                return True
        return False

    def path_free(self, path_poses, step=CHECK_STEP) -> bool:
        """Every pose along the path, densified so that no hand point moves more than step."""
        poses = [(np.array(p[:3]), np.array(p[3:])) for p in path_poses]
        for (x1, q1), (x2, q2) in zip(poses, poses[1:]):
            sweep = np.linalg.norm(x2 - x1) + self.radius * quaternion_angle(q1, q2)
            n = max(1, int(np.ceil(sweep / step)))
            xs, qs = interpolate_poses(x1, q1, x2, q2, np.arange(n + 1) / n)
            if any(self.collides(x, q) for x, q in zip(xs, qs)):
                return False
        return True


def _quat(wxyz):
    from pydrake.common.eigen_geometry import Quaternion

    return Quaternion(np.asarray(wxyz, float) / np.linalg.norm(wxyz))


def _pose(x, R=None):
    R = np.eye(3) if R is None else np.asarray(R, float)
    return RigidTransform(RotationMatrix(R), np.asarray(x, float))


# ----------------------------------------------------------------------------- a wall between poses
@pytest.fixture(scope="module")
def wall_scene():
    """A standalone HandScene with a 30 x 30 x 1 cm wall in the plane x = 0."""
    from topo_drake.scene import HandScene

    wall = trimesh.creation.box(extents=[0.01, 0.30, 0.30])
    return HandScene(wall), wall


# Palm facing +x (approach axis +z of the palm -> world +x).
FACING_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
WALL_START = _pose([-0.45, 0.0, 0.0], FACING_X)
WALL_GOAL = _pose([0.12, 0.0, 0.0], FACING_X)


@pytest.fixture(scope="module")
def wall_paths(wall_scene):
    scene, _ = wall_scene
    return {
        seed: plan_approach(scene, WALL_START, WALL_GOAL, seed=seed, time_budget=5.0) for seed in (3, 3, 4)
    } | {"again": plan_approach(scene, WALL_START, WALL_GOAL, seed=3, time_budget=5.0)}


def test_wall_blocks_the_straight_motion(wall_scene):
    scene, _ = wall_scene
    checker = HandClearance(scene)
    s, g = pose_arrays(WALL_START), pose_arrays(WALL_GOAL)
    assert checker.valid(*s) and checker.valid(*g)
    assert not checker.motion_free(*s, *g)


def test_rrt_path_goes_around_the_wall(wall_scene, wall_paths):
    scene, wall = wall_scene
    res = wall_paths[3]
    assert res.ok, res.reason
    assert res.method == "rrtconnect" and res.start_kind == "heuristic"
    assert len(res.path_poses) >= 3 and len(res.path) == len(res.path_poses)
    np.testing.assert_allclose(res.path_poses[0][:3], WALL_START.translation(), atol=1e-9)
    np.testing.assert_allclose(res.path_poses[-1][:3], WALL_GOAL.translation(), atol=1e-9)
    np.testing.assert_allclose(res.goal_q, res.path[-1])
    check = IndependentCollisionCheck(scene, wall, scene.hand.open_u)
    assert check.path_free(res.path_poses)
    # the detour leaves the wall's plane region: some waypoint is beyond its edge
    P = np.array(res.path_poses)[:, :3]
    assert np.max(np.abs(P[:, 1:]).max(axis=1)) > 0.15
    json.dumps(res.to_dict())


def test_independent_check_sees_the_wall(wall_scene):
    """The re-check is not vacuous: the straight motion through the wall fails it."""
    scene, wall = wall_scene
    check = IndependentCollisionCheck(scene, wall, scene.hand.open_u)
    straight = [pose_to_list(WALL_START), pose_to_list(WALL_GOAL)]
    assert not check.path_free(straight)


def test_same_seed_same_path(wall_paths):
    a, b, c = wall_paths[3], wall_paths["again"], wall_paths[4]
    assert a.ok and b.ok and c.ok
    assert np.array_equal(np.array(a.path_poses), np.array(b.path_poses))
    assert len(a.path_poses) != len(c.path_poses) or not np.allclose(a.path_poses, c.path_poses)


@pytest.mark.parametrize("planner, budget", [("rrt", 5.0), ("rrtstar", 2.0)])
def test_other_planners(wall_scene, planner, budget):
    """RRT stops at its first path; RRT* refines it until the budget ends (or 1.5x the straight
    distance)."""
    scene, wall = wall_scene
    res = plan_approach(scene, WALL_START, WALL_GOAL, planner=planner, seed=1, time_budget=budget)
    assert res.ok, res.reason
    assert res.method == planner
    assert IndependentCollisionCheck(scene, wall, scene.hand.open_u).path_free(res.path_poses)


def test_motion_check_resolution_catches_a_thin_plate():
    """A 1 mm plate between two free poses: caught at 5 mm / 2 deg, in few queries."""
    from topo_drake.scene import HandScene

    plate = trimesh.creation.box(extents=[0.001, 0.4, 0.4])
    scene = HandScene(plate)
    checker = HandClearance(scene)
    s, g = pose_arrays(_pose([-0.5, 0, 0], FACING_X)), pose_arrays(_pose([0.5, 0, 0], FACING_X))
    assert checker.valid(*s) and checker.valid(*g)
    assert not checker.motion_free(*s, *g)
    assert checker.queries < 0.25 * (1.0 / 0.005)  # certified skipping far from the plate
    # a motion parallel to the plate, 10 cm away, is free
    a, b = pose_arrays(_pose([-0.22, -0.3, 0], FACING_X)), pose_arrays(_pose([-0.22, 0.3, 0], FACING_X))
    assert checker.motion_free(*a, *b)


def test_start_or_goal_in_collision(wall_scene):
    scene, _ = wall_scene
    inside = _pose([0.0, 0.0, 0.0], FACING_X)
    assert plan_approach(scene, inside, WALL_GOAL).reason == "start pose in collision"
    assert plan_approach(scene, WALL_START, inside).reason == "no collision-free pre-grasp pose"


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"planner": "prm"}, "unknown planner 'prm'; choose one of: " + ", ".join(PLANNERS)),
        ({"time_budget": 0.0}, "planning time budget must be a positive number of seconds, got 0.0"),
        ({"clearance": -0.001}, "clearance must be a finite non-negative distance in metres, got -0.001"),
        (
            {"resolution": (0.005, 0.0)},
            "resolution must be two positive numbers (metres, radians), got (0.005, 0.0)",
        ),
        ({"resolution": 0.005}, "resolution must be (metres, radians), got 0.005"),
    ],
)
def test_bad_parameters(wall_scene, kwargs, message):
    scene, _ = wall_scene
    with pytest.raises(ParameterError) as err:
        plan_approach(scene, WALL_START, WALL_GOAL, **kwargs)
    assert str(err.value) == message
    with pytest.raises(ParameterError) as err:
        rrt_approach(None, None, None, 0, **kwargs)
    assert str(err.value) == message


# ----------------------------------------------------------------------------- the grasp pipeline
@pytest.fixture(scope="module")
def torus_wall():
    """A torus loop, a GraspDiagram of torus + wall, and a segment whose straight line the wall
    blocks farther than 30 cm from M_i."""
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.objects import get_mesh
    from topo_drake.topology import find_loops, segment_frames

    cloud = load_points("torus", seed=0)
    loop = next(lp for lp in find_loops(cloud.points, seed=0).loops if lp.graspable)
    frames = segment_frames(subdivide_loop(loop.vertices, 0.05))
    target = SegmentTarget.from_frames(frames, 0)
    torus = get_mesh("torus")
    # a 24 x 24 x 1 cm wall across -V1, 36 cm from M_i
    R = np.column_stack([target.T, np.cross(target.V1, target.T), target.V1])
    wall = trimesh.creation.box(extents=[0.24, 0.24, 0.01])
    wall.apply_transform(_pose(target.M - 0.36 * target.V1, R).GetAsMatrix4())
    scene_mesh = trimesh.util.concatenate([torus, wall])
    system = GraspDiagram(scene_mesh)
    return system, target, scene_mesh, initial_configuration, frames


def test_rrt_approach_around_a_wall(torus_wall):
    system, target, mesh, initial_configuration, _ = torus_wall
    res = rrt_approach(system, target, mesh, seed=0)
    assert res.straight_line_blocked is not None and res.straight_line_blocked > 0.3
    assert res.ok, res.reason
    assert res.method == "rrtconnect" and res.start_kind == "heuristic"
    q0, w0 = initial_configuration(system, target)
    np.testing.assert_allclose(res.start_q, q0, atol=1e-9)
    assert w0.min() > 0
    # the pre-grasp pose: palm centre 12-20 cm from M_i, approach axis within 80 deg of V1
    X, _ = system.scene.pose_u_from(res.goal_q)
    centre = X @ system.hand.palm_centre_P
    assert 0.12 - 1e-9 <= np.linalg.norm(centre - target.M) <= 0.20 + 1e-9
    assert (X.rotation().matrix() @ system.hand.approach_axis_P) @ target.V1 > np.cos(np.deg2rad(80.5))
    assert system.signed_distance(res.goal_q, 0.05).min_distance >= 0.005
    check = IndependentCollisionCheck(system.scene, mesh, system.hand.open_u)
    assert check.path_free(res.path_poses)
    again = rrt_approach(system, target, mesh, seed=0)
    assert np.array_equal(np.array(again.path_poses), np.array(res.path_poses))


def test_goal_region_and_goal_starts(torus_wall):
    """Goals: the heuristic orientation turned about T_i (fingers in Pi_i), palm centre 12-20 cm
    from M_i on the turned approach axis. Goal starts: each goal's orientation, palm centre on
    the 50 cm sphere on the same line from M_i (checked with scipy's rotations)."""
    from scipy.spatial.transform import Rotation

    system, target, _, initial_configuration, _ = torus_wall
    hand = system.hand
    X0, _ = system.scene.pose_u_from(initial_configuration(system, target)[0])
    goals = planning.pregrasp_poses(target, X0.rotation().matrix(), hand)
    starts = planning.goal_start_poses(target, goals, hand)
    assert len(goals) == len(starts) == len(planning.GOAL_TILTS) * len(hand.pregrasp_standoffs)

    def centre_axis(x, q):
        R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        return x + R @ hand.palm_centre_P, R @ hand.approach_axis_P, R

    tilts = []
    for (xg, qg), (xs, qs) in zip(goals, starts):
        cg, ag, Rg = centre_axis(xg, qg)
        cs, _, Rs = centre_axis(xs, qs)
        np.testing.assert_allclose(Rs, Rg, atol=1e-12)
        assert 0.12 - 1e-9 <= np.linalg.norm(cg - target.M) <= 0.20 + 1e-9
        np.testing.assert_allclose(target.M - cg, np.linalg.norm(target.M - cg) * ag, atol=1e-9)  # faces M_i
        assert abs(ag @ target.T) < 1e-9  # the approach axis stays in Pi_i
        assert np.linalg.norm(cs - target.M) == pytest.approx(0.5, abs=1e-9)
        np.testing.assert_allclose(
            cs - target.M, (cg - target.M) * 0.5 / np.linalg.norm(cg - target.M), atol=1e-9
        )
        tilts.append(np.degrees(np.arctan2(np.cross(target.V1, ag) @ target.T, ag @ target.V1)))
    # turned by every |tilt| of GOAL_TILTS, up to 180 degrees (approaching from the loop's centre)
    assert sorted({abs(round(t)) for t in tilts}) == sorted(
        {abs(round(np.degrees(t))) for t in planning.GOAL_TILTS}
    )


def test_rrt_approach_direct_when_free(torus_wall):
    """The segment across the loop has the wall behind the torus: the straight motion is the path."""
    from topo_drake.control.task_map import SegmentTarget

    system, _, mesh, _, frames = torus_wall
    far = SegmentTarget.from_frames(frames, len(frames.M) // 2)
    res = rrt_approach(system, far, mesh, seed=0)
    assert res.ok and res.method == "direct", res.reason
    assert res.straight_line_blocked is None
    assert len(res.path_poses) == 2
    assert IndependentCollisionCheck(system.scene, mesh, system.hand.open_u).path_free(res.path_poses)


# ----------------------------------------------------------------------------- clean output
def _path_line(stdout: str):
    return json.loads(next(line for line in stdout.splitlines() if line.startswith("PATH "))[5:])


def test_quiet_output_and_verbose_log(tmp_path, wall_paths):
    """No OMPL log lines or nanobind leak report at exit unless verbose; and the same seed gives
    the same path in a fresh process."""
    script = textwrap.dedent("""
        import json, sys, numpy as np, trimesh
        from pydrake.math import RigidTransform, RotationMatrix
        from topo_drake.scene import HandScene
        from topo_drake.planning import configure_ompl_output, plan_approach
        configure_ompl_output(verbose=sys.argv[1] == "1")
        R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        scene = HandScene(trimesh.creation.box(extents=[0.01, 0.3, 0.3]))
        res = plan_approach(scene, RigidTransform(RotationMatrix(R), [-0.45, 0, 0]),
                            RigidTransform(RotationMatrix(R), [0.12, 0, 0]), seed=3, time_budget=5.0)
        print(res.ok, res.method)
        print("PATH " + json.dumps(res.path_poses))
    """)
    path = tmp_path / "plan.py"
    path.write_text(script)
    quiet = subprocess.run([sys.executable, str(path), "0"], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout.splitlines()[0].split() == ["True", "rrtconnect"]
    assert "nanobind" not in quiet.stderr and "leaked" not in quiet.stderr
    assert "RRTConnect" not in quiet.stderr + quiet.stdout and "Info:" not in quiet.stderr + quiet.stdout
    assert _path_line(quiet.stdout) == wall_paths[3].path_poses
    loud = subprocess.run([sys.executable, str(path), "1"], capture_output=True, text=True, timeout=120)
    assert loud.returncode == 0, loud.stderr
    assert "RRTConnect" in loud.stderr + loud.stdout
    assert _path_line(loud.stdout) == wall_paths[3].path_poses


# ----------------------------------------------------------------------------- start axes of a hand
@pytest.mark.parametrize("hand_name", ["barrett", "wsg"])
def test_start_pose_along_the_hand_start_axis(hand_name):
    """start_rotation/start_position for each hand: its approach axis along its start axis (V_i1,
    or V_i2 for the WSG), its closing-plane normal along +-T_i (fingers in Pi_i), a proper rotation,
    and the palm centre start_distance behind M_i (checked against scipy's rotations)."""
    from types import SimpleNamespace

    from scipy.spatial.transform import Rotation

    from topo_drake.hands import get_hand
    from topo_drake.planning import start_axis, start_position, start_rotation

    hand = get_hand(hand_name)
    R = Rotation.random(random_state=7).as_matrix()
    target = SimpleNamespace(M=np.array([0.1, -0.2, 0.3]), T=R[:, 0], V1=R[:, 1], V2=R[:, 2])
    expected = R[:, 2] if hand.start_axis == "V2" else R[:, 1]
    np.testing.assert_allclose(start_axis(target, hand), expected, atol=1e-15)
    for flip, sign in ((False, 1.0), (True, -1.0)):
        Rp = start_rotation(target, flip, hand)
        np.testing.assert_allclose(Rotation.from_matrix(Rp).as_matrix(), Rp, atol=1e-12)
        assert np.linalg.det(Rp) == pytest.approx(1.0)
        np.testing.assert_allclose(Rp @ hand.approach_axis_P, expected, atol=1e-12)
        np.testing.assert_allclose(Rp @ hand.closing_plane_normal_P, sign * target.T, atol=1e-12)
        x = start_position(target, Rp, hand)
        np.testing.assert_allclose(
            x + Rp @ hand.palm_centre_P, target.M - hand.start_distance * expected, atol=1e-12
        )
