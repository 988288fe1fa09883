"""HTML replay of a grasp: faithful to the hypothesis, self-contained, and a real Meshcat scene
when opened in headless Chromium (Debian's ``chromium``; scripts/setup.sh installs it)."""

import json

import numpy as np
import pytest

pytest.importorskip("pydrake")

from chromium import dump_dom

from topo_drake.errors import ParameterError
from topo_drake.grasp import grasp_segment, subdivide_loop
from topo_drake.io import load_points
from topo_drake.topology import find_loops, segment_frames

pytestmark = pytest.mark.xdist_group("drake_replay")


@pytest.fixture(scope="module")
def one_grasp():
    """One hypothesis on the torus computed by Procedure 1's own segment function, and its diagram."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget

    cloud = load_points("torus", points=800, seed=0)
    loops = find_loops(cloud.points, seed=0)
    loop = loops.loops[0].vertices
    frames = segment_frames(subdivide_loop(loop, 0.2))
    system = GraspDiagram(cloud.mesh, decomposition=convex_decomposition(cloud.mesh))
    surface = loops.complex.boundary_surface()
    hyp = grasp_segment(system, loop, 0, 1, SegmentTarget.from_frames(frames, 1), surface, "straight")
    assert hyp.accepted, hyp.reason
    return cloud, loop, system, hyp


@pytest.fixture(scope="module")
def replay_file(one_grasp, tmp_path_factory):
    from topo_drake.replay import grasp_trajectory, write_grasp_replay

    cloud, loop, system, hyp = one_grasp
    # the hypothesis as a JSON round trip, as a user would load it from grasps.json
    data = json.loads(json.dumps(hyp.to_dict()))
    trajectory = grasp_trajectory(system, data, loop)
    path = tmp_path_factory.mktemp("replay") / "grasp.html"
    write_grasp_replay(
        cloud.mesh, trajectory, path, points=cloud.points, decomposition=system.scene.decomposition
    )
    return trajectory, path


def test_trajectory_reproduces_the_hypothesis(one_grasp, replay_file):
    from topo_drake.poses import pose_to_list

    cloud, loop, system, hyp = one_grasp
    trajectory, _ = replay_file
    scene = system.scene
    # starts at the recorded start pose with the open hand, ends at the recorded final grasp
    np.testing.assert_allclose(
        pose_to_list(scene.pose_u_from(trajectory.q[0])[0]), hyp.start_pose, atol=1e-12
    )
    X, u = scene.pose_u_from(trajectory.q[-1])
    np.testing.assert_allclose(pose_to_list(X), hyp.pose, atol=1e-9)
    np.testing.assert_allclose(u, hyp.u, atol=1e-9)
    assert trajectory.deviation < 1e-9
    # phases in Procedure 1's order, with controller iterates that actually move the hand
    order = [p for i, p in enumerate(trajectory.phases) if i == 0 or p != trajectory.phases[i - 1]]
    assert order == ["start", "control", "autograsp", "final"]
    control = trajectory.q[[p == "control" for p in trajectory.phases]]
    assert len(control) > 10 and np.linalg.norm(control[-1][4:7] - control[0][4:7]) > 0.1
    # the recorded control curves link the loop as the hypothesis says (independent GLI)
    from topo_drake.invariants import gauss_linking

    system.set_q(trajectory.q[-1])
    gli = [gauss_linking(c, loop, closed_a=False, closed_b=True) for c in system.scene.control_curves()]
    np.testing.assert_allclose(gli, hyp.gauss_linking, atol=1e-9)


def test_html_is_self_contained(replay_file):
    _, path = replay_file
    html = path.read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or html.lstrip().lower().startswith("<html")
    assert "<script src" not in html and 'rel="stylesheet" href' not in html
    assert len(html) > 100_000  # the viewer and the scene are inlined


def test_chromium_finds_the_scene(replay_file, one_grasp):
    _, path = replay_file
    system = one_grasp[2]
    dom = dump_dom(path, timeout=180)
    # the scene tree is built by the viewer's JavaScript: absent from the file, present in the DOM
    html = path.read_text()
    checkbox = 'class="meshcat-visibility-checkbox"'
    assert checkbox not in html and dom.count(checkbox) > 20
    names = ["object_visual", "loop", "target_M", "points", "control_curves", *system.hand.links]
    assert not [n for n in names if f">{n}<" in html]
    missing = [n for n in names if f">{n}<" not in dom]
    assert not missing, missing
    # the recording became an animation with playback controls
    assert ">play<" in dom and ">pause<" in dom and ">play<" not in html


def test_rejected_hypothesis_is_a_clear_error(one_grasp, tmp_path):
    from topo_drake.replay import write_grasp_replay

    cloud, loop, system, hyp = one_grasp
    rejected = {**hyp.to_dict(), "accepted": False, "reason": "straight line to M_i blocked 0.400 m from M_i"}
    with pytest.raises(ParameterError, match=r"^this start pose was rejected: there is no grasp to replay"):
        write_grasp_replay(cloud.mesh, rejected, tmp_path / "x.html", system=system)
    assert not (tmp_path / "x.html").exists()


def test_unwritable_path_is_a_clear_error(one_grasp, tmp_path):
    from topo_drake.replay import write_grasp_replay

    cloud, loop, system, hyp = one_grasp
    with pytest.raises(ParameterError, match=r"^cannot write HTML replay .*: folder .* does not exist$"):
        write_grasp_replay(cloud.mesh, hyp, tmp_path / "missing" / "x.html", system=system)


def test_rrt_hypothesis_replays_its_approach_path(one_grasp):
    """With approach "rrt" the replay runs along the planned path, then re-runs the controller
    from its end and lands on the recorded grasp."""
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import APPROACHES
    from topo_drake.poses import pose_to_list
    from topo_drake.replay import grasp_trajectory

    if "rrt" not in APPROACHES:
        pytest.skip("the rrt approach is not wired into grasp.py in this build")
    cloud, loop, system, _ = one_grasp
    loops = find_loops(cloud.points, seed=0)
    frames = segment_frames(subdivide_loop(loop, 0.2))
    hyp = grasp_segment(
        system,
        loop,
        0,
        3,
        SegmentTarget.from_frames(frames, 3),
        loops.complex.boundary_surface(),
        "rrt",
        seed=5,
    )
    assert hyp.accepted and len(hyp.approach_path) >= 2, hyp.reason
    trajectory = grasp_trajectory(system, json.loads(json.dumps(hyp.to_dict())), loop)
    assert trajectory.deviation < 1e-9
    approach = trajectory.q[[p == "approach" for p in trajectory.phases]]
    X_end = system.scene.pose_u_from(approach[-1])[0]
    np.testing.assert_allclose(pose_to_list(X_end), hyp.approach_path[-1], atol=1e-9)
    order = [p for i, p in enumerate(trajectory.phases) if i == 0 or p != trajectory.phases[i - 1]]
    assert order == ["start", "approach", "control", "autograsp", "final"]
