"""topo-drake batch on Ray: the local runtime, a Ray head on 127.0.0.1, resume after a killed
driver, a bad object among good ones, and the exit statuses.

Every batch runs as its own process (the CLI), with Ray on 2 CPUs, a 100 MB object store
and a short-stop scenario (200 control iterations at most, 24 V-HACD pieces) on three small
family objects plus one corrupt file. The reference run is compared with an in-process
``generate_grasp_hypotheses`` of one object (the `grasp` command's code path), with the
Gauss linking recomputed from grasps.json, and with the other runs row by row.
"""

from __future__ import annotations

import glob
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray")
pytest.importorskip("pyarrow")

from topo_drake.batch.dataset import TIMING_COLUMNS, read_dataset  # noqa: E402

pytestmark = pytest.mark.xdist_group("ray")

ROOT = Path(__file__).resolve().parents[1]
OPTIONS = ["--points", "800", "--segment-length", "0.06", "--approach", "straight"]
LOCAL = ["--cpus", "2", "--object-store", "100"]


def _env(ray_tmp: str) -> dict:
    path = os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
    return {**os.environ, "PYTHONPATH": path, "RAY_TMPDIR": ray_tmp, "RAY_USAGE_STATS_ENABLED": "0"}


@pytest.fixture(scope="module")
def ray_tmp():
    path = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's socket paths live under it
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Two family mugs, one family torus (manifests with genus 1) and a corrupt mesh file, and
    a scenario file that stops the controller early."""
    from topo_drake.families import write_family

    d = tmp_path_factory.mktemp("objects")
    write_family("mugs", 2, 0, d / "mugs")
    write_family("tori", 1, 0, d / "tori")
    (d / "corrupt.obj").write_text("this is not a mesh\n")
    text = (ROOT / "topo_drake" / "scenarios" / "barrett.yaml").read_text()
    assert "\n  object:" not in text and "\n  stop_rule:" not in text
    text += (
        "  name: barrett_quick\n"
        "  object:\n    vhacd:\n      maxConvexHulls: 24\n      resolution: 60000\n"
        "  stop_rule:\n    window: 40\n    max_iterations: 200\n"
    )
    (d / "quick.yaml").write_text(text)
    return d


def _args(inputs, out, *extra):
    return [
        "batch",
        str(inputs / "mugs"),
        str(inputs / "tori"),
        str(inputs / "corrupt.obj"),
        "--out",
        str(out),
        *OPTIONS,
        "--scenario",
        str(inputs / "quick.yaml"),
        *extra,
    ]


def _cli(args, ray_tmp, timeout=900):
    return subprocess.run(
        [sys.executable, "-m", "topo_drake.cli", *args],
        capture_output=True,
        text=True,
        env=_env(ray_tmp),
        timeout=timeout,
        cwd=str(ROOT),
    )


@pytest.fixture(scope="module")
def reference(inputs, ray_tmp, tmp_path_factory):
    """The uninterrupted batch on the local runtime."""
    out = tmp_path_factory.mktemp("reference")
    run = _cli(_args(inputs, out, *LOCAL), ray_tmp)
    return out, run


def _comparable(table):
    keep = [c for c in table.column_names if c not in TIMING_COLUMNS]
    return table.select(keep).to_pylist()


def test_local_batch_writes_the_dataset(reference, inputs):
    out, run = reference
    assert run.returncode == 3, run.stderr  # the corrupt file failed, the batch went on
    objects, hyps = read_dataset(out)
    rows = {r["object_id"]: r for r in objects.to_pylist()}
    assert sorted(rows) == ["corrupt", "mugs-s0-0000", "mugs-s0-0001", "tori-s0-0000"]
    bad = rows.pop("corrupt")
    assert bad["status"] == "failed" and str(inputs / "corrupt.obj") in bad["error"]
    assert "\n" not in bad["error"] and bad["hypotheses"] == 0
    for r in rows.values():
        assert r["status"] == "ok", r["error"]
        assert r["expected_b1"] == 1 and r["b1"] == 1 and r["b1_matches"] is True
        assert r["start_poses"] == int(np.sum(np.array(hyps["object_id"].to_pylist()) == r["object_id"])) > 0
        assert r["hypotheses"] + r["rejected"] == r["start_poses"]
        assert len(r["input_sha256"]) == 64 and r["version"]
    # progress lines (stderr is not a terminal) with throughput and the time left; Ray's own
    # log lines (its one-time "Generated new authentication token" notice) start with "[" too
    lines = [s for s in run.stderr.splitlines() if re.match(r"\[\d+/\d+\] ", s)]
    assert len(lines) == 4 and all("hypotheses/min" in s and "left" in s for s in lines)
    assert re.search(r"batch: 4 runs \(1 failed, 3 ok; 0 already done\), \d+ hypotheses", run.stdout)


def test_rows_match_grasps_json_and_hand_coupling(reference):
    from topo_drake.hands import get_hand
    from topo_drake.invariants import gauss_linking

    out, _ = reference
    objects, hyps = read_dataset(out)
    hand = get_hand("barrett")
    by_run = {}
    for h in hyps.to_pylist():
        by_run.setdefault(h["object_id"], []).append(h)
    for o in objects.to_pylist():
        if o["status"] != "ok":
            continue
        data = json.loads((out / o["grasps_json"]).read_text())
        assert data["betti"][1] == o["b1"] and data["summary"]["start_poses"] == o["start_poses"]
        accepted = {(h["loop"], h["segment"]): h for h in data["hypotheses"]}
        for row in by_run[o["object_id"]]:
            if not row["accepted"]:
                assert row["reason"] and row["max_gauss_linking"] is None
                continue
            h = accepted[(row["loop"], row["segment"])]
            loop = np.array(data["loops"][row["loop"]]["vertices"])
            gli = [
                gauss_linking(np.array(c), loop, closed_a=False, closed_b=True) for c in h["control_curves"]
            ]
            np.testing.assert_allclose(row["gauss_linking"], gli, atol=1e-9)
            np.testing.assert_allclose(row["pose"], h["pose"], atol=0)
            joints = np.clip(hand.coupling @ np.array(row["u"]), hand.joint_lower, hand.joint_upper)
            np.testing.assert_allclose(row["joints"], joints, atol=1e-12)
            assert row["escape_found"] is None and row["held"] is None  # no --verify


def test_batch_equals_the_grasp_code_path(reference, inputs):
    """One object's rows against generate_grasp_hypotheses in this process (one worker)."""
    from topo_drake.grasp import generate_grasp_hypotheses
    from topo_drake.io import load_points
    from topo_drake.topology import find_loops

    out, _ = reference
    _, hyps = read_dataset(out)
    cloud = load_points(inputs / "tori" / "tori_0000.obj", points=800, seed=0)
    result = generate_grasp_hypotheses(
        cloud.points,
        find_loops(cloud.points, seed=0),
        mesh=cloud.mesh,
        approach="straight",
        seed=0,
        workers=1,
        max_segment_length=0.06,
        scenario=str(inputs / "quick.yaml"),
    )
    rows = [h for h in hyps.to_pylist() if h["object_id"] == "tori-s0-0000"]
    want = sorted(result.hypotheses + result.rejected, key=lambda h: (h.loop, h.segment))
    assert [(r["loop"], r["segment"], r["accepted"]) for r in rows] == [
        (h.loop, h.segment, h.accepted) for h in want
    ]
    for r, h in zip(rows, want):
        if h.accepted:
            np.testing.assert_allclose(r["pose"], h.pose, atol=1e-12)
            np.testing.assert_allclose(r["gauss_linking"], h.gauss_linking, atol=1e-12)
            assert r["iterations"] == h.iterations


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop_group(proc: subprocess.Popen, grace: float = 15.0) -> None:
    """Stop a process started in its own session, and everything in its process group."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(grace)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(30)
    _kill_session(proc.pid)


def _kill_session(sid: int) -> None:
    """SIGKILL the processes left in session ``sid`` (Ray workers get their own groups)."""
    ps = subprocess.run(["ps", "-o", "pid=,stat=", "-s", str(sid)], capture_output=True, text=True).stdout
    for line in ps.splitlines():
        pid, stat = line.split()
        if not stat.startswith("Z"):
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_batch_on_a_ray_head_by_address(reference, inputs, ray_tmp, tmp_path):
    """The same batch on a Ray head started here (ray start --head on 127.0.0.1), joined by its
    address: the same rows apart from timings; and through the Ray Client (ray://HOST:PORT)
    with --seeds 2: seed 0's rows are the reference's, seed 1 is a run of its own."""
    port, client = _free_port(), _free_port()
    ray = str(Path(sys.executable).with_name("ray"))
    head_tmp = tempfile.mkdtemp(prefix="rh", dir="/tmp")
    log = Path(head_tmp) / "head.log"
    cmd = [
        ray,
        "start",
        "--head",
        "--block",
        "--port",
        str(port),
        "--node-ip-address",
        "127.0.0.1",
        "--ray-client-server-port",
        str(client),
        "--num-cpus",
        "2",
        "--object-store-memory",
        "100000000",
        "--include-dashboard",
        "false",
        "--disable-usage-stats",
        "--temp-dir",
        head_tmp,
    ]
    # the Ray Client server gives a new client's own server process 30 s to answer (its Python,
    # Ray and the job's runtime_env with topo_drake); a loaded CI machine can need more. When
    # that process dies at start (seen under load), the CLI joins once more.
    env = {**_env(ray_tmp), "RAY_CLIENT_SERVER_CHECK_CHANNEL_TIMEOUT_S": "120"}
    with open(log, "w") as sink:
        head = subprocess.Popen(cmd, env=env, stdout=sink, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.time() + 180
        while "Ray runtime started" not in log.read_text():  # printed once every process is up
            assert head.poll() is None and time.time() < deadline, "the Ray head did not start"
            time.sleep(0.5)
        out = tmp_path / "cluster"
        run = _cli(_args(inputs, out, "--address", f"127.0.0.1:{port}"), ray_tmp)
        assert run.returncode == 3, run.stderr
        # the same head through the Ray Client (ray://), two seeds of one object
        client_out = tmp_path / "client"
        client_args = ["batch", str(inputs / "tori"), "--out", str(client_out), *OPTIONS]
        client_args += ["--scenario", str(inputs / "quick.yaml"), "--seeds", "2"]
        by_client = _cli([*client_args, "--address", f"ray://127.0.0.1:{client}"], ray_tmp)
        # the proxy's log, then each client's own server's (the one that says why it stopped)
        server_logs = "".join(
            f"\n== {Path(f).name} ==\n" + Path(f).read_text(errors="replace")[-3000:]
            for f in sorted(glob.glob(f"{head_tmp}/session_*/logs/ray_client_server*.err"))
        )
        assert by_client.returncode == 0, by_client.stderr + server_logs
    finally:
        _stop_group(head)
        shutil.rmtree(head_tmp, ignore_errors=True)
    ref_objects, ref_hyps = read_dataset(reference[0])
    objects, hyps = read_dataset(out)
    assert _comparable(objects) == _comparable(ref_objects)
    assert _comparable(hyps) == _comparable(ref_hyps)

    def one(rows, object_id, seed):
        return [r for r in rows if r["object_id"] == object_id and r["seed"] == seed]

    c_objects, c_hyps = (_comparable(t) for t in read_dataset(client_out))
    assert sorted((r["object_id"], r["seed"]) for r in c_objects) == [
        ("tori-s0-0000", 0),
        ("tori-s0-0000", 1),
    ]
    # seed 0 is the reference's run; seed 1 is another sample of the same mesh, also genus 1
    assert one(c_objects, "tori-s0-0000", 0) == one(_comparable(ref_objects), "tori-s0-0000", 0)
    assert one(c_hyps, "tori-s0-0000", 0) == one(_comparable(ref_hyps), "tori-s0-0000", 0)
    (s1,) = one(c_objects, "tori-s0-0000", 1)
    assert s1["status"] == "ok" and s1["b1_matches"] is True and s1["hypotheses"] > 0
    poses = {tuple(r["start_pose"]) for r in one(c_hyps, "tori-s0-0000", 0)}
    assert not poses & {tuple(r["start_pose"]) for r in one(c_hyps, "tori-s0-0000", 1)}


def test_resume_after_the_driver_is_killed(reference, inputs, ray_tmp, tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "topo_drake.cli", *_args(inputs, out, *LOCAL)],
        env=_env(ray_tmp),
        cwd=str(ROOT),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 600
        while len(glob.glob(str(out / "objects" / "*.parquet"))) < 2:  # the corrupt file and one object
            assert proc.poll() is None and time.time() < deadline, "the batch ended before it was killed"
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the local Ray runtime, mid-batch
        proc.wait(30)
    finally:
        _kill_session(proc.pid)
    killed_objects, _ = read_dataset(out)
    assert 2 <= len(killed_objects) < 4
    run = _cli(_args(inputs, out, *LOCAL), ray_tmp)
    assert run.returncode == 3, run.stderr
    done = int(re.search(r"; (\d+) already done\)", run.stdout).group(1))
    assert done == len(killed_objects)
    ref_objects, ref_hyps = read_dataset(reference[0])
    objects, hyps = read_dataset(out)
    assert _comparable(objects) == _comparable(ref_objects)
    assert _comparable(hyps) == _comparable(ref_hyps)
    # nothing to do: every run is skipped, the exit status is the dataset's
    again = _cli(_args(inputs, out, *LOCAL, "--quiet"), ray_tmp)
    assert again.returncode == 3 and again.stdout == "" and again.stderr == ""


@pytest.mark.parametrize(
    "args, message",
    [
        (["batch", "no_such_file.obj", "--out", "{tmp}/d"], "input no_such_file.obj is neither a file"),
        (
            ["batch", "torus", "--out", "{tmp}/d", "--address", "auto", "--cpus", "2"],
            "--cpus and --object-store",
        ),
        (["batch", "--out", "{tmp}/d"], "no input objects"),
        (["batch", "torus", "--out", "{tmp}/d", "--list", "{tmp}/missing.txt"], "cannot read the list"),
        (["batch", "torus", "--out", "{tmp}/d", "--scenario", "nope"], "unknown scenario"),
        (["batch", "torus", "--out", "{tmp}/d", "--hand", "nope"], "nope"),
        (["batch", "torus", "--out", "{tmp}/d", "--seeds", "0"], "expected a positive whole number"),
        (["batch", "{tmp}/empty", "--out", "{tmp}/d"], "holds no cloud or mesh file"),
        (["batch", "{tmp}/*.stl", "--out", "{tmp}/d"], "no cloud or mesh file matches"),
        (["objects", "--family", "cups", "--out", "{tmp}/f"], "unknown family 'cups'"),
        (["objects", "--count", "3"], "--count, --seed and --out go with --family"),
    ],
)
def test_bad_arguments_exit_2_before_ray_starts(args, message, tmp_path, capsys):
    from topo_drake.cli import main

    (tmp_path / "empty").mkdir()
    try:
        status = main([a.replace("{tmp}", str(tmp_path)) for a in args])
    except SystemExit as exc:  # argparse's own usage errors
        status = exc.code
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and re.match(r"topo-drake( \w+)?: error: ", lines[0]) and message in lines[0], (
        lines
    )
    assert not (tmp_path / "d" / "objects").exists()


def test_list_file_and_names(inputs, tmp_path):
    from topo_drake.batch.inputs import resolve_inputs

    lst = tmp_path / "objects.txt"
    lst.write_text(f"# objects\n{inputs / 'mugs'}\n\ntorus\n{inputs / 'tori' / 'tori_0000.obj'}\n")
    jobs = resolve_inputs(["cup", str(inputs / "tori")], str(lst))
    ids = [j.object_id for j in jobs]
    # the torus file reached twice (manifest folder and path) is one object
    assert ids == ["cup", "tori-s0-0000", "mugs-s0-0000", "mugs-s0-0001", "torus"]
    assert [j.expected_b1 for j in jobs] == [1, 1, 1, 1, 1]
    assert jobs[0].builtin and not jobs[1].builtin


def test_verify_adds_verdicts(inputs, ray_tmp, tmp_path):
    from topo_drake.batch.tasks import verification_available

    if not verification_available():
        pytest.skip("the verification package topo_drake.verify is not installed")
    out = tmp_path / "verified"
    run = _cli(
        [
            "batch",
            str(inputs / "tori"),
            "--out",
            str(out),
            *OPTIONS,
            "--segment-length",
            "0.2",
            "--scenario",
            str(inputs / "quick.yaml"),
            "--verify",
            "--escape-budget",
            "1",
            *LOCAL,
        ],
        ray_tmp,
    )
    assert run.returncode == 0, run.stderr
    objects, hyps = read_dataset(out)
    accepted = [h for h in hyps.to_pylist() if h["accepted"]]
    assert accepted and all(
        isinstance(h["escape_found"], bool)
        and isinstance(h["held"], bool)
        and isinstance(h["cage_held"], bool)
        for h in accepted
    )
    o = objects.to_pylist()[0]
    assert o["caged"] == pytest.approx(np.mean([not h["escape_found"] for h in accepted]))
    assert o["held"] == pytest.approx(np.mean([h["held"] for h in accepted]))
    data = json.loads((out / o["grasps_json"]).read_text())
    assert [h["verification"]["hold"]["held"] for h in data["hypotheses"]] == [h["held"] for h in accepted]


def test_ctrl_c_stops_cleanly_and_keeps_the_dataset_consistent(inputs, ray_tmp, tmp_path):
    from topo_drake.batch.dataset import Dataset

    out = tmp_path / "interrupted"
    proc = subprocess.Popen(
        [sys.executable, "-m", "topo_drake.cli", *_args(inputs, out, *LOCAL)],
        env=_env(ray_tmp),
        cwd=str(ROOT),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 600
        while len(glob.glob(str(out / "objects" / "*.parquet"))) < 2:
            assert proc.poll() is None and time.time() < deadline, "the batch ended before Ctrl-C"
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        _kill_session(proc.pid)
    assert proc.returncode == 130
    assert "interrupted" in err and "run the same command again to resume" in err
    objects, hyps = read_dataset(out)
    assert 2 <= len(objects) <= 4
    for o in objects.to_pylist():
        n = sum(1 for h in hyps["object_id"].to_pylist() if h == o["object_id"])
        assert n == o["start_poses"]
    assert not list((out / "objects").glob(".*.parquet")) and not list((out / "hypotheses").glob(".*"))
    assert len(Dataset(out).done_runs()) == len(objects)
