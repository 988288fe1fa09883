"""Retries of a grasp that does not link (``topo_drake.retry``), on the built-in cup (seed 0).

Known answers from outside the retry: the first retry start is the paper's own start, so on a
segment whose run from the planned pre-grasp pose ends in a local minimum, the second try is
exactly the paper's run (``--approach straight``) of that segment; where the paper's run links,
the retry keeps it, after 2 tries. Which segments end in a local minimum depends on the last
bits of floating point (BLAS kernels differ between CPUs), so the tests choose their segments
from runs made here, and assert that the cup has them. The paper's procedure never retries,
even where it does not link."""

import json

import numpy as np
import pytest

from topo_drake.errors import ParameterError
from topo_drake.retry import check_tries

pytest.importorskip("pydrake")


@pytest.fixture(scope="module")
def cup():
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.grasp import prepare_segments
    from topo_drake.hands import get_hand
    from topo_drake.io import load_points
    from topo_drake.topology import find_loops

    cloud = load_points("cup", seed=0)
    loops = find_loops(cloud.points, hand_min_diameter=get_hand("barrett").min_loop_diameter)
    chosen = [k for k, lp in enumerate(loops.loops) if lp.graspable]
    work = prepare_segments(loops, chosen, mesh=cloud.mesh)
    system = GraspDiagram(work.collision_mesh, decomposition=work.decomposition)
    return work, system


def _segment(cup, segment, approach, tries):
    from topo_drake.grasp import grasp_segment

    work, system = cup
    k, i, target, _, seed = work.items[segment]
    return grasp_segment(
        system, work.loop_vertices[k], k, i, target, work.surface, approach, seed=seed, tries=tries
    )


@pytest.fixture(scope="module")
def runs(cup):
    """Per segment of the cup: (one rrt run, the paper's straight run), made once."""
    work, _ = cup
    return [(_segment(cup, s, "rrt", 1), _segment(cup, s, "straight", 1)) for s in range(len(work.items))]


def test_a_start_that_fails_is_retried_and_the_retry_links(cup, runs):
    """On the segments whose run from the planned pre-grasp ends in a local minimum and whose
    paper's run is accepted, two tries are the first run (cut where it stalls) and the paper's
    run; the better one is kept, and where the paper's start links the retry links."""
    from topo_drake.constants import GLI_LINKED

    stuck = [s for s, (once, paper) in enumerate(runs) if once.max_gauss_linking < GLI_LINKED]
    candidates = [s for s in stuck if runs[s][1].accepted]
    rescued = [s for s in candidates if runs[s][1].max_gauss_linking >= GLI_LINKED]
    assert rescued, "no cup segment ends in a local minimum that the paper's start escapes"
    kept_paper = 0
    for s in candidates:
        once, paper = runs[s]
        assert once.tries == 1  # the local minimum
        retried = _segment(cup, s, "rrt", 2)
        first = retried.tries_gauss_linking[0]
        if s in rescued:
            assert retried.max_gauss_linking >= GLI_LINKED
        if first >= GLI_LINKED:  # the first run, cut where it stalled, links: it is kept
            assert retried.tries == 1 and retried.max_gauss_linking == first
            continue
        # the second try is the last and runs to the stop rule, so it is the paper's run exactly
        assert retried.tries == 2 and retried.tries_gauss_linking == [first, paper.max_gauss_linking]
        assert retried.max_gauss_linking == max(first, paper.max_gauss_linking)
        if paper.max_gauss_linking <= first:
            continue
        kept_paper += 1
        assert retried.start_kind == "retry"
        assert retried.gauss_linking == paper.gauss_linking and retried.pose == paper.pose
        assert retried.iterations == paper.iterations
        # the recorded path leads from the first start to where the kept run began
        assert retried.approach_path[0] == pytest.approx(retried.start_pose, abs=1e-9)
        assert retried.approach_path[-1] == pytest.approx(paper.start_pose, abs=1e-9)
    assert kept_paper >= 1, "no retry kept the paper's run"


