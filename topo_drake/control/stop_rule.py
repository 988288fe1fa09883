"""When a controller run stops (paper Sec. IV), applied to one record per control iteration.

A run's records are indexed by the control iteration k: k = 0 is the start configuration,
record k the configuration after the controller's k-th periodic update. ``StopMonitor``
consumes them in order, so the decision depends on the control iterations only, not on how
many simulator steps (for example a visualizer's publish events) lie between them.
"""

from dataclasses import dataclass

import numpy as np

from topo_drake.constants import PENETRATION_TOLERANCE
from topo_drake.errors import ParameterError


@dataclass
class StopRule:
    """When the controller stops (paper Sec. IV).

    window: control iterations over which the winding gain is measured (paper: 200).
    min_gain: a gain (max over the curves, turns) below this is insignificant.
    max_iterations: iteration cap. stuck_iterations: consecutive stuck steps that stop it.
    max_penetration: the run returns the last iterate whose hand-object signed distance is
        above -max_penetration (m): a linearised safety filter can overshoot by a millimetre
        or two where the closest features of two convex pieces switch.
    """

    window: int = 200
    min_gain: float = 0.01
    max_iterations: int = 1500
    stuck_iterations: int = 25
    max_penetration: float = PENETRATION_TOLERANCE

    def check(self) -> "StopRule":
        """This, after checking the counts are positive and the tolerances non-negative (ParameterError)."""
        for name in ("window", "max_iterations", "stuck_iterations"):
            if not getattr(self, name) >= 1:
                raise ParameterError(
                    f"stop_rule {name} must be a positive number of iterations, got {getattr(self, name)}"
                )
        for name in ("min_gain", "max_penetration"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ParameterError(f"stop_rule {name} must be a finite non-negative number, got {value}")
        return self


class StopMonitor:
    """The stop rule over one run's per-iteration records.

    ``add(windings, min_distance, step_ok)`` takes record k (k = 0 first: the start, whose
    ``step_ok`` is ignored) and returns True when the run stops after it. Afterwards
    ``reason`` is "converged" (the windings gained less than ``min_gain`` over the last
    ``window`` iterations), "stuck" (``stuck_iterations`` consecutive unusable steps) or
    "iteration cap"; ``safe_index`` is the last iteration whose min distance (m) was above
    ``-max_penetration``; ``windings`` (k+1, l) holds the records' winding numbers (turns).
    """

    def __init__(self, rule: StopRule):
        self.rule = rule.check()
        self._windings: list[np.ndarray] = []
        self.safe_index = 0
        self.reason = "iteration cap"
        self._stuck = 0

    @property
    def windings(self) -> np.ndarray:
        return np.array(self._windings)

    @property
    def count(self) -> int:
        """Records taken so far (the next record is iteration ``count``)."""
        return len(self._windings)

    def add(self, windings, min_distance: float, step_ok: bool) -> bool:
        rule = self.rule
        self._windings.append(np.array(windings, dtype=np.float64))
        k = len(self._windings) - 1
        if min_distance >= -rule.max_penetration:
            self.safe_index = k
        if k == 0:
            return False
        self._stuck = 0 if step_ok else self._stuck + 1
        if self._stuck >= rule.stuck_iterations:
            self.reason = "stuck"
            return True
        if k >= rule.window and np.max(self._windings[k] - self._windings[k - rule.window]) < rule.min_gain:
            self.reason = "converged"
            return True
        return False
