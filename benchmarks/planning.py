"""Benchmark of the OMPL approach planner on the chair, every loop segment.

For each graspable loop segment (loops from ``find_loops`` on ``load_points("chair")``, targets
every ~1.5 cm as in the grasp pipeline) it runs ``planning.rrt_approach`` (RRTConnect, 2 s
budget) and, in the same run, two references:
  * the paper's straight-line test (``straight_line_obstruction`` on the filtered Delaunay
    boundary surface: hits beyond the loop's own bar), whose acceptance is the baseline of the
    start-pose figures; the count under the paper's literal 30 cm wording is printed too;
  * one bare validity check (``GraspDiagram.signed_distance`` of the open hand at the pre-grasp
    pose, 5 mm margin), the unit cost the planner spends its time on.

Prints per object scale the median of ``--repeats`` runs (fresh distance caches each run) of the
median planning seconds per approach, its ratio to both references, and the figures it is judged by:
start poses accepted by the straight-line test, by a straight motion of the hand (the planner's
"direct" case) and by RRT; the share of straight-line-blocked segments with a path within 2 s.
Targets: median <= 0.5 s per approach; RRT accepts >= 1.5x the straight-line test; >= 95 % of
the blocked segments get a path within 2 s.

Usage: python benchmarks/planning.py [--repeats 3] [--scales 1.0 2.0] [--every 1] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np


def chair_problem(scale: float, seed: int):
    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.control.task_map import SegmentTarget
    from topo_drake.grasp import subdivide_loop
    from topo_drake.io import load_points
    from topo_drake.topology import find_loops, segment_frames

    cloud = load_points("chair", scale=scale, seed=seed)
    loops = find_loops(cloud.points, seed=seed)
    targets = []
    for k, lp in enumerate(loops.loops):
        if lp.graspable:
            frames = segment_frames(subdivide_loop(lp.vertices))
            targets += [(k, i, SegmentTarget.from_frames(frames, i)) for i in range(len(frames.M))]
    return cloud, loops, loops.complex.boundary_surface(), GraspDiagram(cloud.mesh), targets


def one_run(system, surface, targets, seed: int, budget: float):
    from topo_drake.planning import (
        OBSTRUCTION_DISTANCE,
        clear_planning_caches,
        initial_configuration,
        rrt_approach,
        straight_line_obstruction,
    )

    clear_planning_caches()
    rows, literal = [], []
    for _k, _i, tg in targets:
        q0, _ = initial_configuration(system, tg)
        x0 = system.scene.pose_u_from(q0)[0].translation()
        t = time.perf_counter()
        blocked = straight_line_obstruction(surface, x0, tg.M)
        t_line = time.perf_counter() - t
        literal.append(straight_line_obstruction(surface, x0, tg.M, OBSTRUCTION_DISTANCE))
        res = rrt_approach(system, tg, surface, seed=seed, time_budget=budget)
        t_check = float("nan")
        if res.goal_q is not None:
            t = time.perf_counter()
            system.signed_distance(res.goal_q, 0.005)
            t_check = time.perf_counter() - t
        rows.append((blocked, t_line, t_check, res))
    return rows, literal


def main(argv=None) -> int:
    from topo_drake.planning import configure_ompl_output

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0])
    ap.add_argument("--every", type=int, default=1, help="use every n-th segment (default all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--budget", type=float, default=2.0, help="seconds per approach (default 2)")
    args = ap.parse_args(argv)
    configure_ompl_output(False)
    ok_all = True
    for scale in args.scales:
        t0 = time.perf_counter()
        cloud, loops, surface, system, targets = chair_problem(scale, args.seed)
        targets = targets[:: max(1, args.every)]
        print(
            f"== chair x{scale:g}: {len(cloud.points)} points, {len(loops.loops)} loops, {len(targets)} segments "
            f"(setup {time.perf_counter() - t0:.1f} s), RRTConnect, budget {args.budget:g} s, seed {args.seed} =="
        )
        print(
            f"{'run':>4s} {'median s':>9s} {'mean s':>8s} {'max s':>7s} {'line test s':>11s} {'ratio':>7s} "
            f"{'check s':>9s} {'checks/appr':>11s} {'ratio':>7s}"
        )
        medians, runs = [], []
        for r in range(max(1, args.repeats)):
            rows, literal = one_run(system, surface, targets, args.seed, args.budget)
            runs.append(rows)
            t = np.array([row[3].planning_seconds for row in rows])
            t_line = float(np.median([row[1] for row in rows]))
            t_check = float(np.nanmedian([row[2] for row in rows]))
            checks = float(np.median([row[3].checks for row in rows]))
            med = float(np.median(t))
            medians.append(med)
            print(
                f"{r:4d} {med:9.4f} {t.mean():8.4f} {t.max():7.3f} {t_line:11.5f} {med / t_line:7.1f} "
                f"{t_check:9.5f} {checks:11.1f} {med / t_check:7.1f}"
            )
        rows = runs[-1]
        n = len(rows)
        line_ok = sum(b is None for b, *_ in rows)
        literal_ok = sum(b is None for b in literal)
        direct = sum(res.ok and res.method == "direct" and res.start_kind == "heuristic" for *_, res in rows)
        rrt_ok = sum(res.ok for *_, res in rows)
        blocked = [res for b, _, _, res in rows if b is not None]
        blocked_ok = sum(res.ok and res.planning_seconds <= 2.0 for res in blocked)
        med = float(np.median(medians))
        ratio = rrt_ok / max(line_ok, 1)
        share = blocked_ok / len(blocked) if blocked else float("nan")
        same = all(
            np.array_equal(np.array(a[3].path_poses), np.array(b[3].path_poses))
            for a, b in zip(runs[0], runs[-1])
        )
        print(
            f"median planning time per approach: {med:.4f} s (median of {len(medians)} runs)   "
            f"target <= 0.5 s: {'ok' if med <= 0.5 else 'MISSED'}"
        )
        print(
            f"start poses accepted: straight-line test {line_ok}/{n}, straight hand motion {direct}/{n}, "
            f"RRT {rrt_ok}/{n}; RRT / straight-line test = {ratio:.2f}x   "
            f"target >= 1.5x: {'ok' if ratio >= 1.5 else 'MISSED'}; RRT / straight motion = "
            f"{rrt_ok / max(direct, 1):.2f}x"
        )
        print(
            f"  (the paper's literal 30 cm wording accepts {literal_ok}/{n}: RRT / that = "
            f"{rrt_ok / max(literal_ok, 1):.2f}x)"
        )
        print(
            f"straight line blocked: {len(blocked)} segments, {blocked_ok} with a path within 2 s "
            f"({100 * share:.0f} %)   target >= 95 %: {'ok' if blocked and share >= 0.95 else 'MISSED' if blocked else 'n/a'}"
        )
        print(
            f"methods {dict(Counter(res.method or '-' for *_, res in rows))}, starts "
            f"{dict(Counter(res.start_kind for *_, res in rows if res.ok))}, failures "
            f"{dict(Counter(res.reason.split(';')[0] for *_, res in rows if not res.ok))}"
        )
        print(f"same seed, same paths across runs: {same}\n")
        ok_all &= med <= 0.5 and same
    return 0 if ok_all else 1


if __name__ == "__main__":
    raise SystemExit(main())
