"""The ``topo-drake`` command line.

Subcommands: ``objects`` (the built-in objects), ``loops`` (graspable loops of a cloud or
mesh), ``grasp`` (Procedure 1), ``experiment`` (the paper's Sec. IV experiments), ``pick``
(the robot cell, ``topo_drake.cell``). Errors a user can cause print one line and exit with status 2. Heavy modules (pydrake,
open3d, ompl) are imported inside the commands that need them, so ``--help`` starts fast.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

from topo_drake import __version__
from topo_drake.constants import GLI_PARTIAL, GLI_THRESHOLDS, MAX_SEGMENT_LENGTH
from topo_drake.errors import ParameterError, TopoDrakeError

log = logging.getLogger("topo_drake")

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line ``topo-drake: error: ...`` and exit 2."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"topo-drake: error: {message} (see {self.prog} --help)\n")


def _epsilon(text: str):
    if text == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'auto' or an edge limit in metres, got '{text}'"
        ) from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"the edge limit must be a positive length in metres, got {text}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {value}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"the seed must be a whole number from 0 to 2^63 - 1, got {value}")
    return value


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None


def _verbosity_parent(top_level: bool) -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    default = 0 if top_level else argparse.SUPPRESS
    parent.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=default,
        help="more output: the pipeline's steps, each approach, Drake's log lines and "
        "OMPL's when it plans (-vv: debug messages)",
    )
    parent.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=False if top_level else argparse.SUPPRESS,
        help="only errors and the requested files",
    )
    return parent


def add_input_arguments(p: argparse.ArgumentParser) -> None:
    """INPUT and the options that turn it into points (shared by loops, grasp, experiments)."""
    p.add_argument(
        "input",
        metavar="INPUT",
        help="a point cloud or mesh file, or a built-in object name (see 'topo-drake objects')",
    )
    g = p.add_argument_group("input")
    g.add_argument(
        "--points",
        type=_positive_int,
        default=None,
        help="surface samples for a mesh (default 2100); for a cloud, keep a random subset of this size",
    )
    g.add_argument(
        "--noise",
        type=_float,
        default=None,
        help="Gaussian noise sigma in metres (default 0.003 for a mesh, 0 for a cloud)",
    )
    g.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (default 0)")
    g.add_argument(
        "--no-downsample",
        action="store_true",
        help="keep clouds above 200,000 points whole (default: a voxel grid reduces them)",
    )
    g.add_argument(
        "--view",
        default=None,
        metavar="X,Y,Z",
        help="keep only the points visible from this camera position (metres)",
    )
    g.add_argument(
        "--scale",
        type=_float,
        default=1.0,
        help="scale the input by this factor about the origin (the paper's cup sweep: 0.4 to 1.4; its real mug: 2.5)",
    )


def add_loops_arguments(p: argparse.ArgumentParser) -> None:
    """The topology options (shared by loops and grasp)."""
    from topo_drake.hands import HANDS

    g = p.add_argument_group("loops")
    g.add_argument(
        "--epsilon",
        type=_epsilon,
        default="auto",
        metavar="E|auto",
        help="edge limit of the filtered Delaunay complex in metres, or 'auto' (default): "
        "chosen from the H1 persistence of the edge-length filtration; the paper uses 0.04",
    )
    g.add_argument(
        "--exact", action="store_true", help="provably shortest homology basis (every vertex a root)"
    )
    g.add_argument(
        "--check-exact",
        action="store_true",
        help="also compute the exact basis and report how much longer the fast one is",
    )
    g.add_argument(
        "--min-diameter",
        type=_float,
        default=None,
        metavar="M",
        help="reject loops whose inner diameter is below M metres (default: the hand's)",
    )
    g.add_argument(
        "--hand",
        default=None,
        help=f"hand model: its loop-size limits and grasps (available: "
        f"{', '.join(HANDS.names())}; default: the scenario's, else {HANDS.default})",
    )


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (sub-commands registered in order)."""
    parser = _Parser(
        prog="topo-drake",
        parents=[_verbosity_parent(True)],
        description="Find graspable loops on objects with holes and generate caging grasps "
        "around them (Drake, OMPL).",
    )
    parser.add_argument("--version", action="version", version=f"topo-drake {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    verbosity = _verbosity_parent(False)

    p = sub.add_parser(
        "objects",
        parents=[verbosity],
        help="list the built-in objects, or write a family",
        description="List the built-in objects with their sizes and expected loop counts; "
        "with --family, write N procedural meshes of known genus and a manifest.",
    )
    f = p.add_argument_group("family")
    f.add_argument("--family", help="write members of this family: mugs or tori")
    f.add_argument("--count", type=_positive_int, default=None, help="members to write (default 10)")
    f.add_argument("--seed", type=int, default=None, help="the family's seed (default 0)")
    f.add_argument(
        "--out", metavar="DIR", default=None, help="where to write them (default results/objects/<family>)"
    )
    p.set_defaults(func=cmd_objects)

    p = sub.add_parser(
        "loops",
        parents=[verbosity],
        help="find the graspable loops of a cloud or mesh",
        description="Build the filtered Delaunay complex, its Z/2 homology and a shortest "
        "basis of loops; report the graspable ones.",
    )
    add_input_arguments(p)
    add_loops_arguments(p)
    o = p.add_argument_group("output")
    o.add_argument("--json", metavar="PATH", help="write the loops as JSON")
    o.add_argument("--plot", metavar="PATH", help="write a PNG of points, complex and loops (paper Fig. 5)")
    o.add_argument("--plot-persistence", metavar="PATH", help="write the H1 persistence diagram as PNG")
    p.set_defaults(func=cmd_loops)

    p = sub.add_parser(
        "grasp",
        parents=[verbosity],
        help="grasp hypotheses around every graspable loop",
        description="Procedure 1 of the paper: for every segment of every graspable loop, a start "
        "pose, an approach, control in topology coordinates, auto-grasp, and the Gauss "
        "linking score.",
    )
    add_input_arguments(p)
    add_loops_arguments(p)
    add_grasp_arguments(p)
    from topo_drake.verify.command import add_verify_options, add_verify_parser

    add_verify_options(p, flag=True)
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
        "--meshcat", action="store_true", help="show the scene in Meshcat (off by default: headless)"
    )
    o.add_argument(
        "--html",
        metavar="PATH",
        help="write a self-contained HTML 3-D replay (Meshcat recording) of the best grasp",
    )
    p.set_defaults(func=cmd_grasp)

    add_verify_parser(sub, parents=[verbosity])
    add_experiment_parser(sub, parents=[verbosity])

    from topo_drake.cell.command import add_pick_parser

    add_pick_parser(sub, parents=[verbosity])

    from topo_drake.batch.command import add_batch_parser

    add_batch_parser(sub, parents=[verbosity])
    return parser


