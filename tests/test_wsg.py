"""The Schunk WSG 50 gripper: its description against the SDF's own geometry (parsed here from
the XML, independently of Drake), its Jacobians against finite differences, and the controller
closing it around a torus."""

import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from topo_drake.hands import get_hand, hand_names

pytest.importorskip("pydrake")
from pydrake.math import RigidTransform, RotationMatrix  # noqa: E402

from topo_drake.packages import local_drake_models  # noqa: E402

pytestmark = pytest.mark.xdist_group("drake_wsg")

SDF_REL = "wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf"


def _sdf_root():
    base = local_drake_models()
    if base is None or not (base / SDF_REL).is_file():
        pytest.skip("needs the local drake_models copy (TOPO_DRAKE_DRAKE_MODELS)")
    return ET.parse(base / SDF_REL).getroot().find("model")


def _pose(text):
    """4x4 transform of an SDF <pose> "x y z roll pitch yaw" (fixed-axis roll, pitch, yaw)."""
    v = [float(x) for x in (text or "0 0 0 0 0 0").split()]
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", v[3:]).as_matrix()
    T[:3, 3] = v[:3]
    return T


class SdfGripper:
    """The gripper as the SDF describes it: link poses in the model frame, joint axes (in the
    child link's frame, SDF 1.7's default), limits, collision boxes and spheres."""

    def __init__(self, model):
        self.links = {lk.get("name"): lk for lk in model.findall("link")}
        self.X_ML = {n: _pose(lk.findtext("pose")) for n, lk in self.links.items()}
        self.joints = {}
        for j in model.findall("joint"):
            axis = j.find("axis")
            self.joints[j.findtext("child")] = {
                "name": j.get("name"),
                "type": j.get("type"),
                "xyz": np.array([float(x) for x in axis.findtext("xyz").split()]),
                "lower": float(axis.find("limit").findtext("lower")),
                "upper": float(axis.find("limit").findtext("upper")),
            }

    def box(self, link):
        for c in self.links[link].findall("collision"):
            size = c.find("geometry/box/size")
            if size is not None:
                return np.array([float(x) for x in size.text.split()]), _pose(c.findtext("pose"))[:3, 3]
        raise AssertionError(f"no box on {link}")

    def spheres(self, link):
        out = []
        for c in self.links[link].findall("collision"):
            r = c.find("geometry/sphere/radius")
            if r is not None:
                out.append((_pose(c.findtext("pose"))[:3, 3], float(r.text)))
        return out

    def point_in_palm(self, link, p_L, q):
        """A point p_L fixed in ``link`` at joint travel q, in the palm (``body``) frame."""
        j = self.joints[link]
        X = self.X_ML[link].copy()
        X[:3, 3] += q * (X[:3, :3] @ j["xyz"])  # prismatic: the child slides along its axis
        p_M = X[:3, :3] @ p_L + X[:3, 3]
        X_MB = self.X_ML["body"]
        return X_MB[:3, :3].T @ (p_M - X_MB[:3, 3])


@pytest.fixture(scope="module")
def sdf():
    return SdfGripper(_sdf_root())


@pytest.fixture(scope="module")
def scene():
    from topo_drake.scene import HandScene

    _sdf_root()
    return HandScene(hand="wsg")


def test_registry_and_description():
    hand = get_hand("wsg")
    assert hand_names() == ["barrett", "wsg"]
    assert hand.nu == 1 and hand.n_tangent == 7 and hand.actuated_names == ("opening",)
    assert hand.u_units == ("m",) and hand.closing_signs == (-1.0,) and hand.closing_u == (0,)
    assert hand.scenario == "wsg" and hand.start_axis == "V2" and hand.closed_curves
    assert get_hand("barrett").closing_signs == (1.0,) * 3 and get_hand("barrett").min_loop_diameter == 0.03
    d = hand.to_dict()
    assert d["model_file"].startswith("package://drake_models/wsg_50_description/")
    assert d["control_curves"] == [["left_tip", "left_root", "palm_centre", "right_root", "right_tip"]]


def test_unknown_hand_lists_the_hands_in_one_line():
    proc = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", "grasp", "cup", "--hand", "shadow"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr == "topo-drake: error: unknown hand 'shadow'; available: barrett, wsg\n"
    assert proc.stdout == ""


