"""``real-mug`` (paper Fig. 10): the YCB 025_mug scan seen from one camera position (a
partial view of ~3200 points), scaled by 2.5 as the paper did, with the collision potential
taken from the filtered Delaunay mesh (as the paper); and the same view at the mug's real
size."""

from __future__ import annotations

import time

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL
from topo_drake.experiments.config import QUICK, ExperimentConfig
from topo_drake.experiments.records import ExperimentResult
from topo_drake.experiments.runs import find_cloud_loops, grasp_run
from topo_drake.experiments.table import verify_columns
from topo_drake.io import load_points

#: The paper's numbers (Sec. IV, Fig. 10), quoted beside ours in the report.
PAPER = {"points": 3213, "scale": 2.5, "loops": 1, "hypotheses": 13, "gli>=1.0": 9}
#: Camera of the real-mug view in the mug's real-size frame (m): 40 cm in front of the
#: handle (the handle ring lies in the x-z plane on +x), at handle height, so the hole is seen
#: through and the open top is not (one loop, as in the paper's Fig. 10).
MUG_CAMERA = (0.12, -0.40, 0.04)
MUG_SCALE = 2.5
MUG_POINTS = 3200  # visible points wanted (the paper's view has 3213)
MUG_NOISE = 0.001  # m at real size, depth noise added to the visible points (scaled with the mug)


def partial_view(
    source: str, target_points: int, camera, scale: float, noise: float, seed: int, max_rounds: int = 4
):
    """A one-camera view of ``source`` with about ``target_points`` visible points.

    Samples the surface densely, keeps the points visible from ``camera`` (hidden point
    removal, ``io.load_points(view=...)``), and re-samples with a corrected count until the
    visible count is within 5 % of the target; then adds Gaussian depth noise ``noise`` (m)
    to the visible points (a camera sees the surface, then measures it with noise).

    Returns:
        (PointCloud of the noise-free view, points (M,3) with noise, samples used).
    """
    samples = 5 * target_points
    for _ in range(max_rounds):
        cloud = load_points(source, points=samples, noise=0.0, seed=seed, view=camera, scale=scale)
        m = len(cloud.points)
        if abs(m - target_points) <= 0.05 * target_points:
            break
        samples = int(round(samples * target_points / max(m, 1)))
    rng = np.random.default_rng(seed + 1)
    pts = cloud.points + rng.normal(0.0, noise, size=cloud.points.shape) if noise > 0 else cloud.points.copy()
    return cloud, pts, samples


def real_mug(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 10: the YCB mug from one camera, scaled by 2.5, and at its real size.

    Collision potential from the filtered Delaunay mesh (as the paper; mesh=None). At real
    size the handle is found but its hole is narrower than the hand; the run with the
    hand-size filter off shows what the hand then does with it.
    """
    config = config or ExperimentConfig()
    t0 = time.perf_counter()
    target = config.points or (QUICK["mug_points"] if config.quick else MUG_POINTS)
    sigma = MUG_NOISE if config.noise is None else config.noise
    approach = (config.approaches or ("straight",))[0]
    runs, rows = [], []
    cases = [("mug_x2.5", MUG_SCALE, None), ("mug_real_size", 1.0, None)]
    if not config.quick:
        cases.append(("mug_real_size_no_filter", 1.0, 0.0))
    hands = config.hands
    for (label, s, md), hand in ((c, h) for h in hands for c in cases):
        hc = config.for_hand(hand)
        label = label + (f"_{hand}" if len(hands) > 1 else "")
        camera = s * np.asarray(MUG_CAMERA)
        _, pts, samples = partial_view("ycb_mug", target, camera, s, sigma * s, config.seed)
        loops = find_cloud_loops(pts, hc, min_diameter=md)
        r = grasp_run(label, "ycb_mug", s, pts, loops, None, approach, hc)
        r.note = (r.note + f" (samples before the view: {samples})").strip()
        runs.append(r)
        rows.append(
            {
                "run": label,
                **({"hand": hand} if len(hands) > 1 else {}),
                "scale": s,
                "hand filter": "off" if md == 0.0 else "on",
                "points": r.n_points,
                "edge limit (cm)": round(100 * r.epsilon, 2),
                "loops": f"{r.graspable_loops}/{len(r.loops)}",
                "inner diam. (mm)": ", ".join(f"{1000 * lp['inner_diameter']:.0f}" for lp in r.loops) or "-",
                "start poses": r.start_poses,
                "rejected": r.rejected,
                "hypotheses": r.hypotheses,
                f"GLI>={GLI_LINKED}": r.gli_count(GLI_LINKED),
                f"GLI>={GLI_PARTIAL}": r.gli_count(GLI_PARTIAL),
                "median GLI": r.median_gli(),
                **verify_columns(r),
                "time (s)": round(r.seconds, 1),
            }
        )
    p = PAPER
    notes = [
        f"paper: {p['points']} points, scaled by {p['scale']}, {p['loops']} loop, {p['hypotheses']} grasps, "
        f"{p['gli>=1.0']} of them with GLI >= 1.0.",
        f"view: camera at {tuple(MUG_CAMERA)} m (real-size frame, scaled with the mug), hidden point removal, "
        f"depth noise sigma {1000 * sigma:.1f} mm at real size; collision potential from the filtered "
        "Delaunay mesh (the paper's choice).",
        "GLI columns here are counts of hypotheses.",
    ]
    for r in runs:
        if r.note:
            notes.append(f"{r.label}: {r.note}")
    if config.quick:
        notes.append(
            "quick mode: fewer visible points and grasp targets, no run without the hand filter; "
            "not comparable with the paper."
        )
    return ExperimentResult(
        "real-mug",
        "Real mug scan, one camera (paper Fig. 10)",
        runs,
        rows,
        PAPER,
        config.to_dict(),
        notes,
        seconds=time.perf_counter() - t0,
    )
