"""Retries of a grasp that does not link: the controller again from other collision-free starts.

The controller in topology coordinates can end in a local minimum of its task error: the
fingers press on the bar (the collision term c about 1) with the windings at 0.6-0.8 turns,
below the one turn a cage needs, and the stop rule ends the run there. Which starts end in
such a minimum depends sensitively on the start: on the built-in cup (seed 0) the same
segment links from 50 cm and not from 15 cm on the same line, or the other way round.
So where a hypothesis does not link (``linked``: its GLI with its loop is below ``GLI_LINKED``,
or, for a parallel gripper, the bar lies at its fingertips: ``DEEP_LINKING``),
``retry_unlinked`` runs the controller again from the next start of ``retry_starts``, up to
``tries`` runs in all, and keeps the first run that links, else the run with the largest GLI
(then the largest open-curve GLI). The hypothesis records
``tries`` (runs made), ``tries_gauss_linking`` (each run's GLI, in order) and, when a retry
is kept, ``approach_goal_q``: the plant positions that run started from.

Retry starts (``retry_starts``), in order: the paper's start itself (the controller then makes
the approach from 50 cm, which links more often on the cup than a run from the planner's
pre-grasp pose 15 cm away: 13 against 7 of 18 segments, seed 0), then the palm centre
``Hand.start_distance`` from M_i on the other approach lines of the planner's goal region
(``planning.start.pregrasp_poses``: the heuristic orientation turned about T_i by +-20, +-40,
... degrees, so that the fingers stay in Pi_i with the heuristic's winding sign), each kept
only when it keeps the planner's clearance and its straight motion to the nearest free
pre-grasp pose on its line is free (the controller starts in free space in front of the bar).
The approach planner (``planning.approach.plan_approach``) connects the hypothesis's first
start to the retry start; a start it cannot reach is skipped, and the path is recorded on the
hypothesis.

A run that a retry follows hands over early when it stalls short of a turn (``HANDOVER``,
``control.stop_rule.Handover``): its windings gained under the stop rule's ``min_gain`` over
the last 50 control iterations while the largest is below 0.6 turns (the fingers stalled on
the bar). On the built-in cup (seed 0) 23 of its 44 runs meet the criterion somewhere; the 4
of them that link in the end link when cut there too, 3 that do not link do when cut (the
auto-grasp closes the hand from where the run stops), and the cuts save 26 % of the control
iterations. The last run a hypothesis may make runs to the stop rule.

Only approaches that plan retry (``RETRY_APPROACHES``: ``rrt``): the paper's procedure
(``--approach straight``) runs the controller once per segment, from the paper's start.
"""

from __future__ import annotations

import itertools

import numpy as np

from topo_drake.constants import GLI_LINKED
from topo_drake.control.stop_rule import Handover

#: Default number of controller runs per hypothesis (the first and up to 3 retries).
DEFAULT_TRIES = 4
#: When a run that a retry follows stops early (see the module doc).
HANDOVER = Handover(window=50, winding=0.6)
#: A closed curve (a parallel gripper's finger-palm-finger, closed across the fingertips) links
#: a loop by the integer linking number whether the bar lies deep between the fingers or at
#: the gap across their tips; only the first is a cage (at the tips the bar slides out of the
#: fingers). The open curve's Gauss linking tells them apart: on the real YCB mug with the WSG
#: (one view, seed 0) the two linked runs at 0.99 are cages and the four at 0.40-0.65 escape.
#: A run of such a hand links when its open curve reaches this too.
DEEP_LINKING = 0.75
#: Approach modes whose hypotheses are retried (a planner makes any free start reachable).
RETRY_APPROACHES = ("rrt",)


def check_tries(tries) -> int:
    """``tries`` as a positive int (ParameterError otherwise)."""
    from topo_drake.errors import ParameterError

    if isinstance(tries, bool) or not isinstance(tries, (int, np.integer)) or tries < 1:
        raise ParameterError(f"tries must be a positive whole number of controller runs, got {tries!r}")
    return int(tries)


def linked(outcome: dict) -> bool:
    """Whether a run's outcome (``grasp.control_and_score``) links its loop: GLI >= GLI_LINKED
    and, for a hand whose curves are scored closed, an open-curve GLI of at least
    ``DEEP_LINKING`` (the bar inside the fingers and palm, see there)."""
    if outcome["max_gauss_linking"] < GLI_LINKED:
        return False
    open_gli = outcome.get("gauss_linking_open") or []
    return not open_gli or max(open_gli) >= DEEP_LINKING


