"""Benchmark of large clouds: wall time and peak memory of ``topo-drake loops`` at 10^6 and 10^7
points (voxel-grid downsampling above 200,000 points), and the loops against the full cloud.

Each run is a fresh ``topo-drake loops OBJECT --points N --json ...`` process measured by
``/usr/bin/time -v`` (elapsed wall clock and maximum resident set size; without it, by
``resource.getrusage(RUSAGE_CHILDREN)`` of a fresh child). Targets: 10^6 points <= 20 s and
<= 3 GB, 10^7 points <= 90 s and <= 6 GB. The reference runs the same 10^6-point clouds with
``--no-downsample`` (minutes and about 12.5 GB each; ``--skip-reference`` leaves them out) and
the loops must be equal: the same number of loops, each matched to one of the full cloud's
with centroids within 1 cm, lengths within 10 % and the same graspable status.

Usage: python benchmarks/large_clouds.py [--objects torus cup double_torus] [--skip-reference]
       [--skip-10m] [--out /tmp/large_clouds]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

TARGETS = {1_000_000: (20.0, 3.0), 10_000_000: (90.0, 6.0)}  # (seconds, GB)


def measure(args: list[str]) -> tuple[float, float, int, float]:
    """(wall seconds, peak RSS in GB, exit status, CPU seconds) of one ``topo-drake`` run in a
    fresh process (CPU time, user + system, is less sensitive than wall time to other jobs)."""
    cmd = [sys.executable, "-m", "topo_drake.cli", *args]
    if shutil.which("time") or os.path.exists("/usr/bin/time"):
        proc = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True, check=False)
        wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", proc.stderr)
        rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
        h, m, s = wall.groups()
        seconds = 3600 * int(h or 0) + 60 * int(m) + float(s)
        cpu = sum(
            float(re.search(rf"{k} time \(seconds\): ([\d.]+)", proc.stderr).group(1))
            for k in ("User", "System")
        )
        return seconds, int(rss.group(1)) / 1e6, proc.returncode, cpu
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    code = subprocess.run(cmd, capture_output=True, check=False).returncode
    seconds = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return seconds, after.ru_maxrss / 1e6, code, cpu


def loops_of(path: Path) -> list[dict]:
    data = json.loads(path.read_text())
    out = []
    for lp in data["loops"]:
        v = np.asarray(lp["vertices"])
        out.append({"centroid": v.mean(axis=0), "length": lp["length"], "graspable": lp["graspable"]})
    return out


def same_loops(a: list[dict], b: list[dict]) -> tuple[bool, str]:
    """Equal loop sets: the same count, matched by centroid (Hungarian), each pair within 1 cm,
    10 % of length and with the same graspable status."""
    if len(a) != len(b):
        return False, f"{len(a)} loops against {len(b)}"
    if not a:
        return True, "no loops in either"
    cost = np.array([[np.linalg.norm(x["centroid"] - y["centroid"]) for y in b] for x in a])
    rows, cols = linear_sum_assignment(cost)
    worst_d = max(cost[i, j] for i, j in zip(rows, cols))
    worst_l = max(abs(a[i]["length"] - b[j]["length"]) / b[j]["length"] for i, j in zip(rows, cols))
    flags = all(a[i]["graspable"] == b[j]["graspable"] for i, j in zip(rows, cols))
    ok = worst_d < 0.01 and worst_l < 0.10 and flags
    return ok, (
        f"{len(a)} loops, centroids within {worst_d * 1000:.1f} mm, lengths within {100 * worst_l:.1f} %"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["torus", "cup", "double_torus"])
    ap.add_argument("--skip-reference", action="store_true", help="no --no-downsample runs")
    ap.add_argument("--skip-10m", action="store_true", help="no 10^7-point run")
    ap.add_argument("--out", default="/tmp/large_clouds", help="folder for the JSON outputs")
    opts = ap.parse_args()
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    sizes = [1_000_000] + ([] if opts.skip_10m else [10_000_000])
    for name in opts.objects:
        for n in sizes:
            if n == 10_000_000 and name != opts.objects[0]:
                continue
            js = out / f"{name}_{n}.json"
            seconds, gb, code, cpu = measure(["loops", name, "--points", str(n), "--json", str(js)])
            t_s, t_gb = TARGETS[n]
            row = {
                "object": name,
                "points": n,
                "mode": "downsampled",
                "seconds": round(seconds, 1),
                "CPU s": round(cpu, 1),
                "peak GB": round(gb, 2),
                "target": f"<= {t_s:.0f} s, <= {t_gb:.0f} GB",
                "met": code == 0 and seconds <= t_s and gb <= t_gb,
                "loops": "-",
            }
            if code == 0:
                row["loops"] = len(loops_of(js))
            rows.append(row)
            print(row, flush=True)
        if not opts.skip_reference:
            ref = out / f"{name}_1000000_full.json"
            seconds, gb, code, cpu = measure(
                ["loops", name, "--points", "1000000", "--no-downsample", "--json", str(ref)]
            )
            row = {
                "object": name,
                "points": 1_000_000,
                "mode": "full (--no-downsample)",
                "seconds": round(seconds, 1),
                "CPU s": round(cpu, 1),
                "peak GB": round(gb, 2),
                "target": "reference",
                "met": code == 0,
                "loops": "-",
            }
            if code == 0:
                ok, text = same_loops(loops_of(out / f"{name}_1000000.json"), loops_of(ref))
                row["loops"] = f"{'equal' if ok else 'DIFFERENT'}: {text}"
                row["met"] = ok
            rows.append(row)
            print(row, flush=True)
    from topo_drake.report import format_table

    print(format_table(rows))
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0 if all(r["met"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
