"""The objects of a batch: INPUTS (files, folders, globs, built-in names, family manifests)
and ``--list`` files turned into one ``ObjectJob`` each.

- a file with a supported extension is one object; its id is the file's stem;
- ``manifest.json`` of a family (``topo_drake.families``), or a folder holding one, gives its
  objects with their ids and known genus;
- any other folder gives its supported files (not recursive), sorted by name;
- a glob (``*``, ``?``, ``[``) gives the matching files, sorted;
- a built-in object name (``topo-drake objects``) is one object with its expected b1;
- ``--list FILE``: one INPUT a line (blank lines and ``#`` comments skipped), relative paths
  from the list file's folder.

An INPUT that names nothing (a missing file, an empty folder or glob, an unknown name) is a
usage error. Content is not checked here: a file that exists but cannot be read as a cloud
or mesh is a failed object of the batch, recorded with its reason.
"""

from __future__ import annotations

import glob
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from topo_drake.errors import ParameterError


@dataclass(frozen=True)
class ObjectJob:
    """One object of a batch.

    object_id: unique, file-name safe id; source: a file path or a built-in name; builtin:
    whether ``source`` is a built-in name; input_sha256: of the file's bytes (of the built-in's
    committed mesh, or its name, for a built-in); expected_b1: the known genus (manifest or
    built-in table) or None; family: the manifest's family or ""; error: why the input could
    not be read (the object is then recorded as failed).
    """

    object_id: str
    source: str
    builtin: bool
    input_sha256: str
    expected_b1: int | None = None
    family: str = ""
    error: str = ""

    def read_bytes(self) -> bytes | None:
        """The input file's bytes (shipped to the worker, which may be on another machine)."""
        return None if self.builtin else Path(self.source).read_bytes()


def _sha256_file(path: Path) -> tuple[str, str]:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest(), ""
    except OSError as exc:
        return "", f"cannot read {path}: {exc.strerror or exc}"


def _builtin_job(name: str) -> ObjectJob:
    from topo_drake.objects import OBJECTS, mesh_path

    path = mesh_path(name)
    data = path.read_bytes() if path.is_file() else b""
    digest = hashlib.sha256(b"builtin:" + name.encode() + b"\n" + data).hexdigest()
    return ObjectJob(
        object_id=name, source=name, builtin=True, input_sha256=digest, expected_b1=OBJECTS[name].expected_b1
    )


def _file_job(path: Path, expected_b1=None, family: str = "", object_id: str | None = None) -> ObjectJob:
    digest, error = _sha256_file(path)
    return ObjectJob(
        object_id=object_id or path.stem,
        source=str(path),
        builtin=False,
        input_sha256=digest,
        expected_b1=expected_b1,
        family=family,
        error=error,
    )


def _manifest_jobs(path: Path) -> list[ObjectJob]:
    from topo_drake.families import read_manifest

    data = read_manifest(path)
    return [
        _file_job(
            Path(e["path"]), expected_b1=e["genus"], family=str(data.get("family", "")), object_id=e["id"]
        )
        for e in data["objects"]
    ]


def _supported(path: Path) -> bool:
    from topo_drake.readers import SUPPORTED_EXTENSIONS

    return path.is_file() and path.suffix.lower() in SUPPORTED_EXTENSIONS


def _expand(text: str, base: Path | None = None) -> list[ObjectJob]:
    from topo_drake.families import MANIFEST
    from topo_drake.objects import OBJECTS

    path = Path(text)
    if base is not None and not path.is_absolute():
        path = base / path
    if path.is_dir():
        if (path / MANIFEST).is_file():
            return _manifest_jobs(path / MANIFEST)
        files = sorted(p for p in path.iterdir() if _supported(p))
        if not files:
            raise ParameterError(f"folder {text} holds no cloud or mesh file")
        return [_file_job(p) for p in files]
    if path.is_file():
        return _manifest_jobs(path) if path.name == MANIFEST or path.suffix == ".json" else [_file_job(path)]
    if any(c in text for c in "*?["):
        files = sorted(Path(p) for p in glob.glob(str(path)) if _supported(Path(p)))
        if not files:
            raise ParameterError(f"no cloud or mesh file matches {text}")
        return [_file_job(p) for p in files]
    if text in OBJECTS:
        return [_builtin_job(text)]
    raise ParameterError(
        f"input {text} is neither a file, a folder, a glob nor a built-in object (see 'topo-drake objects')"
    )


def read_list(path: str | Path) -> list[str]:
    """The INPUT lines of a ``--list`` file."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(
            f"cannot read the list {path}: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    return [s.strip() for s in lines if s.strip() and not s.strip().startswith("#")]


_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def resolve_inputs(inputs: list[str], list_file: str | None = None) -> list[ObjectJob]:
    """Every object named by ``inputs`` and the ``list_file``, once each, in order.

    Ids are made file-name safe; two different inputs with the same id get the first 8 hex
    digits of their hash appended.

    Raises:
        ParameterError: an input names nothing, the list cannot be read, or no input at all.
    """
    jobs: list[ObjectJob] = []
    for text in inputs:
        jobs += _expand(text)
    if list_file is not None:
        base = Path(list_file).parent
        for text in read_list(list_file):
            jobs += _expand(text, base)
    if not jobs:
        raise ParameterError("no input objects (give INPUTS or --list FILE)")
    seen: set[tuple[str, bool]] = set()
    unique = []
    for j in jobs:
        key = (str(Path(j.source).resolve()) if not j.builtin else j.source, j.builtin)
        if key not in seen:
            seen.add(key)
            unique.append(j)
    ids: dict[str, int] = {}
    for j in unique:
        ids[_UNSAFE.sub("_", j.object_id)] = ids.get(_UNSAFE.sub("_", j.object_id), 0) + 1
    out = []
    for j in unique:
        oid = _UNSAFE.sub("_", j.object_id)
        if ids[oid] > 1:
            oid = f"{oid}-{(j.input_sha256 or hashlib.sha256(j.source.encode()).hexdigest())[:8]}"
        out.append(ObjectJob(oid, j.source, j.builtin, j.input_sha256, j.expected_b1, j.family, j.error))
    if len({j.object_id for j in out}) != len(out):
        raise ParameterError("two inputs with the same name and content; give each object once")
    return out
