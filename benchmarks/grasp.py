"""Benchmark of the grasp pipeline: the converged stop rule against the paper's, per object.

Each run is the real command line, ``python -m topo_drake.cli grasp OBJECT --workers W
--stop-rule RULE --out DIR --no-figures`` (2100 points, sigma 3 mm, seed 0), in a child
process; the two rules alternate within each repeat so that a change of machine load hits
both. Per object and rule, the medians over the repeats of:

- the share of hypotheses with GLI >= 1.0 and the median GLI (quality; the same every repeat
  unless a planner budget ran out, so the medians show the typical run);
- control iterations per hypothesis (median over the hypotheses);
- seconds per hypothesis (the hypotheses' own ``seconds``: approach, control, auto-grasp);
- the command's wall time and its CPU time (user + system of the command and its workers);

and the converged rule's ratio to the paper rule's figure of the same repeats. Targets:
quality not below the paper rule's; at most 0.15 s per hypothesis and ``grasp cup`` at most
3 s of wall time on 2 cores. The convex decomposition is cached on disk and warmed before
timing. The load average is printed before and after (the machine may be shared).

Usage: python benchmarks/grasp.py [--objects cup,double_torus,scissors,toy,chair]
       [--repeats 3] [--workers 2] [--reference]
(--reference also times one task-map evaluation and one bare signed-distance query on the
cup, so that seconds per hypothesis can be read as iterations x iteration cost.)
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RULES = ("paper", "converged")


def run_cli(obj: str, rule: str, workers: int, out: Path) -> dict:
    """One ``topo-drake grasp`` run: its figures from grasps.json, wall and CPU seconds."""
    cmd = [sys.executable, "-m", "topo_drake.cli", "grasp", obj, "--workers", str(workers)]
    cmd += ["--stop-rule", rule, "--out", str(out), "--no-figures", "--quiet"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = json.loads((out / "grasps.json").read_text())
    assert data["scenario"]["stop_rule"]["kind"] == rule
    hyps = data["hypotheses"]
    g = np.array([h["max_gauss_linking"] for h in hyps], dtype=float)
    return {
        "hypotheses": len(hyps),
        "gli1": float(np.mean(g >= 1.0)) if len(g) else 0.0,
        "median_gli": float(np.median(g)) if len(g) else float("nan"),
        "iterations": float(np.median([h["iterations"] for h in hyps])) if hyps else float("nan"),
        "per_hypothesis": float(np.median([h["seconds"] for h in hyps])) if hyps else float("nan"),
        "wall": wall,
        "cpu": cpu,
    }


def warm_cache(obj: str) -> None:
    """The object's convex decomposition into the on-disk cache (as the command computes it)."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.io import load_points
    from topo_drake.scenario import load_scenario

    convex_decomposition(load_points(obj).mesh, load_scenario("barrett").object.vhacd)


def reference() -> None:
    """One task-map evaluation and one bare signed-distance query on the cup (ms)."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget, evaluate_task_map
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.planning import initial_configuration
    from topo_drake.topology import find_loops, segment_frames

    cloud = load_points("cup")
    loops = find_loops(cloud.points)
    system = GraspDiagram(cloud.mesh, decomposition=convex_decomposition(cloud.mesh))
    lp = next(lp for lp in loops.loops if lp.graspable)
    target = SegmentTarget.from_frames(segment_frames(subdivide_loop(lp.vertices)), 0)
    q, _ = initial_configuration(system, target)
    system.set_q(system.run(target, q).q)
    qo, n = system.query_object(), 300
    t0 = time.perf_counter()
    for _ in range(n):
        evaluate_task_map(system.scene, target, system.scene.plant_context, qo)
    t_map = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        qo.ComputeSignedDistancePairwiseClosestPoints(0.01)
    t_sd = (time.perf_counter() - t0) / n
    print(
        f"reference (cup): one task-map evaluation {1e3 * t_map:.3f} ms, one bare signed-distance "
        f"query {1e3 * t_sd:.3f} ms"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="cup,double_torus,scissors,toy,chair")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reference", action="store_true")
    args = ap.parse_args()
    objects = [o.strip() for o in args.objects.split(",") if o.strip()]
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for obj in objects:
            warm_cache(obj)
            runs = {rule: [] for rule in RULES}
            for r in range(args.repeats):
                for rule in RULES:
                    runs[rule].append(run_cli(obj, rule, args.workers, Path(tmp) / f"{obj}_{rule}_{r}"))
                    print(f"  {obj} {rule} repeat {r}: {runs[rule][-1]}", file=sys.stderr, flush=True)
            med = {
                rule: {k: float(np.median([x[k] for x in runs[rule]])) for k in runs[rule][0]}
                for rule in RULES
            }
            rows.append((obj, med))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{args.repeats} repeats, {args.workers} workers, medians; ratio = converged / paper, same repeats")
    print(
        "| object | rule | hypotheses | GLI >= 1.0 | median GLI | iterations | s per hypothesis | "
        "wall s | CPU s | ratio s/hyp | ratio wall |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for obj, med in rows:
        for rule in RULES:
            m = med[rule]
            ratio = ""
            if rule == "converged":
                p = med["paper"]
                ratio = f" {m['per_hypothesis'] / p['per_hypothesis']:.2f} | {m['wall'] / p['wall']:.2f} |"
            else:
                ratio = " 1 | 1 |"
            print(
                f"| {obj} | {rule} | {m['hypotheses']:.0f} | {100 * m['gli1']:.0f} % | {m['median_gli']:.3f} | "
                f"{m['iterations']:.0f} | {m['per_hypothesis']:.3f} | {m['wall']:.1f} | {m['cpu']:.1f} |{ratio}"
            )
    if args.reference:
        reference()


if __name__ == "__main__":
    main()
