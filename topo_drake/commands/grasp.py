"""``topo-drake grasp``: Procedure 1 on one input, its summary table and output folder."""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import replace

from topo_drake import interrupts, status
from topo_drake.arguments import positive_int
from topo_drake.commands.inputs import find_input_loops, load_input, output_transaction
from topo_drake.commands.options import (
    add_grasp_arguments,
    add_input_arguments,
    add_loops_arguments,
    configure_logging,
    say,
)
from topo_drake.constants import GLI_PARTIAL, GLI_THRESHOLDS
from topo_drake.hands import get_hand
from topo_drake.provenance import provenance
from topo_drake.ranking import RANKED_VERDICTS
from topo_drake.report import format_table, save_figure, write_json
from topo_drake.retry import DEFAULT_TRIES
from topo_drake.verify import command as verify_cmd
from topo_drake.verify.command import add_verify_options

log = logging.getLogger("topo_drake")


def add_grasp_parser(sub, parents) -> None:
    """Register ``grasp`` on the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "grasp",
        parents=parents,
        help="grasp hypotheses around every graspable loop",
        description="Procedure 1 of the paper: for every segment of every graspable loop, a start "
        "pose, an approach, control in topology coordinates, auto-grasp, and the Gauss "
        "linking score.",
    )
    add_input_arguments(p)
    add_loops_arguments(p)
    add_grasp_arguments(p)
    p.add_argument(
        "--tries",
        type=positive_int,
        default=DEFAULT_TRIES,
        metavar="N",
        help=f"controller runs per hypothesis at most: a grasp that does not link (GLI < 1) is run "
        f"again from other collision-free starts (rrt approach only; default {DEFAULT_TRIES}, 1: no retry)",
    )
    add_verify_options(p, flag=True)
    p.add_argument(
        "--no-shadow",
        action="store_true",
        help="with --view: plan against the seen surface only, not also the space behind it the "
        "camera could not see (the view's shadow)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="FILE|NAME",
        help="the scenario: a YAML file or a built-in name (default: the hand's, else barrett): "
        "hand model directives, collision, controller, stop rule and planner settings",
    )
    o = p.add_argument_group("output")
    o.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="write grasps.json and the figures here (default results/grasp/<input name>)",
    )
    o.add_argument("--json", metavar="PATH", help="also write the JSON to this path")
    o.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    o.add_argument(
        "--top",
        type=positive_int,
        default=None,
        metavar="K",
        help="keep the K best hypotheses in grasps.json (ranked by verification verdicts when run, "
        "then GLI, then clearance; default: all)",
    )
    o.add_argument(
        "--meshcat", action="store_true", help="show the scene in Meshcat (off by default: headless)"
    )
    o.add_argument(
        "--html",
        metavar="PATH",
        help="write a self-contained HTML 3-D replay (Meshcat recording) of the best grasp",
    )
    p.set_defaults(func=cmd_grasp)


def grasp_summary_rows(result) -> list[dict]:
    """The summary table of ``topo-drake grasp``: starts accepted by the straight-line test and
    by RRT side by side, hypotheses and their Gauss-linking shares, and the best grasp's
    numbers (rank 1: its loop and segment, GLI, clearance and, when verified, verdicts)."""
    s = result.summary()
    rrt = "-" if s["accepted_rrt"] is None else s["accepted_rrt"]
    best = s["best"] or {}
    shown = {}
    if best:
        shown = {
            "best (loop/segment)": f"{best['loop']}/{best['segment']}",
            "best GLI": f"{best['max_gauss_linking']:.3g}",
            "best clearance (mm)": f"{1000 * best['min_distance']:.1f}",
        }
        shown.update({f"best {k}": "yes" if best[k] else "no" for k in RANKED_VERDICTS if k in best})
    return [
        {
            "loops": f"{s['graspable_loops']}/{s['loops']}",
            "start poses": s["start_poses"],
            "accepted (straight)": s["accepted_straight"],
            "accepted (rrt)": rrt,
            "rejected": s["rejected"],
            "hypotheses": s["hypotheses"],
            **{f"GLI>={t}": f"{100 * s[f'gli>={t}']:.0f} %" for t in GLI_THRESHOLDS},
            "median GLI": s["median_gli"],
            "retried (mean tries)": f"{s['retried']} ({s['mean_tries']:.2f})" if s["hypotheses"] else "-",
            "time (s)": s["seconds"],
            **shown,
        }
    ]


def write_grasp_outputs(
    result, points, out_dir, figures: bool = True, provenance: dict | None = None
) -> list:
    """grasps.json (with ``provenance`` when given) and the figures (start poses, final grasps,
    GLI box plot) into out_dir."""
    from topo_drake import figures as fig  # loads pydrake and matplotlib

    data = result.to_dict()
    if provenance is not None:
        data["provenance"] = provenance
    written = [write_json(out_dir / "grasps.json", data)]
    if figures:
        name = lambda f: out_dir / f  # noqa: E731
        written.append(save_figure(fig.plot_start_poses(result, points), name("start_poses.png")))
        written.append(save_figure(fig.plot_grasps(result, points), name("grasps.png")))
        written.append(
            save_figure(fig.plot_grasps(result, points, min_gli=GLI_PARTIAL), name("grasps_gli075.png"))
        )
        gli = [h.max_gauss_linking for h in result.hypotheses]
        written.append(save_figure(fig.plot_gli_boxplot({"hypotheses": gli}), name("gli_boxplot.png")))
    return written


def cmd_grasp(args) -> int:
    with output_transaction(args) as tx:
        return _grasp(args, tx)


def _grasp(args, tx) -> int:
    from pathlib import Path

    out_dir = Path(args.out) if args.out else Path("results") / "grasp" / Path(str(args.input)).stem
    from topo_drake.scenario import load_scenario, scenario_for  # loads pydrake

    scenario = load_scenario(scenario_for(args.hand, args.scenario))
    if args.stop_rule is not None:
        scenario = replace(scenario, stop_rule=replace(scenario.stop_rule, kind=args.stop_rule))
    hand = get_hand(args.hand if args.hand is not None else scenario.hand)
    args.hand = hand.name  # the hand the run uses, for the loop limits and the provenance
    json_path = tx.add_file(args.json, "JSON") if args.json else None
    html_path = tx.add_file(args.html, "HTML replay") if args.html else None
    staged = tx.add_folder(out_dir)
    t0 = time.perf_counter()
    cloud = load_input(args, hand)
    result_loops = find_input_loops(args, cloud, hand)
    for line in result_loops.summary_lines():
        log.info(line)
    from topo_drake.grasp import generate_grasp_hypotheses  # loaded when the command runs (--help stays fast)

    status.say(
        f"grasping around {len(result_loops.graspable_loops)} loop(s) with {args.workers or 'all'} worker(s)"
    )
    from_view = args.view is not None
    verify = verify_cmd.options_from_args(args) if args.verify else None
    result = generate_grasp_hypotheses(
        cloud.points,
        result_loops,
        mesh=None if from_view else cloud.mesh,
        decomposition=view_pieces(args, cloud, result_loops, scenario) if from_view else None,
        hand=hand.name,
        approach=args.approach,
        controller=args.controller,
        seed=args.seed,
        workers=args.workers,
        progress=not args.quiet and sys.stderr.isatty(),
        meshcat=args.meshcat,
        verbose=args.verbose > 0,
        verify=None if from_view else verify,
        scenario=scenario,
        tries=args.tries,
        **({"max_segment_length": args.segment_length} if args.segment_length is not None else {}),
    )
    if from_view:
        check_view_grasps(args, result, cloud, result_loops, scenario, verify)
    result.input_options = verify_cmd.input_options(args, result_loops, hand.name, args.scenario)
    result.top = args.top
    say(
        args,
        f"{cloud.name}: {len(cloud.points)} points, edge limit {result_loops.epsilon:.4f} m, "
        f"b1 = {result_loops.betti[1]}, approach {args.approach}, controller {args.controller}",
    )
    say(args, format_table(grasp_summary_rows(result)))
    if args.verify:
        say(args, format_table(verify_cmd.verification_rows(result.summary())))
    if args.verbose:
        for line in approach_lines(result):
            log.info(line)
    record = provenance(args, cloud, hand=hand.name, scenario=result.input_options.get("scenario"))
    written = write_grasp_outputs(
        result, cloud.points, staged, figures=not args.no_figures, provenance=record
    )
    written = [out_dir / Path(p).name for p in written]
    if args.json:
        data = result.to_dict()
        data["provenance"] = record
        write_json(json_path, data)
        written.append(Path(args.json))
    if args.html:
        from topo_drake.replay import replay_best_hypothesis  # loads pydrake

        configure_logging(args.verbose, args.quiet)  # again, now that pydrake's logger exists

        collision_mesh = cloud.mesh if cloud.mesh is not None else result_loops.complex.boundary_surface()
        replay_best_hypothesis(result, collision_mesh, html_path, points=cloud.points)
        written.append(Path(args.html))
    interrupts.check()
    tx.commit()
    say(args, "wrote " + ", ".join(str(p) for p in written))
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat shows the last grasp; press Enter to exit. ")
    log.info("done in %.2f s", time.perf_counter() - t0)
    return 0


def view_pieces(args, cloud, loops_result, scenario):
    """The collision pieces a grasp from a one-camera view (--view) plans against: the filtered
    Delaunay surface of the seen points plus the view's shadow (``topo_drake.shadow``; not with
    --no-shadow), the shadow starting the view's noise sigma in front of each seen point."""
    from topo_drake.io import parse_view
    from topo_drake.shadow import ShadowParams, view_decomposition

    surface = loops_result.complex.boundary_surface()
    params = ShadowParams(margin=cloud.noise)
    camera = parse_view(args.view)
    return view_decomposition(
        cloud.points, surface, camera, scenario.object.vhacd, params, not args.no_shadow
    )


