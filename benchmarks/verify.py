"""Benchmark of the verification (issue 14): escape search, hold test, grasp cup --verify.

Targets: an escape search that finds its way out takes a median of at most 1 s; the hold
test, 8.5 s of simulated time, at most 5 s of wall time per hypothesis on one core;
``topo-drake grasp cup --verify`` at most 60 s on 2 cores.

Cases (``topo_drake.verify.cases``): escapes of the ring from the open hand (seeds 0..R-1),
the hold test of the ring threaded on the closed hand (friction 0.05, the full 8.5 s
protocol: it holds, so nothing stops it early). References measured in the same run: one
Drake collision check of the escape (the search's unit of work) and 8.5 s of the same SAP
plant with the object out of reach (the simulation without contact).

Wall and CPU seconds are both printed: on a machine shared with other jobs the wall time
grows while the CPU time of this process does not.

Usage: python benchmarks/verify.py [--repeats 5] [--skip-cup] [--workers 2]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--hold-repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-cup", action="store_true")
    args = ap.parse_args()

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

    # escape that finds its way out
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
    _, w, _ = timed(lambda: [checker.valid(p, q0) for p in poses])
    check_ms = 1e3 * w / len(poses)
    print(
        f"escape, ring from the open hand (RRTConnect, {args.repeats} seeds): median "
        f"{statistics.median(walls):.3f} s wall, {statistics.median(cpus):.3f} s CPU, "
        f"{statistics.median(checks):.0f} collision checks (target <= 1 s)"
    )
    print(
        f"  reference: one collision check near the hand {check_ms:.3f} ms; "
        f"search = {statistics.median(walls) / (check_ms / 1e3):.0f} checks' time"
    )

    # hold test, 8.5 s simulated
    hold = build_hold_plant(mesh, pieces)
    walls, cpus = [], []
    for _ in range(args.hold_repeats):
        res, w, cpu = timed(lambda: run_hold(hold, RigidTransform(), CLOSED, 0.05))
        assert res.held and abs(res.simulated - 8.5) < 1e-6
        walls.append(w)
        cpus.append(cpu)
    far = RigidTransform([0.0, 0.0, -2.0])  # the hand 2 m below the ring: no contact
    ref, w_ref, c_ref = timed(lambda: run_hold(hold, far, CLOSED, 0.05, hand_bounding_radius=1e3))
    print(
        f"hold test, ring on the closed hand, 8.5 s simulated ({args.hold_repeats} runs): median "
        f"{statistics.median(walls):.2f} s wall, {statistics.median(cpus):.2f} s CPU (target <= 5 s)"
    )
    print(
        f"  reference: the same 8.5 s without contact {w_ref:.2f} s wall, {c_ref:.2f} s CPU; "
        f"ratio {statistics.median(cpus) / c_ref:.2f}x (CPU)"
    )

    if args.skip_cup:
        return
    with tempfile.TemporaryDirectory() as out:
        cmd = [
            sys.executable,
            "-m",
            "topo_drake.cli",
            "-q",
            "grasp",
            "cup",
            "--verify",
            "--no-figures",
            "--workers",
            str(args.workers),
            "--out",
            out,
        ]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        subprocess.run(cmd[:-6] + ["--no-figures", "--workers", str(args.workers), "--out", out], check=True)
        plain = time.perf_counter() - t0
    print(
        f"topo-drake grasp cup --verify, {args.workers} workers: {wall:.1f} s (target <= 60 s); "
        f"reference: grasp cup without --verify {plain:.1f} s"
    )


if __name__ == "__main__":
    main()
