"""An experiment's PNGs: per run its loops, start poses and grasps; the start-pose counts
and GLI box plots of all runs; GLI against the verdicts when verified."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL
from topo_drake.experiments.records import ExperimentResult
from topo_drake.report import save_figure


def plot_start_counts(labels, generated, rejected, paper=None, title: str = "start poses"):
    """Bars of start poses generated and rejected per run (paper Fig. 7 top, Fig. 9 top);
    ``paper`` (same length, None entries allowed) draws the paper's generated counts as dots."""
    from topo_drake.figures import _new_figure  # loads pydrake and matplotlib

    fig = _new_figure((max(4.0, 0.9 * len(labels) + 2.0), 3.2))
    ax = fig.add_subplot(111)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, generated, 0.4, label="generated", color="tab:blue")
    ax.bar(x + 0.2, rejected, 0.4, label="rejected", color="tab:red")
    if paper is not None and any(p is not None for p in paper):
        px = [i for i, p in enumerate(paper) if p is not None]
        ax.scatter(
            np.asarray(px) - 0.2,
            [paper[i] for i in px],
            marker="D",
            color="k",
            zorder=3,
            label="paper: generated",
        )
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("start poses")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return fig


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def write_figures(exp: ExperimentResult, out_dir: Path) -> list[Path]:
    """The experiment's PNGs: per run loops, start poses and grasps; counts; GLI box plots."""
    from topo_drake import figures as fig  # loads pydrake and matplotlib

    # loaded when the figures are drawn (the CLI imports this package at start to list them)
    from topo_drake.topology import plot

    written: list[Path] = []
    seen_loops = set()
    for r in exp.runs:
        key = r.label.rsplit("_", 1)[0] if exp.name == "objects" else r.label
        if key not in seen_loops and r.loops_result is not None:
            seen_loops.add(key)
            path = out_dir / f"loops_{slug(key)}.png"
            title = f"{key}: {len(r.loops)} loop{'' if len(r.loops) == 1 else 's'}"
            written.append(save_figure(plot.plot_loops(r.loops_result, title=title), path, dpi=110))
        if r.result is not None:
            written.append(
                save_figure(
                    fig.plot_start_poses(r.result, r.points), out_dir / f"start_poses_{slug(r.label)}.png"
                )
            )
            written.append(
                save_figure(fig.plot_grasps(r.result, r.points), out_dir / f"grasps_{slug(r.label)}.png")
            )
            t = GLI_LINKED if exp.name == "real-mug" else GLI_PARTIAL
            written.append(
                save_figure(
                    fig.plot_grasps(r.result, r.points, min_gli=t),
                    out_dir / f"grasps_gli{int(100 * t):03d}_{slug(r.label)}.png",
                )
            )
    if exp.name == "objects":
        for approach in dict.fromkeys(r.approach for r in exp.runs):
            rs = [r for r in exp.runs if r.approach == approach]
            labels = [r.object if len({q.hand for q in rs}) == 1 else f"{r.object} {r.hand}" for r in rs]
            written.append(
                save_figure(
                    plot_start_counts(
                        labels,
                        [r.start_poses for r in rs],
                        [r.rejected for r in rs],
                        [exp.paper["start_poses"].get(r.object) for r in rs],
                        title=f"start poses, approach {approach} (paper Fig. 9 top)",
                    ),
                    out_dir / f"start_counts_{approach}.png",
                )
            )
            several = len({r.hand for r in rs}) > 1
            written.append(
                save_figure(
                    fig.plot_gli_boxplot(
                        {(f"{r.object} {r.hand}" if several else r.object): r.max_gli for r in rs},
                        title=f"max GLI, approach {approach} (paper Fig. 9 bottom)",
                    ),
                    out_dir / f"gli_boxplot_{approach}.png",
                )
            )
    else:
        labels = [row.get("scale") if exp.name == "scale-sweep" else row["run"] for row in exp.rows]
        labels = [f"{x} {row['hand']}" if "hand" in row else str(x) for x, row in zip(labels, exp.rows)]
        top = "paper Fig. 7 top" if exp.name == "scale-sweep" else "paper Fig. 10"
        written.append(
            save_figure(
                plot_start_counts(
                    labels,
                    [r.start_poses for r in exp.runs],
                    [r.rejected for r in exp.runs],
                    title=f"start poses ({top})",
                ),
                out_dir / "start_counts.png",
            )
        )
        bottom = "paper Fig. 7 bottom" if exp.name == "scale-sweep" else "paper Fig. 10"
        written.append(
            save_figure(
                fig.plot_gli_boxplot(
                    {lab: r.max_gli for lab, r in zip(labels, exp.runs)},
                    title=f"max GLI per hypothesis ({bottom})",
                ),
                out_dir / "gli_boxplot.png",
            )
        )
    verified = [h for r in exp.runs if r.result is not None and r.verification for h in r.result.hypotheses]
    if verified:  # how well GLI predicts the verdicts, all runs of the experiment pooled
        from topo_drake.verify.figures import plot_gli_verdicts  # only for verified runs

        written.append(
            save_figure(
                plot_gli_verdicts(verified, title=f"{exp.title}: GLI against the verdicts"),
                out_dir / "gli_verdicts.png",
            )
        )
    return written
