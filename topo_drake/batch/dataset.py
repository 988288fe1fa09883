"""The batch dataset on disk: two Parquet tables and a grasps.json per object run.

Layout of ``--out DIR`` (one run = one object at one seed, id ``<object_id>__s<seed>``)::

    DIR/objects/<run>.parquet      one row per run (OBJECT_SCHEMA)
    DIR/hypotheses/<run>.parquet   one row per start pose tried (HYPOTHESIS_SCHEMA)
    DIR/grasps/<run>/grasps.json   the JSON of ``topo-drake grasp`` for that run
    DIR/batch.json                 the last batch's options, version and counts

Each folder of Parquet files is one table (``pyarrow.dataset``; ``read_dataset`` reads both).
A run is written in the order: its objects row removed, grasps.json, hypotheses, objects row,
each file by an atomic rename; the objects row is the commit. ``clean`` removes what a killed
batch can leave (temporary files, hypotheses without an objects row), so a reader joining on
the objects table never sees half a run, and a run counts as done only when its objects row
exists with the same input hash and options hash (``done_runs``).
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

_f64 = pa.float64()
_vec = pa.list_(pa.float64())

#: One row per start pose (accepted hypotheses and rejected starts). Poses are
#: [x, y, z, qw, qx, qy, qz] of the palm (m); u the hand's closing coordinates and joints
#: its joint positions (rad, in the objects row's ``joint_names`` order); verification
#: columns are null without ``--verify``; *_seconds are timings.
HYPOTHESIS_SCHEMA = pa.schema(
    [
        ("object_id", pa.string()),
        ("seed", pa.int64()),
        ("input_sha256", pa.string()),
        ("options_sha256", pa.string()),
        ("loop", pa.int32()),
        ("segment", pa.int32()),
        ("accepted", pa.bool_()),
        ("reason", pa.string()),
        ("approach", pa.string()),
        ("start_kind", pa.string()),
        ("straight_line_accepted", pa.bool_()),
        ("target_M", _vec),
        ("target_T", _vec),
        ("target_V1", _vec),
        ("target_V2", _vec),
        ("start_pose", _vec),
        ("pose", _vec),
        ("u", _vec),
        ("joints", _vec),
        ("gauss_linking", _vec),
        ("max_gauss_linking", _f64),
        ("min_distance", _f64),
        ("windings", _vec),
        ("iterations", pa.int64()),
        ("stop", pa.string()),
        ("autograsp_travel", _f64),
        ("escape_found", pa.bool_()),
        ("escape_path_length", _f64),
        ("held", pa.bool_()),
        ("firm", pa.bool_()),
        ("hold_max_displacement", _f64),
        ("cage_held", pa.bool_()),
        ("cage_firm", pa.bool_()),
        ("cage_max_displacement", _f64),
        ("planning_seconds", _f64),
        ("hypothesis_seconds", _f64),
        ("escape_seconds", _f64),
        ("verify_seconds", _f64),
        ("worker", pa.string()),
        ("version", pa.string()),
    ]
)

#: One row per object run. status: "ok" (hypotheses generated), "no_loops" (the run found no
#: graspable loop: 0 hypotheses, the reason in ``error``) or "failed" (bad input or a raised
#: error, its one-line reason in ``error``). b1_matches compares b1 with the known genus.
OBJECT_SCHEMA = pa.schema(
    [
        ("object_id", pa.string()),
        ("seed", pa.int64()),
        ("source", pa.string()),
        ("family", pa.string()),
        ("input_sha256", pa.string()),
        ("options_sha256", pa.string()),
        ("options", pa.string()),
        ("status", pa.string()),
        ("error", pa.string()),
        ("expected_b1", pa.int64()),
        ("betti", pa.list_(pa.int64())),
        ("b1", pa.int64()),
        ("b1_matches", pa.bool_()),
        ("loops", pa.int64()),
        ("graspable_loops", pa.int64()),
        ("loop_lengths", _vec),
        ("epsilon", _f64),
        ("epsilon_mode", pa.string()),
        ("points", pa.int64()),
        ("start_poses", pa.int64()),
        ("hypotheses", pa.int64()),
        ("rejected", pa.int64()),
        ("gli_ge_075", _f64),
        ("gli_ge_1", _f64),
        ("median_gli", _f64),
        ("caged", _f64),
        ("held", _f64),
        ("cage_held", _f64),
        ("hand", pa.string()),
        ("joint_names", pa.list_(pa.string())),
        ("grasps_json", pa.string()),
        ("load_seconds", _f64),
        ("loops_seconds", _f64),
        ("setup_seconds", _f64),
        ("hypotheses_seconds", _f64),
        ("wall_seconds", _f64),
        ("finished_at", pa.string()),
        ("version", pa.string()),
    ]
)

#: Columns that differ between two runs of the same batch only by timing or placement.
TIMING_COLUMNS = frozenset(
    c
    for c in HYPOTHESIS_SCHEMA.names + OBJECT_SCHEMA.names
    if c.endswith("seconds") or c in ("worker", "finished_at")
)


def run_id(object_id: str, seed: int) -> str:
    return f"{object_id}__s{seed}"


class Dataset:
    """The folder ``root`` of a batch dataset (created on demand)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.objects_dir = self.root / "objects"
        self.hypotheses_dir = self.root / "hypotheses"
        self.grasps_dir = self.root / "grasps"

    def create(self) -> None:
        from topo_drake.report import ensure_dir

        ensure_dir(self.root)
        for d in (self.objects_dir, self.hypotheses_dir, self.grasps_dir):
            ensure_dir(d)

    def grasps_path(self, run: str) -> Path:
        return self.grasps_dir / run / "grasps.json"

    def clean(self) -> list[Path]:
        """Remove temporary files and hypotheses files without an objects row; returns them."""
        removed = []
        committed = {p.stem for p in self.objects_dir.glob("*.parquet")}
        for d in (self.objects_dir, self.hypotheses_dir):
            for p in d.glob(".*"):
                p.unlink(missing_ok=True)
                removed.append(p)
        for p in self.hypotheses_dir.glob("*.parquet"):
            if p.stem not in committed:
                p.unlink(missing_ok=True)
                removed.append(p)
        return removed

    def done_runs(self) -> dict[str, tuple[str, str, str]]:
        """{run id: (input_sha256, options_sha256, status)} of the committed runs."""
        files = sorted(self.objects_dir.glob("*.parquet"))
        if not files:
            return {}
        table = pq.ParquetDataset([str(p) for p in files], schema=OBJECT_SCHEMA).read(
            columns=["object_id", "seed", "input_sha256", "options_sha256", "status"]
        )
        rows = table.to_pylist()
        return {
            run_id(r["object_id"], r["seed"]): (r["input_sha256"], r["options_sha256"], r["status"])
            for r in rows
        }

    def write_run(self, run: str, object_row: dict, hypothesis_rows: list[dict], grasps: dict | None) -> None:
        """Write one run atomically (see the module doc for the order)."""
        from topo_drake.report import atomic_path, ensure_dir, write_json

        (self.objects_dir / f"{run}.parquet").unlink(missing_ok=True)
        if grasps is not None:
            ensure_dir(self.grasps_path(run).parent)
            write_json(self.grasps_path(run), grasps)
        hyp_path = self.hypotheses_dir / f"{run}.parquet"
        if hypothesis_rows:
            with atomic_path(hyp_path) as tmp:
                pq.write_table(pa.Table.from_pylist(hypothesis_rows, schema=HYPOTHESIS_SCHEMA), tmp)
        else:
            hyp_path.unlink(missing_ok=True)
        with atomic_path(self.objects_dir / f"{run}.parquet") as tmp:
            pq.write_table(pa.Table.from_pylist([object_row], schema=OBJECT_SCHEMA), tmp)