def test_limits_and_coupling_are_the_sdf_joints(sdf, scene):
    hand = scene.hand
    left, right = sdf.joints["left_finger"], sdf.joints["right_finger"]
    assert hand.joint_names == (left["name"], right["name"])
    np.testing.assert_allclose(hand.joint_lower, [left["lower"], right["lower"]])
    np.testing.assert_allclose(hand.joint_upper, [left["upper"], right["upper"]])
    # the opening spans both fingers' travel; each finger takes half of it
    assert hand.u_upper[0] == pytest.approx(
        (left["upper"] - left["lower"]) + (right["upper"] - right["lower"])
    )
    for u in (0.0, 0.03, 0.11):
        qL, qR = hand.joint_positions([u])
        assert qR == pytest.approx(u / 2) and qL == pytest.approx(-u / 2)
    # Drake's own joint limits agree
    plant = scene.plant
    for name, lo, hi in (
        (left["name"], left["lower"], left["upper"]),
        (right["name"], right["lower"], right["upper"]),
    ):
        j = plant.GetJointByName(name)
        assert j.position_lower_limits()[0] == pytest.approx(lo) and j.position_upper_limits()[
            0
        ] == pytest.approx(hi)


def test_fingertips_over_the_opening_range_match_the_sdf(sdf, scene):
    """Each control-curve vertex against the SDF: fingertips and roots at the ends of each
    finger's collision box, the palm centre at the middle of the body box's front face."""
    hand = scene.hand
    (size_f, c_f), (size_b, c_b) = sdf.box("right_finger"), sdf.box("body")
    assert np.allclose(sdf.box("left_finger")[0], size_f)
    tip, root = c_f + [0, size_f[1] / 2, 0], c_f - [0, size_f[1] / 2, 0]
    palm = c_b + [0, size_b[1] / 2, 0]
    worst = 0.0
    rng = np.random.default_rng(5)
    for u in np.linspace(0.0, hand.u_upper[0], 12):
        qL, qR = -u / 2, u / 2
        want = np.array(
            [
                sdf.point_in_palm("left_finger", tip, qL),
                sdf.point_in_palm("left_finger", root, qL),
                palm,
                sdf.point_in_palm("right_finger", root, qR),
                sdf.point_in_palm("right_finger", tip, qR),
            ]
        )
        # in the palm frame, and after an arbitrary palm pose
        X = RigidTransform(
            RotationMatrix(Rotation.random(random_state=rng).as_matrix()), rng.uniform(-0.3, 0.3, 3)
        )
        for pose, w in ((RigidTransform(), want), (X, want @ X.rotation().matrix().T + X.translation())):
            scene.set_configuration(pose, [u])
            (got,) = scene.control_curves()
            worst = max(worst, np.abs(got - w).max())
        # the fingertips are u + (twice the tip-to-tip offset at u = 0) apart and symmetric
        assert want[4, 0] == pytest.approx(-want[0, 0]) and want[4, 0] - want[0, 0] == pytest.approx(
            u + 0.023
        )
    assert worst < 1e-9
    # the fingers stand on the palm face and reach 82 mm past it
    assert root[1] + sdf.X_ML["right_finger"][1, 3] - sdf.X_ML["body"][1, 3] == pytest.approx(
        palm[1], abs=1e-3
    )
    np.testing.assert_allclose(hand.palm_centre_P, palm, atol=1e-12)


def test_pad_gap_and_min_loop_diameter_from_the_sdf(sdf, scene):
    """The tip pads (small spheres) stand proud of the finger boxes on the inner side: the pad
    gap is u + 5 mm, and the finger is 15 mm thick with them: the minimum loop."""
    hand = scene.hand
    size_f, c_f = sdf.box("right_finger")
    spheres = sdf.spheres("right_finger")
    inner = min(p[0] - r for p, r in spheres)  # innermost pad surface, finger frame x
    thickness = (c_f[0] + size_f[0] / 2) - inner
    assert thickness == pytest.approx(0.015)
    assert hand.min_loop_diameter == pytest.approx(thickness)
    for u in (0.0, 0.05):
        gap = (
            sdf.point_in_palm("right_finger", np.array([inner, 0, 0]), u / 2)[0]
            - sdf.point_in_palm("left_finger", np.array([inner, 0, 0]), -u / 2)[0]
        )
        assert gap == pytest.approx(u + 0.005)
    # the collision geometry Drake loaded is the same: the right finger's inner extent
    scene.set_configuration(RigidTransform(), [0.05])
    meshes = scene.hand_meshes()
    assert meshes["right_finger"].bounds[0, 0] - meshes["left_finger"].bounds[1, 0] == pytest.approx(
        0.055, abs=2e-4
    )


def _exp(w):
    return Rotation.from_rotvec(w).as_matrix()


def _perturbed(X, u, dp, h):
    R = _exp(dp[:3] * h) @ X.rotation().matrix()
    return RigidTransform(RotationMatrix(R), X.translation() + dp[3:6] * h), u + dp[6:] * h


