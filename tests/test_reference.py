"""The full-mesh pieces that grasps planned from a view are verified against
(``Scenario.object.reference_vhacd``, ``topo_drake.verify.reference``): how far they stand out
of the mesh, measured against the mesh itself (trimesh's signed distance of points sampled
on each piece's hull), on the built-in cup, a watertight mesh with a 10 mm handle."""

import numpy as np
import pytest

pytest.importorskip("pydrake")


def _outside_mm(mesh, pieces) -> np.ndarray:
    """Per piece, how far its hull reaches outside ``mesh`` (mm; 0 when it stays inside)."""
    import trimesh

    out = []
    for p in pieces:
        hull = trimesh.convex.convex_hull(p)
        pts = trimesh.sample.sample_surface(hull, 200, seed=0)[0]
        out.append(max(0.0, -float(trimesh.proximity.signed_distance(mesh, pts).min())))
    return 1000 * np.array(out)


def test_reference_pieces_follow_the_mesh_closer_than_the_planners():
    from topo_drake.collision import convex_decomposition
    from topo_drake.objects import get_mesh
    from topo_drake.scenario import load_scenario

    obj = load_scenario("barrett").object
    mesh = get_mesh("cup")
    assert mesh.is_watertight
    planner = _outside_mm(mesh, convex_decomposition(mesh, obj.vhacd).pieces)
    reference = _outside_mm(mesh, convex_decomposition(mesh, obj.reference_vhacd).pieces)
    assert len(reference) > len(planner)
    assert np.median(reference) < 0.5 and np.percentile(reference, 90) < 2.0
    assert np.percentile(reference, 90) < 0.5 * np.percentile(planner, 90)
