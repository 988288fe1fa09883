"""Benchmark of the robot-cell pick (``topo-drake pick``): success counts and stage times.

For every object and seed, one pick with the default options (one view, 3 attempts): the
object in the seed's stable pose on the table, camera -> loops -> hand hypotheses ->
reachability -> OMPL/Toppra -> execution in physics. Success: the object ends >= 15 cm above
its start and in the hand. Reported per object: picks that lifted the object (for the cup
also how many through a hole: the grasped loop threads one of the object's holes, which for the
cup is its handle), the median seconds of every
stage and of the whole pick, the slowest pick (target: <= 60 s of wall time on 2 cores) and the
median CPU seconds of a pick (this process and its worker processes), of its hypotheses stage
(the one stage that runs on the worker pool) and of the other stages (one process, in turn).
The machine's load average is printed with the results, since the wall times scale with it.

Targets (seeds 0-9): cup >= 8/10, double torus and scissors >= 7/10, the YCB mug at 2.5x
>= 7/10.

Usage: python benchmarks/pick.py [--objects cup,double_torus,scissors,ycb_mug@2.5]
       [--seeds 0-9] [--views 1] [--attempts 3] [--workers 2] [--hand barrett|wsg] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

DEFAULT_OBJECTS = "cup,double_torus,scissors,ycb_mug@2.5"


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def through_hole(result, name: str, scale: float) -> bool | None:
    """Whether a successful pick held the object by a hole: the grasped loop, taken into the
    object's own frame, threads one of the object's holes by the threading-curve oracle
    (``holes.hole_curves``, scaled like the mesh). For the cup, whose one hole is its handle,
    this is "picked by its handle". None for a failed pick or an object without curves."""
    from topo_drake.holes import hole_curves, threaded_holes
    from topo_drake.poses import as_pose

    if not result.success:
        return None
    try:
        curves = [np.asarray(c) * scale for c in hole_curves(name)]
    except Exception:  # a mesh file or an object without threading curves
        return None
    loop = np.asarray(result.loops[result.attempts[result.picked].loop]["vertices"])
    X_OW = as_pose(result.object_pose).inverse()
    local = loop @ X_OW.rotation().matrix().T + X_OW.translation()
    return bool(threaded_holes(local, curves))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default=DEFAULT_OBJECTS, help="comma list; NAME@SCALE scales the object")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--views", type=int, default=1)
    ap.add_argument("--attempts", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--hand", default=None, help="the hand on the arm (its shipped cell scenario; default barrett)"
    )
    ap.add_argument("--json", default=None, help="write every pick's summary here")
    args = ap.parse_args()

    from topo_drake.cell.pick import pick
    from topo_drake.cell.results import STAGES, cpu_seconds
    from topo_drake.cell.scenario import cell_scenario_for
    from topo_drake.errors import TopoDrakeError
    from topo_drake.report import format_table

    rows, records = [], []
    for spec in args.objects.split(","):
        name, _, scale = spec.partition("@")
        scale = float(scale) if scale else 1.0
        per = []
        for seed in _seeds(args.seeds):
            t0 = time.perf_counter()
            cpu0 = cpu_seconds()
            load0 = os.getloadavg()[0]
            try:
                r = pick(
                    name,
                    scenario=cell_scenario_for(args.hand, None),
                    seed=seed,
                    views=args.views,
                    attempts=args.attempts,
                    scale=scale,
                    workers=args.workers,
                )
                rec = {
                    "object": spec,
                    "seed": seed,
                    "success": r.success,
                    **r.counts(),
                    "seconds": r.seconds,
                    "cpu_seconds": r.cpu_seconds,
                    "through_hole": through_hole(r, name, scale),
                    "loops": len(r.loops),
                    "picked": r.picked,
                    "attempts": [a.to_dict() for a in r.attempts],
                    "error": "",
                }
            except TopoDrakeError as exc:
                rec = {
                    "object": spec,
                    "seed": seed,
                    "success": False,
                    "seconds": {"total": time.perf_counter() - t0},
                    "error": str(exc),
                }
            rec["load"] = round((load0 + os.getloadavg()[0]) / 2, 1)
            rec["cpu_s"] = round(cpu_seconds() - cpu0, 1)
            per.append(rec)
            records.append(rec)
            print(
                json.dumps(
                    {k: rec.get(k) for k in ("object", "seed", "success", "through_hole", "error", "load")}
                    | {"total_s": round(rec["seconds"]["total"], 1), "cpu_s": rec["cpu_s"]}
                ),
                flush=True,
            )
        row = {
            "object": spec,
            "picks": len(per),
            "lifted": sum(r["success"] for r in per),
            "through a hole": sum(bool(r.get("through_hole")) for r in per),
            "errors": sum(bool(r["error"]) for r in per),
        }
        for s in (*STAGES, "total"):
            row[f"median {s} (s)"] = round(float(np.median([r["seconds"].get(s, 0.0) for r in per])), 1)
        row["max total (s)"] = round(max(r["seconds"]["total"] for r in per), 1)
        row["median CPU (s)"] = round(float(np.median([r["cpu_s"] for r in per])), 1)
        cpu = [r.get("cpu_seconds", {}) for r in per]
        row["median CPU hypotheses (s)"] = round(float(np.median([c.get("hypotheses", 0.0) for c in cpu])), 1)
        row["median CPU other stages (s)"] = round(
            float(np.median([c.get("total", 0.0) - c.get("hypotheses", 0.0) for c in cpu])), 1
        )
        row["load avg"] = round(float(np.mean([r["load"] for r in per])), 1)
        rows.append(row)
    print(format_table(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(records, f, indent=1)


if __name__ == "__main__":
    main()
