"""Benchmark of the verification: escape search, hold test, ``grasp cup --verify``.

Targets: an escape search that finds its way out takes a median of at most 1 s; the hold
test, 8.5 s of simulated time, at most 5 s of wall time per hypothesis on one core;
``topo-drake grasp cup --verify`` at most 60 s on 2 cores.

Cases:
- constructed (``topo_drake.verify.cases``): escapes of the ring from the open hand (seeds
  0..R-1); the hold test of the ring threaded on the closed hand (friction 0.05, the full
  8.5 s protocol: it holds, so nothing stops it early). References measured in the same run:
  one Drake collision check of the escape (the search's unit of work) and 8.5 s of the same
  SAP plant with the object out of reach (the simulation without contact).
- the cup: ``topo-drake grasp cup --verify`` end to end on ``--workers`` processes, then its
  hypotheses' own figures from the written grasps.json: the escape time of those that
  escaped, the hold tests' times (friction 0.5 and 0.05) and whether the 60 s target can be
  met at all: the caged hypotheses search for the whole budget, so their escape CPU time alone,
  spread over the workers, is a lower bound on the run's wall time.

Wall and CPU seconds are both printed, with the machine's load average: on a machine shared
with other jobs the wall time grows while the CPU time of this process does not.

Usage: python benchmarks/verify.py [--repeats 5] [--hold-repeats 3] [--skip-cup | --only-cup]
           [--workers 2]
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


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def load() -> str:
    return "load average {:.1f} {:.1f} {:.1f} on {} cores".format(*os.getloadavg(), os.cpu_count())


def median(xs) -> float:
    return statistics.median(xs) if xs else float("nan")


def constructed(args) -> None:
    from pydrake.math import RigidTransform

    from topo_drake.scene import HandScene
    from topo_drake.verify.cases import CLOSED, OPEN, ring_mesh, ring_pieces
    from topo_drake.verify.escape import EscapeChecker, hand_shapes_at, search_escape
    from topo_drake.verify.hold import run_hold
    from topo_drake.verify.plant import build_hold_plant

    mesh, pieces = ring_mesh(), ring_pieces().pieces
    scene = HandScene(None)
    shapes = hand_shapes_at(scene, RigidTransform(), OPEN)
    c = mesh.center_mass

    print(f"[{load()}]")
    walls, cpus, checks = [], [], []
    for seed in range(args.repeats):
        res = search_escape(shapes, pieces, c, budget=10.0, seed=seed)
        assert res.found, "the ring must escape the open hand"
        walls.append(res.seconds)
        cpus.append(res.cpu_seconds)
        checks.append(res.checks)
    checker = EscapeChecker(shapes, pieces, c)
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    poses = [c + 0.02 * np.random.default_rng(k).normal(size=3) for k in range(300)]
    _, _, cpu = timed(lambda: [checker.valid(p, q0) for p in poses])
    check_ms = 1e3 * cpu / len(poses)
    print(
        f"escape, ring from the open hand (RRTConnect, {args.repeats} seeds): median "
        f"{median(walls):.3f} s wall, {median(cpus):.3f} s CPU, "
        f"{median(checks):.0f} collision checks (target <= 1 s)"
    )
    print(
        f"  reference: one collision check near the hand {check_ms:.3f} ms CPU; "
        f"search = {median(cpus) / (check_ms / 1e3):.0f} checks' time"
    )

    hold = build_hold_plant(mesh, pieces)
    walls, cpus = [], []
    for _ in range(args.hold_repeats):
        res = run_hold(hold, RigidTransform(), CLOSED, 0.05)
        assert res.held and abs(res.simulated - 8.5) < 1e-6
        walls.append(res.seconds)
        cpus.append(res.cpu_seconds)
    far = RigidTransform([0.0, 0.0, -2.0])  # the hand 2 m below the ring: no contact
    ref = run_hold(hold, far, CLOSED, 0.05, hand_bounding_radius=1e3)
    print(
        f"hold test, ring on the closed hand, 8.5 s simulated ({args.hold_repeats} runs): median "
        f"{median(walls):.2f} s wall, {median(cpus):.2f} s CPU (target <= 5 s)"
    )
    print(
        f"  reference: the same 8.5 s without contact {ref.seconds:.2f} s wall, "
        f"{ref.cpu_seconds:.2f} s CPU; ratio {median(cpus) / ref.cpu_seconds:.2f}x (CPU)"
    )
    print(f"[{load()}]")


def cup(args) -> None:
    with tempfile.TemporaryDirectory() as out:
        base = [sys.executable, "-m", "topo_drake.cli", "-q", "grasp", "cup", "--no-figures"]
        base += ["--workers", str(args.workers), "--out", out]
        print(f"[{load()}]")
        t0 = time.perf_counter()
        before = os.times()
        subprocess.run(base + ["--verify"], check=True)
        after = os.times()
        wall = time.perf_counter() - t0
        cpu = (after.children_user + after.children_system) - (before.children_user + before.children_system)
        data = json.loads((Path(out) / "grasps.json").read_text())
        print(f"[{load()}]")
        t0 = time.perf_counter()
        subprocess.run(base, check=True)
        plain = time.perf_counter() - t0
    print(
        f"topo-drake grasp cup --verify, {args.workers} workers: {wall:.1f} s wall, {cpu:.0f} s CPU "
        f"(target <= 60 s); reference: grasp cup without --verify {plain:.1f} s wall"
    )
    hypotheses(data, args.workers)


def hypotheses(data: dict, workers: int) -> None:
    """The verification figures of a verified grasps.json's hypotheses."""
    hyps = [h for h in data["hypotheses"] if h.get("verification")]
    esc = [h["verification"]["escape"] for h in hyps]
    out_cpu = [e["cpu_seconds"] for e in esc if e["found"]]
    caged_cpu = [e["cpu_seconds"] for e in esc if not e["found"]]
    holds = [h["verification"][k] for h in hyps for k in ("hold", "cage_hold")]
    full = [x for x in holds if abs(x["simulated"] - 8.5) < 1e-6]
    print(
        f"  {len(hyps)} hypotheses: {len(out_cpu)} escaped, median {median(out_cpu):.3f} s CPU "
        f"(target <= 1 s); {len(caged_cpu)} no escape found, each searching its "
        f"{data.get('verify_options', {}).get('escape_budget', 10.0):g} s budget"
    )
    print(
        f"  hold tests: {len(holds)}, median {median([x['seconds'] for x in holds]):.2f} s wall, "
        f"{median([x.get('cpu_seconds', float('nan')) for x in holds]):.2f} s CPU; the {len(full)} that "
        f"ran the full 8.5 s: median {median([x['seconds'] for x in full]):.2f} s wall, "
        f"{median([x.get('cpu_seconds', float('nan')) for x in full]):.2f} s CPU (target <= 5 s)"
    )
    bound = sum(caged_cpu) / workers
    print(
        f"  lower bound on the wall time from the caged searches alone: {sum(caged_cpu):.0f} s CPU / "
        f"{workers} workers = {bound:.0f} s" + (" > 60 s: the target cannot be met" if bound > 60 else "")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--hold-repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-cup", action="store_true")
    ap.add_argument("--only-cup", action="store_true")
    ap.add_argument(
        "--grasps-json",
        metavar="PATH",
        help="only summarise the hypotheses of this verified grasps.json (written with --workers)",
    )
    args = ap.parse_args()
    if args.grasps_json:
        hypotheses(json.loads(Path(args.grasps_json).read_text()), args.workers)
        return
    if not args.only_cup:
        constructed(args)
    if not args.skip_cup:
        cup(args)


if __name__ == "__main__":
    main()
