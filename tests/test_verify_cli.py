"""``topo-drake verify`` and ``grasp --verify``: one-line errors, a verified file end to end."""

import base64
import json
import re

import numpy as np
import pytest

from topo_drake.cli import main
from topo_drake.verify.summary import VERDICTS

pytest.importorskip("pydrake")

ERROR = "topo-drake: error:"
OPEN_FAR = {
    "loop": 0,
    "segment": 0,
    "accepted": True,
    "max_gauss_linking": 0.0,
    "pose": [0.0, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0],
    "u": [0.0, 0.5, 0.5, 0.5],
}


def grasps_file(tmp_path, hypotheses, input_options=None, name="grasps.json"):
    data = {"hand": "barrett", "hypotheses": hypotheses}
    if input_options is not False:
        data["input_options"] = input_options or {
            "input": "torus",
            "points": 500,
            "noise": 0.0,
            "seed": 0,
            "view": None,
            "scale": 1.0,
            "epsilon": 0.03,
            "hand": "barrett",
            "scenario": "barrett",
        }
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


def one_line_error(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(ERROR), err
    for n in needles:
        assert n in err, err
    return err


def test_missing_file(capsys, tmp_path):
    one_line_error(capsys, ["verify", str(tmp_path / "nope.json")], "does not exist")


def test_not_json(capsys, tmp_path):
    path = tmp_path / "grasps.json"
    path.write_text("not json {")
    one_line_error(capsys, ["verify", str(path)], "is not a grasps file", "not JSON")


def test_not_a_grasps_file(capsys, tmp_path):
    path = tmp_path / "loops.json"
    path.write_text(json.dumps({"loops": []}))
    one_line_error(capsys, ["verify", str(path)], "is not a grasps file", "hypotheses")


def test_hypothesis_without_pose(capsys, tmp_path):
    path = grasps_file(tmp_path, [{"loop": 0, "segment": 0}])
    one_line_error(capsys, ["verify", str(path)], "hypothesis 0 has no final pose")


def test_no_hypotheses(capsys, tmp_path):
    one_line_error(capsys, ["verify", str(grasps_file(tmp_path, []))], "no grasp hypotheses")


def test_object_not_recorded(capsys, tmp_path):
    path = grasps_file(tmp_path, [OPEN_FAR], input_options=False)
    one_line_error(capsys, ["verify", str(path)], "does not record its object")


def test_missing_object(capsys, tmp_path):
    options = {"input": str(tmp_path / "gone.obj"), "epsilon": 0.03}
    path = grasps_file(tmp_path, [OPEN_FAR], input_options=options)
    one_line_error(capsys, ["verify", str(path)], "the object of", "is missing")


def test_bad_budget(capsys, tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["verify", str(grasps_file(tmp_path, [OPEN_FAR])), "--escape-budget", "-1"])
    assert info.value.code == 2
    assert "escape budget must be a positive" in capsys.readouterr().err


def test_verify_writes_every_verdict(capsys, tmp_path):
    """An open hand 30 cm above the torus: the torus escapes and falls (not held)."""
    path = grasps_file(tmp_path, [OPEN_FAR, {**OPEN_FAR, "segment": 1, "max_gauss_linking": 1.0}])
    out = tmp_path / "v.json"
    assert main(["verify", str(path), "--json", str(out), "--workers", "1", "--escape-budget", "5"]) == 0
    printed = capsys.readouterr().out
    assert "caged" in printed and "cage-held" in printed and "AUC caged" in printed
    data = json.loads(out.read_text())
    for h in data["hypotheses"]:
        v = h["verification"]
        assert set(v["escape"]) >= {"found", "seconds", "path_length"}
        assert set(v["hold"]) >= {"held", "firm", "max_displacement", "friction"}
        assert set(v["cage_hold"]) >= {"held", "firm", "max_displacement", "friction"}
        assert v["escape"]["found"] and not v["hold"]["held"] and not v["cage_hold"]["held"]
        # the way out is recorded: object poses from the torus's centroid to 0.5 m away
        path = np.asarray(v["escape"]["path"])
        assert path.ndim == 2 and path.shape[1] == 7 and len(path) >= 2
        steps = np.linalg.norm(np.diff(path[:, :3], axis=0), axis=1).sum()
        assert steps == pytest.approx(v["escape"]["path_length"])
        assert np.linalg.norm(path[-1, :3] - path[0, :3]) >= 0.5
        assert np.allclose(np.linalg.norm(path[:, 3:], axis=1), 1.0)
        assert v["hold"]["friction"] == 0.5 and v["cage_hold"]["friction"] == 0.05
    s = data["summary"]
    assert s["verified"] == 2 and all(s[k] == 0.0 for k in VERDICTS)
    assert all(s[f"auc_{k}"] is None for k in VERDICTS)  # one class only: undefined


def test_hold_replay_html(tmp_path):
    """The hold test of the ball beside the open hand, recorded into one HTML file."""
    from topo_drake.verify.cases import OPEN, ball_beside_palm
    from topo_drake.verify.replay import write_hold_replay

    mesh, pieces = ball_beside_palm()
    hyp = {"loop": 0, "segment": 0, "pose": [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], "u": OPEN.tolist()}
    path = write_hold_replay(mesh, pieces, hyp, tmp_path / "hold.html")
    html = path.read_text()
    assert html.lstrip().lower().startswith("<!doctype html")
    blobs = [base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html)]
    assert any(b"set_animation" in b for b in blobs)  # the recording is inlined
    assert any(b"object_visual" in b for b in blobs)  # with the object in it


def test_a_view_is_verified_in_the_reference_pieces():
    """Grasps planned from a view are verified against the full mesh's finer pieces, as
    ``grasp --verify`` verifies them; other grasps against the planner's pieces."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.scenario import load_scenario
    from topo_drake.verify.command import load_object

    options = {"input": "torus", "points": 500, "noise": 0.0, "seed": 0, "scale": 1.0, "epsilon": 0.03}
    parts = load_scenario("barrett").object
    for view, vhacd in ((None, parts.vhacd), ("0,-0.5,0.1", parts.reference_vhacd)):
        mesh, dec, _ = load_object({"input_options": {**options, "view": view}})
        want = convex_decomposition(mesh, vhacd)
        assert len(dec.pieces) == len(want.pieces)
        assert all(np.array_equal(a, b) for a, b in zip(dec.pieces, want.pieces))
    assert parts.reference_vhacd != parts.vhacd