def add_grasp_arguments(p: argparse.ArgumentParser) -> None:
    """The grasp-pipeline options (shared by grasp and the experiments)."""
    from topo_drake.approaches import APPROACHES
    from topo_drake.control import CONTROLLERS

    g = p.add_argument_group("grasp")
    g.add_argument(
        "--approach",
        choices=APPROACHES.names(),
        default=APPROACHES.default,
        help=f"how the hand reaches the loop (default {APPROACHES.default})",
    )
    g.add_argument(
        "--controller",
        choices=CONTROLLERS.names(),
        default=CONTROLLERS.default,
        help="differential IK (default) or the paper's Jacobian transpose",
    )
    g.add_argument(
        "--segment-length",
        type=_float,
        default=None,
        metavar="M",
        help=f"split loop edges longer than M metres into grasp targets (default {MAX_SEGMENT_LENGTH})",
    )
    g.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="worker processes over segments (default: the available cores)",
    )


def configure_logging(verbose: int, quiet: bool) -> None:
    level = (
        logging.ERROR
        if quiet
        else (logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING)
    )
    logging.basicConfig(level=level, format="%(message)s", stream=sys.stderr, force=True)
    # Drake's own messages (e.g. Meshcat's "listening" line) only with --verbose
    logging.getLogger("drake").setLevel(
        logging.DEBUG if verbose > 1 else level if verbose else logging.WARNING
    )


def say(args, text: str = "") -> None:
    """Print a result line unless --quiet."""
    if not args.quiet:
        print(text, flush=True)


def cmd_objects(args) -> int:
    from topo_drake.objects import describe_objects
    from topo_drake.report import format_table

    if args.family is not None:
        return write_family_objects(args)
    if args.count is not None or args.seed is not None or args.out is not None:
        raise ParameterError("--count, --seed and --out go with --family")
    rows = []
    for d in describe_objects():
        ext = d["extents"]
        rows.append(
            {
                "name": d["name"],
                "size (m)": " x ".join(f"{e:.3f}" for e in ext),
                "expected loops (b1)": d["expected_b1"],
                "description": d["description"],
            }
        )
    print(format_table(rows))
    return 0


