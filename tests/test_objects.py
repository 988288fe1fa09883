"""The object library: watertight meshes in metres whose topology is what each object promises.

Truths from outside the code under test: the Euler characteristic of the mesh (genus of a
watertight solid), gudhi's Betti numbers of a filtered Delaunay complex built here from
scipy's qhull on sampled noisy points, the committed mesh files, and plain geometry.
"""

import dataclasses
import filecmp
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from topo_drake import objects
from topo_drake.errors import InputError, ParameterError
from topo_drake.objects import shapes

REPO = Path(__file__).resolve().parent.parent
PROCEDURAL = [n for n, s in objects.OBJECTS.items() if s.source == "procedural"]
ALL_NAMES = [
    "torus",
    "double_torus",
    "cup",
    "chair",
    "scissors",
    "toy",
    "sphere",
    "box",
    "ycb_mug",
    "ycb_scissors",
]

# Edge limits (m) near the middle of the range over which b1 was measured stable for 10 seeds
# (models/objects/README.md); the test uses other seeds.
MID_EDGE = {
    "torus": 0.045,
    "double_torus": 0.035,
    "cup": 0.03,
    "chair": 0.05,
    "scissors": 0.028,
    "toy": 0.045,
    "sphere": 0.05,
    "box": 0.05,
}
# Objects whose measured stable range does not contain the paper's 4 cm (models/objects/README.md).
NOT_4CM = {"chair"}


# ----------------------------------------------------------------------------- helpers


def noisy_cloud(mesh: trimesh.Trimesh, seed: int, n: int = 2100, sigma: float = 0.003) -> np.ndarray:
    """(n,3) points uniform on the surface + N(0, sigma) noise, randomly rotated."""
    rng = np.random.default_rng(seed)
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=rng)
    pts = pts + rng.normal(0.0, sigma, pts.shape)
    return pts @ Rotation.random(random_state=seed).as_matrix().T


def gudhi_betti(points: np.ndarray, max_edge: float) -> list[int]:
    """Betti numbers (gudhi) of the Delaunay complex keeping simplices whose edges are <= max_edge."""
    gudhi = pytest.importorskip("gudhi")
    tets = np.sort(Delaunay(points).simplices, axis=1)
    edge_pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    lengths = np.linalg.norm(
        points[tets[:, [p[0] for p in edge_pairs]]] - points[tets[:, [p[1] for p in edge_pairs]]], axis=2
    )  # (T,6)
    st = gudhi.SimplexTree()
    st.insert_batch(np.arange(len(points))[None, :], np.zeros(len(points)))
    ok_edge = lengths <= max_edge
    for k, (i, j) in enumerate(edge_pairs):  # every kept edge (also those of dropped tetrahedra)
        e = tets[ok_edge[:, k]][:, [i, j]]
        st.insert_batch(e.T, np.zeros(len(e)))
    for tri, ks in [
        ((0, 1, 2), (0, 1, 3)),
        ((0, 1, 3), (0, 2, 4)),
        ((0, 2, 3), (1, 2, 5)),
        ((1, 2, 3), (3, 4, 5)),
    ]:
        t = tets[ok_edge[:, list(ks)].all(axis=1)][:, list(tri)]
        st.insert_batch(t.T, np.zeros(len(t)))
    keep = tets[ok_edge.all(axis=1)]
    st.insert_batch(keep.T, np.zeros(len(keep)))
    st.compute_persistence(persistence_dim_max=True)
    b = st.betti_numbers() + [0, 0, 0]
    return b[:3]


def genus(mesh: trimesh.Trimesh) -> float:
    """Genus of a closed connected surface from its Euler characteristic: (2 - chi) / 2."""
    return (2 - mesh.euler_number) / 2


# ----------------------------------------------------------------------------- registry


def test_names_and_specs():
    assert objects.object_names() == ALL_NAMES
    assert set(objects.OBJECTS) == set(ALL_NAMES)
    expected = {
        "torus": 1,
        "double_torus": 2,
        "cup": 1,
        "chair": 7,
        "scissors": 2,
        "toy": 1,
        "sphere": 0,
        "box": 0,
        "ycb_mug": 1,
        "ycb_scissors": 2,
    }
    for name, spec in objects.OBJECTS.items():
        assert spec.name == name
        assert spec.expected_b1 == expected[name]
        assert spec.description and "\n" not in spec.description
        assert spec.to_dict()["expected_b1"] == expected[name]
    assert dict(objects.OBJECTS["cup"].params) == {"scale": 1.0}
    assert objects.OBJECTS["ycb_mug"].source == "models/objects/ycb/025_mug.obj"
    assert objects.OBJECTS["ycb_scissors"].source == "models/objects/ycb/037_scissors.obj"


