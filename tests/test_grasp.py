"""Procedure 1 end to end on a small object: hypotheses, scores, determinism, CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pydrake")

from topo_drake.errors import NoLoopsError, ParameterError
from topo_drake.grasp import generate_grasp_hypotheses, subdivide_loop
from topo_drake.invariants import gauss_linking
from topo_drake.io import load_points
from topo_drake.topology import find_loops

pytestmark = pytest.mark.xdist_group("drake_torus")

SEGMENT = 0.05  # coarse targets keep the CI run short (about 8 per torus loop)


def _strip_times(d):
    if isinstance(d, dict):
        return {
            k: _strip_times(v)
            for k, v in d.items()
            if k not in ("seconds", "planning_seconds") and not k.startswith("grasp_")
        }
    if isinstance(d, list):
        return [_strip_times(v) for v in d]
    return d


@pytest.fixture(scope="module")
def torus_result():
    cloud = load_points("torus", seed=0)
    loops = find_loops(cloud.points, seed=0)
    return (
        cloud,
        loops,
        generate_grasp_hypotheses(
            cloud.points, loops, mesh=cloud.mesh, seed=0, workers=1, max_segment_length=SEGMENT
        ),
    )


def test_hypotheses_on_torus(torus_result):
    cloud, loops, result = torus_result
    n_segments = len(subdivide_loop(loops.loops[0].vertices, SEGMENT))
    assert len(result.hypotheses) + len(result.rejected) == n_segments
    assert len(result.hypotheses) >= n_segments // 2
    gli = np.array([h.max_gauss_linking for h in result.hypotheses])
    assert np.mean(gli >= 0.75) >= 0.5, gli
    for h in result.hypotheses:
        assert h.min_distance >= -0.002
        assert len(h.pose) == 7 and abs(np.linalg.norm(h.pose[3:]) - 1) < 1e-9
        assert len(h.u) == 4 and len(h.control_curves) == 2
        assert h.iterations > 0 and h.seconds > 0


def test_gli_is_reproduced_from_the_json(torus_result, tmp_path):
    cloud, loops, result = torus_result
    data = json.loads(json.dumps(result.to_dict()))
    loop = np.array(data["loops"][0]["vertices"])
    for h in data["hypotheses"]:
        got = [gauss_linking(np.array(c), loop, closed_a=False, closed_b=True) for c in h["control_curves"]]
        np.testing.assert_allclose(got, h["gauss_linking"], atol=1e-12)
        assert h["max_gauss_linking"] == pytest.approx(max(got))
        assert set(h) >= {
            "loop",
            "segment",
            "approach",
            "accepted",
            "pose",
            "u",
            "control_curves",
            "gauss_linking",
            "max_gauss_linking",
            "min_distance",
            "iterations",
            "seconds",
        }


def test_same_seed_same_json_in_parallel(torus_result):
    cloud, loops, result = torus_result
    again = generate_grasp_hypotheses(
        cloud.points, loops, mesh=cloud.mesh, seed=0, workers=2, max_segment_length=SEGMENT
    )
    assert _strip_times(again.to_dict()) == _strip_times(result.to_dict())


def test_invariance_of_the_score_under_a_rigid_motion(torus_result):
    cloud, loops, result = torus_result
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec([0.3, -0.5, 0.9]).as_matrix()
    h = result.hypotheses[0]
    loop = loops.loops[0].vertices
    moved = [gauss_linking(np.asarray(c) @ R.T + 0.2, loop @ R.T + 0.2) for c in h.control_curves]
    np.testing.assert_allclose(moved, h.gauss_linking, atol=1e-9)


def test_bad_options():
    pts = load_points("torus").points
    with pytest.raises(ParameterError, match="unknown approach"):
        generate_grasp_hypotheses(pts, approach="teleport")
    with pytest.raises(ParameterError, match="unknown controller"):
        generate_grasp_hypotheses(pts, controller="pid")


def test_no_graspable_loop_is_a_clear_error():
    pts = load_points("sphere").points
    with pytest.raises(NoLoopsError, match="no graspable loop"):
        generate_grasp_hypotheses(pts)


def test_cli_grasp_writes_json_and_figures(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "grasp",
            "torus",
            "--points",
            "1500",
            "--out",
            str(out),
            "--json",
            str(tmp_path / "g.json"),
            "--workers",
            "2",
            "--segment-length",
            "0.08",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert "start poses" in proc.stdout and "GLI>=0.75" in proc.stdout
    data = json.loads((out / "grasps.json").read_text())
    assert data["hypotheses"] and data["summary"]["hypotheses"] == len(data["hypotheses"])
    assert json.loads((tmp_path / "g.json").read_text())["summary"] == data["summary"]
    for png in ("start_poses.png", "grasps.png", "grasps_gli075.png", "gli_boxplot.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"


def test_cli_grasp_without_loops_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", "grasp", "sphere", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "no graspable loop" in proc.stderr
    assert not (tmp_path / "grasps.json").exists()


@pytest.mark.parametrize("lo, hi", [(0.1, 1.0), (1.0, 0.1)])
def test_autograsp_march_runs_either_way(lo, hi):
    """Auto-grasp's march finds the first contact towards hi from either side (a hand whose
    closing_sign is -1 closes towards u_lower), to within the bisection's resolution."""
    from topo_drake.autograsp import BISECTIONS, _march

    contact, step = 0.637, 0.05
    touches = (lambda x: x >= contact) if hi > lo else (lambda x: x <= contact)
    x, touched = _march(touches, lo, hi, step)
    assert touched and not touches(x)
    assert abs(x - contact) <= step / 2**BISECTIONS
    assert _march(lambda x: False, lo, hi, step) == (hi, False)