def write_family_objects(args) -> int:
    """``objects --family F``: write the meshes and the manifest, print them."""
    from pathlib import Path

    from topo_drake.families import read_manifest, write_family
    from topo_drake.report import format_table

    out = Path(args.out) if args.out else Path("results") / "objects" / args.family
    manifest = write_family(args.family, args.count or 10, args.seed or 0, out)
    rows = [
        {
            "id": e["id"],
            "file": e["file"],
            "genus": e["genus"],
            "faces": e["faces"],
            "size (m)": " x ".join(f"{x:.3f}" for x in e["extents"]),
        }
        for e in read_manifest(manifest)["objects"]
    ]
    say(args, format_table(rows))
    say(args, f"wrote {len(rows)} meshes and {manifest}")
    return 0


def load_input(args, hand):
    """Turn INPUT and the input options into a validated PointCloud (downsampled for the
    ``hand``'s smallest loop); print its notes (stdout: standard error carries only the error
    line)."""
    from topo_drake.io import load_points, parse_view

    view = parse_view(args.view) if args.view is not None else None
    min_loop = args.min_diameter if getattr(args, "min_diameter", None) else hand.min_loop_diameter
    cloud = load_points(
        args.input,
        points=args.points,
        noise=args.noise,
        seed=args.seed,
        view=view,
        scale=args.scale,
        downsample=not getattr(args, "no_downsample", False),
        min_loop_diameter=min_loop,
    )
    for note in cloud.notes:
        say(args, f"note: {note}")
    from topo_drake import interrupts

    interrupts.check()  # a signal some library swallowed ends the run here
    return cloud


def find_input_loops(args, cloud, hand):
    """Run the topology stage on a loaded cloud with the loops options: loops narrower than
    --min-diameter, else the ``hand``'s ``min_loop_diameter``, or wider than its
    ``max_loop_diameter`` are marked not graspable."""
    from topo_drake.hand_limits import reject_wide_loops
    from topo_drake.topology import find_loops

    if args.min_diameter is not None and not args.min_diameter >= 0:
        raise ParameterError(f"--min-diameter must be >= 0 metres, got {args.min_diameter}")
    from topo_drake import memory

    n = len(cloud.points)
    memory.require(n * memory.TOPOLOGY_BYTES_PER_POINT, f"the loops of {n} points")
    min_diameter = hand.min_loop_diameter if args.min_diameter is None else args.min_diameter
    result = find_loops(
        cloud.points,
        epsilon=args.epsilon,
        exact=args.exact,
        check_exact=args.check_exact,
        seed=args.seed,
        hand_min_diameter=min_diameter,
    )
    reject_wide_loops(result.loops, hand.max_loop_diameter)
    from topo_drake import interrupts

    interrupts.check()
    return result


def output_transaction(args):
    """An OutputTransaction that protects what the run reads: the input file, the package data
    and the V-HACD cache."""
    from importlib import resources
    from pathlib import Path

    from topo_drake.collision import cache_dir
    from topo_drake.outputs import OutputTransaction

    path = Path(str(args.input))
    inputs = [path] if path.exists() and (path.suffix or path.parent != Path(".")) else []
    return OutputTransaction(inputs=inputs, reads=[Path(str(resources.files("topo_drake"))), cache_dir()])


def cmd_loops(args) -> int:
    from topo_drake import interrupts
    from topo_drake.provenance import provenance
    from topo_drake.report import write_json

    with output_transaction(args) as tx:
        staged = {
            key: tx.add_file(path, what)
            for key, path, what in (
                ("json", args.json, "JSON"),
                ("plot", args.plot, "plot"),
                ("persistence", args.plot_persistence, "persistence plot"),
            )
            if path
        }
        t0 = time.perf_counter()
        from topo_drake.hands import HANDS, get_hand

        hand = get_hand(args.hand or HANDS.default)
        cloud = load_input(args, hand)
        result = find_input_loops(args, cloud, hand)
        for line in result.summary_lines():
            say(args, line)
        if not result.loops and result.regime == "solid":
            say(args, "no loops found: the complex has no 1-dimensional holes at this edge limit")
        if args.json:
            data = result.to_dict()
            data["input"] = cloud.name
            data["provenance"] = provenance(args, cloud)
            write_json(staged["json"], data)
        if args.plot or args.plot_persistence:
            from topo_drake.report import save_figure
            from topo_drake.topology import plot

            for key, draw in (("plot", plot.plot_loops), ("persistence", plot.plot_persistence)):
                if key in staged:
                    save_figure(draw(result), staged[key], dpi=110)
        interrupts.check()
        tx.commit()
    for target, _ in tx.files:
        log.info("wrote %s", target)
    log.info("done in %.2f s", time.perf_counter() - t0)
    return 0


