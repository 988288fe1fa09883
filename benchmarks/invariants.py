"""Benchmark of topo_drake.invariants: run as ``python benchmarks/invariants.py``.

Measures, on one thread (BLAS/OpenMP pinned to 1 thread before numpy is imported):
* gauss_linking: segment pairs per second (target >= 1e7) on two linked closed polygons,
  and its speed-up over the reference, adaptive quadrature of the Gauss double integral
  per segment pair (scipy dblquad), measured in the same run on a subset of pairs;
* winding_number of a 1e5-point open polyline (target <= 5 ms);
* small inputs, the grasp controller's per-iteration calls (2 curves x 8 points):
  winding_number(_gradient) on (2, 8, 2) (target <= 40 us) and projected_winding of (2, 8, 3)
  with an explicit basis and the gradient (target <= 60 us), plus gauss_linking_many of the
  grasp pipeline ((2, 8, 3) curves x a 10..40-point loop) and gauss_linking(_gradient).
  Each call is timed on its own (median of many), interleaved with a reference measured in
  the same run (one np.arctan2 on 16 elements) and with the general path (fast paths
  switched off), and reported as ratios too, since the machine is shared and loaded.
Reports the median of repeated runs (wall clock and process CPU time; the CPU time is the
better figure on a shared machine).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import contextlib  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy import integrate  # noqa: E402

from topo_drake.invariants import (  # noqa: E402  # noqa: E402
    gauss_linking,
    gauss_linking_gradient,
    gauss_linking_many,
    linking,
    plane_basis,
    projected,
    projected_winding,
    winding,
    winding_number,
    winding_number_gradient,
)


def timed(fn, repeats: int):
    """(median wall s, median CPU s, last result) over ``repeats`` calls after one warm-up."""
    out = fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu)), out


def linked_polygons(n: int, seed: int = 0):
    """Two linked closed n-gons (a noisy Hopf link), float64 (n, 3) each, metres."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    a = np.stack([np.cos(t), np.sin(t), np.zeros(n)], axis=1) * 0.05
    b = np.stack([0.05 - 0.05 * np.cos(t), np.zeros(n), 0.05 * np.sin(t)], axis=1)
    return a + rng.normal(scale=1e-4, size=a.shape), b + rng.normal(scale=1e-4, size=b.shape)


def quadrature_pairs(a, b, n_pairs: int):
    """Reference: dblquad of the Gauss integrand over the first n_pairs segment pairs."""
    total = 0.0
    m = len(b)
    for k in range(n_pairs):
        i, j = divmod(k, m)
        p0, p1 = a[i], a[(i + 1) % len(a)]
        q0, q1 = b[j], b[(j + 1) % m]
        s, t = p1 - p0, q1 - q0
        c = np.cross(s, t)

        def f(v, u, p0=p0, q0=q0, s=s, t=t, c=c):
            d = (p0 + u * s) - (q0 + v * t)
            return float(d @ c) / float(np.sqrt(d @ d)) ** 3

        total += integrate.dblquad(f, 0.0, 1.0, 0.0, 1.0, epsabs=1e-10, epsrel=1e-10)[0]
    return total / (4 * np.pi)


_FAST_PATHS = ((winding, "winding_small"), (projected, "_projected_small"), (linking, "_normalized_small"))


@contextlib.contextmanager
def general_path():
    """Switch the small-input fast paths off (every call takes the general path)."""
    saved = {(module, name): getattr(module, name) for module, name in _FAST_PATHS}
    for module, name in saved:
        setattr(module, name, lambda *a, **k: None)
    try:
        yield
    finally:
        for (module, name), fn in saved.items():
            setattr(module, name, fn)


def per_call(fns: dict, rounds: int) -> dict:
    """Median seconds per call of each callable, each call timed on its own, all interleaved
    round by round (so load changes hit every case alike). A value (fn, True) runs fn with
    the fast paths off."""
    times = {k: [] for k in fns}
    clock = time.perf_counter
    for fn in fns.values():  # warm-up
        fn[0]() if isinstance(fn, tuple) else fn()
    for _ in range(rounds):
        for key, fn in fns.items():
            if isinstance(fn, tuple):
                with general_path():
                    t0 = clock()
                    fn[0]()
                    t1 = clock()
            else:
                t0 = clock()
                fn()
                t1 = clock()
            times[key].append(t1 - t0)
    return {k: float(np.median(v)) for k, v in times.items()}


