"""An experiment's folder: results.json, table.csv, report.md, the figures and
``runs/<label>.json`` with every hypothesis."""

from __future__ import annotations

from pathlib import Path

from topo_drake.experiments.figures import slug, write_figures
from topo_drake.experiments.records import ExperimentResult
from topo_drake.report import atomic_path, ensure_dir, write_csv, write_json


def report_markdown(exp: ExperimentResult, command: str = "") -> str:
    """report.md: the table, the paper's numbers, notes and the figures."""
    lines = [f"# {exp.title}", ""]
    if command:
        lines += ["```", command, "```", ""]
    lines += [exp.table(), ""]
    lines += [f"- {n}" for n in exp.notes]
    lines += ["", f"Total time {exp.seconds:.0f} s.", ""]
    summary = [f for f in exp.figures if f.startswith(("start_counts", "gli_boxplot"))]
    for f in summary + [f for f in exp.figures if f not in summary]:
        if f.endswith(".png"):
            lines.append(f"![{f}]({f})")
    return "\n".join(lines) + "\n"


def write_experiment(
    exp: ExperimentResult, out_dir: str | Path, command: str = "", folder=None, provenance: dict | None = None
) -> list[Path]:
    """Write ``out_dir/<name>/`` (or ``folder``, a staged one): results.json, table.csv,
    report.md, figures, runs/<label>.json; every JSON file gets ``provenance`` when given."""
    d = ensure_dir(Path(folder) if folder is not None else Path(out_dir) / exp.name)
    runs_dir = ensure_dir(d / "runs")
    written = []
    extra = {} if provenance is None else {"provenance": provenance}
    for r in exp.runs:
        if r.result is not None:
            written.append(write_json(runs_dir / f"{slug(r.label)}.json", {**r.result.to_dict(), **extra}))
    if exp.config.get("figures", True):
        figs = write_figures(exp, d)
        exp.figures = [p.name for p in figs]
        written += figs
    written.append(write_csv(d / "table.csv", exp.rows))
    written.append(write_json(d / "results.json", {**exp.to_dict(), **extra}))
    md = d / "report.md"
    with atomic_path(md) as tmp:
        tmp.write_text(report_markdown(exp, command))
    written.append(md)
    return written
