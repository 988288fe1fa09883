"""Benchmark of the grasp pipeline: seconds per hypothesis and for the whole cup.

Targets: median <= 0.5 s per hypothesis, <= 10 s for the whole cup (scale 1.0, 2100 points,
sigma 3 mm) on 2 cores. Measured in the same run as a reference: one control iteration's
task-map evaluation (Gamma, J_Gamma, signed distances) and one bare Drake signed-distance
query, so that the per-hypothesis time can be read as "iterations x iteration cost".

The convex decomposition of the object is cached on disk, so the first run on a new machine
also pays V-HACD (a few seconds); the timings below are warm (the decomposition is computed
once before timing).

Usage: python benchmarks/grasp.py [--object cup] [--repeats 3] [--workers 2] [--controller diffik]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="cup")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--controller", default="diffik")
    args = ap.parse_args()

    from topo_drake.collision import convex_decomposition
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget, evaluate_task_map
    from topo_drake.grasp import generate_grasp_hypotheses, subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.planning import initial_configuration
    from topo_drake.topology import find_loops, segment_frames

    cloud = load_points(args.object)
    loops = find_loops(cloud.points)
    convex_decomposition(cloud.mesh)  # warm the on-disk cache

    totals, per_hyp, results = [], [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        results = generate_grasp_hypotheses(
            cloud.points, loops, mesh=cloud.mesh, workers=args.workers, controller=args.controller
        )
        totals.append(time.perf_counter() - t0)
        per_hyp.extend(h.seconds for h in results.hypotheses)
    iters = [h.iterations for h in results.hypotheses]

    # reference: one task-map evaluation and one bare signed-distance query, same process
    system = GraspDiagram(cloud.mesh)
    lp = next(lp for lp in loops.loops if lp.graspable)
    frames = segment_frames(subdivide_loop(lp.vertices))
    target = SegmentTarget.from_frames(frames, 0)
    q, _ = initial_configuration(system, target)
    run = system.run(target, q)
    system.set_q(run.q)
    qo = system.query_object()
    n = 300
    t0 = time.perf_counter()
    for _ in range(n):
        evaluate_task_map(system.scene, target, system.scene.plant_context, qo)
    t_map = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for _ in range(n):
        qo.ComputeSignedDistancePairwiseClosestPoints(0.01)
    t_sd = (time.perf_counter() - t0) / n

    s = results.summary()
    print(
        f"object {args.object}: {s['start_poses']} start poses, {s['hypotheses']} hypotheses, "
        f"GLI>=0.75 {100 * s['gli>=0.75']:.0f} %, GLI>=1.0 {100 * s['gli>=1.0']:.0f} %"
    )
    print("| measure | median | target |")
    print("|---|---|---|")
    print(f"| seconds per hypothesis ({args.workers} workers) | {np.median(per_hyp):.3f} s | <= 0.5 s |")
    print(f"| whole {args.object}, {args.repeats} runs | {np.median(totals):.2f} s | <= 10 s |")
    print(f"| control iterations per hypothesis | {np.median(iters):.0f} | |")
    print(f"| reference: one task-map evaluation | {1e3 * t_map:.3f} ms | |")
    print(f"| reference: one bare signed-distance query | {1e3 * t_sd:.3f} ms | |")
    print(
        f"| seconds per hypothesis / (iterations x task-map time) | "
        f"{np.median(per_hyp) / (np.median(iters) * t_map):.2f} | |"
    )


if __name__ == "__main__":
    main()
