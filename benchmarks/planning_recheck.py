"""Independent re-check of every chair approach path (the target: "every returned
path is collision-free when re-checked at 2 mm resolution by an independent check").

Plans every graspable chair segment with ``planning.rrt_approach`` (as ``benchmarks/planning.py``)
and re-checks each returned path with ``tests/test_planning.py``'s ``IndependentCollisionCheck``:
trimesh hand primitives against the original object mesh (not Drake, not the convex pieces),
poses spaced so that no hand point moves more than 2 mm between them.

Usage: python benchmarks/planning_recheck.py [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "tests")]


def main(argv=None) -> int:
    from planning import chair_problem
    from test_planning import IndependentCollisionCheck

    from topo_drake.planning import configure_ompl_output, rrt_approach

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    configure_ompl_output(False)
    cloud, _, surface, system, targets = chair_problem(1.0, args.seed)
    check = IndependentCollisionCheck(system.scene, cloud.mesh, system.hand.open_u)
    t0 = time.perf_counter()
    results = [rrt_approach(system, tg, surface, seed=args.seed) for _, _, tg in targets]
    free = sum(check.path_free(r.path_poses) for r in results if r.ok)
    planned = sum(r.ok for r in results)
    print(
        f"chair, seed {args.seed}: {planned}/{len(results)} segments with a path; {free}/{planned} paths free under "
        f"the independent 2 mm re-check ({time.perf_counter() - t0:.0f} s)"
    )
    return 0 if free == planned else 1


if __name__ == "__main__":
    sys.exit(main())
