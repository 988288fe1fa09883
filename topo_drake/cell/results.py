"""What a pick did: one ``Attempt`` per hand hypothesis and the ``PickResult`` (JSON via
``to_dict``), with the stage names the timings use."""

from __future__ import annotations

import resource
import time
from dataclasses import asdict, dataclass, field

STAGES = ("scene", "perception", "loops", "hypotheses", "reachability", "planning", "execution")


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its finished child processes (a
    worker pool counts once it is joined, as the hand pipeline's is when its stage ends)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


class StageClock:
    """Wall and CPU seconds per stage: ``lap(stage)`` adds the time since the previous lap (or
    the clock's start) to ``stage``; ``wall`` and ``cpu`` map every stage of ``STAGES`` and,
    after ``stop``, "total"."""

    def __init__(self):
        self.wall = {s: 0.0 for s in STAGES}
        self.cpu = {s: 0.0 for s in STAGES}
        self._start = self._mark = (time.perf_counter(), cpu_seconds())

    def lap(self, stage: str) -> None:
        now = (time.perf_counter(), cpu_seconds())
        self.wall[stage] += now[0] - self._mark[0]
        self.cpu[stage] += now[1] - self._mark[1]
        self._mark = now

    def stop(self) -> None:
        self.wall["total"] = time.perf_counter() - self._start[0]
        self.cpu["total"] = cpu_seconds() - self._start[1]


@dataclass
class Attempt:
    """One hand hypothesis in the cell: its rank (by max Gauss linking, ties in the hand
    pipeline's ranking), the hand pipeline's loop, segment, palm pose and u, and what each
    stage made of it. reached: IK was tried (the pick stops reaching hypotheses once one lifts
    the object or its attempts are executed; the rest keep reached False and say so in
    ``reason``). gauss_linking_open: the hypothesis's open-curve Gauss linking (a hand whose
    curves are scored closed, the gripper; empty for other hands)."""

    rank: int
    loop: int
    segment: int
    max_gauss_linking: float
    pose: list
    u: list
    reached: bool = False
    reachable: bool = False
    reason: str = ""
    ik_pregrasp: dict = field(default_factory=dict)
    ik_grasp: dict = field(default_factory=dict)
    planned: bool = False
    plan: dict = field(default_factory=dict)
    executed: bool = False
    execution: dict = field(default_factory=dict)
    lifted: bool = False
    gauss_linking_open: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class PickResult:
    """Everything one pick did (JSON via ``to_dict``): seconds and cpu_seconds per stage and
    in total (wall; CPU of the process and its joined workers, ``StageClock``)."""

    object: str
    scenario: dict
    seed: int
    views: list
    object_pose: list
    cloud: dict
    loops: list
    attempts: list
    success: bool
    seconds: dict
    picked: int | None = None
    cpu_seconds: dict = field(default_factory=dict)

    def counts(self) -> dict:
        a = self.attempts
        return {
            "hypotheses": len(a),
            "reached": sum(x.reached for x in a),
            "reachable": sum(x.reachable for x in a),
            "planned": sum(x.planned for x in a),
            "executed": sum(x.executed for x in a),
            "lifted": sum(x.lifted for x in a),
        }

    def table_row(self) -> dict:
        row = {"object": self.object, "seed": self.seed, **self.counts()}
        for s in STAGES:
            row[f"{s} (s)"] = round(self.seconds.get(s, 0.0), 2)
        row["total (s)"] = round(self.seconds.get("total", 0.0), 2)
        return row

    def to_dict(self) -> dict:
        return {
            "object": self.object,
            "scenario": self.scenario,
            "seed": self.seed,
            "views": self.views,
            "object_pose": self.object_pose,
            "cloud": self.cloud,
            "loops": self.loops,
            "success": self.success,
            "picked": self.picked,
            "summary": self.counts(),
            "seconds": self.seconds,
            "cpu_seconds": self.cpu_seconds,
            "attempts": [a.to_dict() for a in self.attempts],
        }
