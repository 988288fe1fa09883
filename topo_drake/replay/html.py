"""A self-contained HTML 3-D replay of one grasp hypothesis (Drake Meshcat, ``StaticHtml``).

The replay shows the object, the loop, the target segment's midpoint M_i and the hand moving
through the hypothesis' trajectory (``replay.trajectory``: start, approach, control,
auto-grasp, final), with the control curves of the start and the final configuration drawn.
The frames are published with a ``MeshcatVisualizer`` while Meshcat records, the recording is
published as an animation and ``Meshcat.StaticHtml()`` gives one HTML file (the viewer's
JavaScript inlined; no server needed to open it), written atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba, Sphere, StartMeshcat
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.framework import DiagramBuilder

from topo_drake.collision import convex_decomposition
from topo_drake.control import CONTROLLERS
from topo_drake.control.diagram import GraspDiagram
from topo_drake.errors import NoLoopsError, ParameterError
from topo_drake.hands import HANDS
from topo_drake.replay.trajectory import GraspTrajectory, grasp_trajectory
from topo_drake.report import atomic_path, check_writable
from topo_drake.scene import HandScene

FPS = 30.0
PREFIX = "/topo_drake"


# ----------------------------------------------------------------------------- rendering
_MESHCAT = {}


def _meshcat():
    """One Meshcat server per process (localhost, works offline), cleared for each replay."""
    if "m" not in _MESHCAT:
        _MESHCAT["m"] = StartMeshcat()
    m = _MESHCAT["m"]
    m.Delete()
    m.DeleteRecording()
    return m


def _closed(v: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[:1]]).T


#: the replay's camera looks at the object's centre from this many object radii away
CAMERA_DISTANCE = 3.0


def camera_pose(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(camera position (3,), target (3,)) in metres that frame an object of vertices (N, 3):
    the target is the bounding-box centre, the camera ``CAMERA_DISTANCE`` bounding-sphere radii
    away, looking down at 30 degrees from the -y side (Meshcat's default of about 1 m shows a
    cup as a few pixels)."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.01)
    direction = np.array([0.0, -np.cos(np.pi / 6), np.sin(np.pi / 6)])
    return target + CAMERA_DISTANCE * radius * direction, target


def render_replay_html(
    object_mesh,
    trajectory: GraspTrajectory,
    *,
    hand: str = HANDS.default,
    decomposition=None,
    points=None,
    fps: float = FPS,
    meshcat=None,
) -> str:
    """The HTML text of a Meshcat recording of ``trajectory`` (see module doc).

    Args:
        object_mesh: trimesh of the object (m). points: optional (N,3) cloud to show.
        decomposition: the object's ConvexDecomposition (skips V-HACD).
        meshcat: a pydrake Meshcat (default: this process's, started on first use).
    """
    if len(trajectory) == 0:
        raise ParameterError("the trajectory has no frames to replay")
    m = meshcat if meshcat is not None else _meshcat()
    builder = DiagramBuilder()
    scene = HandScene(object_mesh, hand=hand, decomposition=decomposition, builder=builder)
    params = MeshcatVisualizerParams()
    params.publish_period = 1.0 / fps
    vis = MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, m, params)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    positions = scene.get_positions_input_port()  # the geometry poses Meshcat draws
    positions_context = positions.get_system().GetMyMutableContextFromRoot(context)
    if trajectory.loop is not None:
        m.SetLine(f"{PREFIX}/loop", _closed(trajectory.loop), 4.0, Rgba(0.1, 0.35, 0.95, 1.0))
    if trajectory.target_M is not None:
        m.SetObject(f"{PREFIX}/target_M", Sphere(0.004), Rgba(0.9, 0.1, 0.1, 1.0))
        m.SetTransform(f"{PREFIX}/target_M", RigidTransform(trajectory.target_M))
    camera, target = camera_pose(np.asarray(object_mesh.vertices, dtype=np.float64))
    m.SetCameraPose(camera, target)
    if points is not None:
        pts = np.asarray(points, dtype=np.float64)
        cloud = PointCloud(len(pts))
        cloud.mutable_xyzs()[:] = pts.T
        m.SetObject(f"{PREFIX}/points", cloud, 0.002, Rgba(0.4, 0.4, 0.4, 1.0))
    curve_frames = {"start": 0, "final": len(trajectory) - 1}
    colours = {"start": Rgba(0.95, 0.6, 0.1, 1.0), "final": Rgba(0.1, 0.7, 0.2, 1.0)}
    for name, k in curve_frames.items():
        scene.set_positions(trajectory.q[k])
        for j, c in enumerate(scene.control_curves()):
            m.SetLine(f"{PREFIX}/control_curves/{name}/{j}", np.asarray(c).T, 3.0, colours[name])
    animation = vis.StartRecording(set_transforms_while_recording=False)
    for k, q in enumerate(trajectory.q):
        context.SetTime(k / fps)
        positions.FixValue(positions_context, q)
        diagram.ForcedPublish(context)
    vis.StopRecording()
    last = int(round(len(trajectory) - 1))
    animation.SetProperty(0, f"{PREFIX}/control_curves/start", "visible", True)
    animation.SetProperty(1, f"{PREFIX}/control_curves/start", "visible", False)
    animation.SetProperty(0, f"{PREFIX}/control_curves/final", "visible", False)
    animation.SetProperty(last, f"{PREFIX}/control_curves/final", "visible", True)
    vis.PublishRecording()
    return m.StaticHtml()


def write_grasp_replay(
    object_mesh,
    hypothesis_or_trajectory,
    path,
    *,
    loop_vertices=None,
    points=None,
    hand: str = HANDS.default,
    controller: str = CONTROLLERS.default,
    params=None,
    decomposition=None,
    stop_rule=None,
    system=None,
    meshcat=None,
    fps: float = FPS,
) -> Path:
    """Write a self-contained HTML replay of one grasp to ``path`` (atomically).

    Args:
        object_mesh: trimesh of the object the grasp was generated on (the collision mesh
            given to ``generate_grasp_hypotheses``; m).
        hypothesis_or_trajectory: an accepted ``GraspHypothesis`` (or its dict), re-run on a
            GraspDiagram built here (or ``system``) with hand/controller/params/stop_rule; or a
            ``GraspTrajectory``.
        loop_vertices: (s,3) the loop the hypothesis grasps (m); points: (N,3) cloud to show.
        decomposition: the object's ConvexDecomposition (default: computed, cached on disk).

    Returns:
        path. Raises ParameterError for a rejected hypothesis or an unwritable path.
    """
    path = check_writable(path, "HTML replay")
    if isinstance(hypothesis_or_trajectory, GraspTrajectory):
        trajectory = hypothesis_or_trajectory
        if loop_vertices is not None:
            trajectory.loop = np.asarray(loop_vertices, dtype=np.float64)
    else:
        if system is None:
            decomposition = decomposition or convex_decomposition(object_mesh)
            system = GraspDiagram(
                object_mesh, hand=hand, controller=controller, params=params, decomposition=decomposition
            )
        decomposition = decomposition or system.scene.decomposition
        trajectory = grasp_trajectory(system, hypothesis_or_trajectory, loop_vertices, stop_rule)
    html = render_replay_html(
        object_mesh,
        trajectory,
        hand=hand,
        decomposition=decomposition,
        points=points,
        fps=fps,
        meshcat=meshcat,
    )
    with atomic_path(path) as tmp:
        tmp.write_text(html)
    return path


def replay_best_hypothesis(result, object_mesh, path, points=None, **kwargs) -> Path:
    """The replay of the best hypothesis of a ``GraspResult`` (``topo_drake.ranking``)."""
    from topo_drake.ranking import best_hypothesis

    if not result.hypotheses:
        raise NoLoopsError("no accepted grasp hypothesis to replay")
    best = best_hypothesis(result.hypotheses)
    loop = result.loops.loops[best.loop].vertices
    if result.scenario and "stop_rule" not in kwargs:  # re-run with the rule the grasps were made with
        from topo_drake.control.stop_rule import StopRule

        kwargs["stop_rule"] = StopRule(**result.scenario["stop_rule"])
    return write_grasp_replay(
        object_mesh,
        best,
        path,
        loop_vertices=loop,
        points=points,
        hand=result.hand,
        controller=result.controller,
        **kwargs,
    )
