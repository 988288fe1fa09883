"""Rows of the batch tables (``dataset.OBJECT_SCHEMA``, ``HYPOTHESIS_SCHEMA``) and the
grasps.json of one run, from what the tasks returned."""

from __future__ import annotations

import datetime
import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from topo_drake import __version__


def options_digest(opts, scenario) -> tuple[str, str]:
    """(sha256, JSON text) of the batch options; the scenario enters by its content."""
    data = asdict(opts)
    data["scenario"] = scenario.to_dict()
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest(), text


def _vec(v) -> list | None:
    return None if v is None or len(v) == 0 else [float(x) for x in np.ravel(v)]


def _verdicts(v: dict | None) -> dict:
    v = v or {}
    esc, hold, cage = v.get("escape") or {}, v.get("hold") or {}, v.get("cage_hold") or {}
    return {
        "escape_found": esc.get("found"),
        "escape_path_length": esc.get("path_length"),
        "escape_seconds": esc.get("seconds"),
        "held": hold.get("held"),
        "firm": hold.get("firm"),
        "hold_max_displacement": hold.get("max_displacement"),
        "cage_held": cage.get("held"),
        "cage_firm": cage.get("firm"),
        "cage_max_displacement": cage.get("max_displacement"),
    }


def hypothesis_row(job, seed: int, options_sha: str, res: dict) -> dict:
    """One HYPOTHESIS_SCHEMA row from a ``tasks.grasp_item`` result."""
    h = res["hypothesis"]
    t = h.target
    row = {
        "object_id": job.object_id,
        "seed": seed,
        "input_sha256": job.input_sha256,
        "options_sha256": options_sha,
        "loop": h.loop,
        "segment": h.segment,
        "accepted": h.accepted,
        "reason": h.reason,
        "approach": h.approach,
        "start_kind": h.start_kind,
        "straight_line_accepted": h.straight_line_accepted,
        "target_M": _vec(t.get("M")),
        "target_T": _vec(t.get("T")),
        "target_V1": _vec(t.get("V1")),
        "target_V2": _vec(t.get("V2")),
        "start_pose": _vec(h.start_pose),
        "pose": _vec(h.pose),
        "u": _vec(h.u),
        "joints": _vec(res["joints"]),
        "gauss_linking": _vec(h.gauss_linking),
        "max_gauss_linking": h.max_gauss_linking if h.accepted else None,
        "min_distance": h.min_distance if h.accepted else None,
        "windings": _vec(h.windings),
        "iterations": h.iterations,
        "stop": h.stop,
        "autograsp_travel": (h.autograsp or {}).get("travel"),
        "planning_seconds": h.planning_seconds,
        "hypothesis_seconds": h.seconds,
        "verify_seconds": res.get("verify_seconds"),
        "worker": res["worker"],
        "version": __version__,
    }
    row.update(_verdicts(res.get("verification")))
    return row


def _share(values) -> float | None:
    values = [bool(v) for v in values if v is not None]
    return float(np.mean(values)) if values else None


def object_row(
    job,
    seed: int,
    options_sha: str,
    options_text: str,
    meta: dict,
    results: list[dict],
    status: str,
    error: str,
    opts,
    grasps_json: str,
    summary: dict | None,
    wall_seconds: float,
) -> dict:
    """One OBJECT_SCHEMA row of a run."""
    loops = meta.get("loops") if meta else None
    betti = [int(b) for b in loops.betti] if loops is not None else None
    b1 = betti[1] if betti else None
    s = summary or {}
    verdicts = [_verdicts(r.get("verification")) for r in results if r["hypothesis"].accepted]
    sec = (meta or {}).get("seconds", {})
    return {
        "object_id": job.object_id,
        "seed": seed,
        "source": job.source,
        "family": job.family,
        "input_sha256": job.input_sha256,
        "options_sha256": options_sha,
        "options": options_text,
        "status": status,
        "error": error,
        "expected_b1": job.expected_b1,
        "betti": betti,
        "b1": b1,
        "b1_matches": None if job.expected_b1 is None or b1 is None else b1 == job.expected_b1,
        "loops": len(loops.loops) if loops is not None else None,
        "graspable_loops": sum(lp.graspable for lp in loops.loops) if loops is not None else None,
        "loop_lengths": [float(lp.length) for lp in loops.loops] if loops is not None else None,
        "epsilon": float(loops.epsilon) if loops is not None else None,
        "epsilon_mode": loops.epsilon_mode if loops is not None else None,
        "points": (meta or {}).get("points"),
        "start_poses": s.get("start_poses", 0),
        "hypotheses": s.get("hypotheses", 0),
        "rejected": s.get("rejected", 0),
        "gli_ge_075": s.get("gli>=0.75"),
        "gli_ge_1": s.get("gli>=1.0"),
        "median_gli": s.get("median_gli"),
        "caged": _share(None if v["escape_found"] is None else not v["escape_found"] for v in verdicts)
        if opts.verify
        else None,
        "held": _share(v["held"] for v in verdicts) if opts.verify else None,
        "cage_held": _share(v["cage_held"] for v in verdicts) if opts.verify else None,
        "hand": opts.hand,
        "joint_names": (meta or {}).get("joint_names") or None,
        "grasps_json": grasps_json,
        "load_seconds": sec.get("load"),
        "loops_seconds": sec.get("loops"),
        "setup_seconds": sec.get("setup"),
        "hypotheses_seconds": float(sum(r["hypothesis"].seconds for r in results)),
        "wall_seconds": wall_seconds,
        "finished_at": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "version": __version__,
    }


def grasps_data(job, seed: int, meta: dict, results: list[dict], opts, wall_seconds: float):
    """(grasps.json data, GraspResult summary) of a run, as ``topo-drake grasp`` writes them,
    with the ``input_options`` that ``topo-drake verify`` rebuilds the object from (a built-in
    name or the input's path as the batch was given it)."""
    from topo_drake.hypotheses import GraspResult
    from topo_drake.scenario import scenario_for

    hyps = sorted((r for r in results), key=lambda r: (r["hypothesis"].loop, r["hypothesis"].segment))
    accepted = [r for r in hyps if r["hypothesis"].accepted]
    result = GraspResult(
        loops=meta["loops"],
        hypotheses=[r["hypothesis"] for r in accepted],
        rejected=[r["hypothesis"] for r in hyps if not r["hypothesis"].accepted],
        approach=opts.approach,
        controller=opts.controller,
        hand=opts.hand,
        seconds={
            "setup": meta["seconds"].get("setup", 0.0),
            "hypotheses": float(sum(r["hypothesis"].seconds for r in hyps)),
            "total": wall_seconds,
            "workers": len({r["worker"] for r in hyps}),
        },
    )
    data = result.to_dict()
    if meta.get("complex") is not None:
        data["complex"] = meta["complex"]
    if opts.verify:
        for d, r in zip(data["hypotheses"], accepted):
            d["verification"] = r["verification"]
    data.update({"input": job.source, "object_id": job.object_id, "seed": seed})
    source = str(scenario_for(opts.hand, opts.scenario))
    if Path(source).is_file():
        source = str(Path(source).resolve())
    data["input_options"] = {
        "input": job.source,
        "points": opts.points,
        "noise": opts.noise,
        "seed": seed,
        "view": None,
        "scale": 1.0,
        "epsilon": float(meta["loops"].epsilon),
        "hand": opts.hand,
        "scenario": source,
    }
    return data, result.summary()