def test_control_curve_and_palm_jacobians_match_finite_differences(scene):
    rng = np.random.default_rng(3)
    hand = scene.hand
    h = 1e-6
    for _ in range(8):
        X = RigidTransform(
            RotationMatrix(Rotation.random(random_state=rng).as_matrix()), rng.uniform(-0.5, 0.5, 3)
        )
        u = rng.uniform(hand.u_lower + 1e-3, hand.u_upper - 1e-3)
        scene.set_configuration(X, u)
        (J,) = scene.control_curve_jacobians()
        c, Jc = scene.palm_centre_jacobian()
        for i in range(hand.n_tangent):
            e = np.zeros(hand.n_tangent)
            e[i] = 1.0
            scene.set_configuration(*_perturbed(X, u, e, h))
            (cp,), xp = scene.control_curves(), scene.palm_centre()
            scene.set_configuration(*_perturbed(X, u, e, -h))
            (cm,), xm = scene.control_curves(), scene.palm_centre()
            np.testing.assert_allclose(J[:, :, i], (cp - cm) / (2 * h), atol=1e-7)
            np.testing.assert_allclose(Jc[:, i], (xp - xm) / (2 * h), atol=1e-7)
        # opening moves each fingertip by half the opening rate along the palm x axis (to 1e-6:
        # the SDF turns the left finger by 3.141592 rad, not pi)
        np.testing.assert_allclose(J[0, :, 6], -0.5 * X.rotation().matrix()[:, 0], atol=1e-6)
        np.testing.assert_allclose(J[4, :, 6], 0.5 * X.rotation().matrix()[:, 0], atol=1e-12)


# ----------------------------------------------------------------------------- on a torus
@pytest.fixture(scope="module")
def torus_setup():
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.topology import find_loops, segment_frames

    _sdf_root()
    cloud = load_points("torus", seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=get_hand("wsg").min_loop_diameter)
    assert len(loops.loops) == 1
    frames = segment_frames(subdivide_loop(loops.loops[0].vertices))
    return cloud, loops, frames, GraspDiagram(cloud.mesh, hand="wsg")


@pytest.mark.parametrize("where", ["start", "near contact"])
def test_task_jacobian_equals_finite_differences(torus_setup, where):
    from topo_drake.control.diagram import StopRule
    from topo_drake.control.task_map import SegmentTarget, evaluate_task_map
    from topo_drake.planning import initial_configuration

    _, _, frames, system = torus_setup
    scene = system.scene
    target = SegmentTarget.from_frames(frames, 3)
    q, _ = initial_configuration(system, target)
    if where == "near contact":
        q = system.run(target, q, StopRule(max_iterations=400)).q

    def gamma(q):
        system.set_q(q)
        return evaluate_task_map(scene, target, scene.plant_context, system.query_object())

    g, J, _ = gamma(q)
    if where == "near contact":
        assert g[2] > 0, "the configuration should be inside the collision band"
    _, u = scene.pose_u_from(q)
    free = np.r_[np.ones(6), (u > 1e-4) & (u < system.hand.u_upper - 1e-4)]
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(3):
        dp = rng.normal(size=system.hand.n_tangent) * free
        dp /= np.linalg.norm(dp)
        qp = scene.q_from(*scene.integrate(*scene.pose_u_from(q), h * dp))
        qm = scene.q_from(*scene.integrate(*scene.pose_u_from(q), -h * dp))
        np.testing.assert_allclose(J @ dp, (gamma(qp)[0] - gamma(qm)[0]) / (2 * h), rtol=2e-4, atol=2e-6)


def test_start_pose_approaches_along_v2_with_the_fingers_across_the_bar(torus_setup):
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning import initial_configuration

    _, _, frames, system = torus_setup
    target = SegmentTarget.from_frames(frames, 0)
    q, w0 = initial_configuration(system, target)
    pose, u = system.scene.pose_u_from(q)
    R = pose.rotation().matrix()
    np.testing.assert_allclose(R @ system.hand.approach_axis_P, target.V2, atol=1e-12)  # towards M_i along V2
    assert abs(R[:, 2] @ target.T) == pytest.approx(1.0)  # fingers close in planes normal to the bar
    assert abs(R[:, 0] @ target.V1) == pytest.approx(1.0)  # and spread along V1: one through the hole
    np.testing.assert_allclose(system.scene.palm_centre(), target.M - 0.5 * target.V2, atol=1e-12)
    assert w0[0] > 0 and u[0] == pytest.approx(system.hand.open_u[0])


