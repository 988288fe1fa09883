"""TopologyTaskMap composed in a user's own DiagramBuilder: every context, configuration,
object pose and target gets its own, fresh result, equal to ``evaluate_task_map`` on an
independently built scene; the scene cannot be wired so that SceneGraph sees another q."""

import numpy as np
import pytest

pytest.importorskip("pydrake")

from pydrake.common.eigen_geometry import Quaternion  # noqa: E402
from pydrake.geometry import Convex  # noqa: E402
from pydrake.math import RigidTransform  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from topo_drake.collision import ConvexDecomposition, convex_decomposition  # noqa: E402
from topo_drake.control.task_map import SegmentTarget, TopologyTaskMap, evaluate_task_map  # noqa: E402
from topo_drake.objects import get_mesh  # noqa: E402
from topo_drake.scene import HandScene  # noqa: E402

OUTPUTS = ("task_coordinates", "min_distance")
SHIFT = np.array([0.003, -0.002, 0.001])  # m, the object moved in one context


@pytest.fixture(scope="module")
def torus():
    mesh = get_mesh("torus")
    return mesh, convex_decomposition(mesh)


@pytest.fixture(scope="module")
def reference(torus):
    """An independently built scene (its own diagram) for the direct computation."""
    return HandScene(torus[0], decomposition=torus[1])


def _target():
    T = np.array([0.0, 1.0, 0.0])
    V1 = np.array([1.0, 0.0, 0.0])
    return SegmentTarget(np.array([0.1, 0.0, 0.0]), T, V1, np.cross(T, V1))


def _near_configs(scene, n, rng):
    """n configurations q (nq,) with some hand link 2-8 mm from the object (inside the
    collision band, so c and the min distance depend on where the object is)."""
    out = []
    for _ in range(4000):
        quat = rng.normal(size=4)
        x = rng.uniform([-0.25, -0.25, -0.2], [0.25, 0.25, 0.2])
        X = RigidTransform(Quaternion(quat / np.linalg.norm(quat)), x)
        q = scene.set_configuration(X, rng.uniform(scene.hand.u_lower, scene.hand.u_upper))
        if 0.002 < scene.signed_distance(0.05).min_distance < 0.008:
            out.append(q)
            if len(out) == n:
                return out
    raise AssertionError("no configuration near the torus")


def _direct(scene, q, target):
    scene.set_positions(q)
    gamma, _, sd = evaluate_task_map(scene, target, scene.plant_context, scene.query_object())
    return {"task_coordinates": gamma, "min_distance": np.array([min(sd.min_distance, 0.02)])}


def _users_diagram(mesh, decomposition, target):
    builder = DiagramBuilder()
    scene = HandScene(mesh, decomposition=decomposition, builder=builder)
    task_map = builder.AddSystem(TopologyTaskMap(scene, target))
    builder.ExportInput(scene.get_positions_input_port(), "q")
    builder.ConnectInput("q", task_map.GetInputPort("hand_positions"))
    builder.Connect(scene.scene_graph.get_query_output_port(), task_map.GetInputPort("query_object"))
    for name in OUTPUTS:
        builder.ExportOutput(task_map.GetOutputPort(name), name)
    return scene, task_map, builder.Build()


def _outputs(diagram, context):
    return {name: np.array(diagram.GetOutputPort(name).Eval(context), copy=True) for name in OUTPUTS}


def _assert_equal(got, want):
    for name in OUTPUTS:
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=1e-10, err_msg=name)


def test_two_contexts_a_moved_object_and_a_new_target(torus, reference):
    mesh, decomposition = torus
    target = _target()
    scene, task_map, diagram = _users_diagram(mesh, decomposition, target)
    q1, q2 = _near_configs(reference, 2, np.random.default_rng(4))
    want1, want2 = _direct(reference, q1, target), _direct(reference, q2, target)
    assert abs(want1["task_coordinates"][3] - want2["task_coordinates"][3]) > 1e-3  # c differs

    c1, c2 = diagram.CreateDefaultContext(), diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(c1, q1)
    diagram.get_input_port(0).FixValue(c2, q2)
    _assert_equal(_outputs(diagram, c1), want1)
    _assert_equal(_outputs(diagram, c2), want2)  # not c1's result
    _assert_equal(_outputs(diagram, c1), want1)
    diagram.get_input_port(0).FixValue(c1, q2)  # a new q in the same context
    _assert_equal(_outputs(diagram, c1), want2)

    # the object moved in one context only (each convex piece replaced by its shifted copy)
    c3 = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(c3, q1)
    _assert_equal(_outputs(diagram, c3), want1)
    sg = scene.scene_graph
    sg_context = sg.GetMyMutableContextFromRoot(c3)
    for i, (gid, piece) in enumerate(zip(scene.object_geometry_ids, decomposition.pieces, strict=True)):
        sg.ChangeShape(
            sg_context,
            scene.plant.get_source_id(),
            gid,
            Convex(np.ascontiguousarray((piece + SHIFT).T), f"moved_{i}"),
        )
    moved = HandScene(
        (mesh.vertices + SHIFT, mesh.faces),
        decomposition=ConvexDecomposition(
            [p + SHIFT for p in decomposition.pieces], "moved", decomposition.params, 0.0
        ),
    )
    want_moved = _direct(moved, q1, target)
    assert abs(want_moved["min_distance"][0] - want1["min_distance"][0]) > 1e-4
    _assert_equal(_outputs(diagram, c3), want_moved)
    _assert_equal(_outputs(diagram, c2), want2)  # the other contexts keep their object

    # a new segment frame (the numeric parameter) in one context
    other = SegmentTarget(
        np.array([0.0, 0.1, 0.0]),
        np.array([1.0, 0.0, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        np.array([0.0, 0.0, 1.0]),
    )
    task_map.set_target(task_map.GetMyMutableContextFromRoot(c2), other)
    _assert_equal(_outputs(diagram, c2), _direct(reference, q2, other))
    _assert_equal(_outputs(diagram, c1), want2)


def test_geometry_poses_have_one_source(torus, reference):
    """q fed to the task map only: SceneGraph's poses have no other source, so evaluating
    the outputs raises instead of silently using another configuration."""
    mesh, decomposition = torus
    builder = DiagramBuilder()
    scene = HandScene(mesh, decomposition=decomposition, builder=builder)
    task_map = builder.AddSystem(TopologyTaskMap(scene, _target()))
    builder.ExportInput(task_map.GetInputPort("hand_positions"), "q")
    builder.Connect(scene.scene_graph.get_query_output_port(), task_map.GetInputPort("query_object"))
    builder.ExportOutput(task_map.GetOutputPort("task_coordinates"), "gamma")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    (q,) = _near_configs(reference, 1, np.random.default_rng(5))
    diagram.get_input_port(0).FixValue(context, q)
    with pytest.raises(RuntimeError, match="InputPort.*position_to_geometry_pose.*is not connected"):
        diagram.GetOutputPort("gamma").Eval(context)
    assert "plant" not in {s.get_name() for s in diagram.GetSystems()}  # no plant state to draw poses from
