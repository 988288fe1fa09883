"""``real-mug`` (paper Fig. 10): the YCB 025_mug scan seen from one camera position (a
partial view of ~3200 points), scaled by 2.5 as the paper did, with the collision potential
taken from the filtered Delaunay mesh (as the paper) plus the view's shadow, the space the
camera could not see behind the seen surface (``topo_drake.shadow``); and the same view at
the mug's real size.

Every hypothesis's final hand is measured against the full YCB mesh (the object the camera
saw a part of): its deepest penetration (``topo_drake.penetration``). With ``--verify`` the
escape search and the hold tests run against the full mesh too (its own convex pieces and
mass), since that is the object a robot would hold."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL, PENETRATION_LIMIT
from topo_drake.experiments.config import QUICK, ExperimentConfig
from topo_drake.experiments.records import ExperimentResult
from topo_drake.experiments.runs import find_cloud_loops, grasp_run
from topo_drake.experiments.table import verify_columns
from topo_drake.io import load_points, view_noise

#: The paper's numbers (Sec. IV, Fig. 10), quoted beside ours in the report.
PAPER = {"points": 3213, "scale": 2.5, "loops": 1, "hypotheses": 13, "gli>=1.0": 9}
#: Camera of the real-mug view in the mug's real-size frame (m): 40 cm in front of the
#: handle (the handle ring lies in the x-z plane on +x), at handle height, so the hole is seen
#: through and the open top is not (one loop, as in the paper's Fig. 10).
MUG_CAMERA = (0.12, -0.40, 0.04)
MUG_SCALE = 2.5
MUG_POINTS = 3200  # visible points wanted (the paper's view has 3213)
MUG_NOISE = 0.001  # m at real size, depth noise added to the visible points (scaled with the mug)
#: The view's shadow reaches behind each seen point twice the width of the part of the view
#: the point belongs to (the handle is 1.5 times as deep as it is wide), at most the cloud's
#: largest extent, and starts the depth noise sigma in front of it (``shadow.ShadowParams``).
SHADOW_RATIO = 2.0


def partial_view(
    source: str, target_points: int, camera, scale: float, noise: float, seed: int, max_rounds: int = 4
):
    """A one-camera view of ``source`` with about ``target_points`` visible points.

    Samples the surface densely, keeps the points visible from ``camera`` (hidden point
    removal, ``io.load_points(view=...)``), and re-samples with a corrected count until the
    visible count is within 5 % of the target; then adds Gaussian depth noise ``noise`` (m)
    to the visible points (a camera sees the surface, then measures it with noise;
    ``io.view_noise``, as ``topo-drake grasp --view`` with ``--points`` the samples used).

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
    return cloud, view_noise(cloud.points, noise, seed), samples


def view_collision(points, loops, camera, noise: float, config: ExperimentConfig):
    """The collision pieces of a view: V-HACD of the filtered Delaunay surface, plus the
    shadow's pieces (``config.shadow``). points (N,3), camera (3,), noise sigma: m."""
    from topo_drake.scenario import load_scenario, scenario_for
    from topo_drake.shadow import ShadowParams, view_decomposition

    vhacd = load_scenario(scenario_for(config.hand)).object.vhacd
    params = ShadowParams(ratio=SHADOW_RATIO, margin=noise)
    return view_decomposition(points, loops.complex.boundary_surface(), camera, vhacd, params, config.shadow)


