"""``topo-drake objects``: the built-in objects, or a procedural family written to disk."""

from __future__ import annotations

from topo_drake.arguments import positive_int
from topo_drake.commands.options import say
from topo_drake.errors import ParameterError
from topo_drake.report import format_table


def add_objects_parser(sub, parents) -> None:
    """Register ``objects`` on the sub-command parsers ``sub``."""
    p = sub.add_parser(
        "objects",
        parents=parents,
        help="list the built-in objects, or write a family",
        description="List the built-in objects with their sizes and expected loop counts; "
        "with --family, write N procedural meshes of known genus and a manifest.",
    )
    f = p.add_argument_group("family")
    f.add_argument("--family", help="write members of this family: mugs or tori")
    f.add_argument("--count", type=positive_int, default=None, help="members to write (default 10)")
    f.add_argument("--seed", type=int, default=None, help="the family's seed (default 0)")
    f.add_argument(
        "--out", metavar="DIR", default=None, help="where to write them (default results/objects/<family>)"
    )
    p.set_defaults(func=cmd_objects)


def cmd_objects(args) -> int:
    from topo_drake.objects import describe_objects  # loads trimesh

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

    from topo_drake.families import read_manifest, write_family  # loads trimesh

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
