"""What the experiments share: the configuration and the reduced CI versions (``QUICK``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from topo_drake.approaches import APPROACHES
from topo_drake.constants import MAX_SEGMENT_LENGTH
from topo_drake.control.stop_rule import StopRule
from topo_drake.errors import ParameterError

#: The reduced versions (``quick``): what each experiment keeps.
QUICK = {
    "scales": (0.6, 1.4),
    "sweep_points": 500,
    "objects": ("scissors", "cup"),
    "object_points": 500,
    "mug_points": 1200,
    "segment_length": 0.2,
    "workers": 2,
    # controller stop rule: windings judged over 100 iterations (paper: 200), at most 600
    "stop_window": 100,
    "max_iterations": 600,
}


@dataclass
class ExperimentConfig:
    """Options shared by the experiments.

    quick: the reduced CI versions (``QUICK``). seed: every random choice. workers: processes
    over segments (default: available cores; quick: 2). controller: "diffik" or "jt".
    approaches: approach modes (default: the experiment's own: objects all available modes,
    the others "straight"). stop_rule_kind: a name of ``control.stop_rule.STOP_RULES`` (default:
    the scenario's; quick: the paper's rule, shortened). segment_length: grasp-target spacing along loops (m; default
    ``constants.MAX_SEGMENT_LENGTH``, quick 0.2, i.e. the loop's own edges). epsilon, exact,
    min_diameter: loops options (min_diameter None: the hand's, except the scale sweep which
    tries every loop as the paper did). points, noise: override the paper's samples/sigma.
    figures: write PNGs. progress: tqdm bars on stderr. shadow: real-mug plans against the
    seen surface and the view's shadow (``topo_drake.shadow``); off: the seen surface only.
    """

    quick: bool = False
    seed: int = 0
    workers: int | None = None
    controller: str = "diffik"
    hand: str = "barrett"
    approaches: tuple | None = None
    stop_rule_kind: str | None = None
    segment_length: float | None = None
    epsilon: object = "auto"
    exact: bool = False
    min_diameter: float | None = None
    points: int | None = None
    noise: float | None = None
    figures: bool = True
    progress: bool = False
    verify: object = None  # topo_drake.verify.VerifyOptions: verify every hypothesis (off: None)
    shadow: bool = True

    def __post_init__(self):
        if self.workers is None and self.quick:
            self.workers = QUICK["workers"]
        if self.min_diameter is not None and not (np.isfinite(self.min_diameter) and self.min_diameter >= 0):
            raise ParameterError(f"--min-diameter must be >= 0 metres, got {self.min_diameter}")
        if self.segment_length is not None and not (
            np.isfinite(self.segment_length) and self.segment_length > 0
        ):
            raise ParameterError(
                f"--segment-length must be a positive length in metres, got {self.segment_length}"
            )
        if self.approaches is not None:
            self.approaches = tuple(APPROACHES.check(a) for a in self.approaches)

    @property
    def hands(self) -> tuple[str, ...]:
        """The hands to run: ``hand`` is one registry name or several, comma-separated."""
        return tuple(h.strip() for h in str(self.hand).split(",") if h.strip())

    def for_hand(self, hand: str) -> ExperimentConfig:
        """This configuration with one hand."""
        return replace(self, hand=hand)

    def segment(self) -> float:
        """Grasp-target spacing (m)."""
        if self.segment_length is not None:
            return float(self.segment_length)
        return QUICK["segment_length"] if self.quick else MAX_SEGMENT_LENGTH

    def stop_rule(self):
        """The controller's StopRule: None (the scenario's), the rule ``stop_rule_kind`` names,
        or quick's shorter one (the paper's rule unless ``stop_rule_kind`` says otherwise)."""
        if not self.quick:
            return None if self.stop_rule_kind is None else StopRule(kind=self.stop_rule_kind).check()
        kind = self.stop_rule_kind or "paper"
        return StopRule(kind=kind, window=QUICK["stop_window"], max_iterations=QUICK["max_iterations"])

    def to_dict(self) -> dict:
        d = asdict(self)
        d["verify"] = self.verify.to_dict() if self.verify is not None else None
        d["segment_length"] = self.segment()
        rule = self.stop_rule()
        d["stop_rule"] = asdict(rule) if rule is not None else "default (the scenario's)"
        d["approaches"] = list(self.approaches) if self.approaches is not None else None
        return d


def available_approaches() -> tuple:
    """The approach modes of this build (``approaches.APPROACHES``)."""
    paper_first = [a for a in ("straight", "rrt") if a in APPROACHES]
    return tuple(paper_first + [a for a in APPROACHES if a not in paper_first])
