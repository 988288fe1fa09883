"""Procedure 1 of the paper: grasp hypotheses around every segment of every graspable loop.

For each graspable loop gamma and each segment (X_i, X_{i+1}):

1. start pose (Sec. IV): the palm centre 50 cm from M_i along -V_i1, facing M_i, the
   fingers in Pi_i, turned so that the initial winding numbers are positive;
2. approach: ``rrt`` (default) plans a collision-free path of the open hand with OMPL to a
   pre-grasp pose near M_i (``planning.approach.rrt_approach``), from the heuristic start or another
   start on the 50 cm sphere; ``straight`` rejects the start when the line to M_i meets the
   filtered Delaunay surface beyond the bar the loop runs around (the paper's test,
   ``planning.straight_line.straight_line_obstruction``);
3. control in topology coordinates (``topo_drake.control``) until the windings stop rising;
4. auto-grasp (``topo_drake.autograsp``);
5. score: the Gauss linking integral of each control curve (open, or closed across the
   fingertips for a hand with ``closed_curves``) with the loop (closed).

Segments run in parallel over worker processes, each with one diagram built once. What a
run produces (hypotheses, the result and its summary, the linking score) is in
``topo_drake.hypotheses``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np

from topo_drake.approaches import APPROACHES, approach_start
from topo_drake.collision import convex_decomposition
from topo_drake.constants import MAX_SEGMENT_LENGTH
from topo_drake.control import CONTROLLERS
from topo_drake.errors import NoLoopsError, ParameterError
from topo_drake.hands import get_hand
from topo_drake.hypotheses import GraspHypothesis, GraspResult, control_and_score, score_with_every_loop
from topo_drake.ranking import rank_hypotheses
from topo_drake.retry import DEFAULT_TRIES, HANDOVER, RETRY_APPROACHES, check_tries, retry_unlinked
from topo_drake.smoothing import score_smoothed, smoothed_loops
from topo_drake.topology import find_loops, segment_frames
from topo_drake.workers import default_workers, run_in_workers

log = logging.getLogger(__name__)


def subdivide_loop(vertices, max_length: float = MAX_SEGMENT_LENGTH) -> np.ndarray:
    """The closed polygon ``vertices`` (s,3) with every edge split into ceil(len/max_length)
    equal parts: (m,3), m >= s, the same closed curve (so the same linking numbers)."""
    v = np.asarray(vertices, dtype=np.float64)
    if not (np.isfinite(max_length) and max_length > 0):
        raise ParameterError(f"max segment length must be positive, got {max_length}")
    edge = np.roll(v, -1, axis=0) - v
    parts = np.maximum(1, np.ceil(np.linalg.norm(edge, axis=1) / max_length).astype(int))
    start = np.repeat(np.arange(len(v)), parts)
    offset = np.arange(parts.sum()) - np.repeat(np.cumsum(parts) - parts, parts)
    frac = offset / np.repeat(parts, parts)
    return v[start] + frac[:, None] * edge[start]


# ----------------------------------------------------------------------------- one segment


def segment_seed(seed: int, k: int, i: int) -> int:
    """The planner's seed for segment i of loop k (deterministic, independent of workers)."""
    return int((seed * 1_000_003 + k * 10_007 + i) % (2**31 - 1))


def grasp_segment(
    system,
    loop_vertices,
    k: int,
    i: int,
    target,
    surface,
    approach: str,
    stop_rule=None,
    seed: int = 0,
    tries: int = 1,
) -> GraspHypothesis:
    """Procedure 1's body for segment i of loop k: start, approach, control, auto-grasp, score;
    with ``tries`` > 1 and an approach that plans (``retry.RETRY_APPROACHES``), a grasp that
    does not link is tried again from other collision-free starts (``retry.retry_unlinked``)."""
    from topo_drake.planning import initial_configuration  # loads pydrake
    from topo_drake.planning.straight_line import fitted_target  # loads pydrake
    from topo_drake.poses import pose_to_list  # loads pydrake

    t0 = time.perf_counter()
    target = fitted_target(target, surface, system.hand)  # centred on the bar, its pre-shape
    q0, w0 = initial_configuration(system, target)
    hyp = GraspHypothesis(
        loop=k,
        segment=i,
        approach=approach,
        accepted=False,
        start_pose=pose_to_list(system.scene.pose_u_from(q0)[0]),
        target={
            "M": target.M.tolist(),
            "T": target.T.tolist(),
            "V1": target.V1.tolist(),
            "V2": target.V2.tolist(),
            **({} if target.pre_shape is None else {"pre_shape": target.pre_shape.tolist()}),
        },
    )
    q_control = approach_start(system, target, surface, approach, q0, segment_seed(seed, k, i), hyp)
    if q_control is None:
        hyp.seconds = time.perf_counter() - t0
        return hyp

    hyp.accepted = True
    tries = tries if approach in RETRY_APPROACHES else 1

    def attempt(q, retry_follows: bool) -> dict:
        handover = HANDOVER if retry_follows else None
        return control_and_score(system, loop_vertices, target, q, stop_rule, w0, handover)

    first = attempt(q_control, tries > 1)
    outcome = retry_unlinked(system, target, hyp, q_control, first, attempt, tries, segment_seed(seed, k, i))
    for key, value in outcome.items():
        setattr(hyp, key, value)
    hyp.seconds = time.perf_counter() - t0
    return hyp