def test_every_retried_hypothesis_replays(cup, runs):
    """Whichever try is kept (the paper's start or a start on a turned line), the replay from
    the recorded hypothesis alone re-runs it to the same final grasp."""
    from topo_drake.constants import GLI_LINKED
    from topo_drake.replay import grasp_trajectory

    work, system = cup
    stuck = [s for s, (once, _) in enumerate(runs) if once.max_gauss_linking < GLI_LINKED]
    kept_tries = set()
    for s in stuck:
        retried = _segment(cup, s, "rrt", 4)
        if retried.start_kind != "retry":
            continue
        kept = retried.tries_gauss_linking.index(retried.max_gauss_linking) + 1
        if kept in kept_tries:
            continue
        kept_tries.add(kept)
        record = json.loads(json.dumps(retried.to_dict()))
        assert len(record["approach_goal_q"]) == system.scene.plant.num_positions()
        trajectory = grasp_trajectory(system, record, work.loop_vertices[0])
        assert trajectory.deviation < 1e-9, f"segment {s}, try {kept} kept"
    assert len(kept_tries) >= 2, kept_tries  # the paper's start and a turned line at least


def test_the_paper_procedure_does_not_retry(cup, runs):
    from topo_drake.constants import GLI_LINKED

    unlinked = [s for s, (_, p) in enumerate(runs) if p.accepted and p.max_gauss_linking < GLI_LINKED]
    assert unlinked, "every accepted paper's run links on the cup"
    paper = _segment(cup, unlinked[0], "straight", 4)
    assert paper.max_gauss_linking == runs[unlinked[0]][1].max_gauss_linking
    assert paper.tries == 1 and paper.tries_gauss_linking == [paper.max_gauss_linking]


def test_tries_are_bounded_and_every_retry_start_is_free(cup, runs):
    """A segment that links from no start takes every try it is given, keeps the largest GLI,
    and each retry start keeps the planner's clearance by an independent signed distance."""
    from topo_drake.constants import GLI_LINKED
    from topo_drake.planning import initial_configuration
    from topo_drake.planning.clearance import DEFAULT_RESOLUTION, checker_for
    from topo_drake.retry import retry_starts

    work, system = cup
    stuck = [s for s, (once, _) in enumerate(runs) if once.max_gauss_linking < GLI_LINKED]
    used_all = []
    for s in stuck[:4]:
        hyp = _segment(cup, s, "rrt", 3)
        assert 1 < hyp.tries <= 3 and len(hyp.tries_gauss_linking) == hyp.tries
        # the first run again: with a retry after it, it may hand over early (``retry.HANDOVER``)
        assert hyp.tries_gauss_linking[0] == _segment(cup, s, "rrt", 2).tries_gauss_linking[0]
        assert hyp.max_gauss_linking == max(hyp.tries_gauss_linking)
        if hyp.tries == 3 and hyp.max_gauss_linking < GLI_LINKED:
            used_all.append(s)
    assert used_all, "no cup segment took all 3 tries without linking"
    segment = used_all[0]
    clearance = system.planner_options["clearance"]
    target = work.items[segment][2]
    q0, _ = initial_configuration(system, target)
    starts = list(retry_starts(system, target, q0, checker_for(system, clearance, DEFAULT_RESOLUTION)))
    assert len(starts) >= 3
    for q in starts:
        assert system.signed_distance(q, 0.05).min_distance >= clearance - 1e-9


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "3"])
def test_bad_tries(bad):
    with pytest.raises(ParameterError, match="tries must be a positive whole number"):
        check_tries(bad)


@pytest.mark.parametrize("bad", ["0", "x"])
def test_cli_bad_tries_is_one_line_exit_2(tmp_path, bad):
    from cli_run import run_main

    code, out, err = run_main("grasp", "torus", "--tries", bad, "--out", tmp_path / "out")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("topo-drake: error: argument --tries: expected a")
    assert not (tmp_path / "out").exists()


def test_summary_counts_the_retried():
    from topo_drake.hypotheses import GraspHypothesis, GraspResult

    class _Loops:
        loops = []

    hyps = [
        GraspHypothesis(loop=0, segment=i, approach="rrt", accepted=True, max_gauss_linking=g, tries=t)
        for i, (g, t) in enumerate([(1.2, 1), (1.1, 2), (0.3, 4)])
    ]
    s = GraspResult(_Loops(), hyps, [], "rrt", "diffik", "barrett", {}).summary()
    assert s["retried"] == 2 and s["mean_tries"] == pytest.approx(7 / 3)
    assert np.isclose(s["gli>=1.0"], 2 / 3)