def check_against_mesh(r, true_mesh, config: ExperimentConfig) -> None:
    """Deepest penetration of each hypothesis's final hand into ``true_mesh`` (``r.penetration``)
    and, with ``config.verify``, its escape search and hold tests against that mesh."""
    from topo_drake.ranking import rank_hypotheses
    from topo_drake.scenario import load_scenario, scenario_for
    from topo_drake.verify.reference import check_against_reference
    from topo_drake.verify.summary import verdicts

    hyps = r.result.hypotheses
    scenario = load_scenario(scenario_for(config.hand))
    pen = check_against_reference(hyps, true_mesh, scenario, config.verify, config.workers or 1)
    r.penetration = [
        {"loop": h.loop, "segment": h.segment, "depth_mm": round(1000 * p.depth, 2), "link": p.link}
        for h, p in zip(hyps, pen)
    ]
    if config.verify is None or not hyps:
        return
    r.result.hypotheses = rank_hypotheses(hyps)
    s = r.result.summary()
    r.verification = {
        k: s[k] for k in ("verified", "caged", "held", "cage_held", "auc_caged", "auc_held", "auc_cage_held")
    }
    for name in ("caged", "held"):
        r.verification[f"n_{name}"] = sum(bool(verdicts(h.verification)[name]) for h in hyps)


def _penetration_columns(r) -> dict:
    depth = [p["depth_mm"] for p in r.penetration]
    over = sum(d > 1000 * PENETRATION_LIMIT for d in depth)
    return {
        f"pen. > {1000 * PENETRATION_LIMIT:g} mm": over if depth else "-",
        "max pen. (mm)": round(max(depth), 1) if depth else "-",
        "median pen. (mm)": round(float(np.median(depth)), 1) if depth else "-",
    }


def real_mug(config: ExperimentConfig | None = None) -> ExperimentResult:
    """Paper Fig. 10: the YCB mug from one camera, scaled by 2.5, and at its real size.

    Collision potential from the filtered Delaunay mesh (as the paper; mesh=None) and the
    view's shadow. At real size the handle is found but its hole is narrower than the hand;
    the run with the hand-size filter off shows what the hand then does with it.
    """
    from topo_drake.hands import get_hand
    from topo_drake.objects.library import get_mesh
    from topo_drake.planning.start import toward_camera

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
        loops = toward_camera(find_cloud_loops(pts, hc, min_diameter=md), get_hand(hc.hand), pts, camera)
        pieces = view_collision(pts, loops, camera, sigma * s, hc) if loops.graspable_loops else None
        r = grasp_run(label, "ycb_mug", s, pts, loops, None, approach, replace(hc, verify=None), pieces)
        true_mesh = get_mesh("ycb_mug")
        true_mesh.apply_scale(s)
        if r.result is not None:
            check_against_mesh(r, true_mesh, hc)
        r.note = (r.note + f" (samples before the view: {samples})").strip()
        runs.append(r)
        n = r.verification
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
                **_penetration_columns(r),
                **({"caged (n)": n["n_caged"], "held (n)": n["n_held"]} if n else {}),
                **verify_columns(r),
                "time (s)": round(r.seconds, 1),
            }
        )
    p = PAPER
    shadow = (
        f"plus the view's shadow (behind each seen point {SHADOW_RATIO:g} times the width of its part "
        "of the view, at most the cloud's extent, from the noise sigma in front of it)"
        if config.shadow
        else "only (no shadow: --no-shadow)"
    )
    notes = [
        f"paper: {p['points']} points, scaled by {p['scale']}, {p['loops']} loop, {p['hypotheses']} grasps, "
        f"{p['gli>=1.0']} of them with GLI >= 1.0.",
        f"view: camera at {tuple(MUG_CAMERA)} m (real-size frame, scaled with the mug), hidden point removal, "
        f"depth noise sigma {1000 * sigma:.1f} mm at real size; collision potential from the filtered "
        f"Delaunay mesh (the paper's choice) {shadow}.",
        "pen.: the deepest point of each final hand inside the full YCB mesh (1 mm sampling of the "
        f"hand's collision geometry); target: none deeper than {1000 * PENETRATION_LIMIT:g} mm.",
        "GLI columns here are counts of hypotheses.",
    ]
    if config.verify is not None:
        notes.append("verification (caged, held): against the full YCB mesh, its own convex pieces and mass.")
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
