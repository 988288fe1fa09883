"""``python -m topo_drake.objects [--write DIR]``: list the built-in objects or write their
meshes."""

from __future__ import annotations

import argparse

from topo_drake.objects.library import describe_objects, write_meshes

DESCRIPTION = "The built-in test objects: procedural meshes of objects with holes, in metres, z up."


def main(argv: list[str] | None = None) -> int:
    """``python -m topo_drake.objects [--write DIR]``: list the objects or write their meshes."""
    ap = argparse.ArgumentParser(
        prog="python -m topo_drake.objects",
        description=DESCRIPTION,
    )
    ap.add_argument("--write", metavar="DIR", help="write <name>.obj for every procedural object into DIR")
    args = ap.parse_args(argv)
    if args.write:
        for p in write_meshes(args.write):
            print(p)
        return 0
    for d in describe_objects():
        ext = " x ".join(f"{e:.3f}" for e in d["extents"])
        print(f"{d['name']:14s} {ext:>22s} m  b1={d['expected_b1']}  {d['description']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
