"""The input stage of loops and grasp: INPUT to a validated cloud, its loops, and the output
transaction that protects what a run reads."""

from __future__ import annotations

from topo_drake import interrupts, memory
from topo_drake.collision import cache_dir
from topo_drake.commands.options import say
from topo_drake.errors import ParameterError
from topo_drake.hand_limits import reject_wide_loops
from topo_drake.io import load_points, parse_view
from topo_drake.outputs import OutputTransaction


def load_input(args, hand):
    """Turn INPUT and the input options into a validated PointCloud (downsampled for the
    ``hand``'s smallest loop); print its notes (stdout: standard error carries only the error
    line)."""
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
    interrupts.check()  # a signal some library swallowed ends the run here
    return cloud


def find_input_loops(args, cloud, hand):
    """Run the topology stage on a loaded cloud with the loops options: loops narrower than
    --min-diameter, else the ``hand``'s ``min_loop_diameter``, or wider than its
    ``max_loop_diameter`` are marked not graspable. On a one-camera view (--view) each loop
    runs the way that starts the ``hand`` on the camera's side (``planning.start.toward_camera``,
    as the real-mug experiment): a gripper then comes through what the camera saw."""
    from topo_drake.topology import find_loops  # loaded when the command runs (--help stays fast)

    if args.min_diameter is not None and not args.min_diameter >= 0:
        raise ParameterError(f"--min-diameter must be >= 0 metres, got {args.min_diameter}")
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
    if args.view is not None:
        from topo_drake.planning.start import toward_camera  # loads pydrake

        result = toward_camera(result, hand, cloud.points, parse_view(args.view))
    interrupts.check()
    return result


def output_transaction(args):
    """An OutputTransaction that protects what the run reads: the input file, the package data
    and the V-HACD cache."""
    from importlib import resources
    from pathlib import Path

    path = Path(str(args.input))
    inputs = [path] if path.exists() and (path.suffix or path.parent != Path(".")) else []
    return OutputTransaction(inputs=inputs, reads=[Path(str(resources.files("topo_drake"))), cache_dir()])
