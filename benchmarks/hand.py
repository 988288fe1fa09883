"""Benchmark: the hand-scene queries of one control iteration (targets: <= 1 ms; task map: <= 0.35 ms).

Cases (torus, scenario defaults), each the median over repeated calls cycling through several
seeded configurations of the kind named (so that no Drake cache is reused between calls):

- step: set a configuration p = (pose, u) + control curves + their Jacobians + one
  signed-distance query (max_distance 1 cm) -- target <= 1 ms;
- task_kinematics: the combined query the task map evaluates per control iteration (curves,
  their Jacobians, palm centre and its Jacobian, signed distances), after SetPositions, near
  contact, at 1 cm and 2 cm -- target <= 0.35 ms at 1 cm -- against the same four separate calls;
- the controller's pose round trip: pose_u_from + integrate + q_from, and integrate_q.

Reference measured in the same run: one bare plant.SetPositions + one
CalcJacobianTranslationalVelocity; the "x ref" column is the ratio (the machine is shared).

`--vhacd` instead measures convex-decomposition settings (pieces, V-HACD seconds, distance
accuracy against trimesh, raw signed-distance query cost near contact); see `vhacd_study`.

Run: python benchmarks/hand.py [--repeats 2000] [--vhacd-params JSON]
     python benchmarks/hand.py --vhacd [--objects torus,cup,ycb_mug] [--settings "64 hulls,32 hulls"]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable

from topo_drake import objects
from topo_drake.scene import HandScene


def median_seconds(fn, repeats: int) -> float:
    """Median wall time (s) of fn(i) over `repeats` calls (after one warm-up call)."""
    fn(0)
    ts = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn(i)
        ts[i] = time.perf_counter() - t0
    return float(np.median(ts))


def find_poses(scene: HandScene, lo: float, hi: float, n: int = 1, seed: int = 0, box=None):
    """n seeded random hand configurations (pose, u) whose min hand-object distance lies in (lo, hi]."""
    rng = np.random.default_rng(seed)
    v = scene.object_mesh[0]
    centre, half = 0.5 * (v.max(axis=0) + v.min(axis=0)), 0.5 * (v.max(axis=0) - v.min(axis=0)) + 0.12
    out = []
    for _ in range(40000):
        q = rng.normal(size=4)
        X = RigidTransform(Quaternion(q / np.linalg.norm(q)), centre + rng.uniform(-half, half))
        u = rng.uniform(scene.hand.u_lower, scene.hand.u_upper)
        scene.set_configuration(X, u)
        if lo < scene.signed_distance(0.05).min_distance <= hi:
            out.append((X, u))
            if len(out) == n:
                return out
    raise RuntimeError("no pose found")


def find_pose(scene: HandScene, lo: float, hi: float, seed: int = 0):
    """One seeded configuration (pose, u) with the min hand-object distance in (lo, hi]."""
    return find_poses(scene, lo, hi, 1, seed)[0]


def _pairs_at(scene: HandScene, X, u, max_distance: float) -> int:
    scene.set_configuration(X, u)
    return len(scene.signed_distance(max_distance).links)


def query_benchmarks(
    repeats: int, poses_per_case: int = 8, vhacd: dict | None = None
) -> list[tuple[str, float, float | None]]:
    """Rows (name, median seconds, target seconds or None); vhacd: V-HACD overrides."""
    t0 = time.perf_counter()
    scene = HandScene(objects.get_mesh("torus"), vhacd=vhacd)
    print(
        f"scene build {time.perf_counter() - t0:.2f} s, {len(scene.decomposition.pieces)} convex pieces "
        f"(cache: {scene.decomposition.from_cache})"
    )
    plant, ctx = scene.plant, scene.plant_context
    q0 = plant.GetPositions(ctx).copy()
    frame = plant.GetFrameByName("f1_tip")
    world = plant.world_frame()
    p = np.zeros((3, 1))

    def reference(i=0):
        q0[-1] = 1e-3 * (i % 2)
        plant.SetPositions(ctx, q0)
        plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, frame, p, world, world)

    rows = [
        (
            "reference: SetPositions + 1 CalcJacobianTranslationalVelocity",
            median_seconds(reference, repeats),
            None,
        )
    ]
    cases = {
        "free space (> 5 cm)": find_poses(scene, 0.05, np.inf, poses_per_case, 1),
        "near contact (2-8 mm)": find_poses(scene, 0.002, 0.008, poses_per_case, 2),
        "penetrating (-5..0 mm)": find_poses(scene, -0.005, 0.0, poses_per_case, 3),
    }
    qs = {name: [scene.q_from(X, u) for X, u in ps] for name, ps in cases.items()}
    for name, ps in cases.items():
        k = np.mean([_pairs_at(scene, X, u, 0.01) for X, u in ps])

        def step(i=0, ps=ps):
            X, u = ps[i % len(ps)]
            scene.set_configuration(X, u)
            scene.control_curves()
            scene.control_curve_jacobians()
            scene.signed_distance(0.01)

        rows.append((f"step, {name}, {k:.1f} link pairs", median_seconds(step, repeats), 1e-3))
    for name, md, target in (
        ("near contact (2-8 mm)", 0.01, 0.35e-3),
        ("near contact (2-8 mm)", 0.02, None),
        ("free space (> 5 cm)", 0.01, None),
        ("penetrating (-5..0 mm)", 0.01, None),
    ):
        q_list = qs[name]

        def combined(i=0, q_list=q_list, md=md):
            plant.SetPositions(ctx, q_list[i % len(q_list)])
            scene.task_kinematics(max_distance=md)

        def separate(i=0, q_list=q_list, md=md):
            plant.SetPositions(ctx, q_list[i % len(q_list)])
            scene.control_curves()
            scene.control_curve_jacobians()
            scene.palm_centre_jacobian()
            scene.signed_distance(md)

        def raw_query(i=0, q_list=q_list, md=md):
            plant.SetPositions(ctx, q_list[i % len(q_list)])
            scene.query_object().ComputeSignedDistancePairwiseClosestPoints(md)

        tag = f"{name}, {md * 100:.0f} cm"
        rows.append((f"task_kinematics, {tag}", median_seconds(combined, repeats), target))
        rows.append((f"  4 separate calls, {tag}", median_seconds(separate, repeats), None))
        rows.append(
            ("  of which Drake's raw signed-distance query", median_seconds(raw_query, repeats), None)
        )
    q_near = qs["near contact (2-8 mm)"]
    rng = np.random.default_rng(0)
    dps = rng.normal(size=(16, scene.hand.n_tangent))

    def round_trip(i=0):
        pose, u = scene.pose_u_from(q_near[i % len(q_near)])
        pose, u = scene.integrate(pose, u, dps[i % 16], 0.01)
        scene.q_from(pose, u)

    rows.append(("pose_u_from + integrate + q_from", median_seconds(round_trip, repeats), None))
    rows.append(
        (
            "integrate_q",
            median_seconds(
                lambda i=0: scene.integrate_q(q_near[i % len(q_near)], dps[i % 16], 0.01), repeats
            ),
            None,
        )
    )
    return rows


def print_rows(rows) -> None:
    ref = rows[0][1]
    print(f"\n{'case':<66} {'median us':>10} {'x ref':>7} {'target':>8} {'met':>4}")
    for name, t, target in rows:
        tgt = "" if target is None else f"{target * 1e3:.2f} ms"
        ok = "" if target is None else ("yes" if t <= target else "NO")
        print(f"{name:<66} {t * 1e6:>10.1f} {t / ref:>7.1f} {tgt:>8} {ok:>4}")


# ----------------------------------------------------------------------------- V-HACD settings
#: Settings measured by `vhacd_study` (overrides of topo_drake.collision.DEFAULT_VHACD).
VHACD_SETTINGS = {
    "128 hulls (default)": {},
    "96 hulls": {"maxConvexHulls": 96},
    "64 hulls": {"maxConvexHulls": 64},
    "48 hulls": {"maxConvexHulls": 48},
    "32 hulls": {"maxConvexHulls": 32},
    "64 hulls, err 0.5%": {"maxConvexHulls": 64, "minimumVolumePercentErrorAllowed": 0.5},
    "64 hulls, err 0.2%": {"maxConvexHulls": 64, "minimumVolumePercentErrorAllowed": 0.2},
    "64 hulls, depth 14": {"maxConvexHulls": 64, "maxRecursionDepth": 14},
    "64 hulls, no shrinkWrap": {"maxConvexHulls": 64, "shrinkWrap": False},
    "64 hulls, 32 vertices": {"maxConvexHulls": 64, "maxNumVerticesPerCH": 32},
    "128 hulls, 32 vertices": {"maxNumVerticesPerCH": 32},
    "64 hulls, best plane": {"maxConvexHulls": 64, "findBestPlane": True},
    "64 hulls, 1M voxels": {"maxConvexHulls": 64, "resolution": 1_000_000},
}


def _probe_points(mesh, seed: int, n: int = 1500, offsets=(0.001, 0.002, 0.005, 0.01, 0.015)):
    """Points offset outward from seeded surface samples, with their exact distances (trimesh)."""
    import trimesh

    pts, fi = trimesh.sample.sample_surface(mesh, n, seed=seed)
    P = np.vstack([pts + t * mesh.face_normals[fi] for t in offsets])
    truth = -trimesh.proximity.signed_distance(mesh, P)  # trimesh: positive inside
    keep = truth > 0.0005
    return P[keep], truth[keep]


def _raw_query_seconds(scene: HandScene, qs, md: float, reps: int) -> tuple[float, float]:
    """(mean over configurations of the median raw query time (s), mean number of pairs)."""
    plant, ctx = scene.plant, scene.plant_context
    meds, npairs = [], []
    for q in qs:
        q2 = q.copy()
        q2[-1] += 1e-5
        ts = np.empty(reps)
        for i in range(reps):
            t0 = time.perf_counter()
            plant.SetPositions(ctx, q if i % 2 else q2)
            pairs = scene.query_object().ComputeSignedDistancePairwiseClosestPoints(md)
            ts[i] = time.perf_counter() - t0
        meds.append(np.median(ts))
        npairs.append(len(pairs))
    return float(np.mean(meds)), float(np.mean(npairs))


def vhacd_study(names, objs, reps: int = 200) -> list[dict]:
    """Pieces / V-HACD time / accuracy / signed-distance cost of each setting on each object.

    Accuracy: Drake's distance from points 1-15 mm outside the surface to the pieces minus the
    exact distance to the mesh (trimesh): positive = the pieces lie inside the surface (gap),
    negative = they bulge out. Query cost: Drake's raw ComputeSignedDistancePairwiseClosestPoints
    after SetPositions at 15 seeded near-contact configurations (2-8 mm, found with the default
    pieces), at 1 cm and 2 cm.
    """
    from topo_drake.collision import convex_decomposition

    rows = []
    for obj in objs:
        mesh = objects.get_mesh(obj)
        P, truth = _probe_points(mesh, seed=0)
        ref = HandScene(mesh)
        qs = [ref.q_from(X, u) for X, u in find_poses(ref, 0.002, 0.008, 15, seed=1)]
        for name in names:
            t0 = time.perf_counter()
            dec = convex_decomposition(mesh, VHACD_SETTINGS[name], cache=False)
            secs = time.perf_counter() - t0
            scene = HandScene(mesh, decomposition=dec)
            err = scene.object_distance_to_points(P) - truth
            t10, k10 = _raw_query_seconds(scene, qs, 0.01, reps)
            t20, k20 = _raw_query_seconds(scene, qs, 0.02, reps)
            row = {
                "object": obj,
                "setting": name,
                "pieces": len(dec.pieces),
                "vertices": int(sum(len(p) for p in dec.pieces)),
                "vhacd_s": secs,
                "err_max_mm": 1e3 * np.abs(err).max(),
                "err_p99_mm": 1e3 * np.quantile(np.abs(err), 0.99),
                "bulge_mm": -1e3 * err.min(),
                "gap_mm": 1e3 * err.max(),
                "query_1cm_us": 1e6 * t10,
                "pairs_1cm": k10,
                "query_2cm_us": 1e6 * t20,
                "pairs_2cm": k20,
            }
            rows.append(row)
            print(
                f"{obj:<8} {name:<24} {row['pieces']:>4} pieces {secs:>6.1f} s  err max {row['err_max_mm']:.2f} "
                f"p99 {row['err_p99_mm']:.2f} mm (bulge {row['bulge_mm']:.2f}, gap {row['gap_mm']:.2f})  "
                f"query 1 cm {row['query_1cm_us']:.0f} us / {k10:.1f} pairs, 2 cm {row['query_2cm_us']:.0f} us / "
                f"{k20:.1f} pairs",
                flush=True,
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=2000)
    ap.add_argument("--vhacd", action="store_true", help="measure convex-decomposition settings instead")
    ap.add_argument("--objects", default="torus,cup,ycb_mug")
    ap.add_argument("--settings", default="all", help="comma-separated VHACD_SETTINGS names, or all")
    ap.add_argument(
        "--vhacd-params", default=None, help="V-HACD overrides as JSON, e.g. '{\"maxConvexHulls\": 64}'"
    )
    args = ap.parse_args()
    if args.vhacd:
        names = list(VHACD_SETTINGS) if args.settings == "all" else args.settings.split(",")
        vhacd_study(names, args.objects.split(","))
        return
    import json

    print_rows(
        query_benchmarks(args.repeats, vhacd=json.loads(args.vhacd_params) if args.vhacd_params else None)
    )


if __name__ == "__main__":
    main()
