"""Benchmark of the grasp pipeline: seconds per hypothesis and ``grasp OBJECT`` wall time,
this code against a reference commit, in the same run.

Each run is the real command line, ``python -m topo_drake.cli grasp OBJECT --workers W
--out DIR --no-figures --quiet`` (2100 points, sigma 3 mm, seed 0), in a child process whose
``PYTHONPATH`` is either this checkout or a temporary git worktree of the reference commit
(``--reference-commit``, default ``REFERENCE``); the two alternate within each repeat so that
a change of machine load hits both. Each code runs once untimed first (its numba kernels
compile into its own tree; the convex decomposition is cached on disk). Per object and code,
the medians over the repeats of:

- seconds per hypothesis (the median of the hypotheses' own ``seconds``: approach, control
  with its retries, auto-grasp) and CPU seconds per hypothesis (the command's CPU time, user
  + system of it and its workers, over the hypotheses: start-up included);
- the command's wall and CPU time; control iterations (median over the hypotheses);
- the quality: the share of hypotheses with GLI >= 1.0, the median GLI, the mean tries;

the ratio new / reference of the time figures, and whether the two codes wrote the same
grasps.json (every field but timings and provenance). The load average is printed before
and after each run (the machine may be shared: compare CPU seconds when it is loaded).
Targets: at most 0.15 s per hypothesis and ``grasp cup`` at most 3 s of wall time on 2
cores; the chair at most 25 s.

``--rules`` instead compares the two stop rules (``--stop-rule paper`` and ``converged``)
with this code.

Usage: python benchmarks/grasp.py [--objects cup] [--repeats 3] [--workers 2]
           [--reference-commit REF] [--rules]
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
from contextlib import contextmanager
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the commit the ratios are measured against: the grasp loop before its per-iteration trims
REFERENCE = "4898050"
RULES = ("paper", "converged")
TIMES = ("per_hypothesis", "cpu_per_hypothesis", "wall", "cpu")
#: keys of grasps.json that hold timings or the provenance (left out of the comparison)
TIMING_KEYS = {"seconds", "planning_seconds", "provenance"}


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run_cli(code: Path, obj: str, workers: int, out: Path, extra=()) -> dict:
    """One ``topo-drake grasp`` run of the code at ``code``: its figures from grasps.json."""
    cmd = [sys.executable, "-m", "topo_drake.cli", "grasp", obj, "--workers", str(workers)]
    cmd += ["--out", str(out), "--no-figures", "--quiet", *extra]
    env = dict(os.environ, PYTHONPATH=str(code))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=code, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    data = json.loads((out / "grasps.json").read_text())
    hyps = data["hypotheses"]
    g = np.array([h["max_gauss_linking"] for h in hyps], dtype=float)
    n = max(1, len(hyps))
    return {
        "hypotheses": len(hyps),
        "gli1": float(np.mean(g >= 1.0)) if len(g) else 0.0,
        "median_gli": float(np.median(g)) if len(g) else float("nan"),
        "tries": float(np.mean([h["tries"] for h in hyps])) if hyps else float("nan"),
        "iterations": float(np.median([h["iterations"] for h in hyps])) if hyps else float("nan"),
        "per_hypothesis": float(np.median([h["seconds"] for h in hyps])) if hyps else float("nan"),
        "cpu_per_hypothesis": cpu / n,
        "wall": wall,
        "cpu": cpu,
        "load": os.getloadavg()[0],
        "json": stripped(data),
    }


def stripped(data):
    """grasps.json without its timings and provenance (``TIMING_KEYS``), for comparison."""
    if isinstance(data, dict):
        return {k: stripped(v) for k, v in data.items() if k not in TIMING_KEYS}
    if isinstance(data, list):
        return [stripped(v) for v in data]
    return data


@contextmanager
def reference_tree(commit: str):
    """A temporary detached git worktree of ``commit`` (removed afterwards)."""
    tmp = Path(tempfile.mkdtemp(prefix="grasp-bench-ref-"))
    tree = tmp / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        yield tree
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)
        subprocess.run(["rm", "-rf", str(tmp)], check=False)


def medians(runs: list[dict]) -> dict:
    return {k: float(np.median([r[k] for r in runs])) for k in runs[0] if k != "json"}


def row(obj: str, name: str, m: dict, ratio: str) -> str:
    return (
        f"| {obj} | {name} | {m['hypotheses']:.0f} | {100 * m['gli1']:.0f} % | {m['median_gli']:.3f} | "
        f"{m['tries']:.2f} | {m['iterations']:.0f} | {m['per_hypothesis']:.3f} | "
        f"{m['cpu_per_hypothesis']:.3f} | {m['wall']:.1f} | {m['cpu']:.1f} | {m['load']:.1f} |{ratio}"
    )


HEADER = (
    "| object | {what} | hypotheses | GLI >= 1.0 | median GLI | mean tries | iterations | s per hypothesis "
    "| CPU s per hypothesis | wall s | CPU s | load | ratio s/hyp | ratio CPU/hyp | ratio wall | ratio CPU |"
)


def compare(objects, repeats: int, workers: int, codes: dict, extras: dict, what: str) -> None:
    """Alternate the named (code, extra options) over the repeats; print the table."""
    names = list(codes)
    table = []
    with tempfile.TemporaryDirectory() as tmp:
        for obj in objects:
            for name in names:  # untimed: numba kernels of that tree, V-HACD cache
                run_cli(codes[name], obj, workers, Path(tmp) / f"warm_{obj}_{name}", extras[name])
            runs = {name: [] for name in names}
            for r in range(repeats):
                for name in names:
                    out = Path(tmp) / f"{obj}_{name}_{r}"
                    res = run_cli(codes[name], obj, workers, out, extras[name])
                    runs[name].append(res)
                    shown = {k: round(v, 3) for k, v in res.items() if k != "json"}
                    print(
                        f"  {obj} {name} repeat {r}: {shown} (load now {load()})", file=sys.stderr, flush=True
                    )
            same = all(runs[names[0]][0]["json"] == x["json"] for n in names[1:] for x in runs[n])
            table.append((obj, {n: medians(runs[n]) for n in names}, same))
    print(f"load average after: {load()}")
    print(f"{repeats} repeats, {workers} workers, medians; ratio = {names[-1]} / {names[0]}, same repeats")
    print(HEADER.format(what=what))
    print("|---" * 16 + "|")
    for obj, med, same in table:
        base = med[names[0]]
        for name in names:
            m = med[name]
            ratio = (
                " 1 | 1 | 1 | 1 |" if name == names[0] else "".join(f" {m[k] / base[k]:.2f} |" for k in TIMES)
            )
            print(row(obj, name, m, ratio))
        print(f"{obj}: the same grasps.json (but timings) from {' and '.join(names)}: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="cup")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reference-commit", default=REFERENCE)
    ap.add_argument("--rules", action="store_true", help="compare the stop rules with this code instead")
    args = ap.parse_args()
    objects = [o.strip() for o in args.objects.split(",") if o.strip()]
    print(f"load average before: {load()} on {os.cpu_count()} CPUs", flush=True)
    if args.rules:
        codes = {rule: ROOT for rule in RULES}
        extras = {rule: ("--stop-rule", rule) for rule in RULES}
        compare(objects, args.repeats, args.workers, codes, extras, "rule")
        return
    with reference_tree(args.reference_commit) as ref:
        codes = {f"reference {args.reference_commit}": ref, "this code": ROOT}
        compare(objects, args.repeats, args.workers, codes, dict.fromkeys(codes, ()), "code")


if __name__ == "__main__":
    main()
