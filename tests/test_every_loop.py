"""The score of a grasp against every loop of the object: known linking numbers of closed
curves (a Hopf link) and, on a real run, the target loop's score among them."""

import numpy as np
import pytest

from topo_drake.hypotheses import linking_with_every_loop


def _circle(centre, normal_axis: int, radius=1.0, n=200):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    a, b = [i for i in range(3) if i != normal_axis]
    p = np.zeros((n, 3))
    p[:, a], p[:, b] = radius * np.cos(t), radius * np.sin(t)
    return p + np.asarray(centre, dtype=float)


def test_a_curve_linking_the_second_hole_scores_with_it():
    """Loop A around the origin and loop B 5 m away (both in the xy plane); a closed curve in
    the xz plane through B's disc links B once and A not at all (linking numbers 0 and 1)."""
    loop_a, loop_b = _circle([0, 0, 0], 2), _circle([5, 0, 0], 2)
    through_b = _circle([4.0, 0, 0], 1)  # crosses the xy plane at B's centre and at x = 3, outside both discs
    other = _circle([20, 0, 0], 1)  # far from both
    per_loop, best, loop = linking_with_every_loop([other, through_b], [loop_a, loop_b], closed=True)
    assert per_loop == [0.0, 1.0] and best == 1.0 and loop == 1
    per_loop, best, loop = linking_with_every_loop([through_b], [loop_b, loop_a], closed=True)
    assert per_loop == [1.0, 0.0] and loop == 0


def test_reversed_loop_scores_the_same():
    """A loop's direction is arbitrary: reversing it flips the sign of the linking, not the score."""
    loop, curve = _circle([5, 0, 0], 2), _circle([4.0, 0, 0], 1)
    forward = linking_with_every_loop([curve], [loop], closed=True)
    backward = linking_with_every_loop([curve], [loop[::-1]], closed=True)
    assert forward == backward == ([1.0], 1.0, 0)


def test_real_run_scores_every_loop():
    pytest.importorskip("pydrake")
    from topo_drake.control.stop_rule import StopRule
    from topo_drake.grasp import generate_grasp_hypotheses
    from topo_drake.io import load_points

    cloud = load_points("torus", points=800, seed=0)
    result = generate_grasp_hypotheses(
        cloud.points,
        mesh=cloud.mesh,
        approach="straight",
        workers=1,
        max_segment_length=0.2,
        stop_rule=StopRule(max_iterations=30),
    )
    n_loops = len(result.loops.loops)
    assert result.hypotheses
    for h in result.hypotheses:
        assert len(h.gauss_linking_by_loop) == n_loops
        # the target loop is one of the loops: its |GLI| is its entry
        assert h.gauss_linking_by_loop[h.loop] == pytest.approx(np.max(np.abs(h.gauss_linking)), abs=1e-12)
        assert h.max_gauss_linking_any == max(h.gauss_linking_by_loop) >= h.max_gauss_linking - 1e-12
        assert h.gauss_linking_by_loop[h.best_loop] == h.max_gauss_linking_any
