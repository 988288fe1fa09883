"""Robustness sweep of the loops: are they exactly the object's holes at every density and noise?

For every built-in object (the cup at scales 0.6, 1.0 and 1.4) and the two YCB scans at real
size: densities 1,000 to 50,000 surface samples, Gaussian noise sigma 0.5, 1.5 and 3 mm where
sigma is below a quarter of the object's thinnest bar (``topo_drake.holes.SMALLEST_BAR``),
seeds 0..K-1 (K = --seeds up to 4,000 points, fewer above: ``seeds_for``), each cloud
turned by the random rotation ``Rotation.random(random_state=seed)``.
A run is correct when ``find_loops`` (auto edge limit) reports exactly as many loops as the
object has holes, each loop threads exactly one hole and each hole is threaded by exactly
one loop (linking numbers with the threading curves of ``topo_drake.holes``); for the genus-0
sphere and box, when it reports no loop.

Prints a markdown table (object x noise rows, density columns, share correct) and every
failing run with its reason. Usage:

    python benchmarks/loops_sweep.py [--seeds 10] [--objects cup,ycb_mug] [--densities 2100,4000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

OBJECTS = [
    ("torus", {}),
    ("double_torus", {}),
    ("cup", {"scale": 0.6}),
    ("cup", {"scale": 1.0}),
    ("cup", {"scale": 1.4}),
    ("chair", {}),
    ("scissors", {}),
    ("toy", {}),
    ("ycb_mug", {}),
    ("ycb_scissors", {}),
    ("sphere", {}),
    ("box", {}),
]
DENSITIES = [1000, 2100, 4000, 8000, 16000, 50000]
NOISES = [0.0005, 0.0015, 0.003]


def seeds_for(n: int, seeds: int) -> int:
    """Seeds per cell: all up to 4,000 points, then about as many points in all (at least 1)."""
    return max(1, min(seeds, math.ceil(seeds * 4000 / n)))


def label(name: str, params: dict) -> str:
    return f"{name} x{params['scale']}" if "scale" in params else name


def noises_for(name: str, params: dict) -> list[float]:
    """The sweep's noise levels below a quarter of the object's thinnest bar."""
    from topo_drake.holes import SMALLEST_BAR

    bar = SMALLEST_BAR[name] * params.get("scale", 1.0)
    return [s for s in NOISES if s < 0.25 * bar]


def cloud(name: str, params: dict, n: int, sigma: float, seed: int):
    """(points (n, 3) m, rotation (3, 3)): surface samples with noise, turned by a random rotation."""
    from scipy.spatial.transform import Rotation

    from topo_drake.io import sample_surface
    from topo_drake.objects import get_mesh

    rng = np.random.default_rng(seed)
    p = sample_surface(get_mesh(name, **params), n, rng)
    p = p + rng.normal(0.0, sigma, p.shape)
    R = Rotation.random(random_state=seed).as_matrix()
    return p @ R.T, R


def check(name: str, params: dict, n: int, sigma: float, seed: int) -> tuple[bool, str, dict]:
    """Run one case: (correct, reason if not, details)."""
    from topo_drake.errors import GeometryError
    from topo_drake.holes import hole_curves, threaded_holes
    from topo_drake.topology import find_loops

    p, R = cloud(name, params, n, sigma, seed)
    res = find_loops(p, seed=seed)
    curves = hole_curves(name, **params)
    info = {
        "loops": len(res.loops),
        "regime": res.regime,
        "b2": res.betti[2],
        "epsilon": res.epsilon,
        "seconds": res.seconds["total"],
    }
    if len(res.loops) != len(curves):
        why = f"{len(res.loops)} loops, {len(curves)} holes (regime {res.regime})"
        return False, why, info
    hits = []
    for lp in res.loops:
        try:
            hits.append(threaded_holes(lp.vertices @ R, curves))  # back to the object's frame
        except GeometryError as exc:
            return False, f"oracle: {exc}", info
    per_hole = [sum(i in h for h in hits) for i in range(len(curves))]
    if any(len(h) != 1 for h in hits) or any(k != 1 for k in per_hole):
        return False, f"loops thread holes {hits}", info
    return True, "", info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--objects", default="", help="comma-separated object names (default: all)")
    ap.add_argument("--densities", default="", help="comma-separated point counts (default: all)")
    args = ap.parse_args(argv)
    names = set(args.objects.split(",")) if args.objects else None
    densities = [int(x) for x in args.densities.split(",")] if args.densities else DENSITIES
    t0 = time.perf_counter()
    print(
        f"Loops = the object's holes (correct / seeds; up to {args.seeds} seeds per cell), random "
        "rotations, auto edge limit\n"
    )
    print("| object | sigma (mm) | " + " | ".join(f"{n}" for n in densities) + " |")
    print("|---|---|" + "---|" * len(densities), flush=True)
    failures = []
    for name, params in OBJECTS:
        if names and name not in names:
            continue
        for sigma in noises_for(name, params):
            cells = []
            for n in densities:
                ok, k = 0, seeds_for(n, args.seeds)
                for seed in range(k):
                    good, why, info = check(name, params, n, sigma, seed)
                    ok += good
                    if not good:
                        failures.append(
                            f"{label(name, params)}, {n} points, sigma {sigma * 1000:g} mm, "
                            f"seed {seed}: {why}; edge limit {info['epsilon'] * 100:.2f} cm, "
                            f"b2 {info['b2']}"
                        )
                cells.append(f"{ok}/{k}")
            print(f"| {label(name, params)} | {sigma * 1000:g} | " + " | ".join(cells) + " |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    if failures:
        print(f"\n{len(failures)} failing runs:")
        for f in failures:
            print(f"- {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
