"""``topo-drake experiment``: the paper's experiments (``topo_drake.experiments``) from the
command line."""

from __future__ import annotations

import logging
import sys

from topo_drake.arguments import number, positive_int, seed
from topo_drake.commands.options import add_grasp_arguments, add_loops_arguments, verbosity_parent
from topo_drake.experiments import EXPERIMENTS, ExperimentConfig, run_experiment, write_experiment
from topo_drake.hands import HANDS, get_hand
from topo_drake.outputs import OutputTransaction
from topo_drake.provenance import provenance
from topo_drake.verify.command import add_verify_options, options_from_args

log = logging.getLogger("topo_drake")


def add_experiment_parser(subparsers, parents=None):
    """Register ``topo-drake experiment {scale-sweep,objects,real-mug,all}`` on the CLI's subparsers.

    parents: argparse parents (the CLI's verbosity options); default: the CLI's own.
    """
    if parents is None:
        parents = [verbosity_parent(False)]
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
    p.add_argument(
        "--no-shadow",
        action="store_true",
        help="real-mug: collisions with the seen surface only, not with the space the camera could not "
        "see behind it",
    )
    g = p.add_argument_group("input")
    g.add_argument(
        "--points",
        type=positive_int,
        default=None,
        help="override the paper's point count (real-mug: visible points)",
    )
    g.add_argument("--noise", type=number, default=None, help="override the paper's noise sigma (m)")
    g.add_argument("--seed", type=seed, default=0, help="seed of every random choice (default 0)")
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
    add_verify_options(p, flag=True)
    p.set_defaults(func=cmd_experiment)
    return p


def config_from_args(args):
    """ExperimentConfig from the parsed ``experiment`` options."""
    if getattr(args, "check_exact", False):
        log.warning("note: --check-exact is ignored by the experiments")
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
        stop_rule_kind=args.stop_rule,
        segment_length=args.segment_length,
        epsilon=args.epsilon,
        exact=args.exact,
        min_diameter=args.min_diameter,
        points=args.points,
        noise=args.noise,
        figures=not args.no_figures,
        progress=not getattr(args, "quiet", False) and sys.stderr.isatty(),
        verify=_verify_options(args),
        shadow=not args.no_shadow,
    )


def _verify_options(args):
    return options_from_args(args) if getattr(args, "verify", False) else None


def cmd_experiment(args) -> int:
    """Handler of ``topo-drake experiment``: run, print the tables, write the folders."""
    from pathlib import Path

    config = config_from_args(args)
    names = EXPERIMENTS if args.name == "all" else (args.name,)
    quiet = getattr(args, "quiet", False)
    command = (
        "topo-drake experiment "
        + args.name
        + (" --quick" if args.quick else "")
        + (" --verify" if getattr(args, "verify", False) else "")
        + (" --no-shadow" if args.no_shadow else "")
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
