"""Benchmark of the loop pipeline: complex + homology + loops, auto edge limit (solid regime).

Prints medians of repeated runs (wall clock, and the pipeline's CPU time, less sensitive to
other jobs on the machine) and the ratio to scipy's Delaunay alone on the same points,
measured in the same run (``ratio`` of wall times, ``cpu r`` of CPU times), and the load
average at the start:
  * 2,100 points (torus, cup, ycb_mug): target <= 0.1 s and <= 3x Delaunay;
  * a large double torus at 1k, 3k, 10k, 30k, 100k points: target <= 8 s at 100k, and the
    growth from 1k to 100k.

Usage: python benchmarks/loops.py [--repeats 5] [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def sample(name: str, n: int, seed: int = 0, noise: float = 0.003, scale: float = 1.0) -> np.ndarray:
    import trimesh

    from topo_drake.objects import get_mesh

    mesh = get_mesh(name)
    if scale != 1.0:
        mesh = mesh.copy()
        mesh.apply_scale(scale)
    p, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return p + np.random.default_rng(seed).normal(0.0, noise, p.shape)


def median_time(fn, repeats: int) -> tuple[float, float, object]:
    """(median wall seconds, median CPU seconds, last result) of ``repeats`` calls."""
    ts, cs, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        ts.append(time.perf_counter() - t)
        cs.append(time.process_time() - c)
    return float(np.median(ts)), float(np.median(cs)), out


def main(argv=None) -> int:
    from scipy.spatial import Delaunay

    from topo_drake.topology import find_loops

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 100k-point run")
    args = ap.parse_args(argv)
    r = max(5, args.repeats)

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"== 2,100 points, sigma 3 mm, auto edge limit (median of {r} runs) ==")
    print(
        f"{'object':14s} {'delaunay s':>10s} {'pipeline s':>10s} {'cpu s':>6s} {'ratio':>6s} {'cpu r':>6s} "
        f"{'complex':>8s} "
        f"{'homology':>8s} {'loops':>7s} {'eps cm':>7s} {'loops':>5s} {'tier':>7s} {'regime':>7s}  "
        "targets: <= 0.1 s, <= 3x"
    )
    ok = True
    for name in ("torus", "cup", "ycb_mug", "chair", "box"):
        p = sample(name, 2100)
        find_loops(p)  # warm-up (imports, caches)
        # interleave the two measurements so that machine load affects both alike
        td, dc, tp, cp, res = [], [], [], [], None
        for _ in range(r):
            t, c = time.perf_counter(), time.process_time()
            Delaunay(p)
            td.append(time.perf_counter() - t)
            dc.append(time.process_time() - c)
            t, c = time.perf_counter(), time.process_time()
            res = find_loops(p)
            tp.append(time.perf_counter() - t)
            cp.append(time.process_time() - c)
        d, t, c = float(np.median(td)), float(np.median(tp)), float(np.median(cp))
        cr = c / float(np.median(dc))
        s = res.seconds
        good = t <= 0.1 and t <= 3 * d
        ok &= good
        print(
            f"{name:14s} {d:10.4f} {t:10.4f} {c:6.3f} {t / d:6.2f} {cr:6.2f} {s['complex']:8.4f} "
            f"{s['homology']:8.4f} "
            f"{s['loops']:7.4f} {res.epsilon * 100:7.2f} {len(res.loops):5d} {res.scale.tier:>7s} "
            f"{res.regime:>7s}  {'ok' if good else 'MISSED'}"
        )

    sizes = [1000, 3000, 10000, 30000] + ([] if args.quick else [100000])
    print(
        f"\n== large double torus (scaled x4, sigma 3 mm), auto edge limit, load {os.getloadavg()[0]:.1f} =="
    )
    print(
        f"{'points':>8s} {'delaunay s':>10s} {'pipeline s':>10s} {'cpu s':>6s} {'ratio':>6s} {'cpu r':>6s} "
        f"{'complex':>8s} "
        f"{'homology':>8s} {'loops':>7s} {'eps cm':>7s} {'loops':>5s} {'tier':>7s}"
    )
    base = None
    for n in sizes:
        p = sample("double_torus", n, scale=4.0)
        reps = r if n <= 30000 else max(1, min(r, 5))
        d, dc, _ = median_time(lambda p=p: Delaunay(p), reps)
        t, c, res = median_time(lambda p=p: find_loops(p), reps)
        s = res.seconds
        base = base or t
        print(
            f"{n:8d} {d:10.4f} {t:10.4f} {c:6.2f} {t / d:6.2f} {c / dc:6.2f} {s['complex']:8.4f} "
            f"{s['homology']:8.4f} "
            f"{s['loops']:7.4f} {res.epsilon * 100:7.2f} {len(res.loops):5d} {res.scale.tier:>7s}   "
            f"growth x{t / base:.1f} vs 1k"
        )
        if n == 100000:
            good = t <= 8.0
            ok &= good
            print(
                f"100k points: {t:.2f} s (CPU {c:.2f} s, {t / d:.2f}x Delaunay), target <= 8 s: "
                f"{'ok' if good else 'MISSED'}"
            )
    print("\nall targets met" if ok else "\nsome targets MISSED")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
