"""The command line: help, version, objects, loops, and one-line errors with exit status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest
from cli_run import run_cli
from conftest import torus_points

from topo_drake import __version__
from topo_drake.cli import main

HEAVY = ("pydrake", "open3d", "ompl")


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert __version__ in capsys.readouterr().out


@pytest.mark.parametrize("sub", [[], ["objects"], ["loops"], ["grasp"], ["experiment"]])
def test_help_on_every_command(capsys, sub):
    with pytest.raises(SystemExit) as info:
        main([*sub, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: topo-drake" in out
    assert "--verbose" in out and "--quiet" in out


def test_help_and_loops_do_not_import_heavy_modules():
    code = (
        "import sys, topo_drake.cli as c, topo_drake.topology, topo_drake.io, topo_drake.objects; "
        "c.build_parser(); print(','.join(m for m in %r if m in sys.modules))" % (HEAVY,)
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == ""


def test_usage_error_is_one_line():
    code, out, err = run_cli("loops", "cup", "--epsilon", "-1")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "positive length" in err


def test_objects_lists_every_object(capsys):
    from topo_drake.objects import object_names

    assert main(["objects"]) == 0
    out = capsys.readouterr().out
    for name in [
        "torus",
        "double_torus",
        "cup",
        "chair",
        "scissors",
        "toy",
        "sphere",
        "box",
        "ycb_mug",
        "ycb_scissors",
    ]:
        assert name in object_names()
        assert f"| {name} " in out


def _bad_inputs(tmp_path):
    pts = torus_points(500)
    cases = {}
    cases["missing file"] = (tmp_path / "missing.ply", "no such file")
    (tmp_path / "corrupt.ply").write_bytes(b"\x00garbage")
    cases["corrupt file"] = (tmp_path / "corrupt.ply", "cannot read")
    (tmp_path / "cloud.foo").write_text("1 2 3")
    cases["unknown extension"] = (tmp_path / "cloud.foo", "unknown file extension")
    (tmp_path / "empty.xyz").write_text("")
    cases["empty cloud"] = (tmp_path / "empty.xyz", "empty")
    nan = pts.copy()
    nan[:50] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    cases["NaN cloud"] = (tmp_path / "nan.npy", "NaN or infinite")
    np.save(tmp_path / "few.npy", pts[:5])
    cases["too few points"] = (tmp_path / "few.npy", "at least 10")
    flat = pts.copy()
    flat[:, 2] = 0.0
    np.save(tmp_path / "flat.npy", flat)
    cases["coplanar"] = (tmp_path / "flat.npy", "coplanar")
    np.save(tmp_path / "line.npy", np.outer(np.linspace(0, 1, 50), [1, 2, 3]))
    cases["collinear"] = (tmp_path / "line.npy", "collinear")
    np.save(tmp_path / "mm.npy", pts * 1000)
    cases["millimetres"] = (tmp_path / "mm.npy", "--scale 0.001")
    return cases


def test_every_bad_input_exits_2_with_one_line(tmp_path):
    for label, (path, message) in _bad_inputs(tmp_path).items():
        code, out, err = run_cli("loops", path)
        assert code == 2, label
        assert "Traceback" not in err, label
        lines = err.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (label, err)


def test_unwritable_output_fails_before_work(tmp_path):
    code, out, err = run_cli("loops", "torus", "--json", tmp_path / "no" / "dir" / "x.json")
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1


def test_loops_json_schema(tmp_path):
    path = tmp_path / "loops.json"
    code, out, err = run_cli(
        "loops",
        "torus",
        "--json",
        path,
        "--plot",
        tmp_path / "l.png",
        "--plot-persistence",
        tmp_path / "p.png",
    )
    assert code == 0, err
    data = json.loads(path.read_text())
    assert set(data) >= {"points", "epsilon", "betti", "loops", "seconds"}
    assert data["points"] == 2100 and data["betti"][1] == 1 and len(data["loops"]) == 1
    loop = data["loops"][0]
    assert set(loop) >= {"length", "vertices", "graspable"}
    assert set(data["seconds"]) >= {"complex", "homology", "loops", "total"}
    for png in ("l.png", "p.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "b1" in out or "b0 b1 b2" in out


def test_loops_on_genus_zero_prints_no_loops_and_exits_0(tmp_path):
    path = tmp_path / "s.json"
    code, out, err = run_cli("loops", "sphere", "--json", path)
    assert code == 0, err
    assert "no loops" in out
    assert json.loads(path.read_text())["loops"] == []


def test_outputs_get_the_usual_permissions(tmp_path):
    import os
    import stat

    from topo_drake.report import write_json

    umask = os.umask(0o022)
    try:
        path = write_json(tmp_path / "x.json", {"a": 1})
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
