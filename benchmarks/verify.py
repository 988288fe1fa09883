"""Benchmark of the verification: escape search, hold test, ``grasp cup --verify``.

Targets: an escape search that finds its way out takes a median of at most 1 s; the hold
test, 8.5 s of simulated time, at most 5 s of wall time per hypothesis on one core;
``topo-drake grasp cup --verify`` at most 60 s on 2 cores.

Measured (medians of repeats, wall and CPU seconds, the load average beside each):
- escapes that escape: the ring from the open hand, the ball beside the open hand and the
  block on the flat palm (``topo_drake.verify.cases``), RRTConnect seeds 0..R-1;
- the hold test per hypothesis on one core (one process): the ring threaded on the closed
  hand (friction 0.05, the full 8.5 s: it holds) and, from a verified cup run, the cup
  hypotheses that hold at both frictions -- both hold tests of a hypothesis (0.5 and 0.05),
  which is what ``--verify`` runs per hypothesis;
- ``topo-drake grasp cup --verify --workers W`` end to end, and the verdicts of its
  hypotheses (escape status, held at 0.5 and at 0.05).

With ``--baseline TREE`` (a checkout of older code, e.g. ``git worktree add --detach
/tmp/base COMMIT``) every measurement also runs on that tree, interleaved with this one in
the same run, and the ratio old/new and the verdict comparison are printed. Each
measurement runs in a subprocess with ``PYTHONPATH`` set to the tree it measures.

The caged cup hypotheses search for their whole escape budget (10 CPU s each), so their
escape CPU time alone, spread over the workers, is a lower bound on the wall time of
``grasp cup --verify``; it is printed.

Usage: python benchmarks/verify.py [--baseline TREE] [--repeats 5] [--hold-repeats 3]
           [--cup-repeats 1] [--workers 2] [--skip-cup]
       python benchmarks/verify.py --grasps-json PATH [--workers 2]   (an existing verified run)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]
CUP_SEED = 0


def load() -> str:
    return "load {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count())


def median(xs) -> float:
    return statistics.median(xs) if xs else float("nan")


# ----------------------------------------------------------------------------- in a subprocess
def worker_escape(repeats: int) -> dict:
    """{case: [(wall, cpu, checks, found)] per seed}."""
    from pydrake.math import RigidTransform

    from topo_drake.hands import get_hand
    from topo_drake.scene import HandScene
    from topo_drake.verify.cases import FLAT, OPEN, ball_beside_palm, block_on_palm, ring_mesh, ring_pieces
    from topo_drake.verify.escape import search_escape

    try:
        from topo_drake.verify.checker import hand_shapes_at
    except ImportError:  # a --baseline tree from before verify.checker
        from topo_drake.verify.escape import hand_shapes_at

    scene = HandScene(None)
    ball, ball_pieces = ball_beside_palm()
    block, block_pieces = block_on_palm()
    cases = {
        "ring, open hand": (ring_mesh(), ring_pieces().pieces, OPEN),
        "ball, open hand": (ball, ball_pieces.pieces, get_hand("barrett").open_u),
        "block, flat palm": (block, block_pieces.pieces, FLAT),
    }
    out = {}
    for name, (mesh, pieces, u) in cases.items():
        shapes = hand_shapes_at(scene, RigidTransform(), u)
        rows = []
        for seed in range(repeats):
            r = search_escape(shapes, pieces, mesh.center_mass, budget=10.0, seed=seed)
            rows.append((r.seconds, r.cpu_seconds, r.checks, r.found))
        out[name] = rows
    return out


def worker_hold(repeats: int, grasps_json: str | None) -> dict:
    """{case: [(wall, cpu) per repeat of one hypothesis's hold tests]} and the verdicts."""
    import pickle

    from pydrake.math import RigidTransform

    from topo_drake.verify.cases import CLOSED, ring_mesh, ring_pieces
    from topo_drake.verify.hold import run_hold
    from topo_drake.verify.plant import build_hold_plant
    from topo_drake.verify.settings import PhysicsSettings
    from topo_drake.verify.verifier import hypothesis_seed

    def timed(fn):
        t0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        return res, time.perf_counter() - t0, time.process_time() - c0

    out = {}
    hold = build_hold_plant(ring_mesh(), ring_pieces().pieces)
    rows = []
    for _ in range(repeats):
        res, wall, cpu = timed(lambda: run_hold(hold, RigidTransform(), CLOSED, 0.05))
        rows.append((wall, cpu, res.held))
    out["ring on the closed hand, friction 0.05"] = rows
    if grasps_json:
        obj = pickle.loads(bytes.fromhex(Path(grasps_json).with_suffix(".object").read_text()))
        hold = build_hold_plant(obj["mesh"], obj["pieces"], obj["scenario"])
        s = PhysicsSettings()
        data = json.loads(Path(grasps_json).read_text())
        held = [
            h
            for h in data["hypotheses"]
            if h.get("verification")
            and h["verification"]["hold"]["held"]
            and h["verification"]["cage_hold"]["held"]
        ]
        rows = []
        for h in held[:repeats]:
            seed = hypothesis_seed(CUP_SEED, h["loop"], h["segment"])

            def both(h=h, seed=seed):
                return [
                    run_hold(hold, h["pose"], h["u"], mu, seed=seed) for mu in (s.friction, s.cage_friction)
                ]

            res, wall, cpu = timed(both)
            rows.append((wall, cpu, all(r.held for r in res)))
        out["cup hypothesis held at both frictions (both hold tests)"] = rows
    return out


def save_object(grasps_json: str) -> None:
    """The cup's collision mesh and pieces beside its grasps.json (hex pickle)."""
    import pickle

    from topo_drake.verify.command import load_object

    mesh, dec, scenario = load_object(json.loads(Path(grasps_json).read_text()))
    obj = {
        "mesh": (np.asarray(mesh.vertices), np.asarray(mesh.faces)),
        "pieces": dec.pieces,
        "scenario": str(scenario),
    }
    Path(grasps_json).with_suffix(".object").write_text(pickle.dumps(obj).hex())


def run_worker(tree: Path, *args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", *map(str, args)]
    p = subprocess.run(cmd, env=env, cwd=tree, check=True, capture_output=True, text=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- the report
def escape_report(trees: dict, repeats: int) -> None:
    res = {}
    for name, tree in trees.items():
        before = load()
        res[name] = run_worker(tree, "escape", repeats)
        print(f"  [{name}: {before} -> {load()}]")
    for case in res["new"]:
        line = []
        for name in trees:
            rows = res[name][case]
            assert all(r[3] for r in rows), f"{name}: {case} must escape"
            line.append(
                f"{name} {median([r[0] for r in rows]):.3f} s wall, {median([r[1] for r in rows]):.3f} s CPU, "
                f"{median([r[2] for r in rows]):.0f} checks"
            )
        ratio = ""
        if "old" in res:
            ratio = "; old/new CPU {:.1f}x".format(
                median([r[1] for r in res["old"][case]]) / median([r[1] for r in res["new"][case]])
            )
        print(f"escape, {case} ({repeats} seeds, median): " + "; ".join(line) + ratio + " (target <= 1 s)")


def hold_report(trees: dict, repeats: int, grasps_json: str | None) -> None:
    res = {}
    for name, tree in trees.items():
        before = load()
        res[name] = run_worker(tree, "hold", repeats, grasps_json or "")
        print(f"  [{name}: {before} -> {load()}]")
    for case in res["new"]:
        line = []
        for name in trees:
            rows = res[name][case]
            line.append(
                f"{name} {median([r[0] for r in rows]):.2f} s wall, {median([r[1] for r in rows]):.2f} s CPU "
                f"({len(rows)} runs, held {sum(r[2] for r in rows)})"
            )
        ratio = ""
        if "old" in res:
            ratio = "; old/new CPU {:.2f}x".format(
                median([r[1] for r in res["old"][case]]) / median([r[1] for r in res["new"][case]])
            )
        print(
            f"hold test per hypothesis, {case}, 8.5 s simulated: "
            + "; ".join(line)
            + ratio
            + " (target <= 5 s)"
        )


def cup_run(tree: Path, workers: int, out: Path) -> tuple[float, float]:
    """(wall s, CPU s of the run and its workers) of ``grasp cup --verify``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "topo_drake.cli", "-q", "grasp", "cup", "--no-figures", "--verify"]
    cmd += ["--seed", str(CUP_SEED), "--workers", str(workers), "--out", str(out)]
    t0, before = time.perf_counter(), os.times()
    subprocess.run(cmd, env=env, cwd=tree, check=True)
    after = os.times()
    cpu = (after.children_user + after.children_system) - (before.children_user + before.children_system)
    return time.perf_counter() - t0, cpu


def verdicts(data: dict) -> dict:
    """{(loop, segment): (escape status, held at 0.5, held at 0.05)}."""
    out = {}
    for h in data["hypotheses"]:
        v = h.get("verification")
        if v:
            out[(h["loop"], h["segment"])] = (
                v["escape"]["status"],
                v["hold"]["held"],
                v["cage_hold"]["held"],
            )
    return out


def cup_report(trees: dict, workers: int, repeats: int, tmp: Path) -> str:
    """Runs ``grasp cup --verify`` on every tree; returns the new tree's grasps.json."""
    walls = {name: [] for name in trees}
    cpus = {name: [] for name in trees}
    runs = {}
    for k in range(repeats):
        for name, tree in trees.items():
            out = tmp / f"{name}{k}"
            before = load()
            wall, cpu = cup_run(tree, workers, out)
            print(f"  [{name} run {k}: {before} -> {load()}: {wall:.1f} s wall, {cpu:.0f} s CPU]")
            walls[name].append(wall)
            cpus[name].append(cpu)
            runs.setdefault(name, json.loads((out / "grasps.json").read_text()))
    line = [f"{n} {median(walls[n]):.1f} s wall, {median(cpus[n]):.0f} s CPU" for n in trees]
    ratio = f"; old/new wall {median(walls['old']) / median(walls['new']):.2f}x" if "old" in trees else ""
    print(
        f"grasp cup --verify, {workers} workers ({repeats} runs, median): "
        + "; ".join(line)
        + ratio
        + " (target <= 60 s)"
    )
    for name in trees:
        print(f"  {name}:")
        hypotheses(runs[name], workers)
    if "old" in runs:
        a, b = verdicts(runs["old"]), verdicts(runs["new"])
        same = [k for k in a if b.get(k) == a[k]]
        print(
            f"  verdicts (escape status, held 0.5, held 0.05) the same on {len(same)} of {len(a)} old "
            f"hypotheses ({len(b)} new)"
            + ("" if len(same) == len(a) == len(b) else f"; differ: {sorted(set(a) ^ set(same))}")
        )
    path = tmp / "new0" / "grasps.json"
    return str(path)


def hypotheses(data: dict, workers: int) -> None:
    """The verification figures of a verified grasps.json's hypotheses."""
    hyps = [h for h in data["hypotheses"] if h.get("verification")]
    esc = [h["verification"]["escape"] for h in hyps]
    out_cpu = [e["cpu_seconds"] for e in esc if e["found"]]
    caged_cpu = [e["cpu_seconds"] for e in esc if not e["found"]]
    holds = [h["verification"][k] for h in hyps for k in ("hold", "cage_hold")]
    full = [x for x in holds if abs(x["simulated"] - 8.5) < 1e-6]
    print(
        f"    {len(hyps)} hypotheses: {len(out_cpu)} escaped (median {median(out_cpu):.3f} s CPU), "
        f"{len(caged_cpu)} no escape found, each searching its "
        f"{data.get('verify_options', {}).get('escape_budget', 10.0):g} s budget; held at 0.5: "
        f"{sum(h['verification']['hold']['held'] for h in hyps)}, at 0.05: "
        f"{sum(h['verification']['cage_hold']['held'] for h in hyps)}"
    )
    print(
        f"    hold tests: {len(holds)}, median {median([x['seconds'] for x in holds]):.2f} s wall, "
        f"{median([x.get('cpu_seconds', float('nan')) for x in holds]):.2f} s CPU; the {len(full)} that "
        f"ran the full 8.5 s: median {median([x['seconds'] for x in full]):.2f} s wall, "
        f"{median([x.get('cpu_seconds', float('nan')) for x in full]):.2f} s CPU each"
    )
    bound = sum(caged_cpu) / workers
    print(
        f"    lower bound on the wall time from the caged searches alone: {sum(caged_cpu):.0f} s CPU / "
        f"{workers} workers = {bound:.0f} s" + (" > 60 s: the target cannot be met" if bound > 60 else "")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="escape seeds per case")
    ap.add_argument("--hold-repeats", type=int, default=3, help="hold-test runs per case")
    ap.add_argument("--cup-repeats", type=int, default=1, help="grasp cup --verify runs per tree")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline", metavar="TREE", help="a checkout of the old code, measured in the same run")
    ap.add_argument("--skip-cup", action="store_true")
    ap.add_argument("--grasps-json", metavar="PATH", help="only summarise this verified grasps.json")
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        kind, *rest = args.worker
        if kind == "escape":
            print(json.dumps(worker_escape(int(rest[0]))))
        elif kind == "hold":
            print(json.dumps(worker_hold(int(rest[0]), rest[1] if len(rest) > 1 and rest[1] else None)))
        elif kind == "save-object":
            save_object(rest[0])
            print("{}")
        return
    if args.grasps_json:
        hypotheses(json.loads(Path(args.grasps_json).read_text()), args.workers)
        return
    trees = {"new": HERE}
    if args.baseline:
        trees["old"] = Path(args.baseline).resolve()
    print(f"[{load()}] trees: " + ", ".join(f"{n} {t}" for n, t in trees.items()))
    escape_report(trees, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        grasps = None
        if not args.skip_cup:
            grasps = cup_report(trees, args.workers, args.cup_repeats, Path(tmp))
            run_worker(HERE, "save-object", grasps)
        hold_report(trees, args.hold_repeats, grasps)
    print(f"[{load()}]")


if __name__ == "__main__":
    main()
