"""The stop rule counts control iterations: a Meshcat visualizer (any publish period) adds
simulator steps but changes no hypothesis; the rule itself on constructed records."""

import pytest

pytest.importorskip("pydrake")

from topo_drake.control.stop_rule import StopMonitor, StopRule  # noqa: E402

RULE = StopRule(window=40, max_iterations=300)


def test_monitor_converges_after_a_flat_window():
    """Windings rising by 0.01 turns per iteration for 50 iterations, then flat: the gain over
    the last 40 iterations drops below 0.01 at iteration 50 + 40 = 90 (window end inclusive)."""
    monitor = StopMonitor(StopRule(window=40, min_gain=0.01, max_iterations=500))
    stopped = None
    for k in range(500):
        w = [min(k, 50) * 0.01] * 2
        if monitor.add(w, 0.005, True):
            stopped = k
            break
    assert monitor.reason == "converged"
    # at k = 90 the gain over 40 iterations is w[90] - w[50] = 0 < 0.01; at k = 89 it is 0.01
    assert stopped == 90 and monitor.windings.shape == (91, 2)


def test_monitor_stuck_and_safe_index():
    monitor = StopMonitor(StopRule(stuck_iterations=3, max_penetration=0.001))
    distances = [0.004, 0.002, -0.0005, -0.003, -0.002]
    oks = [True, True, False, False, False]
    results = [monitor.add([0.1 * k], d, ok) for k, (d, ok) in enumerate(zip(distances, oks, strict=True))]
    assert results == [False, False, False, False, True] and monitor.reason == "stuck"
    assert monitor.safe_index == 2  # the last record within 1 mm of penetration


@pytest.fixture(scope="module")
def torus_work():
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.topology import find_loops, segment_frames

    cloud = load_points("torus", seed=0)
    loops = find_loops(cloud.points)
    frames = segment_frames(subdivide_loop(loops.loops[0].vertices))
    return cloud, loops, frames


def _hypotheses(system, cloud, loops, frames, segments):
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import grasp_segment

    surface = loops.complex.boundary_surface()
    out = []
    for i in segments:
        target = SegmentTarget.from_frames(frames, i)
        h = grasp_segment(system, loops.loops[0].vertices, 0, i, target, surface, "straight", RULE, seed=0)
        h = h.to_dict()
        h.pop("seconds")
        out.append(h)
    return out


def test_same_hypotheses_with_and_without_meshcat(torus_work):
    from pydrake.geometry import MeshcatVisualizerParams, StartMeshcat

    from topo_drake.collision import convex_decomposition
    from topo_drake.control.diagram import GraspDiagram

    cloud, loops, frames = torus_work
    decomposition = convex_decomposition(cloud.mesh)
    segments = [0, len(frames.M) // 2]
    headless = GraspDiagram(cloud.mesh, decomposition=decomposition)
    want = _hypotheses(headless, cloud, loops, frames, segments)
    assert all(h["accepted"] for h in want) and any(h["stop"] == "converged" for h in want)
    meshcat = StartMeshcat()
    for period in (None, 0.007):  # Drake's default (1/64 s) and one not commensurate with 0.01 s
        params = None
        if period is not None:
            params = MeshcatVisualizerParams()
            params.publish_period = period
        shown = GraspDiagram(cloud.mesh, decomposition=decomposition, meshcat=meshcat, meshcat_params=params)
        got = _hypotheses(shown, cloud, loops, frames, segments)
        assert got == want, f"publish period {period}"
        # the visualizer did add simulator steps: more steps than control iterations
        steps = shown.simulator.get_num_steps_taken()
        assert steps > want[-1]["iterations"] + 1