# ----------------------------------------------------------------------------- workers
_WORKER: dict = {}


def _init_worker(
    object_mesh,
    decomposition,
    hand,
    controller,
    params,
    surface,
    loops_vertices,
    stop_rule,
    meshcat=False,
    verbose=False,
    scenario=None,
    verify=None,
    tries=1,
):
    from topo_drake.control.diagram import GraspDiagram  # loads pydrake
    from topo_drake.planning import configure_ompl_output  # loads pydrake

    configure_ompl_output(verbose)
    _WORKER["system"] = GraspDiagram(
        object_mesh,
        hand=hand,
        controller=controller,
        params=params,
        decomposition=decomposition,
        meshcat=meshcat,
        scenario=scenario,
    )
    if meshcat:
        log.warning("Meshcat: %s", _WORKER["system"].scene.meshcat.web_url())
    _WORKER["surface"] = surface
    _WORKER["loops"] = loops_vertices
    _WORKER["stop_rule"] = stop_rule
    _WORKER["meshcat"] = meshcat
    _WORKER["tries"] = tries
    if verify is not None:  # the verifier's plant, built once per worker, next to the grasp diagram
        from topo_drake.verify.verifier import init_worker  # only with verify

        init_worker(object_mesh, decomposition, scenario, verify)
        _WORKER["verify"] = True


def _run_item(item):
    k, i, target, approach, seed = item
    hyp = grasp_segment(
        _WORKER["system"],
        _WORKER["loops"][k],
        k,
        i,
        target,
        _WORKER["surface"],
        approach,
        _WORKER["stop_rule"],
        seed,
        _WORKER["tries"],
    )
    if _WORKER["meshcat"]:  # show the final grasp (meshcat runs in one process)
        _WORKER["system"].show(hyp)
    if hyp.accepted and _WORKER.get("verify"):
        from topo_drake.verify.verifier import worker_verify  # only with verify

        hyp.verification = worker_verify(hyp)
    return hyp


@dataclass
class SegmentWork:
    """What every segment of an object's graspable loops needs, computed once per object.

    surface: the filtered Delaunay boundary surface (trimesh) for the straight-line test and
    the planner; collision_mesh: the object's surface for Drake; decomposition: its convex
    pieces; loop_vertices: {loop index: (s, 3) vertices (m)}; items: one
    (loop, segment, SegmentTarget, approach, seed) per grasp target; seconds: set-up time.
    """

    surface: object
    collision_mesh: object
    decomposition: object
    loop_vertices: dict
    items: list
    seconds: float


def prepare_segments(
    loops_result,
    chosen: list[int],
    *,
    mesh=None,
    approach: str = APPROACHES.default,
    seed: int = 0,
    max_segment_length: float = MAX_SEGMENT_LENGTH,
    scenario: str = "barrett",
    decomposition=None,
) -> SegmentWork:
    """Surfaces, convex pieces and grasp targets of the loops ``chosen`` of ``loops_result``
    (``decomposition``: the collision mesh's convex pieces when the caller has them)."""
    from topo_drake.control.task_map import SegmentTarget  # loads pydrake
    from topo_drake.scenario import load_scenario  # loads pydrake

    t0 = time.perf_counter()
    surface = loops_result.complex.boundary_surface()
    collision_mesh = mesh if mesh is not None else surface
    if decomposition is None:
        decomposition = convex_decomposition(collision_mesh, load_scenario(scenario).object.vhacd)
    items = []
    loop_vertices = {k: loops_result.loops[k].vertices for k in chosen}
    for k in chosen:
        frames = segment_frames(subdivide_loop(loop_vertices[k], max_segment_length))
        for i in range(len(frames.M)):
            items.append((k, i, SegmentTarget.from_frames(frames, i), approach, seed))
    return SegmentWork(
        surface=surface,
        collision_mesh=collision_mesh,
        decomposition=decomposition,
        loop_vertices=loop_vertices,
        items=items,
        seconds=time.perf_counter() - t0,
    )