def test_spec_is_frozen():
    spec = objects.OBJECTS["cup"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.expected_b1 = 3
    with pytest.raises(TypeError):
        spec.params["scale"] = 2.0


def test_describe_objects_matches_meshes():
    rows = objects.describe_objects()
    assert [r["name"] for r in rows] == ALL_NAMES
    for r in rows:
        mesh = objects.get_mesh(r["name"])
        np.testing.assert_allclose(r["extents"], mesh.extents, rtol=1e-12)
        assert r["expected_b1"] == objects.OBJECTS[r["name"]].expected_b1
        assert set(r) >= {"name", "extents", "expected_b1", "description"}


# ----------------------------------------------------------------------------- meshes


@pytest.mark.parametrize("name", PROCEDURAL)
def test_watertight_genus_equals_expected_b1(name):
    mesh = objects.get_mesh(name)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    assert mesh.body_count == 1
    assert mesh.volume > 0
    assert genus(mesh) == objects.OBJECTS[name].expected_b1
    # robust to vertex merging, as any loader does
    merged = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=True)
    assert merged.is_watertight and genus(merged) == objects.OBJECTS[name].expected_b1


@pytest.mark.parametrize("name", ALL_NAMES)
def test_metres_scale(name):
    ext = objects.get_mesh(name).extents
    assert 0.015 <= ext.min() and ext.max() <= 0.7, ext  # metres, not millimetres


def test_get_mesh_returns_a_copy():
    a = objects.get_mesh("torus")
    a.apply_translation([1.0, 0.0, 0.0])
    b = objects.get_mesh("torus")
    assert abs(b.bounds.mean(axis=0)[0]) < 1e-9


def test_ycb_scans_load():
    mug = objects.get_mesh("ycb_mug")
    sc = objects.get_mesh("ycb_scissors")
    np.testing.assert_allclose(mug.extents, [0.117, 0.093, 0.081], atol=1e-3)
    np.testing.assert_allclose(sc.extents, [0.204, 0.087, 0.020], atol=1e-3)
    assert not mug.is_watertight  # as scanned


def test_cup_handle_admits_barrett_fingers():
    """At scale 1 the handle leaves a free opening >= 5 cm deep and >= 6 cm high (fingers ~25 mm)."""
    mesh = objects.get_mesh("cup")
    R = shapes.CUP["radius"]
    # probe a 25 mm x 25 mm finger cross-section: points on a grid in the opening's mid plane
    # are outside the solid and farther than half a finger width from it
    zc = 0.5 * shapes.CUP["height"] + 0.003
    xs = np.linspace(R + 0.0125, R + 0.055 - 0.0125, 5)
    zs = np.linspace(zc - 0.035 + 0.0125, zc + 0.035 - 0.0125, 5)
    probe = np.array([[x, 0.0, z] for x in xs for z in zs])
    assert not mesh.contains(probe).any()
    dist = np.abs(trimesh.proximity.signed_distance(mesh, probe))
    assert dist.min() >= 0.0125 - 1e-6
    # and the handle closes the opening: the vertical bar is hit at the far side
    assert mesh.contains([[R + 0.055 + 0.010, 0.0, zc]]).all()


@pytest.mark.parametrize("scale", [0.4, 0.6, 1.0, 1.4])
def test_cup_scale(scale):
    base = objects.get_mesh("cup")
    mesh = objects.get_mesh("cup", scale=scale)
    np.testing.assert_allclose(mesh.extents, scale * base.extents, rtol=1e-9)
    np.testing.assert_allclose(mesh.volume, scale**3 * base.volume, rtol=1e-9)
    assert mesh.is_watertight and genus(mesh) == 1
    np.testing.assert_allclose(mesh.bounds[0][2], 0.0, atol=1e-12)  # still standing on z = 0


