"""The paper's experiments (Sec. IV) as functions, reports and ``topo-drake experiment``.

Three experiments, each a function returning an :class:`ExperimentResult` and written by
:func:`write_experiment` to ``<out>/<name>/`` (results.json, table.csv, report.md, PNGs, and
``runs/<label>.json`` with every hypothesis):

- ``scale_sweep`` (``scale-sweep``, Fig. 6, 7): the cup at 40 % .. 140 %;
- ``objects`` (``objects``, Fig. 8, 9): five objects for every approach mode;
- ``real_mug`` (``real-mug``, Fig. 10): the YCB mug from one camera, scaled by 2.5 and at
  its real size.

What they share: ``config`` (:class:`ExperimentConfig`, the reduced versions ``QUICK``),
``runs`` (one grasp run as a :class:`RunRecord`), ``records`` (the result types), ``table``
(shared table columns), ``figures`` (the PNGs) and ``output`` (the folder on disk).

``quick=True`` runs reduced versions for CI (fewer scales/objects/points, coarse grasp
targets, a shorter controller stop window, 2 workers); the numbers are then not comparable
with the paper's.
"""

from __future__ import annotations

from topo_drake.errors import ParameterError
from topo_drake.experiments import objects, real_mug, scale_sweep
from topo_drake.experiments.config import QUICK, ExperimentConfig, available_approaches
from topo_drake.experiments.output import report_markdown, write_experiment
from topo_drake.experiments.records import ExperimentResult, RunRecord

EXPERIMENTS = ("scale-sweep", "objects", "real-mug")

#: The paper's numbers (Sec. IV, Fig. 6-10) by experiment, quoted beside ours in every report.
PAPER = {"scale-sweep": scale_sweep.PAPER, "objects": objects.PAPER, "real-mug": real_mug.PAPER}

RUNNERS = {
    "scale-sweep": scale_sweep.scale_sweep,
    "objects": objects.objects_experiment,
    "real-mug": real_mug.real_mug,
}


def run_experiment(name: str, config: ExperimentConfig | None = None) -> ExperimentResult:
    """Run one experiment by name ("scale-sweep", "objects", "real-mug")."""
    if name not in RUNNERS:
        raise ParameterError(f"unknown experiment {name!r}; choose one of: {', '.join(EXPERIMENTS)}, all")
    return RUNNERS[name](config)


__all__ = [
    "EXPERIMENTS",
    "PAPER",
    "QUICK",
    "RUNNERS",
    "ExperimentConfig",
    "ExperimentResult",
    "RunRecord",
    "available_approaches",
    "report_markdown",
    "run_experiment",
    "write_experiment",
]
