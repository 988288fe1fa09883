"""When a controller run stops, applied to one record per control iteration.

A run's records are indexed by the control iteration k: k = 0 is the start configuration,
record k the configuration after the controller's k-th periodic update. ``StopMonitor``
consumes them in order, so the decision depends on the control iterations only, not on how
many simulator steps (for example a visualizer's publish events) lie between them.

Two rules (``StopRule.kind``, names in ``STOP_RULES``, the first the default):

- ``converged`` (the default): the grasp has settled: between the two halves of the last
  ``settle_window`` = 100 iterations, the mean of every winding number, of the plane distance
  d and of the collision term c moved by less than ``winding_tolerance`` (turns),
  ``plane_tolerance`` (m) and ``collision_tolerance`` (a contact's chatter averages out, a
  drift does not); or the paper's criterion holds, so that no run takes longer than under the
  paper's rule;
- ``paper`` (paper Sec. IV, ``--stop-rule paper``): the windings gained less than
  ``min_gain`` (max over the curves) over the last ``window`` = 200 iterations, so a run takes
  at least 200 iterations.

With 100 iterations the converged rule links as often as the paper's (``benchmarks/grasp.py
--rules``, seed 0, GLI >= 1.0 in 208 of 396 hypotheses over the five objects against 211;
a 30-iteration window stops a slowly winding run early and links 199) in 0.70-0.96x the
control iterations and 0.80-0.95x the CPU time.

Both also stop after ``stuck_iterations`` consecutive unusable controller steps and at
``max_iterations``.

A run that another start will follow when it does not link (``topo_drake.retry``) can also
hand over early (``Handover``): its windings gained less than ``min_gain`` over the last
``Handover.window`` iterations while the largest stays below ``Handover.winding`` turns (the
fingers stalled on the bar well short of a turn, a local minimum of the task error).
"""

from collections import deque
from dataclasses import dataclass

import numpy as np

from topo_drake.constants import PENETRATION_TOLERANCE
from topo_drake.errors import ParameterError

#: The stop rules by name; the first is the default.
STOP_RULES = ("converged", "paper")


@dataclass
class StopRule:
    """When the controller stops (see the module doc).

    kind: one of ``STOP_RULES``.
    window: the paper rule's iterations over which the winding gain is measured (paper: 200).
    min_gain: the paper rule's insignificant gain (max over the curves, turns).
    settle_window: the converged rule's iterations over which the grasp must have settled.
    winding_tolerance: largest change (turns) of a winding number's mean between its halves.
    plane_tolerance: largest change (m) of the plane distance d's mean between them.
    collision_tolerance: largest change of the collision term c's mean (dimensionless).
    max_iterations: iteration cap. stuck_iterations: consecutive stuck steps that stop it.
    max_penetration: the run returns the last iterate whose hand-object signed distance is
        above -max_penetration (m): a linearised safety filter can overshoot by a millimetre
        or two where the closest features of two convex pieces switch.
    """

    kind: str = STOP_RULES[0]
    window: int = 200
    min_gain: float = 0.01
    settle_window: int = 100
    winding_tolerance: float = 0.005
    plane_tolerance: float = 0.001
    collision_tolerance: float = 0.5
    max_iterations: int = 1500
    stuck_iterations: int = 25
    max_penetration: float = PENETRATION_TOLERANCE

    def check(self) -> "StopRule":
        """This, after checking the kind, that the counts are positive and the tolerances
        non-negative (ParameterError)."""
        if self.kind not in STOP_RULES:
            raise ParameterError(f"stop_rule kind must be one of {', '.join(STOP_RULES)}, got {self.kind!r}")
        for name in ("window", "settle_window", "max_iterations", "stuck_iterations"):
            if not getattr(self, name) >= 1:
                raise ParameterError(
                    f"stop_rule {name} must be a positive number of iterations, got {getattr(self, name)}"
                )
        for name in (
            "min_gain",
            "winding_tolerance",
            "plane_tolerance",
            "collision_tolerance",
            "max_penetration",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ParameterError(f"stop_rule {name} must be a finite non-negative number, got {value}")
        return self


@dataclass(frozen=True)
class Handover:
    """When a run that a retry follows stops early (see the module doc): the windings gained
    less than the rule's ``min_gain`` over ``window`` iterations and the largest is below
    ``winding`` (turns)."""

    window: int = 50
    winding: float = 0.6


class StopMonitor:
    """The stop rule over one run's per-iteration records.

    ``add(gamma, min_distance, step_ok)`` takes record k (k = 0 first: the start, whose
    ``step_ok`` is ignored): the task coordinates gamma (l+3,) = (w_1..w_l (turns), d (m),
    c, r (m)), the smallest hand-object signed distance (m) and whether the controller's step
    was usable; it returns True when the run stops after it. Afterwards ``reason`` is
    "converged" (the rule's criterion held), "stuck" (``stuck_iterations`` consecutive
    unusable steps), "handed over" (``handover``'s criterion held) or "iteration cap";
    ``safe_index`` is the last iteration whose min distance was above ``-max_penetration``;
    ``windings`` (k+1, l) holds the records' winding numbers (turns).
    """

    def __init__(self, rule: StopRule, handover: Handover | None = None):
        self.rule = rule.check()
        self.handover = handover
        self._windings: list[np.ndarray] = []
        self._recent: deque = deque(maxlen=rule.settle_window)  # (w_1..w_l, d, c) per record
        self._tolerance = None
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

    def add(self, gamma, min_distance: float, step_ok: bool) -> bool:
        rule = self.rule
        gamma = np.asarray(gamma, dtype=np.float64)
        self._windings.append(gamma[:-3].copy())
        k = len(self._windings) - 1
        if min_distance >= -rule.max_penetration:
            self.safe_index = k
        if rule.kind == "converged":
            self._recent.append(gamma[:-1])
        if k == 0:
            return False
        self._stuck = 0 if step_ok else self._stuck + 1
        if self._stuck >= rule.stuck_iterations:
            self.reason = "stuck"
            return True
        if self._converged(k):
            self.reason = "converged"
            return True
        if self._stalled(k):
            self.reason = "handed over"
            return True
        return False

    def _stalled(self, k: int) -> bool:
        h, w = self.handover, self._windings
        if h is None or k < h.window:
            return False
        return bool(np.max(w[k] - w[k - h.window]) < self.rule.min_gain and np.max(w[k]) < h.winding)

    def _converged(self, k: int) -> bool:
        rule, w = self.rule, self._windings
        if k >= rule.window and np.max(w[k] - w[k - rule.window]) < rule.min_gain:
            return True  # the paper's criterion
        if rule.kind == "paper" or k < rule.settle_window:
            return False
        if self._tolerance is None:  # limits of (w_1..w_l, d, c)
            l = len(self._windings[0])
            self._tolerance = np.r_[
                np.full(l, rule.winding_tolerance), rule.plane_tolerance, rule.collision_tolerance
            ]
        recent = np.array(self._recent)  # the last settle_window records
        half = len(recent) // 2
        drift = recent[half:].mean(axis=0) - recent[: len(recent) - half].mean(axis=0)
        return bool(np.all(np.abs(drift) < self._tolerance))
