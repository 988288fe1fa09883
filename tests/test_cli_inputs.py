"""Bad inputs and options through the real CLI: exit status 2, one line naming the problem,
and no file changed or appeared (the input's folder is compared before and after)."""

import json

import numpy as np
import pytest
import trimesh
from cli_run import one_error_line, run_main, snapshot
from conftest import torus_points

from topo_drake.hands import get_hand
from topo_drake.objects import get_mesh


@pytest.fixture
def work(tmp_path):
    """A folder with a torus cloud (.npy and .ply) and cup meshes in several states."""
    np.save(tmp_path / "x.npy", torus_points(1500))
    trimesh.PointCloud(torus_points(1500)).export(tmp_path / "x.ply")
    cup = get_mesh("cup")
    cup.export(tmp_path / "cup.ply", encoding="ascii")
    cup.export(tmp_path / "cup.obj")
    return tmp_path


def check_refused(folder, args, *fragments, cwd=None):
    before = snapshot(folder)
    code, out, err = run_main(*args, cwd=cwd)
    assert code == 2, (out, err)
    line = one_error_line(err, *fragments)
    assert snapshot(folder) == before
    return line


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["loops", "x.npy", "--json", "x.npy"], "the JSON output x.npy is the input x.npy"),
        (["loops", "x.ply", "--plot", "x.ply"], "the plot output x.ply is the input x.ply"),
        (["loops", "x.npy", "--plot-persistence", "./x.npy"], "is the input"),
        (["grasp", "x.npy", "--json", "x.npy"], "the JSON output x.npy is the input x.npy"),
        (["grasp", "x.npy", "--html", "x.npy"], "is the input"),
        (["grasp", "x.npy", "--out", "."], "contains the input"),
        (["loops", "x.npy", "--json", "a.json", "--plot", "a.json"], "also another output"),
    ],
)
def test_output_onto_the_input_is_refused(work, args, fragment):
    check_refused(work, args, fragment, cwd=work)


def test_output_through_a_link_to_the_input_is_refused(work):
    (work / "link.npy").symlink_to(work / "x.npy")
    check_refused(work, ["loops", "x.npy", "--json", "link.npy"], "is the input", cwd=work)


def test_truncated_ascii_ply(work):
    lines = (work / "cup.ply").read_bytes().splitlines(keepends=True)
    end = next(i for i, line in enumerate(lines) if line.startswith(b"end_header"))
    (work / "trunc.ply").write_bytes(b"".join(lines[: end + 1 + 710]))
    check_refused(
        work,
        ["loops", work / "trunc.ply", "--json", work / "o.json"],
        "trunc.ply",
        "truncated",
        "790 vertices and 1580 faces",
        "710 lines",
    )


