"""``scale-sweep`` (paper Fig. 6, 7): the cup at 40 % .. 140 % in 20 % steps, ~1000 points,
no noise; per scale the loops, start poses generated and rejected, hypotheses and the
distribution of the max Gauss linking (GLI)."""

from __future__ import annotations

import time

from topo_drake.experiments.config import QUICK, ExperimentConfig
from topo_drake.experiments.records import ExperimentResult
from topo_drake.experiments.runs import find_cloud_loops, grasp_run
from topo_drake.experiments.table import grasp_columns
from topo_drake.hands import get_hand
from topo_drake.io import load_points

#: The paper's numbers (Sec. IV, Fig. 6, 7), quoted beside ours in the report.
PAPER = {
    "scales": [0.4, 0.6, 0.8, 1.0, 1.2, 1.4],
    "points": 1000,
    "noise": 0.0,
    "loops": 1,
    "start_poses": "11 (60 %) to 15 (100 % and 140 %)",
    "rejected": "6 to 8 per scale",
    "gli": "60 % fits the hand best; 140 %: one hypothesis with GLI > 1.0; 40 %: low GLI "
    "(the fingers do not fit through the handle)",
}
SCALES = (0.4, 0.6, 0.8, 1.0, 1.2, 1.4)
SWEEP_POINTS = 1000


def scale_sweep(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 6 / 7: the cup at 40 %..140 % (quick: 60 % and 140 %), ~1000 points, no noise.

    Every loop is tried (hand_min_diameter 0, as the paper did); the table's "inner diam."
    column shows what the hand-size filter (3 cm) would say.
    """
    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    scales = QUICK["scales"] if config.quick else SCALES
    n = config.points or (QUICK["sweep_points"] if config.quick else SWEEP_POINTS)
    noise = 0.0 if config.noise is None else config.noise
    approach = (config.approaches or ("straight",))[0]
    runs, rows = [], []
    hands = config.hands
    for s in scales:
        cloud = load_points("cup", points=n, noise=noise, seed=config.seed, scale=s)
        loops = find_cloud_loops(cloud.points, config, min_diameter=0.0)
        for hand in hands:
            label = f"cup_{round(100 * s):03d}" + (f"_{hand}" if len(hands) > 1 else "")
            sampled = {"input": "cup", "points": n, "noise": noise, "scale": s}
            r = grasp_run(
                label,
                "cup",
                s,
                cloud.points,
                loops,
                cloud.mesh,
                approach,
                config.for_hand(hand),
                sampled=sampled,
            )
            runs.append(r)
            diam = ", ".join(f"{1000 * lp['inner_diameter']:.0f}" for lp in r.loops) or "-"
            rows.append(
                {
                    "scale": f"{100 * s:.0f} %",
                    **({"hand": hand} if len(hands) > 1 else {}),
                    "points": r.n_points,
                    "edge limit (cm)": round(100 * r.epsilon, 2),
                    "loops": len(r.loops),
                    "inner diam. (mm)": diam,
                    **grasp_columns(r),
                }
            )
    notes = [
        f"paper: 1 loop at every scale; {PAPER['start_poses']} start poses generated, "
        f"{PAPER['rejected']} rejected; {PAPER['gli']}.",
        "every loop is tried (as the paper); the hand-size filter of `topo-drake grasp` rejects loops whose "
        "inner diameter is below "
        + ", ".join(f"{1000 * get_hand(h).min_loop_diameter:.0f} mm ({h})" for h in hands)
        + ".",
        f"approach {approach}, controller {config.controller}, grasp targets every {100 * config.segment():.1f} cm "
        "along the loop.",
    ]
    if config.quick:
        notes.append("quick mode: reduced scales, points and grasp targets; not comparable with the paper.")
    return ExperimentResult(
        "scale-sweep",
        "Cup scale sweep (paper Fig. 6 and 7)",
        runs,
        rows,
        PAPER,
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )
