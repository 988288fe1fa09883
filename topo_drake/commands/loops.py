"""``topo-drake loops``: the graspable loops of a cloud or mesh (JSON, plots)."""

from __future__ import annotations

import logging
import time

from topo_drake import interrupts
from topo_drake.commands.inputs import find_input_loops, load_input, output_transaction
from topo_drake.commands.options import add_input_arguments, add_loops_arguments, say
from topo_drake.hands import HANDS, get_hand
from topo_drake.provenance import provenance
from topo_drake.report import save_figure, write_json

log = logging.getLogger("topo_drake")


def add_loops_parser(sub, parents) -> None:
    """Register ``loops`` on the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "loops",
        parents=parents,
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


def cmd_loops(args) -> int:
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
            from topo_drake.topology import plot  # loaded when the command runs (--help stays fast)

            for key, draw in (("plot", plot.plot_loops), ("persistence", plot.plot_persistence)):
                if key in staged:
                    save_figure(draw(result), staged[key], dpi=110)
        interrupts.check()
        tx.commit()
    for target, _ in tx.files:
        log.info("wrote %s", target)
    log.info("done in %.2f s", time.perf_counter() - t0)
    return 0
