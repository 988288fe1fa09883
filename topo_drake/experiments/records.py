"""What an experiment produces: one :class:`RunRecord` per grasp run and the
:class:`ExperimentResult` (runs, table rows, the paper's numbers, notes)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_PARTIAL
from topo_drake.report import format_table


@dataclass
class RunRecord:
    """One grasp run (one object, scale and approach) of an experiment.

    Counts as in the paper's Fig. 7 / 9: start poses generated (accepted + rejected),
    rejected, hypotheses; max_gli (n,) the max Gauss linking of each hypothesis, smoothed_gli
    (n,) its GLI with the smoothed loop (``topo_drake.smoothing``; NaN: not smoothed), tries (n,)
    its controller runs (``topo_drake.retry``); loops: per
    loop its length (m), vertices, inner diameter (m) and graspable flag; penetration: per
    hypothesis its deepest penetration of a reference mesh (real-mug). ``result`` (the
    GraspResult), ``loops_result`` and ``points`` (N,3) stay in memory for the figures.
    """

    label: str
    object: str
    scale: float
    approach: str
    n_points: int
    epsilon: float
    betti: list
    loops: list
    start_poses: int = 0
    rejected: int = 0
    hypotheses: int = 0
    max_gli: list = field(default_factory=list)
    smoothed_gli: list = field(default_factory=list)
    tries: list = field(default_factory=list)
    rejected_reasons: dict = field(default_factory=dict)
    accepted_straight: int | None = None
    seconds: float = 0.0
    note: str = ""
    verification: dict = field(default_factory=dict)
    penetration: list = field(default_factory=list)
    hand: str = ""
    result: object = field(default=None, repr=False)
    loops_result: object = field(default=None, repr=False)
    points: object = field(default=None, repr=False)

    @property
    def graspable_loops(self) -> int:
        return sum(1 for lp in self.loops if lp["graspable"])

    def gli_count(self, threshold: float) -> int:
        """Hypotheses with max GLI >= threshold."""
        return int(np.sum(np.asarray(self.max_gli, dtype=float) >= threshold))

    def gli_share(self, threshold: float) -> float:
        """Share (0..1) of the hypotheses with max GLI >= threshold (0 without hypotheses)."""
        return self.gli_count(threshold) / self.hypotheses if self.hypotheses else 0.0

    def smoothed_share(self, threshold: float) -> float:
        """Share (0..1) of the hypotheses whose GLI with the smoothed loop is >= threshold."""
        g = np.asarray(self.smoothed_gli, dtype=float)
        return float(np.sum(g >= threshold)) / self.hypotheses if self.hypotheses else 0.0

    def median_gli(self) -> float:
        return float(np.median(self.max_gli)) if self.max_gli else float("nan")

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k not in ("result", "loops_result", "points")}
        d.update(
            {
                "graspable_loops": self.graspable_loops,
                f"gli>={GLI_PARTIAL}": self.gli_share(GLI_PARTIAL),
                f"gli>={GLI_LINKED}": self.gli_share(GLI_LINKED),
                f"n_gli>={GLI_LINKED}": self.gli_count(GLI_LINKED),
                "median_gli": self.median_gli(),
            }
        )
        return d


@dataclass
class ExperimentResult:
    """An experiment's runs, its table rows (what the command prints), the paper's numbers,
    the configuration and notes. ``figures`` lists the PNG names written beside it."""

    name: str
    title: str
    runs: list[RunRecord]
    rows: list[dict]
    paper: dict
    config: dict
    notes: list[str] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def table(self) -> str:
        """The table as plain text (markdown-compatible)."""
        return format_table(self.rows)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "title": self.title,
            "config": self.config,
            "paper": self.paper,
            "rows": self.rows,
            "runs": [r.to_dict() for r in self.runs],
            "notes": self.notes,
            "figures": self.figures,
            "seconds": self.seconds,
        }
