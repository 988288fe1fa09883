"""The notebooks execute headless (nbclient) in quick mode and produce their tables and figures."""

import os
from pathlib import Path

import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("pydrake")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
pytestmark = pytest.mark.xdist_group("drake_notebooks")


def _execute(name: str, workdir: Path):
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    old = {k: os.environ.get(k) for k in ("TOPO_DRAKE_QUICK", "TOPO_DRAKE_OUT", "MPLBACKEND")}
    os.environ.update({"TOPO_DRAKE_QUICK": "1", "MPLBACKEND": "Agg"})
    os.environ.pop("TOPO_DRAKE_OUT", None)
    try:
        client = nbclient.NotebookClient(
            nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(workdir)}}
        )
        client.execute()
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb


def _outputs(nb):
    text, images = [], 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            assert out.get("output_type") != "error", out
            text.append(out.get("text", ""))
            data = out.get("data", {})
            text.append(data.get("text/markdown", "") + data.get("text/plain", ""))
            images += "image/png" in data
    return "\n".join(text), images


def test_quickstart_notebook(tmp_path):
    nb = _execute("quickstart.ipynb", tmp_path)
    text, images = _outputs(nb)
    assert "quick mode" in text and "loop 0:" in text
    assert "| start poses" in text or "start poses |" in text
    assert "max GLI" in text and images >= 4
    out = tmp_path / "results" / "notebooks" / "quickstart"
    for f in ("loops.png", "start_poses.png", "grasps.png", "gli_boxplot.png"):
        assert (out / f).read_bytes()[:4] == b"\x89PNG"
    assert "<html" in (out / "replay.html").read_text()[:2000].lower()


def test_paper_reproduction_notebook(tmp_path):
    import json

    nb = _execute("paper_reproduction.ipynb", tmp_path)
    text, images = _outputs(nb)
    assert "Cup scale sweep" in text and "Five objects" in text and "Real mug" in text
    assert images >= 5
    for name in ("scale-sweep", "objects", "real-mug"):
        d = tmp_path / "results" / name
        data = json.loads((d / "results.json").read_text())
        assert data["config"]["quick"] is True and data["rows"]
        assert (d / "table.csv").read_text().count("\n") == len(data["rows"]) + 1
        assert (d / "report.md").read_text().startswith("# ")
        for f in data["figures"]:
            assert (d / f).read_bytes()[:4] == b"\x89PNG"
    # a run of a built-in object records what rebuilds it, so `topo-drake verify` takes it: the
    # rebuilt cloud holds every vertex of the run's loops
    from topo_drake.io import load_points
    from topo_drake.verify.command import read_grasps

    for run in sorted((tmp_path / "results" / "objects" / "runs").glob("*.json")):
        data = read_grasps(run)
        o = data["input_options"]
        cloud = load_points(
            o["input"], points=o["points"], noise=o["noise"], seed=o["seed"], scale=o["scale"]
        )
        assert len(cloud.points) == data["points"]
        for loop in data["loops"]:
            gap = np.linalg.norm(np.asarray(loop["vertices"])[:, None] - cloud.points[None], axis=2).min(
                axis=1
            )
            assert gap.max() < 1e-6, run.name
