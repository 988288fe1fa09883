"""The stop rules on constructed records (the converged rule stops on a settled signal and
not on a changing one; the paper's rule at its 200-iteration window), the paper's rule against
the iterations the pipeline ran before the converged rule existed, and that the rule counts
control iterations: a Meshcat visualizer (any publish period) adds simulator steps but changes
no hypothesis."""

import json

import numpy as np
import pytest

pytest.importorskip("pydrake")

from topo_drake.control.stop_rule import STOP_RULES, StopMonitor, StopRule  # noqa: E402
from topo_drake.errors import ParameterError  # noqa: E402

RULE = StopRule(kind="paper", window=40, max_iterations=300)


def _gamma(w, d=0.02, c=0.0, r=0.001):
    """Task coordinates (w_1..w_l, d, c, r) of a two-curve hand."""
    return np.r_[np.broadcast_to(w, 2), d, c, r]


def _run(rule, records, distance=0.005):
    """(stop iteration or None, monitor) after feeding ``records`` (gamma per iteration)."""
    monitor = StopMonitor(rule)
    for k, gamma in enumerate(records):
        if monitor.add(gamma, distance, True):
            return k, monitor
    return None, monitor


def test_the_default_is_the_converged_rule():
    assert StopRule().kind == STOP_RULES[0] == "converged" and "paper" in STOP_RULES
    assert StopRule().settle_window == 100
    with pytest.raises(ParameterError, match="stop_rule kind must be one of converged, paper"):
        StopRule(kind="soon").check()
    with pytest.raises(ParameterError, match="stop_rule settle_window must be a positive"):
        StopRule(settle_window=0).check()


def test_paper_rule_stops_after_a_flat_window():
    """Windings rising by 0.01 turns per iteration for 50 iterations, then flat: the gain over
    the last 40 iterations drops below 0.01 at iteration 50 + 40 = 90 (window end inclusive)."""
    rule = StopRule(kind="paper", window=40, min_gain=0.01, max_iterations=500)
    stopped, monitor = _run(rule, [_gamma(min(k, 50) * 0.01) for k in range(500)])
    assert monitor.reason == "converged"
    # at k = 90 the gain over 40 iterations is w[90] - w[50] = 0 < 0.01; at k = 89 it is 0.01
    assert stopped == 90 and monitor.windings.shape == (91, 2)


def test_converged_rule_stops_once_the_grasp_has_settled():
    """A winding rising towards 1.2 turns (time constant 15 iterations), the plane distance
    falling to 5 mm, the collision term chattering (uniform noise of +-0.3, seeded) about 0.8
    once in contact: the
    run stops after every signal has settled, long before the paper's 200-iteration window,
    and the windings it stops at are within 0.02 turns of their limit."""
    rule = StopRule(kind="converged", max_iterations=1500)
    k = np.arange(1500)
    w = 1.2 - 0.9 * np.exp(-k / 15.0)
    d = 0.005 + 0.015 * np.exp(-k / 10.0)
    c = np.where(k > 30, 0.8 + np.random.default_rng(0).uniform(-0.3, 0.3, len(k)), 0.0)
    stopped, monitor = _run(rule, [_gamma(*x) for x in zip(w, d, c, strict=True)])
    assert monitor.reason == "converged" and stopped is not None
    assert 40 <= stopped < 200 and 1.2 - w[stopped] < 0.02
    # the same windings and distances with the paper's rule run to its full window
    paper, _ = _run(StopRule(kind="paper"), [_gamma(*x) for x in zip(w, d, c, strict=True)])
    assert paper >= 200 and stopped < paper


def test_converged_rule_never_runs_longer_than_the_papers():
    """Seeded random walks of the windings and plane distance, and a collision term that keeps
    rising (so the grasp never settles): the converged rule stops exactly where the paper's
    rule does, at the first 200-iteration window without gain (or neither stops)."""
    rng = np.random.default_rng(7)
    stops = []
    for _ in range(20):
        w = 0.5 + np.cumsum(rng.normal(0.0, 0.002, 1500))
        d = 0.02 + np.cumsum(rng.normal(0.0, 2e-4, 1500))
        c = 0.1 * np.arange(1500) + rng.uniform(0.0, 0.3, 1500)
        records = [_gamma(*x) for x in zip(w, d, c, strict=True)]
        paper, _ = _run(StopRule(kind="paper"), records)
        converged, _ = _run(StopRule(kind="converged"), records)
        assert converged == paper
        stops.append(paper)
    assert sum(s is not None for s in stops) >= 5  # the walks do stop the paper's rule


@pytest.mark.parametrize("still_changing", ["windings", "plane distance", "collision term"])
def test_converged_rule_does_not_stop_while_a_signal_changes(still_changing):
    """Two of the three signals flat, the third still drifting steadily (several times its
    tolerance over the settle window): the run does not stop before the paper's rule would
    (windings rising: to the iteration cap; flat windings: at the paper's 200 iterations)."""
    rule = StopRule(kind="converged", max_iterations=600)
    k = np.arange(601)
    w, d, c = np.full(601, 0.9), np.full(601, 0.01), np.full(601, 0.5)
    if still_changing == "windings":
        w = 0.3 + 0.001 * k  # 0.05 turns per 50 iterations (half the window): the tolerance is 0.005
    elif still_changing == "plane distance":
        d = 0.13 - 2e-4 * k  # 10 mm per 50 iterations: the tolerance is 1 mm
    else:
        c = 0.1 * k + 0.3 * (-1.0) ** k  # chatter on a trend of 5 per 50 iterations: tolerance 0.5
    stopped, monitor = _run(rule, [_gamma(*x) for x in zip(w, d, c, strict=True)])
    if still_changing == "windings":
        # the cap itself is the simulator's end time (GraspDiagram.run): the monitor never stops
        assert stopped is None and monitor.count == 601 and monitor.reason == "iteration cap"
    else:
        assert stopped == 200 and monitor.reason == "converged"


