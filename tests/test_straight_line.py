"""The paper's straight-line obstruction test (planning.straight_line_obstruction).

Default rule: the line from the hand to M_i is blocked by any part of the object beyond the bar
the loop runs around; the paper's literal wording (hits farther than 30 cm from M_i) is the
``min_distance`` option. Checked on boxes with known distances, and on the cup against an
independent implementation of the rule on the exact solid (``Trimesh.contains`` samples).
"""

import numpy as np
import pytest
import trimesh

from topo_drake.errors import GeometryError
from topo_drake.objects.primitives import box
from topo_drake.planning import OBSTRUCTION_DISTANCE, straight_line_obstruction

DOWN = np.array([0.0, 0.0, -1.0])
M = np.array([0.0, 0.0, 0.01])  # on the top face of the bar
HAND = M + 0.5 * DOWN  # the hand 50 cm below, the line runs down through the bar


BAR = box([-0.1, -0.01, -0.01], [0.1, 0.01, 0.01])  # 2 x 2 cm bar along x


def _slab(z_top: float, thickness: float = 0.02) -> trimesh.Trimesh:
    """A 30 x 30 cm plate whose top face is at z_top (m)."""
    return box([-0.15, -0.15, z_top - thickness], [0.15, 0.15, z_top])


def _with(*parts) -> trimesh.Trimesh:
    return trimesh.util.concatenate([BAR, *parts])


def test_own_bar_alone_is_no_obstacle():
    assert straight_line_obstruction(BAR, HAND, M) is None
    assert straight_line_obstruction(BAR, HAND, M, OBSTRUCTION_DISTANCE) is None


def test_near_obstacle_blocks_but_not_under_the_30cm_wording():
    mesh = _with(_slab(-0.10))  # plate 11-13 cm below M
    assert straight_line_obstruction(mesh, HAND, M) == pytest.approx(0.13, abs=1e-9)
    assert straight_line_obstruction(mesh, HAND, M, OBSTRUCTION_DISTANCE) is None


def test_far_obstacle_blocks_both_rules():
    mesh = _with(_slab(-0.40))  # 41-43 cm below M
    assert straight_line_obstruction(mesh, HAND, M) == pytest.approx(0.43, abs=1e-9)
    assert straight_line_obstruction(mesh, HAND, M, OBSTRUCTION_DISTANCE) == pytest.approx(0.43, abs=1e-9)


def test_obstacle_behind_the_hand_is_ignored():
    assert straight_line_obstruction(_with(_slab(-0.55)), HAND, M) is None


def test_line_leaving_the_bar_at_once():
    """M_i on the top face with the hand above: the first obstacle counts, the bar does not."""
    up_hand = M - 0.5 * DOWN
    assert straight_line_obstruction(_with(_slab(0.08)), up_hand, M) == pytest.approx(0.07, abs=1e-9)
    assert straight_line_obstruction(BAR, up_hand, M) is None


def test_cracks_inside_the_bar_are_not_obstacles():
    """A 1 mm crack through the bar (a noisy surface's artefact) keeps it one bar; a 2 cm gap
    makes the lower half another part of the object."""
    upper = box([-0.1, -0.01, 0.0005], [0.1, 0.01, 0.01])
    lower = box([-0.1, -0.01, -0.02], [0.1, 0.01, -0.0005])
    assert straight_line_obstruction(trimesh.util.concatenate([upper, lower]), HAND, M) is None
    far_lower = box([-0.1, -0.01, -0.04], [0.1, 0.01, -0.02])
    got = straight_line_obstruction(trimesh.util.concatenate([upper, far_lower]), HAND, M)
    assert got == pytest.approx(0.05, abs=1e-9)


def test_entry_at_the_midpoint_without_an_exit_still_finds_the_obstacle():
    """The noisy boundary is not watertight: where the loop grazes a bar, the ray from M_i may
    cross one face entering and none leaving. The plate beyond is still another part (the
    case seen on the chair's ladders); before, its exit was taken for the end of the bar."""
    up_hand = M - 0.5 * DOWN
    flap = trimesh.Trimesh([[-0.01, -0.01, 0.01], [0.01, -0.01, 0.01], [0.0, 0.02, 0.01]], [[0, 2, 1]])
    assert flap.face_normals[0] @ (up_hand - M) < 0  # the ray enters through it
    mesh = trimesh.util.concatenate([flap, _slab(0.20)])
    assert straight_line_obstruction(mesh, up_hand, M) == pytest.approx(0.19, abs=1e-9)
    assert straight_line_obstruction(flap, up_hand, M) is None


def test_hand_at_the_midpoint_is_an_error():
    with pytest.raises(GeometryError, match="coincides"):
        straight_line_obstruction(BAR, M, M)


def _exact_rule(solid: trimesh.Trimesh, hand, m, step=0.002, surface=0.01, gap=0.005) -> bool:
    """The same rule on the exact solid, by sampling the line: blocked when, after the run of
    the solid that M_i lies on (if it lies within ``surface`` of one), the line enters the solid
    again after a free stretch of at least ``gap``."""
    d = hand - m
    t = np.arange(0.0, np.linalg.norm(d), step)
    inside = solid.contains(m + np.outer(t / np.linalg.norm(d), d))
    if inside[t <= surface].any():
        first_in = int(np.argmax(inside))
        out = np.flatnonzero(~inside[first_in:]) + first_in
        # the first free stretch of >= gap after the bar
        run_ok = [k for k in out if (~inside[k : k + int(round(gap / step))]).all()]
        if not run_ok:
            return False
        return bool(inside[run_ok[0] :].any())
    return bool(inside[t > surface].any())


@pytest.mark.parametrize("scale", [0.8, 1.0, 1.4])
def test_cup_rejections_are_confirmed_on_the_exact_solid(scale):
    """On the cup's handle loop, every line the test on the noisy filtered Delaunay surface
    calls blocked is blocked on the exact cup too (the body, behind the loop's own bar).

    The converse fails for some lines near the handle roots: the complex (edge limit ~3 cm)
    fills the corner between a handle arm and the wall, so there the arm and the wall are one
    bar, while on the exact cup the wall is a second obstacle 2-3 cm beyond the arm."""
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.objects import get_mesh
    from topo_drake.topology import find_loops, segment_frames

    solid = get_mesh("cup", scale=scale)
    got_blocked = exact_blocked = 0
    for seed in range(3):
        cloud = load_points("cup", scale=scale, seed=seed)
        res = find_loops(cloud.points, seed=seed)
        surface = res.complex.boundary_surface()
        loop = next(lp for lp in res.loops if lp.graspable)
        frames = segment_frames(subdivide_loop(loop.vertices))
        for m, v1 in zip(frames.M, frames.V1):
            hand = m - 0.5 * v1
            got = straight_line_obstruction(surface, hand, m) is not None
            exact = _exact_rule(solid, hand, m)
            assert exact or not got, (seed, m)
            got_blocked += got
            exact_blocked += exact
    assert got_blocked >= max(3, 0.25 * exact_blocked), (got_blocked, exact_blocked)
