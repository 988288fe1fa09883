"""One grasp run of an experiment: the cloud's loops with the config's options, then
Procedure 1, recorded as a :class:`RunRecord`."""

from __future__ import annotations

import logging
import re
import time

from topo_drake import status
from topo_drake.errors import NoLoopsError
from topo_drake.experiments.config import ExperimentConfig
from topo_drake.experiments.records import RunRecord
from topo_drake.hands import get_hand

log = logging.getLogger(__name__)


def _loops_summary(loops_result) -> list[dict]:
    return [
        {
            "length": float(lp.length),
            "vertices": int(len(lp.vertices)),
            "inner_diameter": float(getattr(lp, "min_inner_diameter", float("nan"))),
            "graspable": bool(lp.graspable),
            "reason": lp.reason,
        }
        for lp in loops_result.loops
    ]


def find_cloud_loops(points, config: ExperimentConfig, min_diameter: float | None = None):
    """``topology.find_loops`` with the config's loops options: the hand-size filter is the
    config's min_diameter, else ``min_diameter``, else the hand's ``min_loop_diameter``."""
    # loaded when an experiment runs (the CLI imports this package at start to list them)
    from topo_drake.topology import find_loops

    md = config.min_diameter if config.min_diameter is not None else min_diameter
    if md is None:
        md = get_hand(config.hand).min_loop_diameter
    return find_loops(
        points, epsilon=config.epsilon, exact=config.exact, seed=config.seed, hand_min_diameter=md
    )


def grasp_run(
    label: str,
    name: str,
    scale: float,
    points,
    loops_result,
    mesh,
    approach: str,
    config: ExperimentConfig,
    decomposition=None,
    sampled: dict | None = None,
) -> RunRecord:
    """Procedure 1 on one cloud with the config's grasp options, as a RunRecord.

    Args:
        points: (N,3) m. loops_result: its LoopsResult. mesh: trimesh for the collision
            potential, or None for the filtered Delaunay boundary surface (the paper's real mug).
        decomposition: the collision pieces (``ConvexDecomposition``) when the caller has
            them (default: V-HACD of the collision mesh).
        sampled: how ``points`` were sampled from a built-in object (``input``, ``points``,
            ``noise``, ``scale``; the seed is the config's), recorded as the result's
            ``input_options`` so that ``topo-drake verify runs/<label>.json`` rebuilds the object;
            None for a cloud it cannot rebuild (a view with its shadow).
    A cloud without a graspable loop gives a record with zero start poses and the reason in
    ``note`` (an experiment reports it rather than failing).
    """
    # loaded when an experiment runs (the CLI imports this package at start to list them)
    from topo_drake.grasp import generate_grasp_hypotheses

    rec = RunRecord(
        label=label,
        object=name,
        scale=float(scale),
        approach=approach,
        n_points=len(points),
        epsilon=float(loops_result.epsilon),
        betti=[int(b) for b in loops_result.betti],
        loops=_loops_summary(loops_result),
        loops_result=loops_result,
        points=points,
        hand=config.hand,
    )
    status.say(
        f"{label}: {len(points)} points, {len(loops_result.graspable_loops)} graspable loop(s), "
        f"approach {approach}"
    )
    t0 = time.perf_counter()
    try:
        result = generate_grasp_hypotheses(
            points,
            loops_result,
            mesh=mesh,
            hand=config.hand,
            approach=approach,
            controller=config.controller,
            seed=config.seed,
            workers=config.workers,
            progress=config.progress,
            max_segment_length=config.segment(),
            stop_rule=config.stop_rule(),
            verify=config.verify,
            decomposition=decomposition,
        )
    except NoLoopsError as exc:
        rec.note = str(exc)
        rec.seconds = time.perf_counter() - t0
        return rec
    if sampled is not None:
        from topo_drake.scenario import scenario_for

        result.input_options = {
            **sampled,
            "seed": config.seed,
            "view": None,
            "epsilon": float(loops_result.epsilon),
            "hand": config.hand,
            "scenario": str(scenario_for(config.hand)),
        }
    s = result.summary()
    rec.result = result
    rec.start_poses, rec.rejected, rec.hypotheses = s["start_poses"], s["rejected"], s["hypotheses"]
    rec.max_gli = [float(h.max_gauss_linking) for h in result.hypotheses]
    rec.smoothed_gli = [float(h.gauss_linking_smoothed) for h in result.hypotheses]
    rec.tries = [int(h.tries) for h in result.hypotheses]
    rec.accepted_straight = s.get("accepted_straight")
    if "verified" in s:  # verification shares and GLI AUCs (topo_drake.verify.summary)
        rec.verification = {
            k: s[k]
            for k in ("verified", "caged", "held", "cage_held", "auc_caged", "auc_held", "auc_cage_held")
        }
    reasons: dict = {}
    for h in result.rejected:
        key = re.sub(r"[-+]?\d+\.\d+", "#", h.reason)
        reasons[key] = reasons.get(key, 0) + 1
    rec.rejected_reasons = reasons
    rec.seconds = time.perf_counter() - t0
    log.info(
        "%s: %d start poses, %d rejected, %d hypotheses in %.1f s",
        label,
        rec.start_poses,
        rec.rejected,
        rec.hypotheses,
        rec.seconds,
    )
    return rec