def _run_handover(records, handover):
    monitor = StopMonitor(RULE, handover)
    for k, gamma in enumerate(records):
        if monitor.add(gamma, 0.005, True):
            return k, monitor
    return None, monitor


def test_a_run_a_retry_follows_hands_over_once_stalled_short_of_a_turn():
    """Windings rising by 0.01 turns per iteration to 0.5, then flat: with a hand-over window of
    20 iterations the gain w[k] - w[k-20] falls below 0.01 at k = 50 + 20 = 70, while the
    paper's 40-iteration window would wait until 90; flat at 0.8 (above the 0.6 bound) the
    run does not hand over and stops by the paper's rule."""
    from topo_drake.control.stop_rule import Handover

    low = [_gamma(min(k, 50) * 0.01) for k in range(300)]
    stopped, monitor = _run_handover(low, Handover(window=20, winding=0.6))
    assert (stopped, monitor.reason) == (70, "handed over")
    assert _run_handover(low, None)[0] == 90  # no hand-over: the paper's rule
    high = [_gamma(min(k, 80) * 0.01) for k in range(300)]
    stopped, monitor = _run_handover(high, Handover(window=20, winding=0.6))
    assert (stopped, monitor.reason) == (120, "converged")


def test_monitor_stuck_and_safe_index():
    monitor = StopMonitor(StopRule(stuck_iterations=3, max_penetration=0.001))
    distances = [0.004, 0.002, -0.0005, -0.003, -0.002]
    oks = [True, True, False, False, False]
    results = [
        monitor.add(_gamma(0.1 * k), d, ok) for k, (d, ok) in enumerate(zip(distances, oks, strict=True))
    ]
    assert results == [False, False, False, False, True] and monitor.reason == "stuck"
    assert monitor.safe_index == 2  # the last record within 1 mm of penetration


def test_cli_stop_rule_is_recorded_and_checked(tmp_path):
    """``--stop-rule paper`` changes only the kind of the scenario's rule (a file's cap of 30
    iterations stays) and grasps.json records it; an unknown rule is one line, exit 2."""
    from cli_run import run_main

    from topo_drake.scenario import load_scenario

    scenario = load_scenario("barrett")
    scenario.stop_rule.max_iterations = 30
    path = tmp_path / "short.yaml"
    path.write_text(scenario.to_yaml())
    out = tmp_path / "out"
    args = ["grasp", "torus", "--points", "800", "--segment-length", "0.2", "--approach", "straight"]
    code, _, err = run_main(
        *args, "--scenario", path, "--stop-rule", "paper", "--workers", "1", "--no-figures", "--out", out
    )
    assert code == 0, err
    data = json.loads((out / "grasps.json").read_text())
    rule = data["scenario"]["stop_rule"]
    assert rule["kind"] == "paper" and rule["max_iterations"] == 30 and rule["window"] == 200
    assert data["hypotheses"] and all(h["iterations"] <= 30 for h in data["hypotheses"])
    code, stdout, err = run_main("grasp", "torus", "--stop-rule", "soon", "--out", tmp_path / "bad")
    assert code == 2 and stdout == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("topo-drake: error: argument --stop-rule: invalid choice: 'soon'")
    assert not (tmp_path / "bad").exists()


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


def _paper_stop(windings, window=200, min_gain=0.01):
    """The paper's rule (Sec. IV) read off a run's winding numbers (K, l), record 0 the start:
    the first iteration k >= window at which no curve's winding gained min_gain turns over
    the last window iterations; None when it never holds."""
    for k in range(window, len(windings)):
        if np.max(windings[k] - windings[k - window]) < min_gain:
            return k
    return None


def test_paper_rule_stops_where_the_papers_criterion_first_holds_on_the_cup():
    """Real controller runs on the cup (straight approach, paper's start): the run stops at
    the first iteration where the paper's criterion holds on the windings recomputed from the
    logged configurations, and the hypothesis reports that run's iterations."""
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.grasp import grasp_segment, prepare_segments
    from topo_drake.hands import get_hand
    from topo_drake.io import load_points
    from topo_drake.planning import initial_configuration
    from topo_drake.topology import find_loops

    cloud = load_points("cup", seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=get_hand("barrett").min_loop_diameter)
    chosen = [k for k, lp in enumerate(loops.loops) if lp.graspable]
    work = prepare_segments(loops, chosen, mesh=cloud.mesh, approach="straight")
    system = GraspDiagram(work.collision_mesh, decomposition=work.decomposition)
    rule = StopRule(kind="paper")
    stopped = 0
    for segment in (0, 1, 2):
        k, i, target, _, seed = work.items[segment]
        q0, _ = initial_configuration(system, target)
        run = system.run(target, q0, rule)
        iterates = system.control_iterates()
        windings = np.array([system.task_coordinates(q, target)[:-3] for q in iterates])
        assert len(windings) == run.iterations + 1
        want = _paper_stop(windings)
        if run.reason == "converged":
            assert run.iterations == want, f"segment {segment}"
            stopped += 1
        else:  # stuck or the cap: the criterion never held before
            assert want is None or want >= run.iterations, f"segment {segment}"
        np.testing.assert_allclose(run.windings, windings[: run.index + 1], atol=1e-12)
        hyp = grasp_segment(system, work.loop_vertices[k], k, i, target, work.surface, "straight", rule, seed)
        assert (hyp.iterations, hyp.stop) == (run.iterations, run.reason)
    assert stopped >= 2  # the criterion, not the cap, ended most runs