def grasp_summary_rows(result) -> list[dict]:
    """The summary table of ``topo-drake grasp``: starts accepted by the straight-line test and
    by RRT side by side, hypotheses and their Gauss-linking shares."""
    s = result.summary()
    rrt = "-" if s["accepted_rrt"] is None else s["accepted_rrt"]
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
            "time (s)": s["seconds"],
        }
    ]


def write_grasp_outputs(
    result, points, out_dir, figures: bool = True, provenance: dict | None = None
) -> list:
    """grasps.json (with ``provenance`` when given) and the figures (start poses, final grasps,
    GLI box plot) into out_dir."""
    from topo_drake import figures as fig
    from topo_drake.report import save_figure, write_json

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

    from topo_drake import interrupts
    from topo_drake.provenance import provenance
    from topo_drake.report import format_table, write_json

    out_dir = Path(args.out) if args.out else Path("results") / "grasp" / Path(str(args.input)).stem
    from topo_drake.hands import get_hand
    from topo_drake.scenario import load_scenario, scenario_for

    scenario = load_scenario(scenario_for(args.hand, args.scenario))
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
    from topo_drake import status
    from topo_drake.grasp import generate_grasp_hypotheses
    from topo_drake.verify import command as verify_cmd

    status.say(
        f"grasping around {len(result_loops.graspable_loops)} loop(s) with {args.workers or 'all'} worker(s)"
    )
    result = generate_grasp_hypotheses(
        cloud.points,
        result_loops,
        mesh=cloud.mesh,
        hand=hand.name,
        approach=args.approach,
        controller=args.controller,
        seed=args.seed,
        workers=args.workers,
        progress=not args.quiet and sys.stderr.isatty(),
        meshcat=args.meshcat,
        verbose=args.verbose > 0,
        verify=verify_cmd.options_from_args(args) if args.verify else None,
        scenario=scenario,
        **({"max_segment_length": args.segment_length} if args.segment_length is not None else {}),
    )
    result.input_options = verify_cmd.input_options(args, result_loops, hand.name, args.scenario)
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
        from topo_drake.replay import replay_best_hypothesis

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


# ----------------------------------------------------------------------------- experiment
def add_experiment_parser(subparsers, parents=None):
    """Register ``topo-drake experiment {scale-sweep,objects,real-mug,all}`` on cli's subparsers.

    parents: argparse parents (the CLI's verbosity options); default: cli's own.
    """
    from topo_drake.experiments import EXPERIMENTS

    if parents is None:
        parents = [_verbosity_parent(False)]
    p = subparsers.add_parser(
        "experiment",
        parents=parents,
        help="reproduce the paper's experiments (Sec. IV)",
        description="Run one of the paper's experiments (or all) and write results/<name>/ with results.json, "
        "table.csv, report.md and the figures. scale-sweep: the cup at 40 to 140 per cent (Fig. 6, 7); "
        "objects: five objects, both approach modes (Fig. 8, 9); real-mug: the YCB mug from one "
        "camera, scaled by 2.5 and at real size (Fig. 10).",
    )
    p.add_argument(
        "name", choices=EXPERIMENTS + ("all",), metavar="NAME", help="scale-sweep, objects, real-mug or all"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced versions for CI (fewer scales/objects/points, coarse grasp targets, 2 workers)",
    )
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (default results/)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    g = p.add_argument_group("input")
    g.add_argument(
        "--points",
        type=_positive_int,
        default=None,
        help="override the paper's point count (real-mug: visible points)",
    )
    g.add_argument("--noise", type=_float, default=None, help="override the paper's noise sigma (m)")
    g.add_argument("--seed", type=_seed, default=0, help="seed of every random choice (default 0)")
    add_loops_arguments(p)
    add_grasp_arguments(p)
    for action in p._actions:  # experiments choose their approach modes unless told
        if action.dest == "approach":
            action.default = None
            action.help = (
                "only this approach mode (default: objects every available mode, the others straight)"
            )
        if action.dest == "hand":
            action.help = (
                "hand model, or several comma-separated (barrett,wsg: a row per hand; default barrett)"
            )
    from topo_drake.verify.command import add_verify_options

    add_verify_options(p, flag=True)
    p.set_defaults(func=cmd_experiment)
    return p


