"""HandScene: scenario files, object collision geometry (holes stay open), signed distances."""

import re
from importlib import resources

import numpy as np
import pytest
import trimesh
import yaml

pytest.importorskip("pydrake")
from pydrake.common.eigen_geometry import Quaternion  # noqa: E402
from pydrake.geometry import ProximityProperties  # noqa: E402
from pydrake.math import RigidTransform  # noqa: E402
from pydrake.multibody.plant import MultibodyPlant  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.primitives import ConstantVectorSource  # noqa: E402

from topo_drake import objects  # noqa: E402
from topo_drake.collision import convex_decomposition  # noqa: E402
from topo_drake.errors import GeometryError, InputError, ParameterError  # noqa: E402
from topo_drake.scenario import load_scenario, scenario_names  # noqa: E402
from topo_drake.scene import HandScene  # noqa: E402
from topo_drake.topology import find_loops  # noqa: E402

PROBE_RADIUS = 0.003  # a 6 mm thick probe
SPACING = 0.001


@pytest.fixture(scope="module")
def torus():
    return objects.get_mesh("torus")


@pytest.fixture(scope="module")
def torus_scene(torus):
    return HandScene(torus)


@pytest.fixture(scope="module")
def cup_scene():
    return HandScene(objects.get_mesh("cup"))


def test_scenarios_listed_and_parsed():
    """The built-in scenario loads through the typed schema; every default comes from the
    dataclasses (the file names only the hand and its directives)."""
    from pydrake.multibody.parsing import ModelDirective

    from topo_drake.collision import DEFAULT_VHACD, VhacdParams
    from topo_drake.constants import PLANNING_CLEARANCE as DEFAULT_CLEARANCE
    from topo_drake.control.controllers import ControllerParams
    from topo_drake.control.stop_rule import StopRule
    from topo_drake.planning import DEFAULT_TIME_BUDGET

    assert "barrett" in scenario_names()
    sc = load_scenario("barrett")
    assert sc.name == "barrett" and sc.hand == "barrett" and sc.hand_model_instance == "hand"
    assert len(sc.directives) == 1 and isinstance(sc.directives[0], ModelDirective)
    assert sc.directives[0].add_model.file.endswith("barrett_hand.sdf")
    assert sc.controller == ControllerParams() and sc.controller.delta == 0.8  # paper Eq. 5
    assert sc.stop_rule == StopRule() and sc.stop_rule.window == 200  # paper Sec. IV
    assert sc.object.vhacd == VhacdParams() and sc.object.vhacd.to_kwargs() == DEFAULT_VHACD
    assert sc.signed_distance.collision_distance == 0.01  # paper Sec. III-C: 1 cm
    assert (sc.planner.time_budget, sc.planner.clearance) == (DEFAULT_TIME_BUDGET, DEFAULT_CLEARANCE)
    raw = (resources.files("topo_drake") / "scenarios" / "barrett.yaml").read_text()
    written = set(yaml.safe_load(raw)["scenario"])
    assert not {"controller", "stop_rule", "planner", "vhacd", "signed_distance"} & written


def test_scenario_round_trips_through_its_dict_and_yaml(tmp_path):
    """to_dict (what grasps.json records) and to_yaml load back to the same tree, overrides kept."""
    import json
    import pickle

    from topo_drake.scenario import scenario_from_dict, scenario_from_yaml

    path = tmp_path / "mine.yaml"
    path.write_text(load_scenario("barrett").to_yaml().replace("window: 200", "window: 50"))
    sc = load_scenario(path)
    assert sc.stop_rule.window == 50 and sc.name == "barrett"
    d = json.loads(json.dumps(sc.to_dict()))
    assert scenario_from_dict(d).to_dict() == d
    assert scenario_from_yaml(sc.to_yaml()).to_dict() == d
    assert pickle.loads(pickle.dumps(sc)).to_dict() == d
    assert load_scenario(str(path)).to_dict() == d


