"""``topo-drake batch``: the sub-command's arguments and handler."""

from __future__ import annotations

import signal
import sys

from topo_drake.arguments import epsilon, positive_int, positive_number
from topo_drake.constants import MAX_SEGMENT_LENGTH
from topo_drake.io import DEFAULT_POINTS

BATCH_DESCRIPTION = (
    "Grasp hypotheses for many objects on Ray, into a Parquet dataset (one row per start pose, "
    "one per object run) and a grasps.json per run. Without --address Ray's local runtime runs "
    "in this process; with one the batch joins that cluster. Re-running the same command resumes; "
    "exit status 0 when every object ran, 3 when some failed (their reasons are in the objects "
    "table), 2 for bad arguments."
)


def add_batch_parser(sub, parents) -> None:
    """Register ``batch`` on the sub-parsers ``sub``."""
    from topo_drake.approaches import APPROACHES
    from topo_drake.control import CONTROLLERS

    p = sub.add_parser(
        "batch",
        parents=parents,
        help="grasp hypotheses for many objects on Ray, as a dataset",
        description=BATCH_DESCRIPTION,
    )
    p.add_argument(
        "inputs",
        nargs="*",
        metavar="INPUTS",
        help="files, folders, globs, family manifests or built-in object names",
    )
    p.add_argument("--list", metavar="FILE", help="a file of INPUTS, one a line")
    p.add_argument("--out", metavar="DIR", required=True, help="the dataset folder")
    r = p.add_argument_group("ray")
    r.add_argument(
        "--address",
        metavar="auto|HOST:PORT|ray://HOST:PORT",
        help="join this Ray cluster (default: start Ray's local runtime here)",
    )
    r.add_argument(
        "--cpus",
        type=positive_int,
        default=None,
        help="cores of the local runtime (default: the available cores)",
    )
    r.add_argument(
        "--object-store",
        type=positive_int,
        default=None,
        metavar="MB",
        help="object store of the local runtime in MB (default 256)",
    )
    g = p.add_argument_group("runs")
    g.add_argument(
        "--seeds", type=positive_int, default=1, help="runs per object with seeds 0..N-1 (default 1)"
    )
    g.add_argument("--force", action="store_true", help="recompute runs already in the dataset")
    g.add_argument("--verify", action="store_true", help="verify every grasp (escape search, hold test)")
    g.add_argument(
        "--escape-budget",
        type=positive_number,
        default=None,
        metavar="S",
        help="with --verify: seconds of the escape search per hypothesis (default: the verifier's)",
    )
    g.add_argument(
        "--points",
        type=positive_int,
        default=None,
        help=f"surface samples of a mesh (default {DEFAULT_POINTS})",
    )
    g.add_argument("--noise", type=float, default=None, help="Gaussian noise sigma in metres")
    g.add_argument(
        "--epsilon", type=epsilon, default="auto", metavar="E|auto", help="edge limit (default auto)"
    )
    g.add_argument(
        "--min-diameter",
        type=positive_number,
        default=None,
        metavar="M",
        help="reject loops with a smaller inner diameter (m)",
    )
    g.add_argument("--approach", choices=APPROACHES.names(), default=APPROACHES.default)
    g.add_argument("--controller", choices=CONTROLLERS.names(), default=CONTROLLERS.default)
    g.add_argument("--hand", default="barrett", help="hand model (default barrett)")
    g.add_argument(
        "--scenario",
        default=None,
        metavar="FILE",
        help="scenario name or YAML file (default: the hand's own)",
    )
    g.add_argument(
        "--segment-length",
        type=positive_number,
        default=None,
        metavar="M",
        help=f"split loop edges longer than M metres into grasp targets (default {MAX_SEGMENT_LENGTH})",
    )
    p.set_defaults(func=cmd_batch)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_batch(args) -> int:
    from topo_drake.batch.inputs import resolve_inputs
    from topo_drake.batch.runner import progress_mode, run_batch
    from topo_drake.batch.tasks import BatchOptions, verification_available
    from topo_drake.errors import ParameterError
    from topo_drake.hands import get_hand
    from topo_drake.scenario import load_scenario, scenario_for

    if args.noise is not None and not args.noise >= 0:
        raise ParameterError(f"--noise must be >= 0 metres, got {args.noise}")
    if args.address is not None and (args.cpus is not None or args.object_store is not None):
        raise ParameterError("--cpus and --object-store set up the local runtime; a cluster has its own")
    if args.escape_budget is not None and not args.verify:
        raise ParameterError("--escape-budget goes with --verify")
    if args.verify and not verification_available():
        raise ParameterError(
            "--verify needs the verification package topo_drake.verify, which is not installed"
        )
    jobs = resolve_inputs(args.inputs, args.list)
    opts = BatchOptions(
        points=args.points,
        noise=args.noise,
        epsilon=args.epsilon,
        min_diameter=args.min_diameter,
        approach=args.approach,
        controller=args.controller,
        hand=get_hand(args.hand).name,
        scenario=args.scenario,
        segment_length=args.segment_length,
        verify=args.verify,
        escape_budget=args.escape_budget,
    )
    load_scenario(
        scenario_for(opts.hand, args.scenario)
    )  # a bad scenario is a usage error, before Ray starts
    quiet = bool(getattr(args, "quiet", False))
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        summary = run_batch(
            jobs,
            opts,
            args.out,
            seeds=args.seeds,
            address=args.address,
            force=args.force,
            progress=progress_mode(quiet),
            cpus=args.cpus,
            object_store_mb=args.object_store,
            argv=sys.argv[1:],
        )
    finally:
        signal.signal(signal.SIGTERM, previous)
    counts = ", ".join(f"{n} {s}" for s, n in sorted(summary.status.items())) or "none"
    if summary.interrupted:
        print(
            f"topo-drake: interrupted; the dataset {args.out} holds every finished run; run the same "
            f"command again to resume",
            file=sys.stderr,
        )
        return 130
    if not quiet:
        print(
            f"batch: {summary.total} runs ({counts}; {summary.skipped} already done), {summary.hypotheses} "
            f"hypotheses in {summary.seconds:.1f} s ({summary.rate:.0f} hypotheses/min); dataset {args.out}"
        )
    return summary.exit_status
