"""The shadow of a partial view and the penetration measure, on constructed views with known
answers: a ball and a box seen from one side, a round bar's width, a hand pushed into the
unseen back of a ball, and the penetration of a hand into a box and into the YCB mug
against independent signed distances (Drake's, trimesh's)."""

import functools

import numpy as np
import pytest

from topo_drake.collision import ConvexDecomposition
from topo_drake.errors import ParameterError
from topo_drake.penetration import MeshSolid, hand_penetration, hand_points
from topo_drake.shadow import (
    ShadowParams,
    inside_pieces,
    shadow_pieces,
    view_rays,
    width_depths,
    with_shadow,
)

R = 0.06  # ball radius (m)
CAMERA = np.array([0.0, -0.5, 0.0])


def camera_view(inside, camera, half_width, n=160, far=1.0, near=0.0):
    """What a depth camera at ``camera`` (3,) looking along +y sees of the solid ``inside``
    (points (K,3) -> (K,) bool): the first hit of each ray of an n x n pixel grid spanning
    +-half_width (tangent units), found by marching 0.5 mm steps from ``near`` to ``far`` (m)
    then bisection. (M,3) m."""
    s = np.linspace(-half_width, half_width, n)
    a, b = np.meshgrid(s, s, indexing="ij")
    d = np.column_stack([a.ravel(), np.ones(a.size), b.ravel()])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ts = np.arange(near, far, 0.0005)
    hit = np.full(len(d), np.nan)
    for k in range(0, len(d), 1000):
        block = d[k : k + 1000]
        occ = inside((camera + ts[None, :, None] * block[:, None, :]).reshape(-1, 3)).reshape(len(block), -1)
        first = np.where(occ.any(axis=1), occ.argmax(axis=1), -1)
        hit[k : k + 1000] = np.where(first > 0, ts[np.maximum(first, 1)], np.nan)
    ok = np.isfinite(hit)
    lo, hi = hit[ok] - 0.0005, hit[ok]
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        occ = inside(camera + mid[:, None] * d[ok])
        hi, lo = np.where(occ, mid, hi), np.where(occ, lo, mid)
    return camera + hi[:, None] * d[ok]


@functools.cache
def _ball_view():
    return camera_view(lambda q: np.linalg.norm(q, axis=1) < R, CAMERA, 0.14, 120, far=0.5, near=0.43)


def ball_view():
    """The camera's view (M,3) of the ball of radius R at the origin."""
    return _ball_view().copy()


def test_ball_shadow_covers_the_unseen_back_and_not_the_free_front():
    seen = ball_view()
    pieces = shadow_pieces(seen, CAMERA, ShadowParams(depth=2 * R, patch=0.015))
    assert 20 < len(pieces) < 400
    rng = np.random.default_rng(1)
    q = rng.uniform(-R, R, size=(6000, 3))
    inner = q[np.linalg.norm(q, axis=1) < R - 0.003]  # the whole ball lies within 2R of its front
    assert inside_pieces(pieces, inner).all()
    # in front of each seen point along its ray: free space the camera saw
    r = view_rays(seen, CAMERA)
    front = np.vstack([seen - t * r for t in (0.001, 0.005, 0.02, 0.1)])
    assert not inside_pieces(pieces, front).any()
    # beside the ball, outside its silhouette: free
    side = np.array([[R + 0.01, 0.0, 0.0], [0.0, 0.0, -R - 0.01], [-R - 0.02, 0.05, 0.03]])
    assert not inside_pieces(pieces, side).any()


def test_the_depth_bounds_the_shadow():
    """A box 4 cm deep seen face-on with a 2 cm shadow: the first 2 cm behind the face are
    covered, the back half is not."""
    rng = np.random.default_rng(2)
    camera = np.array([0.0, -2.0, 0.0])  # far: the rays are nearly parallel to +y
    half = np.array([0.05, 0.02, 0.03])
    face = camera_view(lambda q: np.all(np.abs(q) < half, axis=1), camera, 0.03, 120, far=2.0, near=1.97)
    assert np.allclose(face[:, 1], -0.02, atol=1e-6)  # only the front face is seen
    pieces = shadow_pieces(face, camera, ShadowParams(depth=0.02, patch=0.015))
    inner = np.column_stack(
        [rng.uniform(-0.045, 0.045, 1000), rng.uniform(-0.02, 0.02, 1000), rng.uniform(-0.025, 0.025, 1000)]
    )
    covered = inside_pieces(pieces, inner)
    assert covered[inner[:, 1] < -0.0015].all()
    assert not covered[inner[:, 1] > 0.0015].any()
    assert not inside_pieces(pieces, face + [0.0, -0.002, 0.0]).any()  # in front of the face


