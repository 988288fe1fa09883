"""Options shared by the sub-commands: verbosity, the input, loops and grasp option groups,
logging and result lines."""

from __future__ import annotations

import argparse
import logging
import sys

from topo_drake.approaches import APPROACHES
from topo_drake.arguments import epsilon, number, positive_int, seed
from topo_drake.constants import MAX_SEGMENT_LENGTH
from topo_drake.control import CONTROLLERS
from topo_drake.control.stop_rule import STOP_RULES
from topo_drake.downsample import DOWNSAMPLE_ABOVE
from topo_drake.hands import HANDS
from topo_drake.io import DEFAULT_NOISE, DEFAULT_POINTS


def verbosity_parent(top_level: bool) -> argparse.ArgumentParser:
    """-v/--verbose and -q/--quiet: on the top-level parser (``top_level``, with defaults) and
    on every sub-command (suppressed defaults, so either position works)."""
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
        type=positive_int,
        default=None,
        help=f"surface samples for a mesh (default {DEFAULT_POINTS}); for a cloud, keep a random subset of this size",
    )
    g.add_argument(
        "--noise",
        type=number,
        default=None,
        help=f"Gaussian noise sigma in metres (default {DEFAULT_NOISE:g} for a mesh, 0 for a cloud)",
    )
    g.add_argument("--seed", type=seed, default=0, help="seed of every random choice (default 0)")
    g.add_argument(
        "--no-downsample",
        action="store_true",
        help=f"keep clouds above {DOWNSAMPLE_ABOVE:,} points whole (default: a voxel grid reduces them)",
    )
    g.add_argument(
        "--view",
        default=None,
        metavar="X,Y,Z",
        help="keep only the points visible from this camera position (metres)",
    )
    g.add_argument(
        "--scale",
        type=number,
        default=1.0,
        help="scale the input by this factor about the origin (the paper's cup sweep: 0.4 to 1.4; its real mug: 2.5)",
    )


def add_loops_arguments(p: argparse.ArgumentParser) -> None:
    """The topology options (shared by loops and grasp)."""
    g = p.add_argument_group("loops")
    g.add_argument(
        "--epsilon",
        type=epsilon,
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
        type=number,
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


def add_grasp_arguments(p: argparse.ArgumentParser) -> None:
    """The grasp-pipeline options (shared by grasp and the experiments)."""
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
        "--stop-rule",
        choices=STOP_RULES,
        default=None,
        help="when the controller stops: converged (windings, plane distance and collision term "
        "settled over 100 iterations) or paper (the windings gained under 0.01 turns in 200 "
        "iterations); default: the scenario's, converged",
    )
    g.add_argument(
        "--segment-length",
        type=number,
        default=None,
        metavar="M",
        help=f"split loop edges longer than M metres into grasp targets (default {MAX_SEGMENT_LENGTH})",
    )
    g.add_argument(
        "--workers",
        type=positive_int,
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