@pytest.mark.parametrize("controller", ["diffik", "jt"])
def test_grasp_around_the_torus_links_it(torus_setup, controller):
    """The controller brings the gripper round the bar, auto-grasp closes it onto the bar, and
    the closed finger curve links the torus's loop; the open curve alone links it by more
    than a half too (independent of the closing segment)."""
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import grasp_segment
    from topo_drake.invariants import gauss_linking

    cloud, loops, frames, system = torus_setup
    if controller == "jt":
        system = GraspDiagram(
            cloud.mesh, hand="wsg", controller="jt", decomposition=system.scene.decomposition
        )
    loop = loops.loops[0].vertices
    surface = loops.complex.boundary_surface()
    linked = 0
    for i in (0, 3):
        # the Jacobian-transpose steps are short 50 cm away: start it from the planned pre-grasp
        approach = "straight" if controller == "diffik" else "rrt"
        hyp = grasp_segment(system, loop, 0, i, SegmentTarget.from_frames(frames, i), surface, approach)
        assert hyp.accepted and hyp.min_distance >= -0.001
        (curve,) = np.asarray(hyp.control_curves)
        assert hyp.gauss_linking[0] == round(gauss_linking(curve, loop, closed_a=True, closed_b=True))
        if hyp.max_gauss_linking == 1.0:
            linked += 1
            assert hyp.autograsp["fingers"]["opening"] in ("contact", "contact at start")
            # the 30 mm bar lies between the fingers, whose boxes leave u + 11 mm: they stop on
            # it, not inside it (the 3 mm tip pads are beyond the bar)
            assert hyp.u[0] + 0.011 > 0.03 - 0.002
            assert gauss_linking(curve, loop, closed_a=False, closed_b=True) > 0.5
    assert linked >= 1


def test_auto_grasp_closes_the_opening_onto_a_block():
    """A 40 mm block between the open fingers: auto-grasp moves the palm up to it, then shrinks
    the opening until the pads touch it (pad gap u + 5 mm = 40 mm plus the contact band)."""
    import trimesh

    from topo_drake.autograsp import auto_grasp
    from topo_drake.constants import CONTACT_DISTANCE as CONTACT
    from topo_drake.control.diagram import GraspDiagram

    _sdf_root()
    block = trimesh.creation.box(extents=[0.04, 0.08, 0.03])  # long enough to reach the tip pads
    block.apply_translation([0.0, 0.125, 0.0])
    system = GraspDiagram(block, hand="wsg")
    q = system.scene.q_from(RigidTransform(), [0.09])
    g = auto_grasp(system, q)
    pose, u = system.scene.pose_u_from(g.q)
    assert g.fingers == {"opening": "contact"}
    # both pads stop where the signed distance reaches the contact band, CONTACT from the block
    assert u[0] + 0.005 == pytest.approx(0.04 + 2 * CONTACT, abs=1e-4)
    # the palm moved forward until contact with the block's near face (y = 0.085)
    assert pose.translation()[1] + system.hand.palm_centre_P[1] == pytest.approx(0.085, abs=CONTACT + 1e-4)
    assert g.travel == pytest.approx(0.085 - system.hand.palm_centre_P[1], abs=CONTACT + 1e-4)
    assert math.isfinite(system.signed_distance(g.q, 0.01).min_distance)


def _pads_x(system, q):
    """Palm-frame x (m) of the inner faces of the left and right tip pads at q."""
    from topo_drake.hands.wsg import PAD_INSET

    scene = system.scene
    scene.set_positions(q)
    plant, ctx = scene.plant, scene.plant_context
    X_PW = plant.EvalBodyPoseInWorld(ctx, scene.palm).inverse()
    out = []
    for name, inward in (("left_finger", 1.0), ("right_finger", -1.0)):
        X_PF = X_PW @ plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(name, scene.hand_instance))
        out.append(X_PF.translation()[0] + inward * PAD_INSET)
    return out


@pytest.mark.parametrize("offset", [0.012, -0.02])
def test_parallel_closing_centres_the_palm_on_an_off_centre_block(offset):
    """A 40 mm block off the gripper's centre line by ``offset`` along the closing axis: the
    finger on its side touches first; the palm then follows that finger (which stays put)
    while the other closes, so the palm moved by ``offset`` along x (and nowhere else) and
    both pads end on the block's faces, 20 mm either side of the palm's centre line plus the
    contact band."""
    import trimesh

    from topo_drake.autograsp import auto_grasp
    from topo_drake.constants import CONTACT_DISTANCE as CONTACT
    from topo_drake.control.diagram import GraspDiagram

    _sdf_root()
    block = trimesh.creation.box(extents=[0.04, 0.08, 0.03])
    block.apply_translation([offset, 0.125, 0.0])
    system = GraspDiagram(block, hand="wsg")
    g = auto_grasp(system, system.scene.q_from(RigidTransform(), [0.09]))
    pose, u = system.scene.pose_u_from(g.q)
    assert g.fingers == {"opening": "contact"}
    np.testing.assert_allclose(g.shift, [offset, 0.0, 0.0], atol=2e-4)  # after the forward move
    left, right = _pads_x(system, g.q)
    assert left == pytest.approx(-0.02 - CONTACT, abs=2e-4)
    assert right == pytest.approx(0.02 + CONTACT, abs=2e-4)
    assert u[0] + 0.005 == pytest.approx(0.04 + 2 * CONTACT, abs=2e-4)


