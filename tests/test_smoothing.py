"""Smoothed loops (``topo_drake.smoothing``) against oracles from outside the smoothing: the
holes' threading curves of ``topo_drake.holes`` (linking numbers), the object meshes
(containment) and the cup handle's true centre line, built from the cup's dimensions."""

import numpy as np
import pytest

from topo_drake.holes import hole_curves, linking_numbers
from topo_drake.io import load_points
from topo_drake.objects import shapes
from topo_drake.smoothing import resample_closed, smooth_loop
from topo_drake.topology import find_loops


def _handle_centre_line() -> np.ndarray:
    """The cup handle's centre line (4, 3) (m): the two arms' and the bar's axes, closed
    through the middle of the body's wall (``shapes.mug``)."""
    c = shapes.CUP
    ra, rb = 0.9 * c["handle_bar"], c["handle_bar"]
    zc = 0.5 * c["height"] + shapes.CUP_HANDLE_LIFT
    z_lo, z_hi = zc - 0.5 * c["handle_free_height"] - ra, zc + 0.5 * c["handle_free_height"] + ra
    x_bar, x_wall = c["radius"] + c["handle_free_depth"] + rb, c["radius"] - 0.5 * c["wall"]
    return np.array([[x_wall, 0, z_lo], [x_bar, 0, z_lo], [x_bar, 0, z_hi], [x_wall, 0, z_hi]])


def _distance_to(curve, P) -> np.ndarray:
    dense = resample_closed(curve, 0.0005)
    return np.array([np.linalg.norm(dense - p, axis=1).min() for p in P])


@pytest.fixture(scope="module")
def cup_loop():
    cloud = load_points("cup", seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=0.03)
    (k,) = [k for k, lp in enumerate(loops.loops) if lp.graspable]
    return cloud, loops, loops.loops[k].vertices


def test_cup_loop_moves_to_the_handle_centre_line_and_keeps_its_hole(cup_loop):
    cloud, loops, loop = cup_loop
    s = smooth_loop(loop, cloud.points, loops.epsilon, inside=cloud.mesh.contains)
    assert s.ok, s.reason
    holes = hole_curves("cup")
    assert (
        linking_numbers(s.vertices, holes) == linking_numbers(loop, holes)
        and abs(linking_numbers(loop, holes)[0]) == 1
    )
    assert cloud.mesh.contains(s.vertices).all()  # in the handle's material
    assert not cloud.mesh.contains(loop).any()  # the noisy loop runs in the hole's margin
    centre = _handle_centre_line()
    before, after = np.median(_distance_to(centre, loop)), np.median(_distance_to(centre, s.vertices))
    assert after < 0.6 * before  # measured: 11.7 mm -> 5.3 mm


@pytest.mark.parametrize("name", ["torus", "double_torus", "toy"])
def test_smoothing_keeps_each_loops_hole_and_stays_in_the_object(name):
    cloud = load_points(name, seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=0.03)
    holes = hole_curves(name)
    kept = 0
    for lp in loops.graspable_loops:
        s = smooth_loop(lp.vertices, cloud.points, loops.epsilon, inside=cloud.mesh.contains)
        if s.ok:
            kept += 1
            assert linking_numbers(s.vertices, holes) == linking_numbers(lp.vertices, holes)
            assert cloud.mesh.contains(s.vertices).all()
    assert kept == len(loops.graspable_loops) >= 1


def test_a_smoothing_that_would_cross_the_hole_is_refused():
    """A ball as wide as the torus pulls every vertex to the centroid of all points, which is
    the hole's centre: the loop would collapse through the hole, so it is not kept."""
    cloud = load_points("torus", seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=0.03)
    s = smooth_loop(loops.graspable_loops[0].vertices, cloud.points, 1.0)
    assert not s.ok and s.vertices is None and s.reason


def test_on_the_cup_the_smoothed_score_raises_a_grasp_of_the_true_centre_line(cup_loop):
    """Cup segments, one run each from the planned pre-grasp: a grasp that scores below 1 with
    the noisy loop but at least 1 with the handle's true centre line (on this machine segment 8:
    0.86 and 1.16) scores at least 1 with the smoothed loop. Which segments do depends on the
    last bits of floating point, so they are chosen from the runs, and the cup must have one."""
    pytest.importorskip("pydrake")
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.grasp import grasp_segment, prepare_segments
    from topo_drake.hypotheses import linking_scores
    from topo_drake.smoothing import score_smoothed, smoothed_loops

    cloud, loops, loop = cup_loop
    chosen = [k for k, lp in enumerate(loops.loops) if lp.graspable]
    work = prepare_segments(loops, chosen, mesh=cloud.mesh)
    system = GraspDiagram(work.collision_mesh, decomposition=work.decomposition)
    smoothed = smoothed_loops(loops, chosen, cloud.points, cloud.mesh)
    centre = _handle_centre_line()
    raised = []
    for k, i, target, _, seed in work.items:
        hyp = grasp_segment(
            system, work.loop_vertices[k], k, i, target, work.surface, "rrt", seed=seed, tries=1
        )
        curves = [np.asarray(c) for c in hyp.control_curves]
        if hyp.max_gauss_linking < 1.0 <= np.abs(linking_scores(curves, centre)).max():
            score_smoothed([hyp], smoothed)
            raised.append((i, hyp.gauss_linking_smoothed))
    assert raised, "no cup grasp links the true centre line but not the noisy loop"
    assert all(score >= 1.0 for _, score in raised), raised


def test_the_pipeline_accepts_a_vertex_within_a_millimetre_of_the_surface():
    """Cup seed 1: one vertex of the relaxed handle loop lies 0.3 mm outside the true mesh (a
    corner cut through the 3 mm noise band); strict containment refuses it, the pipeline's
    1 mm tolerance keeps it, and it still threads the handle."""
    from topo_drake.smoothing import smoothed_loops

    cloud = load_points("cup", seed=1)
    loops = find_loops(cloud.points, hand_min_diameter=0.03)
    chosen = [k for k, lp in enumerate(loops.loops) if lp.graspable]
    strict = smooth_loop(loops.loops[chosen[0]].vertices, cloud.points, loops.epsilon, cloud.mesh.contains)
    assert not strict.ok and "outside" in strict.reason
    (kept,) = smoothed_loops(loops, chosen, cloud.points, cloud.mesh).values()
    assert kept.ok
    assert linking_numbers(kept.vertices, hole_curves("cup")) == linking_numbers(
        loops.loops[chosen[0]].vertices, hole_curves("cup")
    )