def config_from_args(args):
    """ExperimentConfig from the parsed ``experiment`` options."""
    from topo_drake.experiments import ExperimentConfig

    if getattr(args, "check_exact", False):
        log.warning("note: --check-exact is ignored by the experiments")
    from topo_drake.hands import HANDS, get_hand

    hand = args.hand or HANDS.default
    for name in hand.split(","):  # one hand or several, comma-separated (a row per hand)
        get_hand(name.strip())
    return ExperimentConfig(
        quick=args.quick,
        seed=args.seed,
        workers=args.workers,
        controller=args.controller,
        hand=hand,
        approaches=(args.approach,) if args.approach else None,
        segment_length=args.segment_length,
        epsilon=args.epsilon,
        exact=args.exact,
        min_diameter=args.min_diameter,
        points=args.points,
        noise=args.noise,
        figures=not args.no_figures,
        progress=not getattr(args, "quiet", False) and sys.stderr.isatty(),
        verify=_verify_options(args),
    )


def _verify_options(args):
    from topo_drake.verify.command import options_from_args

    return options_from_args(args) if getattr(args, "verify", False) else None


def cmd_experiment(args) -> int:
    """Handler of ``topo-drake experiment``: run, print the tables, write the folders."""
    from pathlib import Path

    from topo_drake.experiments import EXPERIMENTS, run_experiment, write_experiment
    from topo_drake.outputs import OutputTransaction
    from topo_drake.provenance import provenance

    config = config_from_args(args)
    names = EXPERIMENTS if args.name == "all" else (args.name,)
    quiet = getattr(args, "quiet", False)
    command = (
        "topo-drake experiment "
        + args.name
        + (" --quick" if args.quick else "")
        + (" --verify" if getattr(args, "verify", False) else "")
    )
    for name in names:
        with OutputTransaction() as tx:  # each experiment's folder replaced as a whole when complete
            staged = tx.add_folder(Path(args.out) / name, "experiment folder")
            exp = run_experiment(name, config)
            record = provenance(args, experiment=name)
            written = write_experiment(exp, args.out, command=command, folder=staged, provenance=record)
            tx.commit()
        if not quiet:
            print(f"== {exp.title}", flush=True)
            print(exp.table())
            for n in exp.notes:
                print(f"- {n}")
            print(f"wrote {Path(args.out) / name}/ ({len(written)} files) in {exp.seconds:.0f} s", flush=True)
    return 0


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


def _interrupted(signum: int) -> None:
    from topo_drake.interrupts import signal_name

    print(f"topo-drake: interrupted ({signal_name(signum)}); no output written", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``topo-drake``; returns the exit status.

    Errors a user can cause print one line ``topo-drake: error: ...`` and return 2; SIGINT and
    SIGTERM return 130 and 143 after the run's staged outputs are removed."""
    import threading
    import warnings

    from topo_drake import interrupts

    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose, args.quiet)
    logging.captureWarnings(True)  # Python warnings become log records: shown with -v only
    logging.getLogger("py.warnings").setLevel(logging.INFO if args.verbose else logging.ERROR)
    warnings.simplefilter("default")
    if threading.current_thread() is threading.main_thread():
        interrupts.install()
    from topo_drake import status

    status.enable(None if args.quiet else lambda text: print(text, flush=True))
    try:
        code = int(args.func(args) or 0)
    except TopoDrakeError as exc:
        code = EXIT_USAGE
        if interrupts.received() is None:
            print(f"topo-drake: error: {exc}", file=sys.stderr)
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", interrupts.received() or 2)
        _interrupted(signum)
        return interrupts.exit_status(signum)
    except MemoryError:
        print(
            "topo-drake: error: out of memory; use fewer --points or keep the default downsampling",
            file=sys.stderr,
        )
        return EXIT_USAGE
    except BrokenPipeError:
        return 0
    signum = interrupts.received()
    if signum is not None:  # an interrupt swallowed inside a C extension still ends the run
        _interrupted(signum)
        return interrupts.exit_status(signum)
    return code


if __name__ == "__main__":
    sys.exit(main())