def test_margin_reaches_in_front_by_the_margin_only():
    """A 3 mm margin: the shadow starts 2 mm in front of the seen points, and covers no free
    point farther than 3 mm from the ball."""
    seen = ball_view()
    r = view_rays(seen, CAMERA)
    pieces = shadow_pieces(seen, CAMERA, ShadowParams(depth=0.02, margin=0.003, patch=0.015))
    assert inside_pieces(pieces, seen - 0.002 * r, tol=1e-9).mean() > 0.99
    front = np.vstack([seen - t * r for t in (0.004, 0.006, 0.01, 0.02)])
    gap = np.linalg.norm(front, axis=1) - R  # distance to the ball (m)
    assert not inside_pieces(pieces, front[gap > 0.003]).any()  # nothing farther than the margin


def test_widths_of_a_round_bar_and_of_a_ball():
    """A bar 2 cm thick seen from the side is 2 cm wide (one pixel of the drawing is twice the
    points' image spacing); a ball is as wide as its diameter."""
    camera = np.array([0.0, -0.5, 0.0])
    bar = camera_view(
        lambda q: (np.hypot(q[:, 1], q[:, 2]) < 0.01) & (np.abs(q[:, 0]) < 0.15), camera, 0.35, 200, 0.6, 0.48
    )
    w = width_depths(bar, camera, ratio=1.0)
    middle = np.abs(bar[:, 0]) < 0.1
    assert np.median(w[middle]) == pytest.approx(0.02, rel=0.25)
    assert np.percentile(w[middle], 5) > 0.012
    d = width_depths(bar, camera, ratio=2.0)
    assert np.median(d[middle]) == pytest.approx(2 * np.median(w[middle]), rel=1e-6)
    wb = width_depths(ball_view(), CAMERA, ratio=1.0)
    assert np.median(wb) == pytest.approx(2 * R, rel=0.15)


def test_a_hole_seen_through_keeps_its_width_and_stays_open():
    """A ring (major radius 5 cm, bar 1 cm) seen face-on: the bar is 1 cm wide, not the ring's
    size, and the hole's axis is free of shadow."""
    camera = np.array([0.0, -0.6, 0.0])

    def torus(q):
        return np.hypot(np.hypot(q[:, 0], q[:, 2]) - 0.05, q[:, 1]) < 0.005

    ring = camera_view(torus, camera, 0.1, 200, far=0.61, near=0.59)
    w = width_depths(ring, camera, ratio=1.0)
    assert np.median(w) == pytest.approx(0.01, rel=0.4)
    pieces = shadow_pieces(ring, camera)
    axis = np.column_stack([np.zeros(50), np.linspace(-0.05, 0.2, 50), np.zeros(50)])
    assert not inside_pieces(pieces, axis).any()
    assert inside_pieces(pieces, np.array([[0.05, 0.0, 0.0], [0.0, 0.003, -0.05]])).all()


def test_bad_parameters():
    with pytest.raises(ParameterError, match="shadow depth"):
        ShadowParams(depth=-1.0).check()
    with pytest.raises(ParameterError, match="shadow patch must be positive"):
        ShadowParams(patch=0.0).check()
    assert shadow_pieces(ball_view(), CAMERA, ShadowParams(depth=0.0)) == []


# ----------------------------------------------------------------------------- hands


