"""Input loading and validation: every format, every bad-input case with its message."""

import numpy as np
import pytest
import trimesh
from conftest import torus_points

from topo_drake.errors import InputError, ParameterError, PointCloudError
from topo_drake.io import load_points, parse_view, sample_surface, visible_points
from topo_drake.validation import validate_points


def write_cloud(path, pts):
    ext = path.suffix
    if ext == ".npy":
        np.save(path, pts)
    elif ext == ".csv":
        np.savetxt(path, pts, delimiter=",", header="x,y,z", comments="")
    elif ext in (".xyz", ".txt"):
        np.savetxt(path, pts)
    elif ext == ".ply":
        trimesh.PointCloud(pts).export(path)
    elif ext == ".pcd":
        import open3d as o3d

        o3d.io.write_point_cloud(str(path), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)))
    return path


@pytest.mark.parametrize("ext", [".npy", ".csv", ".xyz", ".txt", ".ply", ".pcd"])
def test_cloud_formats_round_trip(tmp_path, cloud, ext):
    path = write_cloud(tmp_path / f"c{ext}", cloud)
    got = load_points(path)
    assert got.mesh is None
    np.testing.assert_allclose(got.points, cloud, atol=1e-6)


@pytest.mark.parametrize("ext", [".obj", ".stl", ".ply", ".off", ".glb"])
def test_mesh_formats_are_sampled(tmp_path, ext):
    mesh = trimesh.creation.torus(0.1, 0.03)
    path = tmp_path / f"m{ext}"
    mesh.export(path)
    got = load_points(path, points=500, noise=0.0, seed=3)
    assert got.points.shape == (500, 3)
    # noise-free samples lie on the surface
    _, dist, _ = trimesh.proximity.closest_point(mesh, got.points)
    assert dist.max() < 1e-6


def test_sampling_is_uniform_by_area():
    box = trimesh.creation.box([1.0, 0.1, 0.1])
    pts = sample_surface(box, 40000, np.random.default_rng(0))
    # the two 1 x 0.1 faces at z=+-0.05 hold 0.1/0.42 of the area each
    share = np.mean(np.isclose(np.abs(pts[:, 2]), 0.05))
    assert abs(share - 0.2 / 0.42) < 0.01


def test_defaults_are_the_papers(tmp_path):
    mesh = trimesh.creation.torus(0.1, 0.03)
    path = tmp_path / "t.stl"
    mesh.export(path)
    got = load_points(path)
    assert got.points.shape == (2100, 3)
    _, dist, _ = trimesh.proximity.closest_point(mesh, got.points)
    # distance to the surface of N(0, 3 mm^2 I) noise: RMS of the normal part ~ 3 mm
    assert 0.0025 < np.sqrt(np.mean(dist**2)) < 0.0035


def test_same_seed_same_points_other_seed_other_points(tmp_path):
    mesh = trimesh.creation.torus(0.1, 0.03)
    path = tmp_path / "t.obj"
    mesh.export(path)
    a, b, c = (load_points(path, seed=s).points for s in (1, 1, 2))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_scale_scales(tmp_path, cloud):
    path = write_cloud(tmp_path / "c.npy", cloud)
    np.testing.assert_allclose(load_points(path, scale=2.5).points, 2.5 * cloud)


def test_cloud_subset_and_noise_only_when_asked(tmp_path, cloud):
    path = write_cloud(tmp_path / "c.npy", cloud)
    sub = load_points(path, points=100, seed=0).points
    assert sub.shape == (100, 3)
    assert np.all(np.isin(sub[:, 0], cloud[:, 0]))
    noisy = load_points(path, noise=0.01).points
    assert 0.005 < np.std(noisy - cloud) < 0.015


def test_view_keeps_visible_side():
    pts = torus_points(3000)
    path_pts = visible_points(pts, np.array([0.0, 0.0, 1.0]))
    assert 0.2 * len(pts) < len(path_pts) < 0.8 * len(pts)
    # seen from above: the top of the tube is visible, its bottom much less
    assert np.mean(path_pts[:, 2] > 0) > 0.8


