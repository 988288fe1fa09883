"""Structural checks of input files before a reader parses them.

Readers (trimesh, open3d, numpy) accept many broken files silently: trimesh reads the first
710 of 790 vertices of a truncated ASCII PLY and no faces, an OBJ with vertices but no faces
becomes a point cloud, open3d returns an empty cloud for a PCD whose data is shorter than
its header. Each check here compares what a file's header declares with what it holds and
raises :class:`InputError` naming the file and the problem; nothing here allocates more than
the file's own size.

``check_file(path, ext)`` dispatches on the extension: ``.ply``, ``.pcd``, ``.obj``,
``.off``, ``.stl``; the other formats have no header to check (``.npy`` is checked by numpy,
text clouds row by row).
"""

from __future__ import annotations

import re
from pathlib import Path

from topo_drake.errors import InputError

PLY_SIZES = {
    "char": 1,
    "uchar": 1,
    "int8": 1,
    "uint8": 1,
    "short": 2,
    "ushort": 2,
    "int16": 2,
    "uint16": 2,
    "int": 4,
    "uint": 4,
    "int32": 4,
    "uint32": 4,
    "float": 4,
    "float32": 4,
    "double": 8,
    "float64": 8,
}
MAX_HEADER = 1 << 16  # bytes; a longer header is not a header


def fail(path: Path, problem: str):
    raise InputError(f"cannot read {path}: {problem}")


def check_file(path: Path, ext: str) -> None:
    """Raise InputError when the file at ``path`` contradicts its own header or is empty."""
    size = path.stat().st_size
    if size == 0 and ext not in (".xyz", ".txt", ".csv"):  # an empty text cloud is an empty cloud
        fail(path, "the file is empty")
    checker = {
        ".ply": check_ply,
        ".pcd": check_pcd,
        ".obj": check_obj,
        ".off": check_off,
        ".stl": check_stl,
    }.get(ext)
    if checker is not None:
        checker(path, size)


def _text_lines(data: bytes, path: Path) -> list[str]:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        fail(path, f"not UTF-8 or ASCII text (byte 0x{data[exc.start]:02x} at offset {exc.start})")
    return text.splitlines()


def _count_data_lines(data: bytes) -> int:
    return sum(1 for line in data.splitlines() if line.strip() and not line.lstrip().startswith(b"#"))


def _header(path: Path, data: bytes, end: bytes) -> tuple[list[str], int, list[str]]:
    """The header lines before the line that starts with ``end``, the offset of the data after
    that line and that line's fields."""
    m = re.search(rb"^" + re.escape(end) + rb"[^\n]*\n?", data[:MAX_HEADER], re.MULTILINE)
    if m is None:
        fail(path, f"no '{end.decode()}' line: the header is incomplete")
    return _text_lines(data[: m.start()], path), m.end(), _text_lines(m.group(0), path)[0].split()


