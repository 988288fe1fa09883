"""Output files: JSON, CSV and figures, written atomically (never half-written).

Every writer first writes a temporary file beside the target and then renames it, so an
interrupted or failed run leaves either the old file or none, never a truncated one. A run
with several outputs stages them all in an :class:`~topo_drake.outputs.OutputTransaction`
(temporary files and folders beside the targets, moved into place together at the end).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from topo_drake.errors import ParameterError


def check_writable(path: str | Path, what: str = "output") -> Path:
    """Fail early (before any computation) when ``path`` cannot be written.

    Raises:
        ParameterError: the parent folder does not exist or is not writable, or path is a folder.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ParameterError(f"{what} path {path} is a directory; give a file name")
    if not parent.is_dir():
        raise ParameterError(f"cannot write {what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ParameterError(f"cannot write {what} {path}: folder {parent} is not writable")
    return path


def ensure_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create an output folder (and parents); raise ParameterError when that is impossible."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"cannot create {what} {path}: {exc.strerror or exc}") from exc
    if not os.access(path, os.W_OK):
        raise ParameterError(f"cannot write into {what} {path}")
    return path


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path beside ``path``; rename it onto ``path`` when the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual permissions
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def to_jsonable(obj):
    """Convert numpy scalars/arrays and dataclass-like objects (with to_dict) to JSON types."""
    if hasattr(obj, "to_dict"):
        return to_jsonable(obj.to_dict())
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if np.isfinite(value) else None
    return obj


def write_json(path: str | Path, data) -> Path:
    """Write ``data`` as indented JSON atomically; non-finite floats become null."""
    text = json.dumps(to_jsonable(data), indent=1, allow_nan=False)
    with atomic_path(path) as tmp:
        tmp.write_text(text + "\n")
    return Path(path)


def write_csv(path: str | Path, rows: list[dict]) -> Path:
    """Write a list of flat dicts as CSV (columns from the first row) atomically."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(to_jsonable(rows))
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue())
    return Path(path)


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    finally:
        plt.close(fig)
    return Path(path)


def format_table(rows: list[dict], floatfmt: str = "{:.3g}") -> str:
    """Render flat dicts as a plain-text table with aligned columns (markdown-compatible)."""
    if not rows:
        return "(none)"
    cols = list(rows[0])

    def cell(v):
        if isinstance(v, (float, np.floating)):
            return floatfmt.format(v)
        return str(v)

    body = [[cell(r.get(c, "")) for c in cols] for r in rows]
    widths = [max(len(c), *(len(b[i]) for b in body)) for i, c in enumerate(cols)]
    line = lambda vals: "| " + " | ".join(v.ljust(w) for v, w in zip(vals, widths)) + " |"  # noqa: E731
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(cols), sep, *(line(b) for b in body)])
