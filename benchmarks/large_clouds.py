"""Benchmark of large clouds: wall time and peak memory of ``topo-drake loops`` at 10^6 and 10^7
points (voxel-grid downsampling above 200,000 points), and the loops against the full cloud.

Each run is a fresh ``topo-drake loops OBJECT --points N --json ...`` process measured by
``/usr/bin/time -v`` (elapsed wall clock and maximum resident set size; without it, by
``resource.getrusage(RUSAGE_CHILDREN)`` of a fresh child), with the CPU time (user + system)
and the load average of the machine when the run started. Targets: 10^6 points <= 20 s and
<= 3 GB, 10^7 points <= 90 s and <= 6 GB. The reference runs the same 10^6-point clouds with
``--no-downsample`` (a few minutes and about 6 GB each; ``--skip-reference`` leaves them out)
and the loops must be equal: the same number of loops, each threading exactly one hole of the
object (linking number +-1 with the hole's threading curve, ``topo_drake.holes``), and the
same holes threaded in both; the centroid distance and length difference of the loops
matched by hole are reported beside.

Usage: python benchmarks/large_clouds.py [--objects torus cup double_torus] [--skip-reference]
       [--skip-10m] [--out /tmp/large_clouds] [--reuse]

Each run is recorded beside its JSON (``NAME.run``: wall, CPU, peak GB, status, load);
``--reuse`` prints the table from the recorded runs without running them again.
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

TARGETS = {1_000_000: (20.0, 3.0), 10_000_000: (90.0, 6.0)}  # (seconds, GB)


ROOT = Path(__file__).resolve().parents[1]  # the checkout measured (``python -m`` runs from it)


def parse_time_v(stderr: str) -> tuple[float, float, float]:
    """(wall seconds, peak RSS in GB, CPU seconds user + system) from ``/usr/bin/time -v``."""
    wall = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", stderr)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", stderr)
    h, m, s = wall.groups()
    seconds = 3600 * int(h or 0) + 60 * int(m) + float(s)
    cpu = sum(
        float(re.search(rf"{k} time \(seconds\): ([\d.]+)", stderr).group(1)) for k in ("User", "System")
    )
    return seconds, int(rss.group(1)) / 1e6, cpu


def measure(args: list[str], record: Path, reuse: bool = False) -> dict:
    """Wall seconds, peak RSS (GB), exit status, CPU seconds (user + system, less sensitive than
    wall time to other jobs) and the load average at the start of one ``topo-drake`` run in a
    fresh process; saved to ``record`` (JSON), which ``reuse`` reads instead of running again."""
    if reuse and record.exists():
        return json.loads(record.read_text())
    cmd = [sys.executable, "-m", "topo_drake.cli", *args]
    load = os.getloadavg()[0]
    if shutil.which("time") or os.path.exists("/usr/bin/time"):
        proc = subprocess.run(
            ["/usr/bin/time", "-v", *cmd], capture_output=True, text=True, check=False, cwd=ROOT
        )
        seconds, gb, cpu = parse_time_v(proc.stderr)
        code = proc.returncode
    else:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        code = subprocess.run(cmd, capture_output=True, check=False, cwd=ROOT).returncode
        seconds = time.perf_counter() - t
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        gb = after.ru_maxrss / 1e6
    run = {"seconds": seconds, "peak_gb": gb, "status": code, "cpu": cpu, "load": load, "args": args}
    record.write_text(json.dumps(run))
    return run


def loops_of(path: Path) -> list[dict]:
    data = json.loads(path.read_text())
    out = []
    for lp in data["loops"]:
        v = np.asarray(lp["vertices"])
        out.append(
            {"vertices": v, "centroid": v.mean(axis=0), "length": lp["length"], "graspable": lp["graspable"]}
        )
    return out


def same_loops(name: str, a: list[dict], b: list[dict]) -> tuple[bool, str]:
    """Equal loop sets of the object ``name``: the same count, each loop of either set threads
    exactly one hole, the same holes are threaded (each by one loop) and the loops paired by
    hole have the same graspable status; their centroid distance and relative length
    difference are reported."""
    from topo_drake.holes import hole_curves, threaded_holes

    curves = hole_curves(name)
    ha = [threaded_holes(lp["vertices"], curves) for lp in a]
    hb = [threaded_holes(lp["vertices"], curves) for lp in b]
    text = f"{len(a)} vs {len(b)} loops, holes {ha} vs {hb}"
    one = all(len(h) == 1 for h in ha + hb)
    if len(a) != len(b) or not one or sorted(h[0] for h in ha) != sorted(h[0] for h in hb):
        return False, text
    if len(set(h[0] for h in ha)) != len(ha):
        return False, text + " (a hole threaded twice)"
    if not a:
        return True, "no loops in either"
    by_hole = {h[0]: lp for h, lp in zip(hb, b)}
    pairs = [(lp, by_hole[h[0]]) for h, lp in zip(ha, a)]
    dist = max(float(np.linalg.norm(x["centroid"] - y["centroid"])) for x, y in pairs)
    dlen = max(abs(x["length"] - y["length"]) / y["length"] for x, y in pairs)
    if any(x["graspable"] != y["graspable"] for x, y in pairs):
        return False, text + " (graspable status differs)"
    return True, (
        f"{len(a)} loops, holes {sorted(h[0] for h in ha)} each threaded once in both; centroids "
        f"within {dist * 1000:.1f} mm, lengths within {100 * dlen:.1f} %"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=["torus", "cup", "double_torus"])
    ap.add_argument("--skip-reference", action="store_true", help="no --no-downsample runs")
    ap.add_argument("--skip-10m", action="store_true", help="no 10^7-point run")
    ap.add_argument("--out", default="/tmp/large_clouds", help="folder for the JSON outputs")
    ap.add_argument(
        "--reuse", action="store_true", help="reuse the runs recorded in --out (NAME.run beside NAME.json)"
    )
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
            run = measure(
                ["loops", name, "--points", str(n), "--json", str(js)], js.with_suffix(".run"), opts.reuse
            )
            seconds, gb, code, cpu, load = (run[k] for k in ("seconds", "peak_gb", "status", "cpu", "load"))
            t_s, t_gb = TARGETS[n]
            row = {
                "object": name,
                "points": n,
                "mode": "downsampled",
                "seconds": round(seconds, 1),
                "CPU s": round(cpu, 1),
                "peak GB": round(gb, 2),
                "load": round(load, 1),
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
            args = ["loops", name, "--points", "1000000", "--no-downsample", "--json", str(ref)]
            run = measure(args, ref.with_suffix(".run"), opts.reuse)
            seconds, gb, code, cpu, load = (run[k] for k in ("seconds", "peak_gb", "status", "cpu", "load"))
            row = {
                "object": name,
                "points": 1_000_000,
                "mode": "full (--no-downsample)",
                "seconds": round(seconds, 1),
                "CPU s": round(cpu, 1),
                "peak GB": round(gb, 2),
                "load": round(load, 1),
                "target": "reference",
                "met": code == 0,
                "loops": "-",
            }
            if code == 0:
                ok, text = same_loops(name, loops_of(out / f"{name}_1000000.json"), loops_of(ref))
                row["loops"] = f"{'equal' if ok else 'DIFFERENT'}: {text}"
                row["met"] = ok
            rows.append(row)
            print(row, flush=True)
    from topo_drake.report import format_table

    print(format_table(rows, floatfmt="{:.4g}"))
    print(f"load: the 1-minute load average at the start of each run, on {os.cpu_count()} cores")
    return 0 if all(r["met"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
