"""The ``topo-drake`` command line: the parser and ``main``.

Sub-commands, each in its own module: ``objects``, ``loops``, ``grasp`` and ``experiment``
(``topo_drake.commands``), ``verify`` (``topo_drake.verify.command``), ``pick``
(``topo_drake.cell.command``) and ``batch`` (``topo_drake.batch.command``). Errors a user
can cause print one line and exit with status 2. Heavy modules (pydrake, open3d, ompl) are
imported inside the commands that need them, so ``--help`` starts fast.
"""

from __future__ import annotations

import argparse
import logging
import sys

from topo_drake import __version__, interrupts, status
from topo_drake.batch.command import add_batch_parser
from topo_drake.cell.command import add_pick_parser
from topo_drake.commands.experiment import add_experiment_parser
from topo_drake.commands.grasp import add_grasp_parser
from topo_drake.commands.loops import add_loops_parser
from topo_drake.commands.objects import add_objects_parser
from topo_drake.commands.options import configure_logging, verbosity_parent
from topo_drake.errors import TopoDrakeError
from topo_drake.interrupts import signal_name
from topo_drake.verify.command import add_verify_parser

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line ``topo-drake: error: ...`` and exit 2."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"topo-drake: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (sub-commands registered in order)."""
    parser = _Parser(
        prog="topo-drake",
        parents=[verbosity_parent(True)],
        description="Find graspable loops on objects with holes and generate caging grasps "
        "around them (Drake, OMPL).",
    )
    parser.add_argument("--version", action="version", version=f"topo-drake {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    parents = [verbosity_parent(False)]
    add_objects_parser(sub, parents)
    add_loops_parser(sub, parents)
    add_grasp_parser(sub, parents)
    add_verify_parser(sub, parents=parents)
    add_experiment_parser(sub, parents=parents)

    add_pick_parser(sub, parents=parents)

    add_batch_parser(sub, parents=parents)
    return parser


def _interrupted(signum: int) -> None:
    print(f"topo-drake: interrupted ({signal_name(signum)}); no output written", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``topo-drake``; returns the exit status.

    Errors a user can cause print one line ``topo-drake: error: ...`` and return 2; SIGINT and
    SIGTERM return 130 and 143 after the run's staged outputs are removed."""
    import threading
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(args.verbose, args.quiet)
    logging.captureWarnings(True)  # Python warnings become log records: shown with -v only
    logging.getLogger("py.warnings").setLevel(logging.INFO if args.verbose else logging.ERROR)
    warnings.simplefilter("default")
    if threading.current_thread() is threading.main_thread():
        interrupts.install()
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