def generate_grasp_hypotheses(
    points,
    loops_result=None,
    *,
    mesh=None,
    hand: str | None = None,
    approach: str = APPROACHES.default,
    controller: str = CONTROLLERS.default,
    epsilon="auto",
    seed: int = 0,
    params=None,
    workers: int | None = None,
    progress: bool = False,
    loops: list[int] | None = None,
    max_segment_length: float = MAX_SEGMENT_LENGTH,
    stop_rule=None,
    meshcat: bool = False,
    verbose: bool = False,
    scenario=None,
    verify=None,
    decomposition=None,
    tries: int = DEFAULT_TRIES,
) -> GraspResult:
    """Procedure 1 over every graspable loop and its segments.

    Args:
        points: (N, 3) object points (m).
        loops_result: a ``LoopsResult`` (default: ``find_loops(points, epsilon, seed=seed)`` with
            the hand's ``min_loop_diameter``).
        mesh: the object's surface for collisions (trimesh); default: the filtered Delaunay
            boundary surface at the chosen edge limit (the paper uses the original mesh when
            there is one, so pass it).
        hand: hand name (default: the scenario's). approach: a name of ``APPROACHES``: "rrt"
            (OMPL, default) or "straight" (the paper's test). controller: a name of
            ``control.CONTROLLERS`` ("diffik" or "jt"). seed: also seeds each segment's planner.
        params: ControllerParams. stop_rule: control.diagram.StopRule.
        workers: processes (default: available cores).
        progress: show a tqdm progress bar on stderr. loops: restrict to these loop indices.
        max_segment_length: loop edges longer than this (m) are split for grasp targets.
        meshcat: show the runs in Meshcat (one worker; the URL is logged).
        verbose: let OMPL's log lines through.
        scenario: a Scenario, a built-in scenario name or a YAML path (hand model, V-HACD,
            controller, stop rule and planner settings; default: the hand's); params and
            stop_rule override its ones. The result records the scenario used (``GraspResult.scenario``).
        verify: ``topo_drake.verify.VerifyOptions``: also verify every hypothesis (escape
            search, hold tests) in the same workers, into ``GraspHypothesis.verification``.
        decomposition: the collision mesh's convex pieces (``ConvexDecomposition``), when the
            caller has them (default: V-HACD of the collision mesh).
        tries: the most controller runs per hypothesis (``topo_drake.retry``: a grasp that
            does not link is run again from other collision-free starts; only with the
            ``rrt`` approach, the paper's ``straight`` runs once).

    Returns:
        GraspResult with the accepted hypotheses ranked best first (``topo_drake.ranking``:
        verification verdicts when run, then GLI, then clearance) and the rejected starts
        sorted by (loop, segment).

    Raises:
        NoLoopsError: no graspable loop.
    """
    from topo_drake.scenario import load_scenario, scenario_for  # loads pydrake

    scenario = load_scenario(scenario_for(hand, scenario))
    hand = hand if hand is not None else scenario.hand
    used = replace(
        scenario,
        hand=hand,
        controller=params if params is not None else scenario.controller,
        stop_rule=stop_rule if stop_rule is not None else scenario.stop_rule,
    )
    APPROACHES.check(approach)
    tries = check_tries(tries)
    CONTROLLERS.check(controller)
    t_all = time.perf_counter()
    points = np.asarray(points, dtype=np.float64)
    if loops_result is None:
        loops_result = find_loops(
            points, epsilon=epsilon, seed=seed, hand_min_diameter=get_hand(hand).min_loop_diameter
        )
    chosen = [k for k, lp in enumerate(loops_result.loops) if lp.graspable and (loops is None or k in loops)]
    if not chosen:
        note = loops_result.regime_note() if loops_result.regime != "solid" else ""
        found = note or f"{len(loops_result.loops)} loops found, none the hand can close around"
        raise NoLoopsError(f"no graspable loop ({found})")
    work = prepare_segments(
        loops_result,
        chosen,
        mesh=mesh,
        approach=approach,
        seed=seed,
        max_segment_length=max_segment_length,
        scenario=scenario,
        decomposition=decomposition,
    )
    items = work.items
    n_workers = 1 if meshcat else max(1, min(workers or default_workers(), len(items)))
    init = (
        work.collision_mesh,
        work.decomposition,
        hand,
        controller,
        params,
        work.surface,
        work.loop_vertices,
        stop_rule,
        meshcat,
        verbose,
        scenario,
        verify,
        tries,
    )
    t0 = time.perf_counter()
    results = list(_map(items, init, n_workers, progress))
    t_control = time.perf_counter() - t0
    results.sort(key=lambda h: (h.loop, h.segment))
    closed = get_hand(hand).closed_curves
    score_with_every_loop(results, [lp.vertices for lp in loops_result.loops], closed)
    smoothed = smoothed_loops(loops_result, chosen, points, mesh)
    score_smoothed(results, smoothed, closed)
    return GraspResult(
        loops=loops_result,
        hypotheses=rank_hypotheses([h for h in results if h.accepted]),
        rejected=[h for h in results if not h.accepted],
        approach=approach,
        controller=controller,
        hand=hand,
        seconds={
            "setup": work.seconds,
            "hypotheses": t_control,
            "total": time.perf_counter() - t_all,
            "workers": n_workers,
        },
        scenario=used.to_dict(),
        smoothed=smoothed,
    )


def _map(items, init, n_workers: int, progress: bool):
    """Run the items in one process or a fork pool, each worker building its diagram once."""
    try:
        yield from run_in_workers(
            _run_item, items, _init_worker, init, n_workers, ("grasps", "segment") if progress else None
        )
    finally:
        if _WORKER.get("verify"):
            from topo_drake.verify.verifier import release_worker  # only with verify

            release_worker()
        _WORKER.clear()