def test_binary_ply_shorter_than_its_header(work):
    get_mesh("cup").export(work / "bin.ply")
    data = (work / "bin.ply").read_bytes()
    (work / "cut.ply").write_bytes(data[: len(data) // 2])
    check_refused(work, ["loops", work / "cut.ply"], "cut.ply", "truncated")


def test_obj_with_vertices_but_no_faces(work):
    text = (work / "cup.obj").read_text()
    kept = [ln + "\n" for ln in text.splitlines() if not ln.startswith("f ")]
    (work / "nofaces.obj").write_text("".join(kept))
    check_refused(
        work,
        ["grasp", work / "nofaces.obj", "--out", work / "out"],
        "nofaces.obj",
        "790 vertices but no faces",
    )


def test_obj_face_beyond_its_vertices(work):
    (work / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    check_refused(work, ["loops", work / "bad.obj"], "bad.obj", "vertex 9", "3 vertices")


def test_off_counts_against_data(work):
    (work / "bad.off").write_text("OFF\n8 12 0\n0 0 0\n1 0 0\n")
    check_refused(work, ["loops", work / "bad.off"], "bad.off", "truncated", "8 vertices and 12 faces")


def test_stl_size_against_its_triangle_count(work):
    get_mesh("torus").export(work / "t.stl")
    data = (work / "t.stl").read_bytes()
    (work / "cut.stl").write_bytes(data[:-50])
    check_refused(work, ["loops", work / "cut.stl"], "cut.stl", "inconsistent")


def test_non_finite_mesh_vertex(work):
    (work / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nf 1 2 3\nf 1 2 4\n")
    check_refused(work, ["loops", work / "nan.obj"], "nan.obj", "non-finite")


def test_non_finite_cloud_names_the_file(work):
    pts = torus_points(500)
    pts[:50] = np.inf
    np.save(work / "inf.npy", pts)
    check_refused(work, ["loops", work / "inf.npy"], "inf.npy", "NaN or infinite")


def test_text_cloud_in_another_encoding(work):
    (work / "u16.xyz").write_text("0 0 0\n1 0 0\n", encoding="utf-16")
    check_refused(work, ["loops", work / "u16.xyz"], "u16.xyz", "not UTF-8")


@pytest.mark.parametrize(
    "name,content,fragment",
    [
        (
            "trunc.pcd",
            (
                b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                b"WIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA ascii\n0 0 0\n1 1 1\n"
            ),
            "truncated",
        ),
        (
            "count.pcd",
            (
                b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                b"WIDTH 10\nHEIGHT 1\nPOINTS 1000000000\nDATA binary\n"
            )
            + b"\x00" * 120,
            "inconsistent header",
        ),
        (
            "huge.pcd",
            (
                b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                b"WIDTH 4000000000\nHEIGHT 1\nPOINTS 4000000000\nDATA binary\n"
            )
            + b"\x7f" * 120,
            "truncated",
        ),
        (
            "nofields.pcd",
            (
                b"VERSION 0.7\nFIELDS a b\nSIZE 4 4\nTYPE F F\nCOUNT 1 1\nWIDTH 2\nHEIGHT 1\n"
                b"POINTS 2\nDATA ascii\n1 2\n3 4\n"
            ),
            "no x y z",
        ),
    ],
)
def test_malformed_pcd_is_one_line_without_library_warnings(work, name, content, fragment):
    (work / name).write_bytes(content)
    line = check_refused(work, ["loops", work / name], name, fragment)
    assert "Open3D" not in line and "RuntimeWarning" not in line


def test_pcd_with_huge_coordinates_gives_no_runtime_warning(work):
    pts = torus_points(500).astype(np.float32)
    pts[:3] = 3e38
    header = (
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 500\nHEIGHT 1\n"
        b"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 500\nDATA binary\n"
    )
    (work / "big.pcd").write_bytes(header + pts.tobytes())
    check_refused(work, ["loops", work / "big.pcd"], "coordinates reach 3e+38 m")


def test_mesh_in_centimetres_is_hinted_and_its_loop_too_wide(work):
    cup = get_mesh("cup")
    cup.apply_scale(10.0)
    cup.export(work / "cup10.obj")
    before = snapshot(work)
    code, out, err = run_main("loops", work / "cup10.obj", "--json", work / "l.json")
    assert code == 0 and err == "", err
    assert "2.4 m across" in out and "--scale 0.01" in out
    data = json.loads((work / "l.json").read_text())
    assert [lp["graspable"] for lp in data["loops"]] == [False]
    hmax = get_hand("barrett").max_loop_diameter
    assert f"hand maximum {hmax * 1000:.0f} mm" in data["loops"][0]["reason"]
    assert data["loops"][0]["min_inner_diameter"] > hmax
    assert set(snapshot(work)) - set(before) == {"l.json"}
    # grasp finds nothing graspable and writes nothing
    (work / "l.json").unlink()
    check_refused(work, ["grasp", work / "cup10.obj", "--out", work / "res" / "cup10"], "no graspable loop")


@pytest.mark.parametrize(
    "scale,unit,hint", [(100.0, "centimetres", "--scale 0.01"), (1000.0, "millimetres", "--scale 0.001")]
)
def test_units_hint(work, scale, unit, hint):
    np.save(work / "u.npy", torus_points(800) * scale)
    check_refused(work, ["loops", work / "u.npy"], unit, hint)


@pytest.mark.parametrize(
    "args,fragments",
    [
        (["loops", "cup", "--noise", "10"], ["--noise 10 is a sigma in metres", "--noise 0.01"]),
        (["loops", "cup", "--seed", "-5"], ["seed must be a whole number from 0"]),
        (
            ["loops", "cup", "--points", "1000000000000"],
            ["--points 1000000000000 would need about", "TB", "available"],
        ),
        (["loops", "cup", "--points", "1e12"], ["expected a whole number"]),
        (["loops", "cup", "--epsilon", "-1"], ["positive length", "see topo-drake loops --help"]),
        (["grasp", "cup", "--workers", "0"], ["positive whole number"]),
        (["loops", "cup", "--bogus"], ["unrecognized arguments: --bogus"]),
        (["experiment", "nosuch"], ["invalid choice"]),
    ],
)
def test_option_errors_are_one_prefixed_line(work, args, fragments):
    check_refused(work, args, *fragments, cwd=work)


def test_memory_guard_refuses_no_downsample_before_allocating(work, monkeypatch):
    from topo_drake import memory

    monkeypatch.setattr(memory, "available_bytes", lambda: 10**9)
    check_refused(
        work,
        ["loops", "torus", "--points", "300000", "--no-downsample"],
        "--points 300000 with --no-downsample would need about 2.0 GB",  # 300,000 x 6.6 kB
        "1.0 GB are available",
    )


def test_builtin_name_is_not_shadowed_by_a_folder(work):
    (work / "cup").mkdir()
    (work / "cup" / "grasps.json").write_text("{}")
    before = snapshot(work)
    code, out, err = run_main("loops", "cup", cwd=work)
    assert code == 0, err
    assert "loop 0:" in out and "graspable" in out
    assert snapshot(work) == before


def test_non_watertight_mesh_is_accepted_with_a_note(work):
    torus = trimesh.creation.torus(0.08, 0.025)
    keep = np.ones(len(torus.faces), dtype=bool)
    keep[:4] = False
    torus.update_faces(keep)
    assert not torus.is_watertight
    torus.export(work / "open.obj")
    code, out, err = run_main("loops", work / "open.obj")
    assert code == 0 and err == "", err
    assert "note: the mesh in" in out and "not watertight" in out
    assert "loop 0:" in out


def test_large_cloud_is_downsampled_with_one_line(work):
    from topo_drake.io import load_points

    np.save(work / "big.npy", load_points("torus", points=250_000, noise=0.0, downsample=False).points)
    code, out, err = run_main("loops", work / "big.npy")
    assert code == 0, err
    notes = [ln for ln in out.splitlines() if "voxel grid" in ln]
    assert len(notes) == 1 and "250000 points are more than 200000" in notes[0]
    assert "--no-downsample" in notes[0]
    assert "betti: b0=1 b1=1 b2=0" in out


def test_verbose_lets_ompl_log_lines_through(capfd):
    """-v reaches OMPL (grasp passes it to every worker's configure_ompl_output): its log lines
    appear when it plans (OMPL prints its information lines on standard output); without -v
    OMPL prints nothing."""
    import ompl.util as ou

    from topo_drake.planning.ompl_solver import configure_ompl_output

    configure_ompl_output(True)
    ou.OMPL_INFORM("probe with -v")
    configure_ompl_output(False)
    ou.OMPL_INFORM("probe without -v")
    captured = capfd.readouterr()
    text = captured.out + captured.err
    assert "probe with -v" in text and "probe without -v" not in text


def test_readme_loops_json_matches_real_output(tmp_path):
    from readme_json import readme_blocks, shape_errors

    code, out, err = run_main("loops", "torus", "--json", tmp_path / "l.json")
    assert code == 0, err
    real = json.loads((tmp_path / "l.json").read_text())
    assert shape_errors(readme_blocks()["loops"], real) == []
    assert isinstance(real["rejected"], int)  # loops JSON: the number of loops not graspable


def test_replay_camera_frames_the_object():
    """The HTML replay's camera looks at the object's bounding-box centre from 3 bounding
    radii away (the cup: about 0.3 m, not Meshcat's default of about 1 m)."""
    from topo_drake.replay.html import CAMERA_DISTANCE, camera_pose

    v = np.asarray(get_mesh("cup").vertices)
    camera, target = camera_pose(v)
    lo, hi = v.min(axis=0), v.max(axis=0)
    np.testing.assert_allclose(target, 0.5 * (lo + hi))
    radius = 0.5 * np.linalg.norm(hi - lo)
    assert np.linalg.norm(camera - target) == pytest.approx(CAMERA_DISTANCE * radius)
    assert 0.2 < np.linalg.norm(camera - target) < 0.5
    assert camera[2] > target[2]  # from above
