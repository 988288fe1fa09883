"""Benchmark of ``topo-drake batch`` on Ray against ``topo-drake grasp`` object by object.

The same family mugs and options, measured in one run: the reference runs the ``grasp``
command on each mug one after another with ``--workers 2`` (each object its own pool of 2
processes, as a user would script it, figures off since the batch writes none); the batch
runs ``topo-drake batch`` over the family's manifest on Ray's local runtime with 2 CPUs,
its start-up and shut-down included. Target: batch wall time <= 1.15 x the reference's
(median over repeats of the ratio within a repeat; the order alternates between repeats).
The V-HACD decompositions are computed once before timing (both paths read the same
disk cache), and their cold cost is measured separately for the cluster estimate.

Also checked: both paths give the same hypotheses (pose and Gauss linking of every start
pose). Printed: wall times, hypotheses per minute, the per-hypothesis and per-object costs
from the dataset, and from them the paper calculation for ``--estimate-objects`` objects on
``--estimate-cores`` cores.

Usage: python benchmarks/batch.py [--count 20] [--repeats 3] [--family mugs] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def _grasp_all(manifest: dict, folder: Path, out: Path, workers: int) -> float:
    from topo_drake.cli import main

    t0 = time.perf_counter()
    for e in manifest["objects"]:
        status = main(
            [
                "-q",
                "grasp",
                str(folder / e["file"]),
                "--workers",
                str(workers),
                "--no-figures",
                "--out",
                str(out / e["id"]),
            ]
        )
        assert status == 0, f"grasp {e['file']} exited {status}"
    return time.perf_counter() - t0


def _batch(folder: Path, out: Path, cpus: int) -> float:
    from topo_drake.cli import main

    t0 = time.perf_counter()
    status = main(["-q", "batch", str(folder), "--out", str(out), "--cpus", str(cpus), "--force"])
    assert status == 0, f"batch exited {status}"
    return time.perf_counter() - t0


def _same_hypotheses(manifest: dict, grasp_out: Path, dataset: Path) -> tuple[int, int]:
    """(start poses with identical pose and Gauss linking in both paths, start poses)."""
    from topo_drake.batch import read_dataset

    _, hyps = read_dataset(dataset)
    rows = {(h["object_id"], h["loop"], h["segment"]): h for h in hyps.to_pylist()}
    same = total = 0
    for e in manifest["objects"]:
        data = json.loads((grasp_out / e["id"] / "grasps.json").read_text())
        for h in data["hypotheses"] + data["rejected"]:
            total += 1
            r = rows.get((e["id"], h["loop"], h["segment"]))
            if r is None or r["accepted"] != h["accepted"]:
                continue
            if not h["accepted"] or (
                np.allclose(r["pose"], h["pose"], atol=1e-12)
                and np.allclose(r["gauss_linking"], h["gauss_linking"], atol=1e-12)
            ):
                same += 1
    return same, total


def _cold_vhacd_seconds(path: Path) -> float:
    """V-HACD of one mug with an empty cache (what every new object of a dataset pays once)."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.io import load_points
    from topo_drake.scenario import load_scenario

    cloud = load_points(path)
    saved = os.environ.get("TOPO_DRAKE_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TOPO_DRAKE_CACHE"] = tmp
        try:
            t0 = time.perf_counter()
            convex_decomposition(cloud.mesh, load_scenario("barrett").object.vhacd)
            return time.perf_counter() - t0
        finally:
            if saved is None:
                os.environ.pop("TOPO_DRAKE_CACHE")
            else:
                os.environ["TOPO_DRAKE_CACHE"] = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="mugs")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--estimate-objects", type=int, default=10_000)
    ap.add_argument("--estimate-cores", type=int, default=100)
    args = ap.parse_args()

    from topo_drake.batch import read_dataset
    from topo_drake.collision import convex_decomposition
    from topo_drake.families import read_manifest, write_family
    from topo_drake.io import load_points
    from topo_drake.scenario import load_scenario

    work = Path(tempfile.mkdtemp(prefix="topo-drake-bench-batch-"))
    folder = work / args.family
    manifest = read_manifest(write_family(args.family, args.count, args.seed, folder))
    vhacd = load_scenario("barrett").object.vhacd
    for e in manifest["objects"]:  # warm the decomposition cache for both paths
        convex_decomposition(load_points(folder / e["file"]).mesh, vhacd)

    ref_times, batch_times, ratios = [], [], []
    for r in range(args.repeats):
        order = ("grasp", "batch") if r % 2 == 0 else ("batch", "grasp")
        t = {}
        for what in order:
            if what == "grasp":
                t[what] = _grasp_all(manifest, folder, work / f"grasp{r}", args.workers)
            else:
                t[what] = _batch(folder, work / "dataset", args.workers)
            print(f"repeat {r + 1}: {what} {t[what]:.1f} s", flush=True)
        ref_times.append(t["grasp"])
        batch_times.append(t["batch"])
        ratios.append(t["batch"] / t["grasp"])
        print(
            f"repeat {r + 1}: grasp one by one {t['grasp']:.1f} s, batch {t['batch']:.1f} s, "
            f"ratio {ratios[-1]:.3f}",
            flush=True,
        )

    objects, hyps = read_dataset(work / "dataset")
    n_hyp = len(hyps)
    same, total = _same_hypotheses(manifest, work / f"grasp{args.repeats - 1}", work / "dataset")
    t_ref, t_batch = statistics.median(ref_times), statistics.median(batch_times)
    per_hyp = float(np.median(hyps["hypothesis_seconds"].to_numpy()))
    mean_hyp = float(np.mean(hyps["hypothesis_seconds"].to_numpy()))
    prep = [
        sum(x or 0.0 for x in (a, b, c))
        for a, b, c in zip(
            objects["load_seconds"].to_pylist(),
            objects["loops_seconds"].to_pylist(),
            objects["setup_seconds"].to_pylist(),
        )
    ]
    cold = _cold_vhacd_seconds(folder / manifest["objects"][0]["file"])
    per_object = n_hyp / len(objects)
    core_seconds = float(np.mean(prep)) + cold + per_object * mean_hyp
    hours = args.estimate_objects * core_seconds / args.estimate_cores / 3600

    print(
        f"\n{args.count} family {args.family} (seed {args.seed}), {n_hyp} start poses "
        f"({per_object:.1f} per object), {args.workers} workers, {args.repeats} repeats (medians)"
    )
    print(f"grasp one by one: {t_ref:.1f} s, {60 * n_hyp / t_ref:.0f} hypotheses/min")
    print(
        f"batch on Ray:     {t_batch:.1f} s, {60 * n_hyp / t_batch:.0f} hypotheses/min "
        f"(Ray start-up and shut-down included)"
    )
    print(
        f"ratio batch / grasp: {statistics.median(ratios):.3f} (target <= 1.15; per repeat: "
        f"{', '.join(f'{x:.3f}' for x in ratios)})"
    )
    print(f"same hypotheses in both paths: {same} of {total}")
    print(
        f"per start pose: median {per_hyp:.2f} s, mean {mean_hyp:.2f} s of one core; per object: "
        f"{np.mean(prep):.2f} s input + loops + set-up (warm), V-HACD cold {cold:.1f} s"
    )
    print(
        f"estimate, {args.estimate_objects} objects on {args.estimate_cores} cores: "
        f"{args.estimate_objects} x ({np.mean(prep):.2f} + {cold:.1f} + {per_object:.1f} x {mean_hyp:.2f}) s "
        f"/ {args.estimate_cores} = {hours:.1f} h at full use "
        f"({args.estimate_objects * per_object / (hours * 60):.0f} hypotheses/min)"
    )


if __name__ == "__main__":
    main()
