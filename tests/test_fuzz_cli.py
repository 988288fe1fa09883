"""Property-based fuzzing of ``topo-drake loops``: random and mutated files in every supported
format and random option values. Whatever the input, the CLI exits 0 or 2, never prints a
traceback, prints at most one line on standard error when it exits 2, and writes no file
when it exits 2. The budget is bounded (about 200 examples, derandomized so CI is
reproducible); the CLI runs in-process (``cli_run.run_main``, output captured at the file
descriptors so library messages count too)."""

import io
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh
from cli_run import run_main, snapshot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

FUZZ = settings(
    max_examples=70,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _mesh():
    return trimesh.creation.torus(0.08, 0.025, major_sections=24, minor_sections=12)


def _cloud(n=400):
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 2 * np.pi, (2, n))
    return np.column_stack(
        [(0.08 + 0.025 * np.cos(v)) * np.cos(u), (0.08 + 0.025 * np.cos(v)) * np.sin(u), 0.025 * np.sin(v)]
    )


def _pcd(points, binary):
    head = (
        f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\n"
        f"DATA {'binary' if binary else 'ascii'}\n"
    ).encode()
    if binary:
        return head + points.astype("<f4").tobytes()
    return head + "".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in points).encode()


def base_files() -> dict:
    """One valid file per format (name -> bytes)."""
    mesh, pts = _mesh(), _cloud()
    files = {}
    for ext, kwargs in ((".obj", {}), (".stl", {}), (".off", {}), (".glb", {})):
        files[f"m{ext}"] = mesh.export(file_type=ext[1:], **kwargs)
    files["mesh_ascii.ply"] = mesh.export(file_type="ply", encoding="ascii")
    files["mesh_bin.ply"] = mesh.export(file_type="ply")
    files["cloud.ply"] = trimesh.PointCloud(pts).export(file_type="ply", encoding="ascii")
    files["cloud_ascii.pcd"] = _pcd(pts, binary=False)
    files["cloud_bin.pcd"] = _pcd(pts, binary=True)
    files["c.xyz"] = "".join(f"{x} {y} {z}\n" for x, y, z in pts).encode()
    files["c.csv"] = ("x,y,z\n" + "".join(f"{x},{y},{z}\n" for x, y, z in pts)).encode()
    files["c.txt"] = files["c.xyz"]
    buf = io.BytesIO()
    np.save(buf, pts)
    files["c.npy"] = buf.getvalue()
    return {k: v if isinstance(v, bytes) else v.encode() for k, v in files.items()}


BASE = base_files()
NAMES = sorted(BASE)


@st.composite
def mutated_file(draw):
    """(file name, bytes): a valid file of some format, then one or more mutations."""
    name = draw(st.sampled_from(NAMES))
    data = bytearray(BASE[name])
    kinds = draw(
        st.lists(
            st.sampled_from(["truncate", "flip", "counts", "nonfinite", "empty", "garbage", "none"]),
            min_size=1,
            max_size=3,
        )
    )
    for kind in kinds:
        if kind == "truncate" and data:
            data = data[: draw(st.integers(0, len(data) - 1))]
        elif kind == "flip" and data:
            for _ in range(draw(st.integers(1, 8))):
                i = draw(st.integers(0, len(data) - 1))
                data[i] ^= 1 << draw(st.integers(0, 7))
        elif kind == "counts":  # a number in the first 400 bytes (header counts) replaced
            head = bytes(data[:400])
            numbers = list(re.finditer(rb"\d+", head))
            if numbers:
                m = numbers[draw(st.integers(0, len(numbers) - 1))]
                new = str(draw(st.sampled_from([0, 1, 3, 7, 10**6, 10**9, 2**32 + 5, 10**15]))).encode()
                data = data[: m.start()] + new + data[m.end() :]
        elif kind == "nonfinite":
            text = bytes(data)
            floats = list(re.finditer(rb"-?\d+\.\d+(e-?\d+)?", text[:20000]))
            for m in floats[: draw(st.integers(1, 30))]:
                tok = draw(st.sampled_from([b"nan", b"inf", b"-inf", b"1e308", b"NaN"]))
                text = text[: m.start()] + tok + text[m.end() :]
                break
            data = bytearray(text)
        elif kind == "empty":
            data = bytearray()
        elif kind == "garbage":
            data = bytearray(draw(st.binary(min_size=0, max_size=300)))
    return name, bytes(data)


OPTION_VALUES = {
    "--points": ["10", "300", "-5", "0", "abc", "1e3", "99999999999999", "2.5"],
    "--noise": ["0", "0.002", "-1", "nan", "inf", "10", "1e-9"],
    "--seed": ["0", "7", "-5", "x", str(2**64)],
    "--scale": ["1", "0.5", "0", "-2", "nan", "1e9", "1e-9"],
    "--epsilon": ["auto", "0.04", "-1", "0", "inf", "paper", "1e-9"],
    "--view": ["0,0,1", "1,2", "a,b,c", "0,0,0", "nan,0,1"],
    "--min-diameter": ["0", "0.03", "-1", "nan"],
}


@st.composite
def options(draw):
    """A random subset of the loops options with valid and invalid values."""
    keys = draw(st.lists(st.sampled_from(sorted(OPTION_VALUES)), unique=True, max_size=4))
    args = []
    for k in keys:
        args += [k, draw(st.sampled_from(OPTION_VALUES[k]))]
    if draw(st.booleans()):
        args.append(draw(st.sampled_from(["--exact", "--no-downsample", "--check-exact", "-q", "-v"])))
    return args


def check_run(args, folder: Path):
    before = snapshot(folder)
    code, out, err = run_main(*args)
    assert code in (0, 2), (args, code, err[-2000:])
    assert "Traceback" not in err and "Traceback" not in out, (args, err[-2000:])
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) <= 1, (args, err)
        assert not lines or lines[0].startswith("topo-drake: error: "), (args, err)
        assert snapshot(folder) == before, args
    return code


@FUZZ
@given(mutated_file(), options())
def test_mutated_files_with_random_options(case, opts):
    name, data = case
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        (folder / name).write_bytes(data)
        if "--points" not in opts:
            opts = [*opts, "--points", "300"]
        check_run(["loops", folder / name, "--json", folder / "out.json", *opts], folder)


@FUZZ
@given(st.sampled_from(NAMES), st.binary(min_size=0, max_size=2000))
def test_random_bytes_in_every_format(name, data):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        path = folder / ("r" + Path(name).suffix)
        path.write_bytes(data)
        check_run(["loops", path, "--json", folder / "out.json", "--plot", folder / "out.png"], folder)


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(options(), st.sampled_from(["torus", "sphere", "nosuch", "cup.obj", "."]))
def test_random_options_on_builtin_inputs(opts, source):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        if "--points" not in opts:
            opts = [*opts, "--points", "300"]
        check_run(["loops", source, "--json", folder / "out.json", *opts], folder)


@pytest.mark.parametrize("name", NAMES)
def test_every_base_file_is_read(name, tmp_path):
    """The unmutated files are valid: each gives loops (exit 0), so the fuzzing starts from
    inputs the CLI accepts."""
    (tmp_path / name).write_bytes(BASE[name])
    code, out, err = run_main("loops", tmp_path / name, "--points", "600")
    assert code == 0, err
    assert "betti:" in out