def test_experiment_tables_show_the_retried_and_the_smoothed_share():
    from topo_drake.experiments.records import RunRecord
    from topo_drake.experiments.table import grasp_columns

    rec = RunRecord("cup", "cup", 1.0, "rrt", 2100, 0.03, [1, 1, 0], [], hypotheses=4)
    rec.max_gli, rec.smoothed_gli, rec.tries = (
        [1.2, 0.9, 0.3, 1.0],
        [1.3, 1.1, float("nan"), 0.99],
        [1, 2, 4, 1],
    )
    cols = grasp_columns(rec)
    assert cols["GLI>=1.0"] == "50 %" and cols["smoothed GLI>=1.0"] == "50 %" and cols["retried"] == 2


def test_a_stalled_run_hands_over_on_the_same_trajectory(cup):
    """From the paper's start, segment 3's windings stall short of a turn: with the hand-over
    (``retry.HANDOVER``) the run stops earlier, "handed over", at the first iteration k where
    its windings (evaluated here again, iterate by iterate, through the task map) gained
    under the rule's min_gain over the last ``HANDOVER.window`` iterations while below
    ``HANDOVER.winding``; and its iterates are the full run's first k + 1, bit for bit."""
    from topo_drake.planning import initial_configuration
    from topo_drake.retry import HANDOVER

    work, system = cup
    target = work.items[3][2]
    q0, _ = initial_configuration(system, target)
    full = system.run(target, q0)
    Q = system.control_iterates().copy()
    short = system.run(target, q0, handover=HANDOVER)
    Qs = system.control_iterates().copy()
    assert short.reason == "handed over" and short.iterations < full.iterations
    assert len(Qs) == short.iterations + 1 and np.array_equal(Qs, Q[: len(Qs)])
    l = system.task_map.num_windings
    w = np.array([system.task_coordinates(q, target)[:l] for q in Q[: len(Qs)]])
    h, gain = HANDOVER.window, system.stop_rule.min_gain
    k = next(
        k for k in range(h, len(w)) if np.max(w[k] - w[k - h]) < gain and np.max(w[k]) < HANDOVER.winding
    )
    assert k == short.iterations


def _u_curve(depth_of_bar: float):
    """A parallel gripper's control curve (tip, root, palm, root, tip: fingers 80 mm long,
    40 mm apart) in the plane z = 0, and a loop whose straight 2 m bar runs along z through
    the curve's plane ``depth_of_bar`` m beyond the palm, midway between the fingers (the rest
    of the loop far away: a 2 m square)."""
    a, length = 0.02, 0.08
    curve = np.array([[-a, length, 0], [-a, 0, 0], [0, 0, 0], [a, 0, 0], [a, length, 0]], dtype=float)
    y = depth_of_bar
    loop = np.array([[0, y, -1], [0, y, 1], [0, y + 2, 1], [0, y + 2, -1]], dtype=float)
    return curve, loop


@pytest.mark.parametrize("depth", [0.01, 0.04, 0.07, 0.078])
def test_the_open_curve_tells_a_bar_deep_in_the_fingers_from_one_at_their_tips(depth):
    """Closed across the fingertips, the curve links the loop once wherever the bar lies
    between the fingers; the open curve's Gauss linking is the angle it sweeps about the bar
    over 2 pi: 2 pi less the angle the fingertip gap subtends, 2 atan(a / (L - d)) (the bar
    2 m long, so nearly a line: within 0.01). The retry counts only the deep ones as linked."""
    from topo_drake.hypotheses import linking_scores
    from topo_drake.retry import DEEP_LINKING, linked

    curve, loop = _u_curve(depth)
    closed = linking_scores([curve], loop, closed=True)[0]
    open_ = linking_scores([curve], loop)[0]
    sweep = (2 * np.pi - 2 * np.arctan(0.02 / (0.08 - depth))) / (2 * np.pi)
    assert abs(closed) == 1.0
    assert abs(abs(open_) - sweep) < 0.01
    outcome = {"max_gauss_linking": abs(closed), "gauss_linking_open": [abs(open_)]}
    assert linked(outcome) == (sweep >= DEEP_LINKING)
    assert linked(outcome) == (depth <= 0.05)  # near the tips: 0.5-0.65 turns, not a cage


def test_a_hand_without_closed_curves_links_by_its_gauss_linking_alone():
    from topo_drake.retry import linked

    assert linked({"max_gauss_linking": 1.0, "gauss_linking_open": []})
    assert not linked({"max_gauss_linking": 0.9, "gauss_linking_open": []})
    assert not linked({"max_gauss_linking": 0.9, "gauss_linking_open": [0.99]})