@pytest.fixture(scope="module")
def ball_and_hand():
    import trimesh

    from topo_drake.scene import HandScene

    ball = trimesh.creation.icosphere(subdivisions=4, radius=R)
    seen = ball_view()
    deep = shadow_pieces(seen, CAMERA, ShadowParams(depth=2 * R, patch=0.015))
    thin = shadow_pieces(seen, CAMERA, ShadowParams(depth=0.002, patch=0.015))  # the seen surface alone
    base = ConvexDecomposition(pieces=[], key="none", params={}, seconds=0.0)
    scenes = {
        name: HandScene(ball, hand="barrett", decomposition=with_shadow(base, p))
        for name, p in (("shadow", deep), ("seen", thin))
    }
    return ball, scenes, HandScene(None, hand="barrett")


def test_a_hand_in_the_unseen_back_collides_with_the_shadow(ball_and_hand):
    from pydrake.math import RigidTransform

    ball, scenes, hand_only = ball_and_hand
    u = hand_only.hand.open_u
    # push the hand into the ball's back until it penetrates the true ball by 5-15 mm
    solid = MeshSolid(ball.vertices, ball.faces)
    for y in np.linspace(R + 0.06, -0.02, 200):  # the palm origin from behind the ball
        X = RigidTransform(np.array([0.0, y, 0.0]))
        pen = hand_penetration(hand_only, solid, X, u, spacing=0.002)
        if pen.depth > 0.005:
            break
    assert 0.005 < pen.depth < 0.015
    scenes["shadow"].set_configuration(X, u)
    assert scenes["shadow"].signed_distance(0.0).min_distance < -0.003
    scenes["seen"].set_configuration(X, u)
    sd = scenes["seen"].signed_distance(0.01)
    assert len(sd.distances) == 0 or sd.min_distance > 0.0  # the seen surface alone misses it


def test_penetration_into_a_box_matches_drake(ball_and_hand):
    """A hand lowered into a large box: the deepest sampled point (1 mm grid) against Drake's
    signed distance to the box as one convex piece (exact for convex shapes)."""
    import trimesh
    from pydrake.math import RigidTransform

    from topo_drake.scene import HandScene

    box = trimesh.creation.box(extents=[0.6, 0.6, 0.2])
    box.apply_translation([0.0, 0.0, -0.1])  # top face at z = 0
    dec = ConvexDecomposition(pieces=[np.asarray(box.vertices)], key="box", params={}, seconds=0.0)
    scene = HandScene(box, hand="barrett", decomposition=dec)
    _, _, hand_only = ball_and_hand
    solid = MeshSolid(box.vertices, box.faces)
    u = hand_only.hand.open_u
    hand_only.set_configuration(RigidTransform(), u)
    lowest = min(p[:, 2].min() for p in hand_points(hand_only).values())
    for depth in (0.0005, 0.003, 0.012):
        X = RigidTransform(np.array([0.0, 0.0, -lowest - depth]))
        pen = hand_penetration(hand_only, solid, X, u)
        scene.set_configuration(X, u)
        drake = -scene.signed_distance(0.0).min_distance
        assert pen.depth == pytest.approx(depth, abs=0.0009)
        assert drake == pytest.approx(depth, abs=1e-4)


def test_mug_depth_agrees_with_trimesh():
    """The depth inside the YCB mug (open3d) against trimesh's signed distance (closest
    triangle and its own inside test) at points around the handle and the wall."""
    import trimesh

    from topo_drake.objects.library import get_mesh
    from topo_drake.penetration import solid_part

    mug = solid_part(get_mesh("ycb_mug"))
    solid = MeshSolid(mug.vertices, mug.faces)
    rng = np.random.default_rng(5)
    on = mug.sample(600, seed=6)
    q = on + rng.normal(0.0, 0.003, size=on.shape)
    ours = solid.depth(q)
    theirs = np.maximum(0.0, trimesh.proximity.signed_distance(mug, q))  # trimesh: positive inside
    assert np.mean(ours > 0) > 0.2
    clear = np.abs(theirs - ours) < 1e-5
    assert clear.mean() > 0.98
    assert np.allclose(solid.signed_distance(q)[clear & (ours > 0)], -ours[clear & (ours > 0)], atol=1e-6)


