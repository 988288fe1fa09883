"""Benchmark of one camera's view in the robot cell: does it show the object's hole?

For every camera and seed: the object in the seed's stable pose on the table (as ``topo-drake
pick``), that camera alone renders depth, then the pick's perception (``perceive``), the loops
stage and the see-through test, and nothing after (no hypotheses, no arm). Each loop is taken
into the object's frame and checked against the object's holes by the threading-curve oracle
(``topo_drake.holes``). Per camera the seeds are counted by what the view gives:

- hole kept: some loop threads a hole and the see-through test keeps it (a pick can go on);
- hole set aside: a loop threads a hole, but no loop that does is kept;
- rim only: loops, none through a hole (for the cup: the rim of its mouth);
- no loop: the loops stage reports none (no solid regime, or no persistent class), or the
  view shows no object above the table.

Cameras: the cell scenario's by name, or ``x,y,z`` (m, world): a camera at that point looking at
the middle of the placement region (``--target``), with the scenario's first camera's
intrinsics. Only the perception runs, about 2 s per seed and camera, so many seeds show how
often one view can see the hole at all: the pick's one-view success is bounded by the
"hole kept" share.

Usage: python benchmarks/views.py [--object cup] [--scale 1] [--seeds 10-39]
       [--cameras "camera_far;camera_right;camera_left;1.35,0,0.45"] [--json PATH]
"""

from __future__ import annotations

import argparse
import copy
import json
import os

import numpy as np


def look_at(eye, target):
    """X_WC (RigidTransform) of a camera at ``eye`` looking at ``target`` (m, world), its image
    x axis horizontal (Drake's camera frame: z forward, x right, y down)."""
    from pydrake.math import RigidTransform, RotationMatrix

    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:  # looking straight down: any horizontal x
        x = np.array([0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    return RigidTransform(RotationMatrix(np.column_stack([x, np.cross(z, x), z])), eye)


def camera_config(scenario, spec: str, target):
    """A CameraConfig: the scenario's camera named ``spec``, or one at ``spec`` = "x,y,z"."""
    from pydrake.common.schema import Transform

    named = {c.name: c for c in scenario.cameras}
    if spec in named:
        return named[spec]
    eye = [float(v) for v in spec.split(",")]
    if len(eye) != 3:
        raise SystemExit(f"camera '{spec}': not one of {', '.join(named)} nor x,y,z")
    cam = copy.deepcopy(scenario.cameras[0])
    cam.name = "camera_at_" + "_".join(f"{v:g}" for v in eye)
    cam.X_PB = Transform(look_at(eye, target))
    return cam


def classify(loops, X_WO, curves) -> str:
    """What the view gave: "hole kept", "hole set aside", "rim only" or "no loop"."""
    from topo_drake.holes import threaded_holes

    if not loops.loops:
        return "no loop"
    X_OW = X_WO.inverse()
    R, p = X_OW.rotation().matrix(), X_OW.translation()
    through = [bool(threaded_holes(lp.vertices @ R.T + p, curves)) for lp in loops.loops]
    if any(t and lp.graspable for t, lp in zip(through, loops.loops)):
        return "hole kept"
    return "hole set aside" if any(through) else "rim only"


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="cup")
    ap.add_argument("--scale", type=float, default=1.0, help="scale of the object's mesh")
    ap.add_argument("--seeds", default="10-39")
    ap.add_argument("--cameras", default="camera_far;camera_right;camera_left", help="semicolon list")
    ap.add_argument("--target", default="0.615,0,0.05", help="x,y,z (m) the x,y,z cameras look at")
    ap.add_argument("--json", default=None, help="write every seed's verdict here")
    args = ap.parse_args()

    from topo_drake.cell.grasps import load_object_mesh, physics_pieces
    from topo_drake.cell.perception import perceive
    from topo_drake.cell.scenario import load_cell_scenario
    from topo_drake.cell.see_through import mark_seen_through
    from topo_drake.cell.station import CellPhysics, build_station, place_object
    from topo_drake.errors import TopoDrakeError
    from topo_drake.hands import get_hand
    from topo_drake.holes import hole_curves
    from topo_drake.report import format_table
    from topo_drake.scenario import load_scenario
    from topo_drake.topology import find_loops

    sc = load_cell_scenario("cell")
    hand, physics = get_hand(sc.hand), CellPhysics()
    name, mesh = load_object_mesh(args.object, args.scale)
    vhacd = load_scenario(sc.hand_scenario).object.vhacd.to_kwargs()
    pieces = physics_pieces(mesh, vhacd, physics.object_hulls)
    curves = [np.asarray(c) * args.scale for c in hole_curves(name)]
    target = [float(v) for v in args.target.split(",")]
    seeds = _seeds(args.seeds)
    kinds = ("hole kept", "hole set aside", "rim only", "no loop")
    rows, records = [], []
    for spec in args.cameras.split(";"):
        scenario = copy.deepcopy(sc)
        scenario.cameras = [camera_config(sc, spec, target)]
        counts = dict.fromkeys(kinds, 0)
        # one station per camera; each seed only moves the object (a free body) in the context
        station = build_station(
            scenario, mesh, pieces, place_object(mesh, seeds[0], scenario.placement), physics, cameras=1
        )
        context = station.diagram.CreateDefaultContext()
        plant_context = station.plant.GetMyMutableContextFromRoot(context)
        for seed in seeds:
            X_WO = place_object(mesh, seed, scenario.placement)
            station.plant.SetFreeBodyPose(plant_context, station.object_body, X_WO)
            try:
                rendered, seen, points = perceive(station, context, scenario.perception, 1, seed)
                loops = find_loops(points, seed=seed, hand_min_diameter=hand.min_loop_diameter)
                loops, _ = mark_seen_through(loops, rendered, seen.points)
                kind = classify(loops, X_WO, curves)
            except TopoDrakeError:
                kind = "no loop"
            counts[kind] += 1
            records.append({"camera": spec, "seed": seed, "view": kind})
        rows.append({"camera": spec, "seeds": len(seeds), **counts})
        print(json.dumps(rows[-1]), flush=True)
    print(f"{name} x{args.scale:g}, seeds {args.seeds}, one camera each (load {os.getloadavg()[0]:.1f})")
    print(format_table(rows))
    if args.json:
        from topo_drake.report import write_json

        write_json(args.json, records)


if __name__ == "__main__":
    main()