def test_committed_meshes_equal_generator():
    for name in PROCEDURAL:
        path = objects.mesh_path(name)
        assert path == REPO / "topo_drake" / "models" / "objects" / f"{name}.obj"
        stored = trimesh.load(path, process=False, force="mesh")
        made = objects.get_mesh(name)
        assert stored.faces.shape == made.faces.shape, name
        np.testing.assert_array_equal(stored.faces, made.faces)
        np.testing.assert_allclose(stored.vertices, made.vertices, atol=1e-8)
        loaded = trimesh.load(path, force="mesh")  # default processing, as io.py would
        assert loaded.is_watertight and genus(loaded) == objects.OBJECTS[name].expected_b1


def test_regeneration_command_reproduces_committed_files(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "topo_drake.objects", "--write", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    for name in PROCEDURAL:
        assert filecmp.cmp(
            tmp_path / f"{name}.obj", REPO / "models" / "objects" / f"{name}.obj", shallow=False
        ), name
    readme = (REPO / "models" / "objects" / "README.md").read_text()
    assert "python -m topo_drake.objects --write models/objects" in readme
    assert "python -m topo_drake.objects --write models/objects" in objects.__doc__


def test_no_heavy_imports():
    code = (
        "import sys, topo_drake.objects as o; o.get_mesh('cup'); "
        "bad = [m for m in ('pydrake', 'open3d', 'ompl') if m in sys.modules]; "
        "assert not bad, bad"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


# ----------------------------------------------------------------------------- errors


def test_unknown_object_message_lists_valid_names():
    with pytest.raises(InputError) as e:
        objects.get_mesh("teapot")
    msg = str(e.value)
    assert "\n" not in msg and "teapot" in msg
    for name in ALL_NAMES:
        assert name in msg


@pytest.mark.parametrize("scale", [0.39, 1.41, 0.0, -1.0, math.nan, math.inf])
def test_cup_scale_out_of_range(scale):
    with pytest.raises(ParameterError) as e:
        objects.get_mesh("cup", scale=scale)
    msg = str(e.value)
    assert "\n" not in msg and "0.4" in msg and "1.4" in msg


def test_cup_scale_not_a_number():
    with pytest.raises(ParameterError, match=r"cup scale must be a number"):
        objects.get_mesh("cup", scale="big")


def test_unknown_parameter():
    with pytest.raises(ParameterError, match=r"object 'torus' has no parameter scale \(valid: none\)"):
        objects.get_mesh("torus", scale=1.0)
    with pytest.raises(ParameterError, match=r"object 'cup' has no parameter size \(valid: scale\)"):
        objects.get_mesh("cup", size=2)


# ----------------------------------------------------------------------------- loops from samples


@pytest.mark.parametrize("name", PROCEDURAL)
def test_sampled_loops_match_expected_b1(name):
    """2100 points, 3 mm noise, random rotation: gudhi's b1 of the filtered Delaunay complex
    equals expected_b1, at an edge limit inside the measured stable range and at the
    paper's fixed 4 cm rule (which every procedural object but the chair satisfies: its 15 mm
    sample spacing leaves sampling gaps alive up to 4.4 cm)."""
    mesh = objects.get_mesh(name)
    exp = objects.OBJECTS[name].expected_b1
    for seed in (101, 202):
        pts = noisy_cloud(mesh, seed)
        for edge in sorted({MID_EDGE[name]} | ({0.04} if name not in NOT_4CM else set())):
            b0, b1, _ = gudhi_betti(pts, edge)
            assert (b0, b1) == (1, exp), (name, seed, edge, b0, b1)


@pytest.mark.parametrize("name,edge,more_than", [("torus", 0.008, 1), ("chair", 0.025, 7)])
def test_too_small_edge_limit_gives_spurious_loops(name, edge, more_than):
    """The test above can fail: far below the stable range, sampling gaps appear as loops."""
    b0, b1, _ = gudhi_betti(noisy_cloud(objects.get_mesh(name), 7), edge)
    assert b1 > more_than


def test_too_large_edge_limit_fills_the_holes():
    """Far above the stable range the holes fill in (the torus' 13 cm hole at 15 cm)."""
    assert gudhi_betti(noisy_cloud(objects.get_mesh("torus"), 7), 0.15)[1] == 0