def test_a_contact_the_closing_does_not_drive_closer_does_not_stop_it():
    """The fingers' flanks rest on a plate (within the contact band, normal along the palm's
    z, across the closing direction) under a 40 mm block: the paper's rule stops at once
    ("contact at start"), the gripper's rule closes onto the block as if the plate were not
    there."""
    import dataclasses

    import trimesh

    from topo_drake.autograsp import auto_grasp
    from topo_drake.collision import ConvexDecomposition
    from topo_drake.constants import CONTACT_DISTANCE as CONTACT
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.hands.wsg import FINGER_HALF_LENGTH, FINGER_JOINT_Y

    _sdf_root()
    block = trimesh.creation.box(extents=[0.04, 0.02, 0.02])
    block.apply_translation([0.0, FINGER_JOINT_Y + FINGER_HALF_LENGTH - 0.01, 0.0])
    plate = trimesh.creation.box(extents=[0.2, 0.08, 0.004])  # from y = 40 mm, clear of the palm
    plate.apply_translation([0.0, 0.08, -0.011 - 0.0005 - 0.002])  # 0.5 mm under the side pads
    scene_mesh = trimesh.util.concatenate([block, plate])
    pieces = ConvexDecomposition(
        [np.asarray(block.vertices), np.asarray(plate.vertices)], "block+plate", {}, 0.0
    )
    system = GraspDiagram(scene_mesh, hand="wsg", decomposition=pieces)
    q = system.scene.q_from(RigidTransform(), [0.09])
    assert system.signed_distance(q, 0.01).min_distance == pytest.approx(0.0005, abs=1e-4)
    g = auto_grasp(system, q)
    assert g.fingers == {"opening": "contact"} and g.travel == 0.0
    left, right = _pads_x(system, g.q)
    assert (left, right) == (
        pytest.approx(-0.02 - CONTACT, abs=2e-4),
        pytest.approx(0.02 + CONTACT, abs=2e-4),
    )
    each = GraspDiagram(
        scene_mesh, hand=dataclasses.replace(system.hand, closing_rule="each"), decomposition=pieces
    )
    assert auto_grasp(each, q).fingers == {"opening": "contact at start"}


def test_parallel_closing_keeps_the_first_contact_when_nothing_is_on_the_other_side():
    """A 3 mm plate, thinner than the 5 mm the pads leave when closed: the right finger
    touches it, the palm follows, the left finger reaches the closed stop without touching:
    the grasp keeps the first contact (palm not moved sideways, the right finger in the
    contact band of the plate, the left one clear of it)."""
    import trimesh

    from topo_drake.autograsp import auto_grasp
    from topo_drake.constants import CONTACT_DISTANCE as CONTACT
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.hands.wsg import FINGER_HALF_LENGTH, FINGER_JOINT_Y

    _sdf_root()
    plate = trimesh.creation.box(extents=[0.003, 0.02, 0.02])
    plate.apply_translation([0.02, FINGER_JOINT_Y + FINGER_HALF_LENGTH - 0.01, 0.0])
    system = GraspDiagram(plate, hand="wsg")
    g = auto_grasp(system, system.scene.q_from(RigidTransform(), [0.09]))
    assert g.fingers == {"opening": "contact (one finger)"}
    np.testing.assert_allclose(g.shift, 0.0, atol=1e-12)
    sd = system.signed_distance(g.q, 0.05)
    near = {link: sd.distances[i] for link, i in sd.per_link().items()}
    assert 0.0 <= near["right_finger"] < CONTACT + 5e-5  # the bisection's last free value
    assert near["left_finger"] > 0.01