def test_view_inside_object_is_an_error():
    pts = torus_points(500)
    with pytest.raises(ParameterError, match="inside the object"):
        visible_points(pts, np.zeros(3))


# ---- bad input: one clear message each -------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_points(tmp_path / "missing.ply")


def test_unknown_name_lists_objects():
    with pytest.raises(InputError, match="neither a file nor a built-in object.*cup"):
        load_points("nosuchobject")


def test_unknown_extension(tmp_path):
    path = tmp_path / "cloud.foo"
    path.write_text("1 2 3\n")
    with pytest.raises(InputError, match="unknown file extension '.foo'"):
        load_points(path)


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        load_points(tmp_path)


@pytest.mark.parametrize(
    "name,content",
    [
        ("bad.ply", b"garbage\x00\x01 not a ply"),
        ("bad.obj", b"garbage that is not an obj\n"),
        ("bad.stl", b"xx"),
        ("bad.npy", b"nonsense"),
        ("bad.pcd", b"nonsense"),
        ("bad.glb", b"nonsense"),
        ("bad.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n"),
        ("bad.csv", b"1,2,3\n4,5,six\n"),
        ("bad.xyz", b"1 2\n3 4\n"),
    ],
)
def test_corrupt_files(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError, match="cannot read") as info:
        load_points(path)
    assert "\n" not in str(info.value)


def test_unreadable_file(tmp_path, cloud):
    import os

    path = write_cloud(tmp_path / "c.xyz", cloud)
    os.chmod(path, 0)
    if os.access(path, os.R_OK):  # root reads anything; simulate with a non-UTF-8 file instead
        path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="cannot read"):
        load_points(path)


def test_empty_cloud(tmp_path):
    path = tmp_path / "empty.xyz"
    path.write_text("")
    with pytest.raises(PointCloudError, match="empty"):
        load_points(path)


def test_few_nans_dropped_with_note(cloud):
    pts = cloud.copy()
    pts[3, 1] = np.nan
    pts[5, 0] = np.inf
    got, notes = validate_points(pts)
    assert len(got) == len(cloud) - 2
    assert any("dropped 2 points" in n for n in notes)


def test_many_nans_are_an_error(cloud):
    pts = cloud.copy()
    pts[:20, 0] = np.nan
    with pytest.raises(PointCloudError, match="NaN or infinite"):
        validate_points(pts)


def test_too_few_points():
    with pytest.raises(PointCloudError, match="at least 10"):
        validate_points(np.random.default_rng(0).random((9, 3)))


def test_coplanar_and_collinear():
    rng = np.random.default_rng(0)
    flat = np.column_stack([rng.random((100, 2)), 1e-6 * rng.random(100)])
    with pytest.raises(PointCloudError, match="coplanar"):
        validate_points(flat)
    line = np.outer(rng.random(100), [1.0, 2.0, 3.0]) + 1e-7 * rng.random((100, 3))
    with pytest.raises(PointCloudError, match="collinear"):
        validate_points(line)


def test_duplicates_merged_with_note(cloud):
    pts = np.vstack([cloud, cloud[:50]])
    got, notes = validate_points(pts)
    assert len(got) == len(cloud)
    assert any("merged 50 duplicate" in n for n in notes)


def test_millimetres_suggest_scale(cloud):
    with pytest.raises(PointCloudError, match=r"millimetres; try --scale 0.001"):
        validate_points(cloud * 1000.0)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"points": 5}, "--points"),
        ({"noise": -1.0}, "--noise"),
        ({"scale": 0.0}, "--scale"),
        ({"view": (1.0, 2.0)}, "--view"),
    ],
)
def test_bad_parameters(tmp_path, cloud, kwargs, match):
    path = write_cloud(tmp_path / "c.npy", cloud)
    with pytest.raises(ParameterError, match=match):
        load_points(path, **kwargs)


def test_parse_view():
    np.testing.assert_array_equal(parse_view("1,2.5,-3"), [1.0, 2.5, -3.0])
    with pytest.raises(ParameterError, match="three comma-separated"):
        parse_view("1,2")
    with pytest.raises(ParameterError, match="three comma-separated"):
        parse_view("a,b,c")