# ----------------------------------------------------------------------------- PLY
def check_ply(path: Path, size: int) -> None:
    """Element counts of the header against the data (ASCII: lines; binary: bytes)."""
    data = path.read_bytes()
    if not data.startswith(b"ply"):
        fail(path, "not a PLY file (it does not start with 'ply')")
    lines, start, _ = _header(path, data, b"end_header")
    fmt, elements = None, []  # [name, count, [(kind, size...)]]
    for line in lines[1:]:
        f = line.split()
        if not f or f[0] in ("comment", "obj_info"):
            continue
        if f[0] == "format" and len(f) >= 2:
            fmt = f[1]
        elif f[0] == "element" and len(f) == 3:
            if not f[2].isdigit():
                fail(path, f"element '{f[1]}' has a count '{f[2]}' that is not a whole number")
            elements.append([f[1], int(f[2]), []])
        elif f[0] == "property" and elements:
            if len(f) >= 5 and f[1] == "list":
                if f[2] not in PLY_SIZES or f[3] not in PLY_SIZES:
                    fail(path, f"unknown PLY type in '{line.strip()}'")
                elements[-1][2].append(("list", PLY_SIZES[f[2]], PLY_SIZES[f[3]]))
            elif len(f) >= 3 and f[1] in PLY_SIZES:
                elements[-1][2].append(("scalar", PLY_SIZES[f[1]]))
            else:
                fail(path, f"unknown PLY property '{line.strip()}'")
        else:
            fail(path, f"unexpected header line '{line.strip()[:40]}'")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        fail(path, f"unknown PLY format {fmt!r}")
    counts = {name: n for name, n, _ in elements}
    if counts.get("vertex", 0) == 0:
        fail(path, "the header declares no vertices")
    body = data[start:]
    if fmt == "ascii":
        rows = _count_data_lines(body)
        want = sum(n for _, n, _ in elements)
        if rows < want:
            fail(path, f"truncated: the header declares {_declared(elements)}, the data holds {rows} lines")
        return
    order = "<" if fmt == "binary_little_endian" else ">"
    offset = 0
    for _, n, props in elements:
        offset = _binary_element_end(body, offset, n, props, order)
        if offset > len(body):
            fail(
                path,
                f"truncated: the header declares {_declared(elements)}, the file ends first "
                f"({len(body)} bytes of data)",
            )


def _binary_element_end(body: bytes, offset: int, n: int, props, order: str) -> int:
    """Offset after ``n`` binary rows of ``props`` starting at ``offset`` (beyond len(body) when
    the data ends first)."""
    import numpy as np

    if all(p[0] == "scalar" for p in props):
        return offset + n * sum(p[1] for p in props)
    ints = {1: "u1", 2: "u2", 4: "u4"}
    if len(props) == 1 and props[0][1] in ints and n > 0:  # one list per row (faces): try a fixed length
        _, cs, item = props[0]
        if offset + cs > len(body):
            return offset + cs
        k = int(np.frombuffer(body, dtype=order + ints[cs], count=1, offset=offset)[0])
        stride = cs + k * item
        end = offset + n * stride
        if end <= len(body):
            counts = np.frombuffer(body[offset:end], dtype=np.uint8).reshape(n, stride)[:, :cs]
            if np.all(counts == counts[0]):
                return end
    for _ in range(n):  # rows of different lengths: walk them
        for p in props:
            if p[0] == "scalar":
                offset += p[1]
                continue
            if offset + p[1] > len(body) or p[1] not in ints:
                return len(body) + 1
            k = int(np.frombuffer(body, dtype=order + ints[p[1]], count=1, offset=offset)[0])
            offset += p[1] + k * p[2]
        if offset > len(body):
            return offset
    return offset


def _declared(elements) -> str:
    plural = {"vertex": "vertices", "face": "faces"}
    return " and ".join(f"{n} {plural.get(name, name)}" for name, n, _ in elements)


# ----------------------------------------------------------------------------- PCD
def check_pcd(path: Path, size: int) -> None:
    """FIELDS with x y z, POINTS = WIDTH x HEIGHT, and enough data for POINTS."""
    data = path.read_bytes()
    lines, start, data_line = _header(path, data, b"DATA")
    head = {}
    for line in lines:
        f = line.split()
        if f and not f[0].startswith("#"):
            head[f[0].upper()] = f[1:]
    kind = data_line[1].lower() if len(data_line) > 1 else ""
    fields = head.get("FIELDS", [])
    if not {"x", "y", "z"} <= set(fields):
        fail(path, f"the PCD header has no x y z fields (FIELDS {' '.join(fields) or 'missing'})")
    try:
        n = int(head["POINTS"][0]) if "POINTS" in head else int(head["WIDTH"][0]) * int(head["HEIGHT"][0])
        sizes = [int(s) for s in head.get("SIZE", [])]
        count = [int(c) for c in head.get("COUNT", ["1"] * len(fields))]
    except (KeyError, IndexError, ValueError):
        fail(path, "the PCD header's POINTS, WIDTH, HEIGHT, SIZE or COUNT is missing or not a number")
    if "WIDTH" in head and "HEIGHT" in head:
        try:
            wh = int(head["WIDTH"][0]) * int(head["HEIGHT"][0])
        except (IndexError, ValueError):
            fail(path, "the PCD header's WIDTH or HEIGHT is not a number")
        if wh != n:
            fail(path, f"inconsistent header: POINTS {n} but WIDTH x HEIGHT = {wh}")
    if n <= 0:
        fail(path, f"the PCD header declares {n} points")
    if len(sizes) != len(fields) or len(count) != len(fields) or min(sizes + count) <= 0:
        fail(path, "the PCD header's SIZE and COUNT do not match its FIELDS")
    body = data[start:]
    if kind == "ascii":
        rows = _count_data_lines(body)
        if rows < n:
            fail(path, f"truncated: the header declares {n} points, the data holds {rows} lines")
    elif kind == "binary":
        need = n * sum(s * c for s, c in zip(sizes, count))
        if len(body) < need:
            fail(
                path, f"truncated: the header declares {n} points ({need} bytes), the file holds {len(body)}"
            )
    elif kind != "binary_compressed":
        fail(path, f"unknown PCD DATA type '{kind}'")


