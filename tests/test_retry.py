"""Retries of a grasp that does not link (``topo_drake.retry``), on the built-in cup (seed 0).

Known answers from outside the retry: segment 5's run from the planned pre-grasp pose ends in
a local minimum (GLI 0.34), and the paper's own procedure (``--approach straight``) links
the same segment (GLI 1.06) from the paper's start, which is the first retry start; so the
retry must link with exactly the paper's run, after 2 tries. The paper's procedure never
retries, even where it does not link (segment 0, GLI 0.28)."""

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


def test_a_start_that_fails_is_retried_and_the_retry_links(cup):
    from topo_drake.constants import GLI_LINKED

    once = _segment(cup, 5, "rrt", 1)
    paper = _segment(cup, 5, "straight", 1)
    assert once.tries == 1 and once.max_gauss_linking < GLI_LINKED  # the local minimum
    assert paper.max_gauss_linking >= GLI_LINKED
    retried = _segment(cup, 5, "rrt", 4)
    assert retried.tries == 2 and retried.start_kind == "retry"
    assert retried.tries_gauss_linking == [once.max_gauss_linking, paper.max_gauss_linking]
    # the kept grasp is the paper's run, bit for bit
    assert retried.gauss_linking == paper.gauss_linking and retried.pose == paper.pose
    assert retried.iterations == paper.iterations
    # the recorded path leads from the first start to where the kept run began
    assert retried.approach_path[0] == pytest.approx(retried.start_pose, abs=1e-9)
    assert retried.approach_path[-1] == pytest.approx(paper.start_pose, abs=1e-9)


def test_the_retried_hypothesis_replays(cup):
    from topo_drake.replay import grasp_trajectory

    work, system = cup
    retried = _segment(cup, 5, "rrt", 4)
    trajectory = grasp_trajectory(system, json.loads(json.dumps(retried.to_dict())), work.loop_vertices[0])
    assert trajectory.deviation < 1e-9


def test_the_paper_procedure_does_not_retry(cup):
    from topo_drake.constants import GLI_LINKED

    paper = _segment(cup, 0, "straight", 4)
    assert paper.accepted and paper.max_gauss_linking < GLI_LINKED
    assert paper.tries == 1 and paper.tries_gauss_linking == [paper.max_gauss_linking]


def test_tries_are_bounded_and_every_retry_start_is_free(cup):
    """Segment 3 links from no start: it takes every try it is given, keeps the largest GLI,
    and each retry start keeps the planner's clearance by an independent signed distance."""
    from topo_drake.planning import initial_configuration
    from topo_drake.planning.clearance import DEFAULT_RESOLUTION, checker_for
    from topo_drake.retry import retry_starts

    work, system = cup
    for tries in (1, 3):
        hyp = _segment(cup, 3, "rrt", tries)
        assert hyp.tries == tries == len(hyp.tries_gauss_linking)
        assert hyp.max_gauss_linking == max(hyp.tries_gauss_linking)
    clearance = system.planner_options["clearance"]
    target = work.items[3][2]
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