def small_cases(seed: int = 0):
    """Controller- and pipeline-sized inputs: (name, callable, target seconds or None)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.2, 2.6, 8)
    finger = np.stack([0.03 + 0.04 * np.cos(t), 0.04 * np.sin(t), np.linspace(-0.01, 0.01, 8)], axis=1)
    curves = np.stack([finger, finger * [1.0, -1.0, 1.0]]) + rng.normal(scale=1e-3, size=(2, 8, 3))
    origin, normal = np.array([0.03, 0.0, 0.0]), np.array([0.1, 0.2, 1.0])
    normal /= np.linalg.norm(normal)
    basis = plane_basis(normal)
    uv = (curves - origin) @ basis.T
    loops = {}
    for m in (10, 25, 40):
        s = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
        loops[m] = np.stack([0.03 + 0.02 * np.cos(s), np.zeros(m), 0.02 * np.sin(s)], axis=1)
    what = "projected control curve"
    return [
        ("winding_number_gradient (2, 8, 2)", lambda: winding_number_gradient(uv, _what=what), 40e-6),
        ("winding_number (2, 8, 2)", lambda: winding_number(uv), None),
        (
            "projected_winding (2, 8, 3), basis, gradient",
            lambda: projected_winding(curves, origin, normal, basis, return_gradient=True),
            60e-6,
        ),
        ("projected_winding (2, 8, 3), no basis", lambda: projected_winding(curves, origin, normal), None),
        *[
            (
                f"gauss_linking_many (2, 8, 3) x loop {m}",
                lambda lp=lp: gauss_linking_many(curves, lp, closed_a=False, closed_b=True),
                None,
            )
            for m, lp in loops.items()
        ],
        ("gauss_linking (8, 3) x loop 25", lambda: gauss_linking(curves[0], loops[25], False, True), None),
        (
            "gauss_linking_gradient (8, 3) x loop 25",
            lambda: gauss_linking_gradient(curves[0], loops[25], False, True),
            None,
        ),
    ]


def small_rows(rounds: int):
    """Table rows of the small-input cases: fast path, general path, ratios, targets."""
    a16, b16 = np.random.default_rng(1).normal(size=(2, 16))
    cases = small_cases()
    fns = {"ref": lambda: np.arctan2(a16, b16)}
    for name, fn, _ in cases:
        fns[name] = fn
        fns[name + " [general]"] = (fn, True)
    med = per_call(fns, rounds)
    ref = med["ref"]
    rows = [
        (
            f"reference: one np.arctan2 on 16 elements ({rounds} calls)",
            f"{ref * 1e6:.2f} us",
            "-",
            "ratio 1",
            "-",
            "-",
        )
    ]
    for name, _, target in cases:
        fast, gen = med[name], med[name + " [general]"]
        met = "-" if target is None else ("yes" if fast <= target else "NO")
        rows.append(
            (
                name,
                f"{fast * 1e6:.1f} us",
                f"general {gen * 1e6:.1f} us",
                f"ratio {fast / ref:.1f} (general {gen / ref:.1f}; x{gen / fast:.1f})",
                "-" if target is None else f"<= {target * 1e6:.0f} us",
                met,
            )
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--points", type=int, default=2000, help="points per linked polygon")
    ap.add_argument("--quad-pairs", type=int, default=40, help="pairs for the quadrature reference")
    ap.add_argument("--small-rounds", type=int, default=3000, help="timed calls per small case")
    ap.add_argument("--small-only", action="store_true", help="only the small-input cases")
    args = ap.parse_args()

    rows = small_rows(args.small_rounds)
    if args.small_only:
        print_table(rows, args.repeats)
        return
    a, b = linked_polygons(args.points)
    pairs = len(a) * len(b)
    wall, cpu, lk = timed(lambda: gauss_linking(a, b, True, True), args.repeats)
    rate_wall, rate_cpu = pairs / wall, pairs / cpu
    rows.append(
        (
            f"gauss_linking, {len(a)} x {len(b)} segments (Lk = {lk:+.12f})",
            f"{wall * 1e3:.1f} ms",
            f"{cpu * 1e3:.1f} ms",
            f"{rate_cpu:.3g} pairs/s (wall {rate_wall:.3g})",
            ">= 1e7 pairs/s",
            "yes" if rate_cpu >= 1e7 else "NO",
        )
    )
    for n in (16, 128):  # small problems: per-call overhead
        sa, sb = linked_polygons(n, seed=1)
        w_s, c_s, _ = timed(lambda sa=sa, sb=sb: gauss_linking(sa, sb, True, True), args.repeats * 5)
        rows.append(
            (
                f"gauss_linking, {n} x {n} segments",
                f"{w_s * 1e3:.3f} ms",
                f"{c_s * 1e3:.3f} ms",
                f"{n * n / c_s:.3g} pairs/s",
                "-",
                "-",
            )
        )

    qa, qb = linked_polygons(40, seed=2)
    k = args.quad_pairs
    wq, cq, _ = timed(lambda: quadrature_pairs(qa, qb, k), max(1, args.repeats // 3))
    q_rate = k / cq
    rows.append(
        (
            f"reference: scipy dblquad, {k} segment pairs",
            f"{wq * 1e3:.1f} ms",
            f"{cq * 1e3:.1f} ms",
            f"{q_rate:.3g} pairs/s",
            "-",
            "-",
        )
    )
    rows.append(
        ("speed-up closed form / quadrature (per pair, CPU)", "", "", f"{rate_cpu / q_rate:.3g} x", "-", "-")
    )

    t = np.linspace(0.0, 40 * np.pi, 100_000)
    rr = 1.0 + 0.3 * np.sin(7 * t)
    curve = np.stack([rr * np.cos(t), rr * np.sin(t)], axis=1)
    ww, cw, w = timed(lambda: winding_number(curve, (0.0, 0.0)), args.repeats * 3)
    rows.append(
        (
            f"winding_number, 1e5-point polyline (w = {w:.6f})",
            f"{ww * 1e3:.2f} ms",
            f"{cw * 1e3:.2f} ms",
            "-",
            "<= 5 ms",
            "yes" if min(ww, cw) <= 5e-3 else "NO",
        )
    )

    print_table(rows, args.repeats)


def print_table(rows, repeats: int) -> None:
    head = ("case", "median wall", "median CPU", "throughput", "target", "met")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    line = "  ".join("-" * w for w in widths)
    print(
        f"topo_drake.invariants benchmark (1 thread, median of {repeats}+ runs, load average "
        f"{os.getloadavg()[0]:.2f}; small inputs: per-call wall-clock medians, with the general "
        "path's in the CPU column)"
    )
    print(line)
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    print(line)
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
    print(line)


if __name__ == "__main__":
    main()