@pytest.mark.parametrize(
    "text, message",
    [
        ("scenario:\n  hand: barrett\n", r"missing key scenario.directives"),
        ("scenario:\n  hand: barrett\n  stop_rule:\n    windw: 3\n", r"unknown key scenario.stop_rule.windw"),
        (
            "scenario:\n  hand: barrett\n  object:\n    vhacd:\n      hulls: 3\n",
            r"unknown key scenario.object.vhacd.hulls",
        ),
        (
            "scenario:\n  hand: barrett\n  directives:\n  - add_modl: {}\n",
            r"unknown key scenario.directives.0.add_modl",
        ),
        ("scenario:\n  hand: barrett\n  controller:\n    delta: lots\n", r"a value has the wrong type"),
        (
            "scenario:\n  hand: barrett\n  controller:\n    delta: -1\n",
            r"controller parameter delta must be positive",
        ),
        ("scenario:\n  hand: barrett\n  stop_rule:\n    window: 0\n", r"stop_rule window must be a positive"),
        ("scenario:\n  planner:\n    planner: prm\n  hand: barrett\n", r"planner.planner must be one of"),
        ("hand: barrett\n", r"has no top-level 'scenario' key"),
        ("scenario: [1\n", r"is not valid YAML"),
    ],
)
def test_scenario_errors_name_the_key_and_file(tmp_path, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(
        InputError,
        match=rf"scenario file {re.escape(str(bad))}: .*{message}|"
        rf"scenario file {re.escape(str(bad))} {message}",
    ) as err:
        load_scenario(bad)
    assert "\n" not in str(err.value)


def test_scenario_errors(tmp_path):
    with pytest.raises(InputError, match=r"unknown scenario 'nope'; available: .*barrett"):
        load_scenario("nope")
    missing = tmp_path / "missing.yaml"
    missing.write_text(
        "scenario:\n  hand: barrett\n  directives:\n  - add_model:\n      name: hand\n"
        "      file: package://topo_drake_models/none.sdf\n"
    )
    with pytest.raises(InputError, match="Drake could not load the models"):
        HandScene(scenario=missing)


def test_object_input_errors(torus_scene):
    with pytest.raises(GeometryError, match=r"object must be a trimesh.Trimesh or a \(vertices, faces\)"):
        HandScene(np.zeros((10, 3)))
    with pytest.raises(GeometryError, match=r"object mesh needs \(N>=4, 3\) vertices"):
        convex_decomposition((np.zeros((2, 3)), np.zeros((4, 3), int)))
    with pytest.raises(ParameterError, match="unknown V-HACD parameter 'hulls'"):
        convex_decomposition(trimesh.creation.box(), {"hulls": 3})
    with pytest.raises(ParameterError, match="max_distance must be a finite non-negative number"):
        torus_scene.signed_distance(-1.0)
    with pytest.raises(GeometryError, match="the scene has no object"):
        HandScene().object_distance_to_points(np.zeros((1, 3)))


def test_decomposition_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TOPO_DRAKE_CACHE", str(tmp_path))
    mesh = trimesh.creation.capsule(height=0.1, radius=0.03)
    params = {"maxConvexHulls": 4, "resolution": 20000}
    a = convex_decomposition(mesh, params)
    b = convex_decomposition(mesh, params)
    assert not a.from_cache and b.from_cache and a.key == b.key
    assert a.path.parent == tmp_path and a.path.exists()
    assert len(a.pieces) == len(b.pieces) and all(np.array_equal(p, q) for p, q in zip(a.pieces, b.pieces))
    c = convex_decomposition(mesh, {**params, "maxConvexHulls": 2})
    assert c.key != a.key
    # The pieces fill the solid (V-HACD takes VTK-style faces; a misread gives a hollow shell).
    vol = sum(trimesh.convex.convex_hull(p).volume for p in a.pieces)
    assert 0.9 * mesh.volume < vol < 1.2 * mesh.volume
    assert a.to_dict()["pieces"] == len(a.pieces)


def _probe_points(centre, axis, half_length=0.06):
    t = np.arange(-half_length, half_length + SPACING / 2, SPACING)
    return centre + t[:, None] * axis


def _loop_probe(loop_vertices):
    c = loop_vertices.mean(axis=0)
    _, _, vt = np.linalg.svd(loop_vertices - c)
    return c, vt[2]


@pytest.mark.parametrize("name", ["torus", "cup"])
def test_holes_stay_open(name, request):
    scene = request.getfixturevalue(f"{name}_scene")
    mesh = objects.get_mesh(name)
    pts = trimesh.sample.sample_surface(mesh, 2100, seed=0)[0]
    loops = find_loops(pts, seed=0).loops
    probed = 0
    for loop in loops:
        centre, axis = _loop_probe(loop.vertices)
        probe = _probe_points(centre, axis)
        mesh_clear = -trimesh.proximity.signed_distance(mesh, probe)
        if mesh_clear.min() <= PROBE_RADIUS + SPACING / 2:
            continue  # this loop's middle is material (e.g. a torus meridian), not a hole
        probed += 1
        # A Mesh collision shape (= its convex hull) would close the hole ...
        assert mesh.convex_hull.contains(centre[None])[0]
        # ... the convex decomposition keeps it open: every probe point is clear by more than
        # the probe radius + half the spacing, so (1-Lipschitz) the whole swept probe is free.
        d = scene.object_distance_to_points(probe)
        assert d.min() > PROBE_RADIUS + SPACING / 2, (name, d.min())
    assert probed >= 1


def _random_outside_configs(scene, rng, n, lo=0.003, hi=0.03):
    hand = scene.hand
    out = []
    for _ in range(4000):
        q = rng.normal(size=4)
        x = rng.uniform([-0.25, -0.25, -0.2], [0.25, 0.25, 0.2])
        X = RigidTransform(Quaternion(q / np.linalg.norm(q)), x)
        u = rng.uniform(hand.u_lower, hand.u_upper)
        scene.set_configuration(X, u)
        r = scene.signed_distance(0.05)
        if lo < r.min_distance < hi:
            out.append((X, u, r))
            if len(out) == n:
                break
    assert len(out) == n
    return out


def test_signed_distance_agrees_with_trimesh(torus_scene, torus):
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(11)
    tree = cKDTree(torus.vertices)
    max_edge = torus.edges_unique_length.max()
    for X, u, r in _random_outside_configs(torus_scene, rng, 10):
        torus_scene.set_configuration(X, u)
        meshes = torus_scene.hand_meshes()
        hand_mesh = trimesh.util.concatenate(list(meshes.values()))
        samples = np.vstack([trimesh.sample.sample_surface(hand_mesh, 8000, seed=1)[0], hand_mesh.vertices])
        assert not torus.contains(samples[::8]).any(), "hand pose is not outside the object"
        # Only samples within (Drake's distance + 5 mm + an edge) of a mesh vertex can be closest.
        near = tree.query(samples)[0] < r.min_distance + 0.005 + max_edge
        sd = trimesh.proximity.signed_distance(torus, samples[near])  # positive inside the torus
        assert near.any() and sd.max() < 0
        truth = -sd.max()
        assert abs(r.min_distance - truth) < 0.002, (r.min_distance, truth)
        # Witness points: on the hand surface, |p_hand - p_object| = d along the normal.
        for k, link in enumerate(r.links):
            gap = r.p_hand_W[k] - r.p_other_W[k]
            assert np.linalg.norm(gap) == pytest.approx(r.distances[k], abs=1e-6)
            np.testing.assert_allclose(gap, r.distances[k] * r.normals_W[k], atol=1e-6)
            _, dist, _ = trimesh.proximity.closest_point(meshes[link], r.p_hand_W[k][None])
            assert dist[0] < 5e-5  # GJK tolerance (cylinder) and the 96-gon palm


def _curved_links(scene) -> set:
    from pydrake.geometry import Capsule, Cylinder, Sphere

    inspector = scene.scene_graph.model_inspector()
    return {
        link
        for gid, link in scene.geometry_link.items()
        if isinstance(inspector.GetShape(gid), (Capsule, Cylinder, Sphere))
    }


def test_signed_distance_jacobian_matches_finite_differences(torus_scene):
    """d phi/dp . dp equals central differences wherever phi is differentiable (forward and
    backward differences agree). On curved hand geometry (the palm cylinder) GJK's witness
    points are accurate to ~5e-5 m only (see the trimesh test), so its normal is off by up to
    ~1e-4 / phi rad and its witness may slide along a near-parallel contact line: there the
    check uses steps without rotation and allows that normal error on the translation."""
    rng = np.random.default_rng(5)
    h = 1e-6
    curved = _curved_links(torus_scene)
    assert curved == {"palm"}
    checked = 0
    for X, u, r in _random_outside_configs(torus_scene, rng, 8, 0.002, 0.04):
        u = np.clip(u, torus_scene.hand.u_lower + 1e-3, torus_scene.hand.u_upper - 1e-3)
        torus_scene.set_configuration(X, u)
        r = torus_scene.signed_distance(0.05)
        dp = rng.normal(size=10)
        dp_flat = dp.copy()
        dp_flat[:3] = 0.0
        for step, links in ((dp, set(r.links) - curved), (dp_flat, set(r.links) & curved)):
            vals = []
            for s in (h, -h):
                torus_scene.set_configuration(*torus_scene.integrate(X, u, step, s))
                vals.append(torus_scene.signed_distance(0.05))
            for k, link in enumerate(r.links):
                ks = [v.links.index(link) if link in v.links else None for v in vals]
                if link not in links or None in ks:
                    continue
                tol = 2e-4 * (1 + np.linalg.norm(step))
                if link in curved:
                    tol += np.linalg.norm(step[3:6]) * 1e-4 / r.distances[k]
                ahead = vals[0].distances[ks[0]] - r.distances[k]
                back = r.distances[k] - vals[1].distances[ks[1]]
                if abs(ahead - back) / h > tol:
                    continue  # not differentiable here: the closest piece or feature switches
                fd = (ahead + back) / (2 * h)
                assert r.jacobian[k] @ step == pytest.approx(fd, abs=tol), link
                checked += 1
    assert checked >= 8


def test_self_pairs_and_adjacent_filtering(torus_scene):
    # Fingers closed onto each other: F1/F2 distal links meet F3's; adjacent links never reported.
    torus_scene.set_configuration(RigidTransform([0.0, 0.0, 1.0]), [0.0, 2.4, 2.4, 2.4])
    r = torus_scene.signed_distance(0.05, include_self=True, all_pairs=True)
    adjacent = {frozenset(p) for p in torus_scene.hand.adjacent_links}
    pairs = {frozenset((a, b)) for a, b in zip(r.links, r.others)}
    assert pairs and not (pairs & adjacent)
    assert all(o != "object" for o in r.others)
    assert torus_scene.signed_distance(0.05).links == []  # far from the object


def test_external_builder_and_query_object(torus):
    from pydrake.systems.rendering import MultibodyPositionToGeometryPose

    own = HandScene(torus)
    X = RigidTransform([0.16, 0.0, 0.0])
    u = np.array([0.0, 0.6, 0.6, 0.6])
    q = own.set_configuration(X, u)
    want = own.signed_distance(0.05)

    builder = DiagramBuilder()
    ext = HandScene(torus, builder=builder)
    assert isinstance(ext.plant, MultibodyPlant)
    assert isinstance(ext.get_positions_input_port().get_system(), MultibodyPositionToGeometryPose)
    src = builder.AddSystem(ConstantVectorSource(q))
    builder.Connect(src.get_output_port(), ext.get_positions_input_port())
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    qo = ext.scene_graph.get_query_output_port().Eval(ext.scene_graph.GetMyContextFromRoot(ctx))
    plant_ctx = ext.plant.CreateDefaultContext()
    ext.set_positions(q, plant_ctx)
    got = ext.signed_distance(0.05, query_object=qo, plant_context=plant_ctx)
    assert got.links == want.links
    np.testing.assert_allclose(got.distances, want.distances, atol=1e-12)
    np.testing.assert_allclose(got.jacobian, want.jacobian, atol=1e-10)
    for a, b in zip(ext.control_curves(plant_ctx), own.control_curves()):
        np.testing.assert_allclose(a, b, atol=1e-12)
    with pytest.raises(ParameterError, match="pass query_object explicitly"):
        ext.signed_distance(0.01)
    with pytest.raises(ParameterError, match="its poses come from set_positions"):
        own.get_positions_input_port()


def _assert_sd_equal(a, b):
    assert a.links == b.links and a.others == b.others and a.max_distance == b.max_distance
    for f in ("distances", "p_hand_W", "p_other_W", "normals_W", "jacobian"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


@pytest.mark.parametrize("max_distance", [0.01, 0.02])
def test_task_kinematics_equals_separate_calls(torus_scene, max_distance):
    """The combined query returns bit-identical results to the four separate calls."""
    rng = np.random.default_rng(8)
    configs = _random_outside_configs(torus_scene, rng, 6, -0.004, max_distance)
    # far away: no pairs
    configs += [(RigidTransform([0.0, 0.0, z]), torus_scene.hand.open_u, None) for z in (0.3, 1.0)]
    with_pairs = 0
    for X, u, _ in configs:
        torus_scene.set_configuration(X, u)
        curves, jacs, x_palm, J_palm, sd = torus_scene.task_kinematics(max_distance=max_distance)
        for a, b in zip(curves, torus_scene.control_curves()):
            assert a.shape == (8, 3) and np.array_equal(a, b)
        for a, b in zip(jacs, torus_scene.control_curve_jacobians()):
            assert a.shape == (8, 3, 10) and np.array_equal(a, b)
        x2, J2 = torus_scene.palm_centre_jacobian()
        assert np.array_equal(x_palm, x2) and np.array_equal(J_palm, J2) and J_palm.shape == (3, 10)
        _assert_sd_equal(sd, torus_scene.signed_distance(max_distance))
        with_pairs += len(sd.links) > 0
    assert with_pairs >= 6


def test_task_kinematics_with_external_context_and_errors(torus_scene):
    ((X, u, _),) = _random_outside_configs(torus_scene, np.random.default_rng(2), 1, 0.002, 0.015)
    # the scene's own context elsewhere
    torus_scene.set_configuration(RigidTransform(), torus_scene.hand.open_u)
    ctx = torus_scene.plant.CreateDefaultContext()
    torus_scene.set_configuration(X, u, plant_context=ctx)
    diagram_ctx = torus_scene.diagram.CreateDefaultContext()
    torus_scene.plant.SetPositions(
        torus_scene.plant.GetMyMutableContextFromRoot(diagram_ctx), torus_scene.plant.GetPositions(ctx)
    )
    sg = torus_scene.scene_graph
    qo = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(diagram_ctx))
    curves, jacs, x_palm, J_palm, sd = torus_scene.task_kinematics(ctx, qo, 0.02)
    assert sd.links, "pose should be near the torus"
    _assert_sd_equal(sd, torus_scene.signed_distance(0.02, query_object=qo, plant_context=ctx))
    assert np.array_equal(np.concatenate(curves), np.concatenate(torus_scene.control_curves(ctx)))
    assert np.array_equal(x_palm, torus_scene.palm_centre_jacobian(ctx)[0])
    # ... and it is the configuration in ctx, not the scene's own
    torus_scene.set_configuration(X, u)
    np.testing.assert_allclose(torus_scene.signed_distance(0.02).distances, sd.distances, atol=1e-12)
    with pytest.raises(ParameterError, match="max_distance must be a finite non-negative number, got nan"):
        torus_scene.task_kinematics(max_distance=float("nan"))


def test_signed_distance_pair_geometry_matches_drake_poses(torus_scene):
    """Witness points from the cached body poses equal SceneGraph's geometry poses applied to
    Drake's witness points (the object pieces sit at the identity)."""
    rng = np.random.default_rng(9)
    for X, u, _ in _random_outside_configs(torus_scene, rng, 4, -0.003, 0.01):
        torus_scene.set_configuration(X, u)
        qo = torus_scene.query_object()
        r = torus_scene.signed_distance(0.01, all_pairs=True)
        pairs = qo.ComputeSignedDistancePairwiseClosestPoints(0.01)
        hand_ids, obj_ids = set(torus_scene.geometry_link), set(torus_scene.object_geometry_ids)
        want = []
        for p in pairs:
            if p.id_A in hand_ids and p.id_B in obj_ids:
                want.append((p.distance, *(qo.GetPoseInWorld(p.id_A) @ p.p_ACa), *p.p_BCb))
            elif p.id_B in hand_ids and p.id_A in obj_ids:
                want.append((p.distance, *(qo.GetPoseInWorld(p.id_B) @ p.p_BCb), *p.p_ACa))
        got = np.column_stack([r.distances, r.p_hand_W, r.p_other_W])
        assert len(want) == len(got) > 0
        np.testing.assert_allclose(got[np.lexsort(got.T[::-1])], np.array(sorted(want)), atol=1e-12)


def test_other_world_geometry_is_not_the_object(torus):
    """A proximity geometry that is neither hand nor object (a floor added to SceneGraph after
    the scene) is never reported as a hand-object pair."""
    from pydrake.geometry import Box, GeometryInstance

    builder = DiagramBuilder()
    scene = HandScene(torus, builder=builder)
    builder.ExportInput(scene.get_positions_input_port(), "q")
    sg = scene.scene_graph
    src = sg.RegisterSource("floor")
    floor = GeometryInstance(RigidTransform([0.0, 0.0, -0.6]), Box(2.0, 2.0, 0.2), "floor")
    floor.set_proximity_properties(ProximityProperties())
    sg.RegisterAnchoredGeometry(src, floor)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    plant_ctx = scene.plant.CreateDefaultContext()
    # the palm 5 cm above the floor
    q = scene.set_configuration(RigidTransform([0.0, 0.0, -0.45]), scene.hand.open_u, plant_ctx)
    diagram.get_input_port(0).FixValue(ctx, q)
    qo = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx))
    assert any(True for _ in qo.ComputeSignedDistancePairwiseClosestPoints(0.1))  # the floor pairs exist ...
    # ... and are dropped
    assert scene.signed_distance(0.1, query_object=qo, plant_context=plant_ctx).links == []
    assert scene.task_kinematics(plant_ctx, qo, 0.1)[4].links == []