def test_real_mug_reports_each_hypothesis_penetration(ball_and_hand):
    """The experiment's check against the true mesh: each hypothesis's deepest penetration,
    and the table's count over 2 mm and maximum (a box as the true mesh, hands lowered into
    it by known depths)."""
    from types import SimpleNamespace

    import trimesh
    from pydrake.math import RigidTransform

    from topo_drake.experiments.config import ExperimentConfig
    from topo_drake.experiments.real_mug import _penetration_columns, check_against_mesh
    from topo_drake.hypotheses import GraspHypothesis
    from topo_drake.poses import pose_to_list

    box = trimesh.creation.box(extents=[0.6, 0.6, 0.2])
    box.apply_translation([0.0, 0.0, -0.1])
    _, _, hand_only = ball_and_hand
    u = [float(x) for x in hand_only.hand.open_u]
    hand_only.set_configuration(RigidTransform(), u)
    lowest = min(p[:, 2].min() for p in hand_points(hand_only).values())
    hyps = []
    for i, depth in enumerate((-0.01, 0.001, 0.004)):
        X = RigidTransform(np.array([0.0, 0.0, -lowest - depth]))
        hyps.append(
            GraspHypothesis(loop=0, segment=i, approach="straight", accepted=True, pose=pose_to_list(X), u=u)
        )
    record = SimpleNamespace(result=SimpleNamespace(hypotheses=hyps), penetration=[], verification={})
    check_against_mesh(record, box, ExperimentConfig(hand="barrett"))
    depths = [p["depth_mm"] for p in record.penetration]
    assert depths == pytest.approx([0.0, 1.0, 4.0], abs=0.9)
    assert [1000 * h.reference_penetration for h in hyps] == pytest.approx(depths, abs=0.01)
    cols = _penetration_columns(record)
    assert cols["pen. > 2 mm"] == 1 and cols["max pen. (mm)"] == pytest.approx(4.0, abs=0.9)


def test_a_views_pieces_are_its_surface_and_its_shadow():
    """``view_decomposition``: the V-HACD pieces of the seen surface, plus (unless shadow is
    off) the shadow's pieces, which hold the ball's unseen back and not the free space in
    front of what the camera saw."""
    import trimesh

    from topo_drake.collision import convex_decomposition
    from topo_drake.shadow import view_decomposition

    seen = ball_view()
    surface = trimesh.convex.convex_hull(seen[seen[:, 1] < -0.02])  # a cap of the seen side
    params = ShadowParams(depth=2 * R, patch=0.015)
    alone = view_decomposition(seen, surface, CAMERA, None, params, shadow=False)
    both = view_decomposition(seen, surface, CAMERA, None, params)
    plain = convex_decomposition(surface)
    assert len(alone.pieces) == len(plain.pieces)
    assert len(both.pieces) == len(plain.pieces) + len(shadow_pieces(seen, CAMERA, params))
    back, front = np.array([[0.0, 0.5 * R, 0.0]]), np.array([[0.0, -R - 0.01, 0.0]])
    assert not inside_pieces(alone.pieces, back)[0] and inside_pieces(both.pieces, back)[0]
    assert not inside_pieces(both.pieces, front)[0]


def test_grasp_on_a_view_plans_with_the_shadow_and_measures_the_full_mesh(tmp_path):
    """``grasp --view`` on a built-in object plans against the view (its surface and shadow)
    and measures every final hand against the object's full mesh: the JSON holds each
    hypothesis's depth, and the printed line their deepest."""
    import json
    import re

    from cli_run import run_main

    out = tmp_path / "g.json"
    code, stdout, err = run_main(
        *("grasp", "torus", "--hand", "wsg", "--scale", "0.3", "--points", "800"),
        *("--view", "0,0,0.5", "--approach", "straight", "--segment-length", "0.1"),
        *("--no-figures", "--workers", "1", "--out", tmp_path / "g", "--json", out),
    )
    assert code == 0, err
    hyps = json.loads(out.read_text())["hypotheses"]
    assert hyps and all(h["reference_penetration"] >= 0.0 for h in hyps)
    line = re.search(
        r"against the full mesh of torus: deepest penetration ([0-9.]+) mm, (\d+) of (\d+)", stdout
    )
    assert line, stdout
    assert float(line[1]) == pytest.approx(1000 * max(h["reference_penetration"] for h in hyps), abs=0.06)
    assert int(line[3]) == len(hyps)