# ----------------------------------------------------------------------------- OBJ, OFF, STL
def check_obj(path: Path, size: int) -> None:
    """Vertices and faces present, face indices within the vertex count."""
    data = path.read_bytes()
    n_v = n_f = 0
    biggest = 0
    for raw in _text_lines(data, path):
        f = raw.split()
        if not f:
            continue
        if f[0] == "v":
            n_v += 1
        elif f[0] == "f":
            n_f += 1
            for ref in f[1:]:
                head = ref.split("/")[0]
                if head.lstrip("-").isdigit():
                    index = int(head)
                    biggest = max(biggest, index if index > 0 else -index)
    if n_v == 0:
        fail(path, "the OBJ file holds no vertices ('v' lines)")
    if n_f == 0:
        fail(
            path,
            f"the OBJ file has {n_v} vertices but no faces ('f' lines); a mesh needs faces "
            "(for a point cloud use .xyz, .ply or .pcd)",
        )
    if biggest > n_v:
        fail(path, f"inconsistent: a face uses vertex {biggest} but the file has {n_v} vertices")


def check_off(path: Path, size: int) -> None:
    """The OFF header's vertex and face counts against the lines that follow."""
    lines = [
        ln for ln in _text_lines(path.read_bytes(), path) if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines or not lines[0].strip().upper().endswith("OFF"):
        fail(path, "not an OFF file (no 'OFF' header)")
    rest = lines[0].strip()[3:].split() or (lines[1].split() if len(lines) > 1 else [])
    first = 1 if lines[0].strip()[3:].split() else 2
    try:
        n_v, n_f = int(rest[0]), int(rest[1])
    except (IndexError, ValueError):
        fail(path, "the OFF header has no vertex and face counts")
    if n_f <= 0:
        fail(path, f"the OFF file declares {n_v} vertices and no faces; a mesh needs faces")
    have = len(lines) - first
    if have < n_v + n_f:
        fail(
            path,
            f"truncated: the header declares {n_v} vertices and {n_f} faces, the data holds {have} lines",
        )


def check_stl(path: Path, size: int) -> None:
    """Binary STL: 84 + 50 x (triangle count) bytes; ASCII STL: at least one facet."""
    with path.open("rb") as fh:
        head = fh.read(84)
    if head[:5].lower() == b"solid" and b"facet" in path.read_bytes()[:4096]:
        return  # ASCII STL; trimesh checks its structure
    if len(head) < 84:
        fail(path, f"not an STL file ({size} bytes, shorter than a binary STL header)")
    n = int.from_bytes(head[80:84], "little")
    if n == 0:
        fail(path, "the STL file declares no triangles")
    if size != 84 + 50 * n:
        fail(
            path,
            f"inconsistent: the header declares {n} triangles ({84 + 50 * n} bytes), "
            f"the file has {size} bytes",
        )
