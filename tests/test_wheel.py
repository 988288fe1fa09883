"""The built wheel carries everything a run needs: built from this checkout, installed into a
fresh virtual environment (dependencies borrowed from the test environment, never the
checkout), and run from another directory."""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    src = (
        tmp_path_factory.mktemp("src") / "topo-drake"
    )  # a copy: the build writes egg-info beside its sources
    shutil.copytree(
        REPO,
        src,
        symlinks=True,
        ignore=shutil.ignore_patterns(
            ".git",
            ".venv",
            "results",
            "build",
            "dist",
            "*.egg-info",
            "__pycache__",
            ".pytest_cache",
            ".hypothesis",
        ),
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            str(out),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=src,
        env={**_clean_env(), "PIP_NO_INDEX": "1"},
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (path,) = out.glob("topo_drake-*.whl")
    return path


@pytest.fixture(scope="module")
def fresh_env(wheel, tmp_path_factory) -> Path:
    """A virtual environment holding only the wheel; a .pth line lends it the dependencies."""
    venv = tmp_path_factory.mktemp("venv") / "env"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(py),
            "install",
            "-q",
            "--no-deps",
            "--no-index",
            str(wheel),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=_clean_env(),
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (site / "topo_drake" / "__init__.py").is_file()
    (site / "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")  # after: pip must not see it
    return venv


def test_wheel_holds_the_package_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in (
        "topo_drake/models/barrett_hand/barrett_hand.sdf",
        "topo_drake/models/objects/cup.obj",
        "topo_drake/models/objects/ycb/025_mug.obj",
        "topo_drake/models/objects/ycb/ATTRIBUTION.md",
        "topo_drake/scenarios/barrett.yaml",
    ):
        assert needed in names, needed


def _run(venv: Path, cwd: Path, *args, timeout=600):
    env = _clean_env()
    return subprocess.run(
        [str(venv / "bin" / "topo-drake"), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout,
    )


def test_installed_wheel_runs_outside_the_checkout(fresh_env, tmp_path):
    where = subprocess.run(
        [str(fresh_env / "bin" / "python"), "-c", "import topo_drake; print(topo_drake.__file__)"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=_clean_env(),
        check=True,
    ).stdout.strip()
    assert str(fresh_env) in where and str(REPO) not in where
    r = _run(fresh_env, tmp_path, "objects")
    assert r.returncode == 0, r.stderr
    assert "ycb_mug" in r.stdout and "cup" in r.stdout
    r = _run(fresh_env, tmp_path, "grasp", "cup", "--workers", "1", "--no-figures", "--out", "out")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "grasps.json").is_file()
    assert "hypotheses" in r.stdout
