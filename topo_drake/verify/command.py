"""The ``verify`` command and the ``--verify`` options of ``grasp``.

A grasps.json written by ``topo-drake grasp`` records its object (``input_options``: the
input, the sampling options, the edge limit, the hand and scenario), so ``topo-drake verify
GRASPS_JSON`` rebuilds the same collision mesh and verifies every hypothesis. Bad input (not
a grasps file, a missing object, no hypotheses) is a ``TopoDrakeError``: one line, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from topo_drake.arguments import escape_budget
from topo_drake.errors import InputError, ParameterError
from topo_drake.verify.escape import DEFAULT_BUDGET, PLANNERS


def add_verify_options(p: argparse.ArgumentParser, flag: bool = False) -> None:
    """The escape-search options (and ``--verify`` itself when ``flag``)."""
    g = p.add_argument_group("verify")
    if flag:
        g.add_argument(
            "--verify",
            action="store_true",
            help="verify every hypothesis: an escape search (caged?) and hold tests "
            "(held at friction 0.5? at 0.05?)",
        )
    g.add_argument(
        "--escape-budget",
        type=escape_budget,
        default=DEFAULT_BUDGET,
        metavar="S",
        help=f"CPU seconds of escape search per hypothesis (default {DEFAULT_BUDGET:g})",
    )
    g.add_argument(
        "--escape-planner",
        choices=PLANNERS,
        default=PLANNERS[0],
        help=f"OMPL planner of the escape search (default {PLANNERS[0]})",
    )


def options_from_args(args, seed: int | None = None):
    """VerifyOptions from the parsed options; the seed: ``seed``, else ``--seed``, else 0."""
    from topo_drake.verify.verifier import VerifyOptions

    if seed is None:
        seed = int(getattr(args, "seed", 0) or 0)
    return VerifyOptions(escape_budget=args.escape_budget, planner=args.escape_planner, seed=seed)


def input_options(args, loops_result, hand: str, scenario: str | None = None) -> dict:
    """What ``verify`` needs to rebuild the object of a ``grasp`` run (into grasps.json);
    scenario None: the hand's own."""
    from topo_drake.scenario import scenario_for

    scenario = str(scenario_for(hand, scenario))
    return {
        "input": str(args.input),
        "points": args.points,
        "noise": args.noise,
        "seed": args.seed,
        "view": args.view,
        "scale": args.scale,
        "epsilon": float(loops_result.epsilon),
        "hand": hand,
        "scenario": scenario,
    }


def verification_rows(summary: dict) -> list[dict]:
    """The verification table (one row) of a summary with verification shares."""
    from topo_drake.verify.summary import summary_row

    return [summary_row(summary)]


def add_verify_parser(sub, parents) -> None:
    """Register ``topo-drake verify``."""
    p = sub.add_parser(
        "verify",
        parents=parents,
        help="verify the hypotheses of a saved grasps.json",
        description="Escape search and hold tests of every hypothesis of a grasps.json "
        "written by 'topo-drake grasp'; the object is rebuilt from what the "
        "file records.",
    )
    p.add_argument("grasps_json", metavar="GRASPS_JSON", help="a grasps.json written by topo-drake grasp")
    add_verify_options(p)
    o = p.add_argument_group("output")
    o.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: the available cores)"
    )
    o.add_argument(
        "--json",
        metavar="PATH",
        default=None,
        help="write the verified grasps here (default: verified.json beside GRASPS_JSON)",
    )
    o.add_argument(
        "--html",
        metavar="PATH",
        help="write an HTML replay (Meshcat recording) of the hold test of the best grasp",
    )
    p.set_defaults(func=cmd_verify)