def _read_folder(folder: Path, schema: pa.Schema) -> pa.Table:
    files = sorted(str(p) for p in folder.glob("*.parquet")) if folder.is_dir() else []
    if not files:
        return schema.empty_table()
    return pq.ParquetDataset(files, schema=schema).read()


def read_dataset(root: str | Path) -> tuple[pa.Table, pa.Table]:
    """(objects, hypotheses) tables of a batch dataset, sorted by (object_id, seed[, loop,
    segment]); hypotheses only of committed runs."""
    ds = Dataset(root)
    objects = _read_folder(ds.objects_dir, OBJECT_SCHEMA)
    hyps = _read_folder(ds.hypotheses_dir, HYPOTHESIS_SCHEMA)
    if len(hyps):
        import pyarrow.compute as pc

        keys = pa.array(
            [run_id(o, s) for o, s in zip(objects["object_id"].to_pylist(), objects["seed"].to_pylist())]
        )
        hkeys = pc.binary_join_element_wise(hyps["object_id"], pc.cast(hyps["seed"], pa.string()), "__s")
        hyps = hyps.filter(pc.is_in(hkeys, value_set=keys))
    objects = objects.sort_by([("object_id", "ascending"), ("seed", "ascending")])
    hyps = hyps.sort_by(
        [("object_id", "ascending"), ("seed", "ascending"), ("loop", "ascending"), ("segment", "ascending")]
    )
    return objects, hyps