def _merit(outcome: dict) -> tuple:
    """The order in which retry keeps runs: linked first, then GLI, then the open-curve GLI."""
    return (linked(outcome), outcome["max_gauss_linking"], max(outcome.get("gauss_linking_open") or [0.0]))


def retry_starts(system, target, q0, checker):
    """The retry starts of segment ``target``, lazily, in order (see the module doc).

    Args:
        system: ``GraspDiagram``. target: ``SegmentTarget``. q0: the paper's start (nq,)
            (``planning.initial_configuration``). checker: ``HandClearance`` of the planner.

    Yields:
        plant positions q (nq,) of the open hand: q0 itself first (so that a free paper's
        start repeats the paper's run exactly), then the starts on the turned lines.
    """
    from topo_drake.planning.start import goal_start_poses, pregrasp_poses  # loads pydrake
    from topo_drake.poses import pose_arrays  # loads pydrake

    hand = system.hand
    R0 = system.scene.pose_u_from(q0)[0].rotation().matrix()
    per_tilt = len(hand.pregrasp_standoffs)
    goals = pregrasp_poses(target, R0, hand)
    for j in range(0, len(goals), per_tilt):
        line = [g for g in goals[j : j + per_tilt] if checker.valid(*g)]
        if not line:
            continue
        start = goal_start_poses(target, line[:1], hand)
        if j == 0:  # the paper's line: its start is q0
            start = [pose_arrays(system.scene.pose_u_from(q0)[0])]
        if start and checker.valid(*start[0]) and checker.motion_free(*start[0], *line[0]):
            yield q0 if j == 0 else checker.q(*start[0])


def retry_unlinked(system, target, hyp, q_first, first: dict, attempt, tries: int, seed: int) -> dict:
    """Run the controller again from other starts while the grasp does not link.

    Args:
        system: ``GraspDiagram``. target: ``SegmentTarget``. hyp: the ``GraspHypothesis``
            (its ``start_pose`` is where the hand begins; on a retry ``approach_path``,
            ``planning_seconds`` and ``start_kind`` "retry" describe the path to the start used).
        q_first: where the first run started (nq,); a retry start at that pose is skipped.
        first: the first run's outcome (a dict of hypothesis fields, ``grasp.control_and_score``).
        attempt: (q (nq,), whether another run may follow) -> outcome, one controller run,
            auto-grasp and score from q.
        tries: the most controller runs in all (``check_tries``). seed: seeds the planner.

    Returns:
        The outcome kept (the first that links, else the largest GLI) with ``tries`` and
        ``tries_gauss_linking`` added.
    """
    from topo_drake.planning.approach import plan_approach  # loads pydrake, OMPL
    from topo_drake.planning.clearance import DEFAULT_RESOLUTION, checker_for  # loads pydrake
    from topo_drake.planning.start import initial_configuration, start_u  # loads pydrake
    from topo_drake.poses import pose_arrays  # loads pydrake

    tries = check_tries(tries)
    best, glis = first, [first["max_gauss_linking"]]
    if linked(first) or tries == 1:
        return {**best, "tries": 1, "tries_gauss_linking": glis}
    options = system.planner_options
    checker = checker_for(system, options["clearance"], DEFAULT_RESOLUTION, start_u(system.hand, target))
    q0, _ = initial_configuration(system, target)
    begin = pose_arrays(hyp.start_pose)
    path_of_best = q_of_best = None
    for n, q in enumerate(itertools.islice(retry_starts(system, target, q0, checker), 2 * tries)):
        if len(glis) >= tries:
            break
        if np.array_equal(q, q_first):
            continue  # the first run's start: the same run again
        start = pose_arrays(system.scene.pose_u_from(q)[0])
        plan = plan_approach(system, [begin], [start], seed=seed + 2 + n, checker=checker, **options)
        if not plan.ok:
            continue
        outcome = attempt(q, len(glis) + 1 < tries)
        glis.append(outcome["max_gauss_linking"])
        if _merit(outcome) > _merit(best):
            best, path_of_best, q_of_best = outcome, plan, q
        if linked(outcome):
            break
    if path_of_best is not None:
        hyp.approach_path = path_of_best.path_poses
        hyp.approach_goal_q = np.asarray(q_of_best, dtype=np.float64).tolist()
        hyp.planning_seconds += float(path_of_best.planning_seconds)
        hyp.start_kind = "retry"
    return {**best, "tries": len(glis), "tries_gauss_linking": glis}
