"""Ranking of hypotheses (verdicts, then GLI, then a gripper's open-curve GLI, then clearance), ``--top K`` and the summary's
best grasp: the order on constructed hypotheses whose right order is known, and the command
line keeping the K best of a real run."""

import json
import math

import pytest

from topo_drake.errors import ParameterError
from topo_drake.ranking import best_hypothesis, check_top, hypothesis_score, rank_hypotheses


def _hyp(name, gli, clearance=0.0, caged=None, held=None):
    """A hypothesis dict; verdicts None: not verified."""
    verification = {}
    if caged is not None:
        verification["escape"] = {"status": "no escape found" if caged else "escaped"}
    if held is not None:
        verification["hold"] = {"held": held}
    return {"name": name, "max_gauss_linking": gli, "min_distance": clearance, "verification": verification}


def test_unverified_hypotheses_rank_by_gli_then_clearance():
    hyps = [
        _hyp("a", 0.5),
        _hyp("b", 1.2, clearance=-0.001),
        _hyp("c", 1.2, clearance=0.0005),
        _hyp("d", math.nan),
        _hyp("e", 0.5),
    ]
    ranked = rank_hypotheses(hyps)
    # equal GLI: the hand further from the object first; equal scores keep their order (a before e)
    assert [h["name"] for h in ranked] == ["c", "b", "a", "e", "d"]
    assert [h["rank"] for h in ranked] == [1, 2, 3, 4, 5]
    assert [h["name"] for h in hyps] == ["a", "b", "c", "d", "e"]  # the input list is not reordered
    assert best_hypothesis(hyps)["name"] == "c"


def test_a_gripper_with_the_bar_deep_between_its_fingers_ranks_before_one_with_it_at_the_tips():
    """Closed curves link by an integer, so two gripper grasps tie on GLI 1; the open curve's
    GLI (near 1: the bar inside the fingers and palm; about 0.5: at the gap across the tips)
    comes next, before the clearance; a hand without closed curves has none and keeps the
    clearance order; verdicts still come first."""
    deep = {**_hyp("deep", 1.0, clearance=-0.001), "gauss_linking_open": [0.99]}
    tips = {**_hyp("tips", 1.0, clearance=0.002), "gauss_linking_open": [0.5]}
    open_hand = _hyp("barrett", 1.0, clearance=0.001)
    assert [h["name"] for h in rank_hypotheses([tips, deep])] == ["deep", "tips"]
    assert math.isnan(hypothesis_score(open_hand)["open_gli"])
    assert [h["name"] for h in rank_hypotheses([_hyp("x", 1.0, -0.001), open_hand])] == ["barrett", "x"]
    caged_tips = {**_hyp("caged tips", 1.0, caged=True), "gauss_linking_open": [0.5]}
    deep_escapes = {**_hyp("deep, escapes", 1.0, caged=False), "gauss_linking_open": [0.99]}
    assert [h["name"] for h in rank_hypotheses([deep_escapes, caged_tips])] == ["caged tips", "deep, escapes"]


def test_verdicts_come_before_gli():
    hyps = [
        _hyp("linked, escapes", 1.9, caged=False, held=True),
        _hyp("caged, dropped", 0.4, caged=True, held=False),
        _hyp("caged and held", 0.3, caged=True, held=True),
        _hyp("not verified", 2.5),
        _hyp("escapes, dropped", 1.5, caged=False, held=False),
    ]
    ranked = [h["name"] for h in rank_hypotheses(hyps)]
    assert ranked == [
        "caged and held",
        "caged, dropped",
        "linked, escapes",
        "not verified",
        "escapes, dropped",
    ]
    score = hypothesis_score(hyps[2])
    assert score["caged"] is True and score["held"] is True and score["gli"] == 0.3
    assert hypothesis_score(hyps[3])["caged"] is None


