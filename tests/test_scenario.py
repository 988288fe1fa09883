"""Scenario files through the real command line: a user's own scenario runs, and a mistyped
key is one line naming the key and the file, exit status 2."""

import json
from importlib import resources

import pytest
from cli_run import run_cli

pytest.importorskip("pydrake")


def _barrett_text() -> str:
    return (resources.files("topo_drake") / "scenarios" / "barrett.yaml").read_text()


@pytest.mark.parametrize(
    "extra, key",
    [
        ("  stop_rule:\n    windw: 3\n", "scenario.stop_rule.windw"),
        ("  controler:\n    delta: 0.5\n", "scenario.controler"),
    ],
)
def test_mistyped_key_is_one_line_error(tmp_path, extra, key):
    path = tmp_path / "mine.yaml"
    path.write_text(_barrett_text() + extra)
    code, out, err = run_cli("grasp", "torus", "--scenario", path, "--out", tmp_path / "out")
    assert code == 2
    assert err == f"topo-drake: error: scenario file {path}: unknown key {key}\n"
    assert not (tmp_path / "out" / "grasps.json").exists()


def test_unknown_scenario_name_is_one_line_error(tmp_path):
    code, out, err = run_cli("grasp", "torus", "--scenario", "nope", "--out", tmp_path / "out")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("topo-drake: error: unknown scenario 'nope'; available: barrett")


def test_cell_scenario_is_refused_by_grasp_naming_pick(tmp_path):
    """cell.yaml is a robot cell, not a hand scenario: grasp neither lists nor loads it, and
    says which command runs it."""
    from cli_run import one_error_line, run_main

    code, out, err = run_main("grasp", "torus", "--scenario", "cell", "--out", tmp_path / "out")
    assert code == 2
    line = one_error_line(err, "'cell' is a robot-cell scenario", "topo-drake pick OBJECT --scenario cell")
    assert "hand scenarios: barrett, wsg or a scenario YAML file" in line
    assert not (tmp_path / "out").exists()
    code, out, err = run_main("grasp", "torus", "--scenario", "nope", "--out", tmp_path / "out")
    assert code == 2 and "cell" not in one_error_line(err, "unknown scenario 'nope'")


def test_users_scenario_runs_and_is_recorded(tmp_path):
    """A scenario with a short stop rule: every run stops within its cap, and grasps.json
    records the whole scenario (defaults included), loadable again."""
    from topo_drake.scenario import scenario_from_dict

    path = tmp_path / "short.yaml"
    path.write_text(_barrett_text() + "  stop_rule:\n    max_iterations: 60\n    window: 30\n")
    code, out, err = run_cli(
        "grasp",
        "torus",
        "--scenario",
        path,
        "--approach",
        "straight",
        "--workers",
        "1",
        "--no-figures",
        "--out",
        tmp_path / "out",
    )
    assert code == 0, err
    data = json.loads((tmp_path / "out" / "grasps.json").read_text())
    assert data["scenario"]["name"] == "short" and data["scenario"]["stop_rule"]["max_iterations"] == 60
    assert data["scenario"]["controller"]["delta"] == 0.8  # a default, recorded too
    assert data["hypotheses"] and all(h["iterations"] <= 60 for h in data["hypotheses"])
    assert scenario_from_dict(data["scenario"]).stop_rule.window == 30