def read_grasps(path) -> dict:
    """The grasps file at ``path``, checked: InputError for a missing or unreadable file, a file
    that is not a grasps.json, or one without hypotheses."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"grasps file {path} does not exist")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path} is not a grasps file (not JSON: {str(exc).splitlines()[0]})") from None
    hyps = data.get("hypotheses") if isinstance(data, dict) else None
    if not isinstance(hyps, list):
        raise InputError(
            f"{path} is not a grasps file (no 'hypotheses' list; write one with topo-drake grasp)"
        )
    if not hyps:
        raise InputError(f"{path} has no grasp hypotheses to verify")
    for k, h in enumerate(hyps):
        ok = (
            isinstance(h, dict)
            and isinstance(h.get("pose"), list)
            and len(h["pose"]) == 7
            and isinstance(h.get("u"), list)
            and len(h["u"]) > 0
        )
        if not ok:
            raise InputError(f"{path} is not a grasps file (hypothesis {k} has no final pose and u)")
    if not isinstance(data.get("input_options"), dict) or "input" not in data["input_options"]:
        raise InputError(
            f"{path} does not record its object (no 'input_options'); write it again with topo-drake grasp"
        )
    return data


def load_object(data: dict, grasps_path="grasps file"):
    """(collision mesh, convex decomposition, scenario) of a grasps file's object.

    Grasps planned from a view are verified as ``grasp --verify`` verifies them
    (``verify.reference``): against the object's full mesh when it is known, else the seen
    surface, in the finer pieces of the scenario's ``object.reference_vhacd``; other grasps
    against the pieces they were planned with (``object.vhacd``)."""
    from topo_drake.collision import convex_decomposition
    from topo_drake.io import load_points, parse_view
    from topo_drake.scenario import load_scenario, scenario_for
    from topo_drake.topology import filtered_delaunay

    o = data["input_options"]
    view = parse_view(o["view"]) if o.get("view") else None
    try:
        cloud = load_points(
            o["input"],
            points=o.get("points"),
            noise=o.get("noise"),
            seed=int(o.get("seed", 0)),
            view=view,
            scale=float(o.get("scale", 1.0)),
        )
    except InputError as exc:
        raise InputError(f"the object of {grasps_path} is missing: {exc}") from None
    scenario = o.get("scenario") or scenario_for(o.get("hand") or "barrett")
    mesh = cloud.mesh
    if mesh is None:
        mesh = filtered_delaunay(cloud.points, float(o["epsilon"])).boundary_surface()
    parts = load_scenario(scenario).object
    return (
        mesh,
        convex_decomposition(mesh, parts.reference_vhacd if view is not None else parts.vhacd),
        scenario,
    )


def cmd_verify(args) -> int:
    """``topo-drake verify GRASPS_JSON``."""
    from topo_drake.ranking import best_summary, rank_hypotheses
    from topo_drake.report import check_writable, format_table, write_json
    from topo_drake.verify.summary import verification_summary
    from topo_drake.verify.verifier import verify_hypotheses
    from topo_drake.workers import default_workers

    src = Path(args.grasps_json)
    out = Path(args.json) if args.json else src.with_name("verified.json")
    check_writable(out, "JSON")
    if args.html:
        check_writable(args.html, "HTML replay")
    if args.workers is not None and args.workers <= 0:
        raise ParameterError(f"--workers must be a positive whole number, got {args.workers}")
    data = read_grasps(src)
    options = options_from_args(args, seed=int(data["input_options"].get("seed") or 0))
    mesh, decomposition, scenario = load_object(data, src)
    hyps = data["hypotheses"]
    results = verify_hypotheses(
        hyps,
        mesh,
        decomposition,
        scenario,
        options,
        workers=args.workers or default_workers(),
        progress=not args.quiet and sys.stderr.isatty(),
    )
    for h, v in zip(hyps, results):
        h["verification"] = v
    hyps = data["hypotheses"] = rank_hypotheses(hyps)  # verdicts first now that they exist
    summary = verification_summary(hyps)
    summary["best"] = best_summary(hyps[0]) if hyps else None
    data.setdefault("summary", {}).update(summary)
    data["verify_options"] = options.to_dict()
    if not args.quiet:
        print(
            f"{data['input_options']['input']}: {len(hyps)} hypotheses verified "
            f"(escape budget {options.escape_budget:g} s, {options.planner})"
        )
        print(format_table(verification_rows(summary)))
    written = [write_json(out, data)]
    if args.html:
        from topo_drake.verify.replay import write_hold_replay

        best = hyps[0]
        written.append(
            write_hold_replay(mesh, decomposition, best, args.html, scenario=scenario, options=options)
        )
    if not args.quiet:
        print("wrote " + ", ".join(str(p) for p in written))
    return 0
