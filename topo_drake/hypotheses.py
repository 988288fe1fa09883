"""What Procedure 1 produces and how it is scored: one :class:`GraspHypothesis` per start
pose (accepted or rejected), the :class:`GraspResult` of an object with its summary (the
paper's Fig. 7/9 counts and GLI shares), and the Gauss-linking score of a grasp."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from topo_drake.constants import GLI_LINKED, GLI_THRESHOLDS, REPORT_DISTANCE
from topo_drake.errors import GeometryError
from topo_drake.invariants import gauss_linking_many
from topo_drake.ranking import best_hypothesis, best_summary, check_top


@dataclass
class GraspHypothesis:
    """One grasp hypothesis (or rejected start when ``accepted`` is False).

    target: the segment frame {M, T, V1, V2} the hand wraps around (segment ``segment`` of the
    loop subdivided by ``subdivide_loop``); start_pose and pose [x, y, z, qw, qx, qy, qz] of
    the palm (m); straight_line_accepted: the paper's obstruction test passed at the heuristic
    start; approach_path: the planned waypoints (poses) with ``approach`` "rrt" (the
    controller starts at the last; with ``tries`` > 1 the path to the retry start the kept run
    began at), start_kind "heuristic", "sphere" or "retry", planning_seconds;
    approach_goal_q: with start_kind "retry", the plant positions (nq,) the kept run started
    from (the replay's start; empty otherwise);
    u (nu,) rad; control_curves list of (n_j, 3)
    lists (m); gauss_linking (l,) of each curve with the loop; min_distance (m) hand-object;
    rank: 1 for the best hypothesis of the result (``topo_drake.ranking``; None: not ranked);
    gauss_linking_by_loop (K,): per loop of the object the largest |GLI| of a curve with it,
    max_gauss_linking_any the largest of those and best_loop its loop
    (``linking_with_every_loop``); tries: controller runs made (more than 1 when the grasp
    did not link and was tried again from other starts, ``topo_drake.retry``) and
    tries_gauss_linking each run's GLI with the loop (the hypothesis is the first that links,
    else the largest); gauss_linking_smoothed: the largest GLI of a curve with the smoothed
    target loop (``topo_drake.smoothing``; NaN when its smoothing was not kept);
    reference_penetration: the depth (m) of the final hand's deepest point inside the
    object's full mesh when the grasp was planned from a view of it
    (``topo_drake.verify.reference``; None otherwise); gauss_linking_open (l,): for a hand
    whose curves are scored closed (``Hand.closed_curves``), each curve's Gauss linking with
    the loop as the open curve it is (without the segment across the fingertips): near 1
    when the bar lies inside the fingers and palm, about 0.5 when the link runs through the
    gap between the fingertips (empty for other hands).
    """

    loop: int
    segment: int
    approach: str
    accepted: bool
    reason: str = ""
    start_pose: list = field(default_factory=list)
    target: dict = field(default_factory=dict)
    straight_line_accepted: bool = True
    start_kind: str = "heuristic"
    approach_path: list = field(default_factory=list)
    approach_goal_q: list = field(default_factory=list)
    planning_seconds: float = 0.0
    pose: list = field(default_factory=list)
    u: list = field(default_factory=list)
    control_curves: list = field(default_factory=list)
    gauss_linking: list = field(default_factory=list)
    max_gauss_linking: float = float("nan")
    min_distance: float = float("nan")
    iterations: int = 0
    stop: str = ""
    windings: list = field(default_factory=list)
    autograsp: dict = field(default_factory=dict)
    seconds: float = 0.0
    verification: dict = field(default_factory=dict)
    rank: int | None = None
    gauss_linking_by_loop: list = field(default_factory=list)
    max_gauss_linking_any: float = float("nan")
    best_loop: int | None = None
    tries: int = 1
    tries_gauss_linking: list = field(default_factory=list)
    gauss_linking_smoothed: float = float("nan")
    reference_penetration: float | None = None
    gauss_linking_open: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class GraspResult:
    """All hypotheses of one object, with the loops they grasp around and the timings.

    input_options: what rebuilds the object (input, sampling options, edge limit, hand,
    scenario; set by the CLI, read by ``topo-drake verify``), written to the JSON when set.
    hypotheses are best first when ranked (``topo_drake.ranking``); top: the JSON keeps only
    the first ``top`` of them (None: all), while the summary counts them all.
    """

    loops: object
    hypotheses: list[GraspHypothesis]
    rejected: list[GraspHypothesis]
    approach: str
    controller: str
    hand: str
    seconds: dict
    input_options: dict = field(default_factory=dict)
    scenario: dict | None = None  # Scenario.to_dict() of the settings the hypotheses were made with
    top: int | None = None
    smoothed: dict = field(default_factory=dict)  # {loop: smoothing.SmoothedLoop} of the graspable loops

    def kept(self) -> list[GraspHypothesis]:
        """The hypotheses the JSON lists: the first ``top`` (all when None)."""
        return self.hypotheses if self.top is None else self.hypotheses[: check_top(self.top)]

    def summary(self) -> dict:
        """Counts of the paper's Fig. 7/9: starts generated/rejected, hypotheses, GLI shares;
        ``retried``: hypotheses run more than once (``topo_drake.retry``), ``mean_tries``;
        ``gli_smoothed>=1.0``: the share linking the smoothed target loop."""
        g = np.array([h.max_gauss_linking for h in self.hypotheses], dtype=float)
        n = len(g)
        graspable = [k for k, lp in enumerate(self.loops.loops) if lp.graspable]
        everything = self.hypotheses + self.rejected
        out = {
            "loops": len(self.loops.loops),
            "graspable_loops": len(graspable),
            "start_poses": n + len(self.rejected),
            "rejected": len(self.rejected),
            "hypotheses": n,
            "accepted_straight": int(sum(h.straight_line_accepted for h in everything)),
            "accepted_rrt": n if self.approach == "rrt" else None,
        }
        for t in GLI_THRESHOLDS:
            out[f"gli>={t}"] = float(np.mean(g >= t)) if n else 0.0
        out["median_gli"] = float(np.median(g)) if n else float("nan")
        smooth = np.array([h.gauss_linking_smoothed for h in self.hypotheses], dtype=float)
        out["gli_smoothed>=1.0"] = float(np.mean(smooth >= GLI_LINKED)) if n else 0.0
        tries = np.array([h.tries for h in self.hypotheses], dtype=float)
        out["retried"] = int(np.sum(tries > 1))
        out["mean_tries"] = float(tries.mean()) if n else float("nan")
        out["seconds"] = self.seconds.get("total", 0.0)
        out["top"] = self.top
        out["best"] = best_summary(best_hypothesis(self.hypotheses)) if n else None
        if any(h.verification for h in self.hypotheses):
            from topo_drake.verify.summary import verification_summary  # only for verified hypotheses

            out.update(verification_summary(self.hypotheses))
        return out

    def to_dict(self) -> dict:
        data = self.loops.to_dict()
        data.update(
            {
                "approach": self.approach,
                "controller": self.controller,
                "hand": self.hand,
                "hypotheses": [h.to_dict() for h in self.kept()],
                "rejected": [h.to_dict() for h in self.rejected],
                "summary": self.summary(),
                "smoothed_loops": [
                    {"loop": k, "ok": sl.ok, "reason": sl.reason, "vertices": _listed(sl.vertices)}
                    for k, sl in sorted(self.smoothed.items())
                ],
            }
        )
        if self.scenario is not None:
            data["scenario"] = self.scenario
        data["seconds"] = {**data.get("seconds", {}), **{f"grasp_{k}": v for k, v in self.seconds.items()}}
        if self.input_options:
            data["input_options"] = dict(self.input_options)
        return data


def linking_scores(curves, loop_vertices, closed: bool = False) -> np.ndarray:
    """Gauss linking (l,) of each control curve with the closed loop (paper Sec. II-B).

    ``closed`` (a hand's ``closed_curves``) joins each curve's last vertex to its first: the
    segment across a gripper's fingertips. The Gauss integral of two closed curves is their
    linking number, an integer; the analytic segment-pair terms sum to it up to round-off
    (~1e-15), which is removed by rounding to the nearest integer.
    A curve touching the loop (possible only in penetration) has no defined linking; it is
    then evaluated with the curves moved 1 micrometre along +z rather than raising, since
    the grasp itself exists.
    """
    stack = np.stack(curves)
    try:
        g = gauss_linking_many(stack, loop_vertices, closed_a=closed, closed_b=True)
    except GeometryError:
        moved = stack + np.array([0.0, 0.0, 1e-6])
        g = gauss_linking_many(moved, loop_vertices, closed_a=closed, closed_b=True)
    return np.round(g) + 0.0 if closed else g


def linking_with_every_loop(curves, loops_vertices, closed: bool = False) -> tuple[list, float, int]:
    """How well the control curves link each loop of the object, not only the target loop.

    curves: the hand's control curves, a list of (n_j, 3) arrays (m); loops_vertices: one
    (s_k, 3) closed polygon per loop of the object (m). Returns (per loop k the largest
    |Gauss linking| over the curves (K,), the largest of those, the loop k that has it). The
    absolute value, because a loop's direction is arbitrary (the target loop's score
    ``max_gauss_linking`` is signed by the start pose's orientation instead).
    """
    per_loop = [float(np.max(np.abs(linking_scores(curves, v, closed)))) for v in loops_vertices]
    best = int(np.argmax(per_loop))
    return per_loop, per_loop[best], best


def _listed(a) -> list:
    return [] if a is None else np.asarray(a, dtype=float).tolist()


def score_with_every_loop(hypotheses, loops_vertices, closed: bool = False) -> None:
    """Set each accepted hypothesis's ``gauss_linking_by_loop``, ``max_gauss_linking_any`` and
    ``best_loop`` (``linking_with_every_loop`` of its control curves with ``loops_vertices``)."""
    for h in hypotheses:
        if h.accepted:
            curves = [np.asarray(c, dtype=np.float64) for c in h.control_curves]
            h.gauss_linking_by_loop, h.max_gauss_linking_any, h.best_loop = linking_with_every_loop(
                curves, loops_vertices, closed
            )


def control_and_score(system, loop_vertices, target, q, stop_rule, w0, handover=None) -> dict:
    """One controller run from plant positions q (nq,), auto-grasp and the Gauss linking score
    with the closed loop ``loop_vertices`` (s, 3) (m): the ``GraspHypothesis`` fields of the
    final grasp by name (``w0`` (l,): the windings reported when the run logged none;
    ``handover``: ``control.stop_rule.Handover`` of a run that a retry follows, or None)."""
    from topo_drake.autograsp import auto_grasp  # loads pydrake
    from topo_drake.poses import pose_to_list  # loads pydrake

    run = system.run(target, q, stop_rule, handover)
    grasp = auto_grasp(system, run.q)
    pose, u = system.scene.pose_u_from(grasp.q)
    system.set_q(grasp.q)
    curves = system.scene.control_curves()
    closed = system.hand.closed_curves
    gli = linking_scores(curves, loop_vertices, closed)
    sd = system.signed_distance(grasp.q, REPORT_DISTANCE)
    return {
        "gauss_linking_open": [float(g) for g in linking_scores(curves, loop_vertices)] if closed else [],
        "pose": pose_to_list(pose),
        "u": [float(x) for x in u],
        "control_curves": [c.tolist() for c in curves],
        "gauss_linking": [float(g) for g in gli],
        "max_gauss_linking": float(np.max(gli)),
        "min_distance": float(min(sd.min_distance, REPORT_DISTANCE)),
        "iterations": run.iterations,
        "stop": run.reason,
        "windings": [float(w) for w in (run.windings[-1] if len(run.windings) else w0)],
        "autograsp": grasp.to_dict(),
    }
