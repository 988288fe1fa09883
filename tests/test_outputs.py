"""Outputs as a transaction: staged beside the target, moved into place only when the run
completes; failed, interrupted and concurrent runs leave the previous result as it was."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_run import one_error_line, run_main, snapshot

from topo_drake.errors import ParameterError
from topo_drake.outputs import MARKER, OutputTransaction

GRASP_FAST = ["--points", "800", "--segment-length", "0.2", "--no-figures"]


def old_result(folder: Path) -> dict:
    """A previous run's folder: grasps.json and a figure."""
    folder.mkdir(parents=True)
    (folder / MARKER).write_text("old\n")
    (folder / "grasps.json").write_text('{"old": true}\n')
    (folder / "grasps.png").write_bytes(b"\x89PNG old")
    return snapshot(folder.parent)


def test_failed_run_leaves_the_previous_result_and_no_temporary_files(tmp_path):
    before = old_result(tmp_path / "res")
    code, out, err = run_main("grasp", "sphere", "--out", tmp_path / "res", *GRASP_FAST)
    assert code == 2
    one_error_line(err, "no graspable loop")
    assert snapshot(tmp_path) == before


def test_failed_run_creates_no_folder(tmp_path):
    code, out, err = run_main("grasp", "sphere", cwd=tmp_path)
    assert code == 2
    one_error_line(err, "no graspable loop")
    assert snapshot(tmp_path) == {}
    code, out, err = run_main("grasp", "sphere", "--out", tmp_path / "a" / "b" / "c")
    assert code == 2 and snapshot(tmp_path) == {}


def test_folder_with_foreign_files_is_refused(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("precious")
    before = snapshot(tmp_path)
    code, out, err = run_main("grasp", "torus", "--out", tmp_path / "mine")
    assert code == 2
    one_error_line(err, "holds files topo-drake did not write", "notes.txt")
    assert snapshot(tmp_path) == before


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path):
    with OutputTransaction() as other:
        other.add_folder(tmp_path / "res")
        before = snapshot(tmp_path)
        code, out, err = run_main("grasp", "torus", "--out", tmp_path / "res", *GRASP_FAST)
        assert code == 2
        one_error_line(err, "another topo-drake run is writing", "res")
        assert snapshot(tmp_path) == before
    assert snapshot(tmp_path) == {}  # the other run aborted: its lock and staging are gone