def test_ranking_takes_hypothesis_objects():
    from topo_drake.hypotheses import GraspHypothesis

    hyps = [
        GraspHypothesis(
            loop=0, segment=i, approach="rrt", accepted=True, max_gauss_linking=g, min_distance=0.0
        )
        for i, g in enumerate([0.2, 1.4, 0.9])
    ]
    ranked = rank_hypotheses(hyps)
    assert [h.segment for h in ranked] == [1, 2, 0] and [h.rank for h in ranked] == [1, 2, 3]


@pytest.mark.parametrize("bad", [0, -3, 2.5, "3", True])
def test_top_must_be_a_positive_whole_number(bad):
    with pytest.raises(ParameterError, match="top must be a positive whole number"):
        check_top(bad)
    assert check_top(None) is None and check_top(4) == 4


def test_result_keeps_the_top_k_and_summarises_all(torus_result):
    from dataclasses import replace

    result = torus_result
    everything = result.to_dict()
    n = len(everything["hypotheses"])
    assert n >= 3
    glis = [h["max_gauss_linking"] for h in everything["hypotheses"]]
    assert glis == sorted(glis, reverse=True)  # unverified: best GLI first
    assert [h["rank"] for h in everything["hypotheses"]] == list(range(1, n + 1))
    top = replace(result, top=2).to_dict()
    assert top["hypotheses"] == everything["hypotheses"][:2]
    # the summary still counts every hypothesis; the best grasp is rank 1
    assert top["summary"]["hypotheses"] == n and top["summary"]["top"] == 2
    best = top["summary"]["best"]
    assert best["max_gauss_linking"] == max(glis) and (best["loop"], best["segment"]) == (
        everything["hypotheses"][0]["loop"],
        everything["hypotheses"][0]["segment"],
    )


@pytest.fixture(scope="module")
def torus_result():
    """A real (short) run: the torus, straight approach, 30-iteration cap, one worker."""
    pytest.importorskip("pydrake")
    from topo_drake.control.stop_rule import StopRule
    from topo_drake.grasp import generate_grasp_hypotheses
    from topo_drake.io import load_points

    cloud = load_points("torus", points=800, seed=0)
    return generate_grasp_hypotheses(
        cloud.points,
        mesh=cloud.mesh,
        approach="straight",
        workers=1,
        max_segment_length=0.2,
        stop_rule=StopRule(max_iterations=30),
    )


@pytest.mark.parametrize(
    "bad, message",
    [
        ("0", "expected a positive whole number, got 0"),
        ("-1", "expected a positive whole number, got -1"),
        ("2.5", "expected a whole number, got '2.5'"),
        ("two", "expected a whole number, got 'two'"),
    ],
)
def test_cli_bad_top_is_one_line_exit_2(tmp_path, bad, message):
    from cli_run import run_main

    code, out, err = run_main("grasp", "torus", "--top", bad, "--out", tmp_path / "out")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith(f"topo-drake: error: argument --top: {message}")
    assert not (tmp_path / "out").exists()


def test_cli_top_keeps_the_best_and_the_table_shows_it(tmp_path):
    pytest.importorskip("pydrake")
    from cli_run import run_main

    from topo_drake.scenario import load_scenario

    scenario = load_scenario("barrett")
    scenario.stop_rule.max_iterations = 30
    path = tmp_path / "short.yaml"
    path.write_text(scenario.to_yaml())
    out = tmp_path / "out"
    args = ["grasp", "torus", "--points", "800", "--segment-length", "0.2", "--approach", "straight"]
    code, stdout, err = run_main(
        *args, "--scenario", path, "--top", "1", "--workers", "1", "--no-figures", "--out", out
    )
    assert code == 0, err
    data = json.loads((out / "grasps.json").read_text())
    assert len(data["hypotheses"]) == 1 and data["hypotheses"][0]["rank"] == 1
    assert data["summary"]["hypotheses"] > 1 and data["summary"]["top"] == 1
    best = data["hypotheses"][0]
    assert best["max_gauss_linking"] == data["summary"]["best"]["max_gauss_linking"]
    assert "best GLI" in stdout and f"{best['max_gauss_linking']:.3g}" in stdout