def check_view_grasps(args, result, cloud, loops_result, scenario, verify) -> None:
    """After planning from a view: each final hand's deepest penetration of the object's full
    mesh when it is known (a built-in object or a mesh file), and with ``verify`` the escape
    search and hold tests against that mesh (else against the seen surface: the shadow is
    where the object may be, not the object); the hypotheses ranked again."""
    from topo_drake.constants import PENETRATION_LIMIT
    from topo_drake.ranking import rank_hypotheses
    from topo_drake.verify.reference import check_against_reference

    hyps = result.hypotheses
    progress = not args.quiet and sys.stderr.isatty()
    if cloud.mesh is not None:
        pen = check_against_reference(hyps, cloud.mesh, scenario, verify, args.workers or 1, progress)
        depths = [p.depth for p in pen]
        if depths:
            over = sum(d > PENETRATION_LIMIT for d in depths)
            say(
                args,
                f"against the full mesh of {cloud.name}: deepest penetration {1000 * max(depths):.1f} mm, "
                f"{over} of {len(depths)} hypotheses deeper than {1000 * PENETRATION_LIMIT:g} mm",
            )
    elif verify is not None:
        surface = loops_result.complex.boundary_surface()
        check_against_reference(
            hyps, surface, scenario, verify, args.workers or 1, progress, penetration=False
        )
    if verify is not None:
        result.hypotheses = rank_hypotheses(hyps)


def approach_lines(result) -> list[str]:
    """One line per start pose: how the hand reached (or failed to reach) its pre-grasp pose."""
    lines = []
    for h in sorted(result.hypotheses + result.rejected, key=lambda h: (h.loop, h.segment)):
        path = getattr(h, "approach_path", None) or []
        how = f"{len(path)} waypoints" if path else "no path"
        lines.append(
            f"approach loop {h.loop} segment {h.segment}: start {getattr(h, 'start_kind', '?')}, "
            f"{how}, straight line {'free' if h.straight_line_accepted else 'blocked'}, "
            f"{'accepted' if h.accepted else 'rejected: ' + str(getattr(h, 'reason', ''))}"
        )
    return lines