def test_commit_replaces_the_folder_as_a_whole(tmp_path):
    old_result(tmp_path / "res")
    with OutputTransaction() as tx:
        staged = tx.add_folder(tmp_path / "res")
        (staged / "grasps.json").write_text('{"new": true}\n')
        assert json.loads((tmp_path / "res" / "grasps.json").read_text()) == {"old": True}
        tx.commit()
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == [MARKER, "grasps.json"]
    assert json.loads((tmp_path / "res" / "grasps.json").read_text()) == {"new": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_an_exception_inside_the_transaction_discards_everything(tmp_path):
    (tmp_path / "a.json").write_text("old")
    with pytest.raises(RuntimeError), OutputTransaction() as tx:
        tx.add_file(tmp_path / "a.json").write_text("new")
        tx.add_folder(tmp_path / "new" / "res")
        raise RuntimeError("boom")
    assert snapshot(tmp_path) == {"a.json": hashlib.sha256(b"old").hexdigest()}


def test_output_inside_a_folder_the_run_reads_is_refused(tmp_path):
    tx = OutputTransaction(reads=[tmp_path])
    with pytest.raises(ParameterError, match="is inside a file the run reads"):
        tx.add_file(tmp_path / "x.json")
    tx.abort()


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_grasp_exits_with_its_status_and_leaves_nothing(tmp_path, signum, status):
    before = old_result(tmp_path / "res")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "grasp",
            "torus",
            "--out",
            str(tmp_path / "res"),
            "--workers",
            "2",
            *GRASP_FAST,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 400
    workers = []
    while time.monotonic() < deadline and proc.poll() is None:  # wait for the worker pool
        workers = _children(proc.pid)
        if len(workers) >= 2:
            break
        time.sleep(0.2)
    assert len(workers) >= 2, "the worker pool never started"
    time.sleep(1.0)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    lines = err.strip().splitlines()
    assert lines == [f"topo-drake: interrupted ({signal.Signals(signum).name}); no output written"], err
    assert snapshot(tmp_path) == before
    time.sleep(0.5)
    assert not [w for w in workers if _alive(w)], "worker processes outlived the run"


def test_sigint_while_loading_leaves_no_file(tmp_path):
    # a text cloud is parsed row by row in Python, where a signal is handled at once (inside a
    # long library call, such as qhull's Delaunay, it takes effect when the call returns)
    rows = "\n".join(f"0.{i % 997:03d} 0.{i % 991:03d} 0.{i % 983:03d}" for i in range(1_000_000))
    (tmp_path / "x.xyz").write_text(rows + "\n")
    before = snapshot(tmp_path)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "loops",
            str(tmp_path / "x.xyz"),
            "--json",
            str(tmp_path / "l.json"),
            "--plot",
            str(tmp_path / "l.png"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(snapshot(tmp_path)) == len(before):
        time.sleep(0.1)  # the staged files appear once the outputs are declared
    proc.send_signal(signal.SIGINT)  # while the million rows are parsed
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["topo-drake: interrupted (SIGINT); no output written"]
    assert snapshot(tmp_path) == before
    assert os.listdir(tmp_path) == ["x.xyz"]


def test_a_killed_run_leaves_staged_files_that_the_next_run_removes(tmp_path):
    """SIGKILL cannot be handled: the killed run's staged outputs stay until the next run that
    declares the same outputs removes them (their writer process is gone). Staged paths of a
    live process are left alone."""
    rows = "\n".join(f"0.{i % 997:03d} 0.{i % 991:03d} 0.{i % 983:03d}" for i in range(1_000_000))
    (tmp_path / "x.xyz").write_text(rows + "\n")
    live = tmp_path / f".l.json.{os.getpid()}.abcd.tmp.json"  # staged by a running process
    live.write_text("{}")
    before = set(os.listdir(tmp_path))
    cmd = [sys.executable, "-m", "topo_drake.cli", "loops"]
    outputs = ["--json", str(tmp_path / "l.json"), "--plot", str(tmp_path / "l.png")]
    proc = subprocess.Popen([*cmd, str(tmp_path / "x.xyz"), *outputs], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and len(set(os.listdir(tmp_path)) - before) < 2:
        time.sleep(0.1)
    proc.kill()
    proc.wait(60)
    stale = set(os.listdir(tmp_path)) - before
    assert len(stale) == 2 and all(
        n.startswith((f".l.json.{proc.pid}.", f".l.png.{proc.pid}.")) for n in stale
    )
    run = subprocess.run([*cmd, "cup", "--points", "800", *outputs], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert sorted(os.listdir(tmp_path)) == sorted([live.name, "l.json", "l.png", "x.xyz"])


def test_grasp_replaces_the_previous_result_and_records_provenance(tmp_path):
    from cli_run import run_cli

    from topo_drake.provenance import versions

    old_result(tmp_path / "res")
    code, out, err = run_cli(
        "grasp",
        "torus",
        "--out",
        tmp_path / "res",
        "--workers",
        "1",
        "-v",
        "--seed",
        "3",
        *GRASP_FAST,
        timeout=900,
    )
    assert code == 0, err
    # one status line before the grasps; -v: one approach line per start pose
    assert "... grasping around 1 loop(s)" in out
    data = json.loads((tmp_path / "res" / "grasps.json").read_text())
    starts = len(data["hypotheses"]) + len(data["rejected"])
    assert sum(line.startswith("approach loop 0 segment") for line in err.splitlines()) == starts
    # the old figure is gone with the old run: the folder holds this run only
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == [MARKER, "grasps.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]
    prov = data["provenance"]
    assert prov["command"].startswith("topo-drake grasp torus --out ")
    assert prov["input"]["name"] == "torus" and prov["input"]["kind"] == "builtin"
    assert len(prov["input"]["sha256"]) == 64
    assert (prov["seed"], prov["points"], prov["noise"], prov["scale"]) == (3, 800, 0.003, 1.0)
    assert (prov["epsilon_mode"], prov["hand"], prov["points_used"]) == ("auto", "barrett", data["points"])
    assert prov["versions"] == versions() and prov["versions"]["drake"] and prov["versions"]["ompl"]
    from readme_json import readme_blocks, shape_errors

    assert shape_errors(readme_blocks()["grasps"], data) == []
    assert isinstance(data["rejected"], list)  # grasps JSON: the rejected start poses


def test_a_signal_inside_a_deferred_block_is_raised_when_it_ends():
    """A signal that arrives while native extensions are imported is recorded and raised after
    the import, not inside it (where a nanobind module's initialisation would abort)."""
    code = (
        "import os, signal\n"
        "from topo_drake import interrupts\n"
        "interrupts.install()\n"
        "reached = False\n"
        "try:\n"
        "    with interrupts.deferred():\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        reached = True\n"
        "except interrupts.Interrupted as exc:\n"
        "    print('interrupted', reached, exc.signum == signal.SIGINT)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ["interrupted", "True", "True"], out.stderr