def test_bar_centred_moves_m_to_the_middle_of_the_bar():
    """A 12 mm bar (a box) with M_i on its inner face: M_i moves 6 mm along -V_i1; with no
    bar within reach (M_i in free space), the target is unchanged."""
    import trimesh

    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning.straight_line import bar_centred

    bar = trimesh.creation.box(extents=[0.012, 0.02, 0.2])  # x from -6 to +6 mm
    T, V1 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])  # centre of the loop at +x
    target = SegmentTarget(np.array([0.006, 0.0, 0.0]), T, V1, np.cross(T, V1))
    moved = bar_centred(target, bar)
    np.testing.assert_allclose(moved.M, [0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(moved.V1, V1)
    far = SegmentTarget(np.array([0.2, 0.0, 0.0]), T, V1, np.cross(T, V1))
    assert bar_centred(far, bar) is far


def test_experiments_take_several_hands():
    from topo_drake.experiments import ExperimentConfig

    config = ExperimentConfig(hand="barrett,wsg")
    assert config.hands == ("barrett", "wsg")
    assert config.for_hand("wsg").hand == "wsg" and config.for_hand("wsg").hands == ("wsg",)
    assert ExperimentConfig().hands == ("barrett",)
    proc = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", "experiment", "objects", "--hand", "barrett,shadow"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr == "topo-drake: error: unknown hand 'shadow'; available: barrett, wsg\n"


# ----------------------------------------------------------------------------- fitted pre-shape
#: A handle-like bar 8 mm thick (x in [-4, 4] mm) beside a wall (the mug's body) 20 mm away
#: (x >= 24 mm), both long along z; the loop runs on the bar's inner face x = +4 mm with its
#: centre at +x (V_i1 = +x), the bar along T = +z.
BAR_HALF, HOLE = 0.004, 0.020


def _bar_and_wall():
    import trimesh

    bar = trimesh.creation.box(extents=[2 * BAR_HALF, 0.03, 0.2])
    wall = trimesh.creation.box(extents=[0.04, 0.03, 0.2])
    wall.apply_translation([BAR_HALF + HOLE + 0.02, 0.0, 0.0])
    return bar, wall, trimesh.util.concatenate([bar, wall])


def _box_gap(points, box):
    """Signed distance (m) of each point (k,3) to the axis-aligned ``box`` (negative inside)."""
    lo, hi = box.bounds
    out = np.maximum(lo - points, points - hi)
    outside = np.linalg.norm(np.maximum(out, 0.0), axis=1)
    return np.where(out.max(axis=1) > 0, outside, out.max(axis=1))


def test_pre_shape_follows_the_bar_and_stays_within_the_limits():
    """Thin bars get narrower openings than thick ones; a hole narrower than a finger leaves the
    smallest gap; nothing opens past the limits or the 40 mm default, nothing measured is the
    default; the Barrett keeps its one pre-shape."""
    from topo_drake.constants import PRESHAPE_MIN_GAP

    hand = get_hand("wsg")
    lo, hi = float(hand.u_lower[0]), float(hand.u_upper[0])
    thin, thick = hand.pre_shape(0.004, HOLE)[0], hand.pre_shape(0.012, HOLE)[0]
    assert thin < thick < hand.open_u[0]
    # the pads stand (u + 5 mm - t) / 2 from the bar: half of the hole minus the 15 mm finger
    assert (thin + 0.005 - 0.004) / 2 == pytest.approx((HOLE - 0.015) / 2)
    narrow = hand.pre_shape(0.008, 0.010)[0]  # the finger does not fit: the smallest gap
    assert (narrow + 0.005 - 0.008) / 2 == pytest.approx(PRESHAPE_MIN_GAP)
    for t in (0.0, 0.001, 0.01, 0.03, 0.2, 1.0):
        for h in (None, 0.0, 0.005, 0.02, 0.06, 1.0):
            u = hand.pre_shape(t, h)
            assert lo <= u[0] <= hi
            assert u[0] <= max(hand.open_u[0], t + 2 * PRESHAPE_MIN_GAP - 0.005) + 1e-12
    assert hand.pre_shape(0.008, 1.0)[0] == pytest.approx(hand.open_u[0])  # a wide hole: 40 mm
    np.testing.assert_array_equal(hand.pre_shape(None, HOLE), hand.open_u)
    np.testing.assert_array_equal(hand.pre_shape(float("nan"), HOLE), hand.open_u)
    barrett = get_hand("barrett")
    np.testing.assert_array_equal(barrett.pre_shape(0.004, 0.02), barrett.open_u)


def test_fitted_pre_shape_keeps_the_finger_in_the_hole_clear_of_the_bar_and_the_wall(scene):
    """The bar and the hole measured on the mesh, the target centred on the bar and given its
    pre-shape: at the start orientation with the fingers across the bar, the finger in the
    hole stands as far from the bar as from the wall (the gaps measured on the hand's own
    collision geometry against the two boxes), both at least 2 mm; the 40 mm default pre-shape
    puts that finger into the wall."""
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning.start import start_rotation
    from topo_drake.planning.straight_line import bar_section, fitted_target

    bar, wall, mesh = _bar_and_wall()
    T, V1 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    target = SegmentTarget(np.array([BAR_HALF, 0.0, 0.0]), T, V1, np.cross(T, V1))
    thickness, hole = bar_section(target, mesh)
    assert thickness == pytest.approx(2 * BAR_HALF, abs=1e-9) and hole == pytest.approx(HOLE, abs=1e-9)
    fitted = fitted_target(target, mesh, scene.hand)
    np.testing.assert_allclose(fitted.M, 0.0, atol=1e-9)
    assert fitted.pre_shape[0] < 0.5 * scene.hand.open_u[0]
    R = start_rotation(fitted, False, scene.hand)
    # palm centre 50 mm before the bar along the approach axis: the 82 mm fingers reach past it
    X = RigidTransform(RotationMatrix(R), fitted.M - 0.05 * fitted.V2 - R @ scene.hand.palm_centre_P)

    def gaps(u):
        import trimesh

        scene.set_configuration(X, u)
        out = {}
        for link, m in scene.hand_meshes().items():
            pts = np.vstack([trimesh.sample.sample_surface(m, 4000, seed=0)[0], m.vertices])
            out[link] = (_box_gap(pts, bar).min(), _box_gap(pts, wall).min())
        return out

    fit = gaps(fitted.pre_shape)
    inner = max(fit, key=lambda link: -fit[link][1])  # the finger nearest the wall: in the hole
    assert inner in ("left_finger", "right_finger")
    d_bar, d_wall = fit[inner]
    assert d_bar == pytest.approx(d_wall, abs=3e-4)
    assert min(min(v) for v in fit.values()) >= 0.002 - 3e-4
    assert gaps(scene.hand.open_u)[inner][1] < -0.01  # the 40 mm pre-shape: 13.5 mm into the wall


def test_the_start_configuration_takes_the_targets_pre_shape(torus_setup):
    from dataclasses import replace

    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning import initial_configuration

    _, _, frames, system = torus_setup
    target = replace(SegmentTarget.from_frames(frames, 0), pre_shape=np.array([0.012]))
    _, u = system.scene.pose_u_from(initial_configuration(system, target)[0])
    assert u[0] == pytest.approx(0.012)


def test_a_fitted_pre_shape_needs_one_closing_length():
    from dataclasses import replace

    from topo_drake.errors import ParameterError

    with pytest.raises(ParameterError, match="fitted_pre_shape"):
        replace(get_hand("barrett"), fitted_pre_shape=True)


def _hollow_body_and_handle():
    """A hollow box (the cup's body: 6 mm walls round a 54 x 60 mm cavity, x in [-66, 0] mm)
    and a handle bar 8 mm thick 20 mm beside it (x in [20, 28] mm), all 0.2 m long along z."""
    import trimesh

    def box(x0, x1, y0, y1):
        b = trimesh.creation.box(extents=[x1 - x0, y1 - y0, 0.2])
        b.apply_translation([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        return b

    parts = [
        box(-0.006, 0.0, -0.036, 0.036),
        box(-0.066, -0.060, -0.036, 0.036),
        box(-0.060, -0.006, -0.036, -0.030),
        box(-0.060, -0.006, 0.030, 0.036),
        box(0.020, 0.028, -0.015, 0.015),
    ]
    return trimesh.util.concatenate(parts)


def test_the_straight_line_test_follows_the_fingers_of_a_gripper():
    """On the handle, both fingers' lines run through the hole and past the bar: free. On the
    body's wall, centred on it, the finger meant for the far side stands in the cavity, and
    its line back to the start crosses the body's side wall: blocked, though the paper's line
    from M_i is not. The Barrett's test is the paper's line alone."""
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning.straight_line import (
        approach_obstruction,
        fitted_target,
        straight_line_obstruction,
    )

    mesh = _hollow_body_and_handle()
    wsg, barrett = get_hand("wsg"), get_hand("barrett")
    T = np.array([0.0, 0.0, 1.0])

    def target(M, V1):
        V1 = np.asarray(V1, float)
        return fitted_target(SegmentTarget(np.asarray(M, float), T, V1, np.cross(T, V1)), mesh, wsg)

    handle = target([0.020, 0.0, 0.0], [-1.0, 0.0, 0.0])  # on the bar's inner face
    wall = target([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])  # on the body's outer face
    np.testing.assert_allclose(handle.M, [0.024, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(wall.M, [-0.003, 0.0, 0.0], atol=1e-9)
    for t in (handle, wall):
        offsets = wsg.straddle_offsets(t.pre_shape)
        assert offsets[0] == -offsets[1] == pytest.approx((t.pre_shape[0] + 0.005 + 0.015) / 2)

    def start(t):
        return t.M - 0.536 * t.V2

    assert approach_obstruction(mesh, start(handle), handle, wsg) is None
    assert straight_line_obstruction(mesh, start(wall), wall.M) is None
    assert approach_obstruction(mesh, start(wall), wall, wsg) is not None
    assert barrett.straddle_offsets(barrett.open_u) == ()
    assert approach_obstruction(mesh, start(wall), wall, barrett) is None


def test_a_blocked_start_says_which_line_is_blocked():
    """The rejection names the blocked line and where (distances from the boxes of
    ``_hollow_body_and_handle``). On the body's wall, the WSG from its start along V_i2: only
    the finger outside the loop (centred on the 6 mm wall at x = -3 mm, 13 mm out: x = -16 mm)
    is blocked, by the side wall 30-36 mm away. The Barrett from its start along -V_i1: the
    palm's line from M_i leaves the wall, crosses the cavity and meets the far wall, whose
    outer face is 63 mm from M_i. The WSG from that start: all three lines, each named."""
    from types import SimpleNamespace

    from topo_drake.approaches import straight_start
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.planning.straight_line import approach_obstructions, fitted_target

    mesh = _hollow_body_and_handle()
    wsg, barrett = get_hand("wsg"), get_hand("barrett")
    T, V1 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    wall = fitted_target(SegmentTarget(np.zeros(3), T, V1, np.cross(T, V1)), mesh, wsg)
    assert wsg.straddle_offsets(wall.pre_shape) == pytest.approx((0.013, -0.013))

    def lines(start, hand):
        return [(o.line, round(o.distance, 6)) for o in approach_obstructions(mesh, start, wall, hand)]

    along_v2, along_v1 = wall.M - 0.536 * wall.V2, wall.M - 0.5 * wall.V1
    assert lines(along_v2, wsg) == [("finger outside the loop", 0.036)]
    assert lines(along_v1, barrett) == [("palm", 0.063)]
    assert lines(along_v1, wsg) == [
        ("palm", 0.063),
        ("finger in the hole", 0.076),
        ("finger outside the loop", 0.05),
    ]

    def reason(blocked):
        hyp = SimpleNamespace(reason="")
        assert straight_start(None, wall, mesh, None, 0, hyp, blocked) is None
        return hyp.reason

    assert reason(approach_obstructions(mesh, along_v2, wall, wsg)) == (
        "the straight line of the finger outside the loop blocked 0.036 m from its place beside the bar"
    )
    assert reason(approach_obstructions(mesh, along_v1, wall, barrett)) == (
        "the palm's straight line to M_i blocked 0.063 m from M_i"
    )
    assert reason(approach_obstructions(mesh, along_v1, wall, wsg)).split("; ") == [
        "the palm's straight line to M_i blocked 0.063 m from M_i",
        "the straight line of the finger in the hole blocked 0.076 m from its place beside the bar",
        "the straight line of the finger outside the loop blocked 0.050 m from its place beside the bar",
    ]


def test_a_hypothesis_records_its_pre_shape_and_replays_with_it():
    """On a small torus (9 mm tube round a 39 mm hole) the WSG's target gets a fitted pre-shape
    narrower than 40 mm; the start, the recorded target and the replay (from the JSON round
    trip) all use it, and the replay ends where the hypothesis did."""
    import json

    from topo_drake.collision import convex_decomposition
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import grasp_segment, subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.replay import grasp_trajectory
    from topo_drake.topology import find_loops, segment_frames

    _sdf_root()
    cloud = load_points("torus", points=800, seed=0, scale=0.3)
    loops = find_loops(cloud.points, seed=0, hand_min_diameter=get_hand("wsg").min_loop_diameter)
    loop = loops.loops[0].vertices
    frames = segment_frames(subdivide_loop(loop, 0.05))
    system = GraspDiagram(cloud.mesh, hand="wsg", decomposition=convex_decomposition(cloud.mesh))
    surface = loops.complex.boundary_surface()
    hyp = grasp_segment(system, loop, 0, 0, SegmentTarget.from_frames(frames, 0), surface, "straight")
    assert hyp.accepted, hyp.reason
    pre = hyp.target["pre_shape"]
    assert 0.005 < pre[0] < 0.035
    data = json.loads(json.dumps(hyp.to_dict()))
    trajectory = grasp_trajectory(system, data, loop)
    assert trajectory.deviation < 1e-6
    _, u_start = system.scene.pose_u_from(trajectory.q[0])
    assert u_start[0] == pytest.approx(pre[0])


@pytest.mark.parametrize("camera_z", [0.5, -0.5])
def test_grasp_on_a_view_starts_the_gripper_on_the_cameras_side(tmp_path, camera_z):
    """``grasp --view`` orients each loop as the real-mug experiment does
    (``planning.start.toward_camera``): the torus (its hole's loop in the x-y plane) seen from
    above or from below, the WSG (which starts along the loop's normal, 50 cm out) starts every
    grasp target on the camera's side of the ring, whichever side that is."""
    import json

    from cli_run import run_main

    _sdf_root()
    out = tmp_path / "g.json"
    code, _, err = run_main(
        *("grasp", "torus", "--hand", "wsg", "--scale", "0.3", "--points", "800"),
        *("--view", f"0,0,{camera_z}", "--approach", "straight", "--segment-length", "0.1"),
        *("--no-figures", "--workers", "1", "--out", tmp_path / "g", "--json", out),
    )
    assert code == 0, err
    data = json.loads(out.read_text())
    starts = [(h["start_pose"][:3], h["target"]["M"]) for h in data["hypotheses"] + data["rejected"]]
    assert len(starts) >= 3
    for x, M in starts:
        assert (x[2] - M[2]) * np.sign(camera_z) > 0.4
