"""The ``topo-drake pick`` command: parser and handler (registered by ``topo_drake.cli``)."""

from __future__ import annotations

import logging
import sys
import time

from topo_drake.arguments import positive_int, seed, whole
from topo_drake.cell.results import STAGES
from topo_drake.hands import get_hand
from topo_drake.report import atomic_path, check_writable, format_table, write_json

log = logging.getLogger("topo_drake")


def add_pick_parser(sub, parents) -> None:
    """Register ``pick`` on the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "pick",
        parents=parents,
        help="pick an object in the robot cell (camera, iiwa, physics)",
        description="Place the object on the table of a robot cell in a seeded stable pose, see it "
        "with a depth camera, find its loops and the hand's grasp hypotheses, check "
        "which the KUKA iiwa reaches (IK), plan (OMPL, Toppra) and execute the best in "
        "physics until one lifts the object. Exit 0: picked; 1: no attempt lifted it.",
    )
    p.add_argument("object", metavar="OBJECT", help="a built-in object name or a mesh file")
    p.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="cell scenario: a shipped name or a YAML file (default: the shipped cell of --hand, else cell)",
    )
    p.add_argument(
        "--hand",
        metavar="NAME",
        default=None,
        help="the hand on the arm: the shipped cell scenario that mounts it (barrett: cell, wsg: cell_wsg)",
    )
    p.add_argument(
        "--seed", type=seed, default=0, help="seed of the placement and every random choice (default 0)"
    )
    p.add_argument("--views", type=whole, default=1, help="depth cameras fused, 1 to 3 (default 1)")
    p.add_argument("--attempts", type=whole, default=3, help="executions in physics at most (default 3)")
    p.add_argument("--scale", type=float, default=1.0, help="scale the object (the paper's real mug: 2.5)")
    p.add_argument("--workers", type=positive_int, default=None, help="processes for the hand hypotheses")
    p.add_argument(
        "--json", metavar="PATH", help="write the scenario, seed, object pose, cloud and every attempt"
    )
    p.add_argument("--html", metavar="PATH", help="write a Meshcat recording of the best pick as HTML")
    p.set_defaults(func=cmd_pick)


def pick_rows(result) -> list[dict]:
    """The summary table: counts, then seconds per stage."""
    c = result.counts()
    row = {k: c[k] for k in ("hypotheses", "reached", "reachable", "planned", "executed", "lifted")}
    for s in STAGES:
        row[f"{s} (s)"] = round(result.seconds.get(s, 0.0), 1)
    row["total (s)"] = round(result.seconds.get("total", 0.0), 1)
    return [row]


def cmd_pick(args) -> int:
    from topo_drake.cell.pick import pick  # loads pydrake

    for path, what in ((args.json, "JSON"), (args.html, "HTML recording")):
        if path:
            check_writable(path, what)
    meshcat = None
    if args.html:
        from pydrake.geometry import StartMeshcat

        if not args.verbose:  # Drake's own log lines (Meshcat's listening line) only with --verbose
            logging.getLogger("drake").setLevel(logging.WARNING)

        meshcat = StartMeshcat()
    t0 = time.perf_counter()
    from topo_drake.cell.scenario import cell_scenario_for  # loads pydrake

    if args.hand is not None:
        get_hand(args.hand)  # an unknown name lists the hands
    scenario = cell_scenario_for(args.hand, args.scenario)
    result = pick(
        args.object,
        scenario=scenario,
        seed=args.seed,
        views=args.views,
        attempts=args.attempts,
        scale=args.scale,
        meshcat=meshcat,
        progress=not args.quiet and sys.stderr.isatty(),
        workers=args.workers,
        html_path=args.html,
        verbose=args.verbose > 0,
    )
    if not args.quiet:
        print(
            f"{result.object}: seed {result.seed}, {result.cloud['points']} points from "
            f"{', '.join(result.views)}, {len(result.loops)} loops, "
            f"{sum(bool(lp['graspable']) for lp in result.loops)} graspable"
        )
        print(format_table(pick_rows(result)))
        if result.success:
            a = result.attempts[result.picked]
            print(
                f"picked: hypothesis {a.rank} (loop {a.loop}, segment {a.segment}, "
                f"GLI {a.max_gauss_linking:.2f}) "
                f"lifted the object {a.execution['lift']:.3f} m"
            )
        else:
            print("not picked: no executed attempt lifted the object")
    written = []
    if args.json:
        written.append(write_json(args.json, result.to_dict()))
    if args.html and result.html is not None:
        with atomic_path(args.html) as tmp:
            tmp.write_text(result.html)
        written.append(args.html)
    if written and not args.quiet:
        print("wrote " + ", ".join(str(p) for p in written))
    log.info("done in %.2f s", time.perf_counter() - t0)
    return 0 if result.success else 1
