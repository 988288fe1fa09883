"""``objects`` (paper Fig. 8, 9): chair, scissors, double torus, toy and cup at 2100 points
with sigma = 3 mm, for every approach mode (``straight``: the paper's obstruction test;
``rrt``: OMPL approach paths, when ``topo_drake.approaches.APPROACHES`` has it), beside the
paper's counts (loops 7, 2, 2, 1, 1; start poses 165, 15, 15, 38, 16)."""

from __future__ import annotations

import time

from topo_drake.experiments.config import QUICK, ExperimentConfig, available_approaches
from topo_drake.experiments.records import ExperimentResult
from topo_drake.experiments.runs import find_cloud_loops, grasp_run
from topo_drake.experiments.table import grasp_columns
from topo_drake.io import load_points

#: The paper's numbers (Sec. IV, Fig. 8, 9), quoted beside ours in the report.
PAPER = {
    "points": 2100,
    "noise": 0.003,
    "loops": {"chair": 7, "scissors": 2, "double_torus": 2, "toy": 1, "cup": 1},
    "start_poses": {"chair": 165, "scissors": 15, "double_torus": 15, "toy": 38, "cup": 16},
    "gli": "all objects but the toy: a large share of hypotheses with GLI > 1.0",
}
OBJECTS = ("chair", "scissors", "double_torus", "toy", "cup")
OBJECT_POINTS = 2100
OBJECT_NOISE = 0.003  # m


def objects_experiment(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 8 / 9: five objects at 2100 points, sigma 3 mm, for every approach mode."""
    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    names = QUICK["objects"] if config.quick else OBJECTS
    n = config.points or (QUICK["object_points"] if config.quick else OBJECT_POINTS)
    noise = OBJECT_NOISE if config.noise is None else config.noise
    approaches = config.approaches or available_approaches()
    runs, rows = [], []
    hands = config.hands
    for name in names:
        cloud = load_points(name, points=n, noise=noise, seed=config.seed)
        for hand in hands:
            hc = config.for_hand(hand)
            loops = find_cloud_loops(cloud.points, hc)
            for approach in approaches:
                label = f"{name}_{approach}" + (f"_{hand}" if len(hands) > 1 else "")
                sampled = {"input": name, "points": n, "noise": noise, "scale": 1.0}
                r = grasp_run(
                    label, name, 1.0, cloud.points, loops, cloud.mesh, approach, hc, sampled=sampled
                )
                runs.append(r)
                rows.append(
                    {
                        "object": name,
                        **({"hand": hand} if len(hands) > 1 else {}),
                        "approach": approach,
                        "loops (paper)": PAPER["loops"][name],
                        "loops": f"{r.graspable_loops}/{len(r.loops)}",
                        "start poses (paper)": PAPER["start_poses"][name],
                        **grasp_columns(r),
                    }
                )
                # the straight-line test's verdict on the same starts, beside "hypotheses"
                rows[-1]["straight-line OK"] = "-" if r.accepted_straight is None else r.accepted_straight
    notes = [
        f"paper: {PAPER['gli']}; the chair loses many start poses to obstruction.",
        "loops: graspable/found; start poses: generated (accepted + rejected), as the paper counts them.",
        f"controller {config.controller}, grasp targets every {100 * config.segment():.1f} cm along each loop "
        "(the paper used the loop's own segments).",
        "approach modes: "
        + ", ".join(approaches)
        + ("" if "rrt" in approaches else " (rrt: not available in this build)"),
    ]
    if config.quick:
        notes.append(
            "quick mode: two objects, fewer points and grasp targets; not comparable with the paper."
        )
    return ExperimentResult(
        "objects",
        "Five objects (paper Fig. 8 and 9)",
        runs,
        rows,
        PAPER,
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )
