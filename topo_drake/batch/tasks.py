"""The work of a batch on a worker: one task per object run, one per start pose.

``prepare_run`` (per object and seed): the input (sent as bytes, so the worker may be on
another machine), the loops, the convex decomposition and the grasp targets; it returns
the small ``meta`` to the driver and the object's ``SegmentWork`` into Ray's object store.
``grasp_item`` (per start pose): approach, control, auto-grasp, Gauss linking and, with
``--verify``, the verification of the final grasp. Each worker process keeps the Drake
diagram (and the verification plant) of the last few objects it served, keyed by run, so
a diagram is built once per worker and object, not once per hypothesis.

Both functions return failures as values (``{"error": one line}``) rather than raising:
a bad object is a row of the dataset, not the end of the batch.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path

from topo_drake.errors import NoLoopsError, TopoDrakeError

#: Objects whose diagrams a worker keeps (a few runs interleave on every worker).
CACHE_SIZE = 4


@dataclass(frozen=True)
class BatchOptions:
    """Options of every run in a batch (those that change results; hashed for resume).

    points/noise: input sampling (None: io's defaults); epsilon: "auto" or metres;
    min_diameter: the hand-size filter (None: the hand's); approach, controller, hand;
    scenario: a scenario name or YAML path (None: the hand's own); segment_length (m);
    verify: run verification; escape_budget: CPU seconds of the escape search per
    hypothesis (None: the verifier's default).
    """

    points: int | None = None
    noise: float | None = None
    epsilon: object = "auto"
    min_diameter: float | None = None
    approach: str = "rrt"
    controller: str = "diffik"
    hand: str = "barrett"
    scenario: str | None = None
    segment_length: float | None = None
    verify: bool = False
    escape_budget: float | None = None


def one_line(exc: BaseException) -> str:
    """An exception as one line: the message of a topo-drake error, else type and message."""
    text = str(exc) if isinstance(exc, TopoDrakeError) else f"{type(exc).__name__}: {exc}"
    lines = [s for s in text.strip().splitlines() if s.strip()]
    return lines[0].strip() if lines else type(exc).__name__


def _load(job, data: bytes | None, seed: int, opts: BatchOptions):
    from topo_drake.io import load_points

    if job.builtin:
        return load_points(job.source, points=opts.points, noise=opts.noise, seed=seed)
    with tempfile.TemporaryDirectory(prefix="topo-drake-batch-") as tmp:
        path = Path(tmp) / Path(job.source).name
        path.write_bytes(data)
        try:
            cloud = load_points(path, points=opts.points, noise=opts.noise, seed=seed)
        except TopoDrakeError as exc:  # name the input, not the worker's copy of it
            raise type(exc)(str(exc).replace(str(path), job.source)) from None
    cloud.name = job.source
    return cloud


def prepare_run(job, data: bytes | None, seed: int, opts: BatchOptions, scenario):
    """(meta, work) of one object run; work is None when the run stops here.

    meta: status ("ok", "no_loops", "failed"), error, loops (a LoopsResult without its
    complex), complex (its JSON summary), points, items [(loop, segment, target, approach,
    seed)], joint_names, seconds {load, loops, setup}.
    """
    from topo_drake.constants import MAX_SEGMENT_LENGTH
    from topo_drake.grasp import prepare_segments
    from topo_drake.hands import get_hand
    from topo_drake.topology import find_loops

    meta = {
        "status": "failed",
        "error": "",
        "loops": None,
        "complex": None,
        "points": None,
        "items": [],
        "joint_names": [],
        "seconds": {},
    }
    t0 = time.perf_counter()
    try:
        if job.error:
            raise TopoDrakeError(job.error)
        cloud = _load(job, data, seed, opts)
        meta["points"] = len(cloud.points)
        t1 = time.perf_counter()
        hand = get_hand(opts.hand)
        min_diameter = hand.min_loop_diameter if opts.min_diameter is None else opts.min_diameter
        loops = find_loops(cloud.points, epsilon=opts.epsilon, seed=seed, hand_min_diameter=min_diameter)
        t2 = time.perf_counter()
        meta["seconds"] = {"load": t1 - t0, "loops": t2 - t1, "setup": 0.0}
        meta["loops"] = replace(loops, complex=None, filtration=None)
        meta["complex"] = loops.complex.to_dict() if loops.complex is not None else None
        meta["joint_names"] = list(hand.joint_names)
        chosen = [k for k, lp in enumerate(loops.loops) if lp.graspable]
        if not chosen:
            raise NoLoopsError(
                f"no graspable loop ({len(loops.loops)} loops found, none the hand can close around)"
            )
        work = prepare_segments(
            loops,
            chosen,
            mesh=cloud.mesh,
            approach=opts.approach,
            seed=seed,
            max_segment_length=opts.segment_length or MAX_SEGMENT_LENGTH,
            scenario=scenario,
        )
        meta["seconds"]["setup"] = work.seconds
        meta["items"], work.items = work.items, []
        meta["status"] = "ok"
        return meta, work
    except NoLoopsError as exc:
        meta["status"], meta["error"] = "no_loops", one_line(exc)
    except Exception as exc:  # a bad object is data: its reason goes into the objects table
        meta["status"], meta["error"] = "failed", one_line(exc)
    return meta, None


_CACHE: OrderedDict = OrderedDict()


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _system(key: str, work_box: list, opts: BatchOptions, scenario):
    """(GraspDiagram, SegmentWork, verifier) of run ``key`` on this worker, built on first use."""
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    import ray

    from topo_drake.control.diagram import GraspDiagram
    from topo_drake.planning import configure_ompl_output

    configure_ompl_output(False)
    work = ray.get(work_box[0])
    system = GraspDiagram(
        work.collision_mesh,
        hand=opts.hand,
        controller=opts.controller,
        decomposition=work.decomposition,
        scenario=scenario,
    )
    verifier = make_verifier(system, work, scenario, opts.escape_budget) if opts.verify else None
    _CACHE[key] = (system, work, verifier)
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return _CACHE[key]


def grasp_item(key: str, work_box: list, item, opts: BatchOptions, scenario) -> dict:
    """One start pose of run ``key``: {"hypothesis", "joints", "verification", "verify_seconds",
    "worker"}, or {"error": one line, "worker"}. ``work_box`` is [ObjectRef of the
    SegmentWork], boxed so that Ray does not fetch it when the diagram is cached."""
    from topo_drake.grasp import grasp_segment

    try:
        system, work, verifier = _system(key, work_box, opts, scenario)
        k, i, target, approach, seed = item
        hyp = grasp_segment(system, work.loop_vertices[k], k, i, target, work.surface, approach, None, seed)
        out = {
            "hypothesis": hyp,
            "joints": [],
            "verification": None,
            "verify_seconds": None,
            "worker": worker_name(),
        }
        if hyp.accepted:
            scene = system.scene
            q = scene.q_from(hyp.pose, hyp.u)
            out["joints"] = [
                float(q[scene.plant.GetJointByName(n, scene.hand_instance).position_start()])
                for n in system.hand.joint_names
            ]
            if verifier is not None:
                t0 = time.perf_counter()
                out["verification"] = verifier(hyp, seed)
                out["verify_seconds"] = time.perf_counter() - t0
                if hasattr(hyp, "verification"):
                    hyp.verification = out["verification"]
        return out
    except Exception as exc:  # recorded as the object's failure
        return {"error": one_line(exc), "worker": worker_name()}


def verification_available() -> bool:
    """Whether the verification package (``topo_drake.verify``) is installed."""
    import importlib.util

    try:
        return importlib.util.find_spec("topo_drake.verify.verifier") is not None
    except ModuleNotFoundError:
        return False


def make_verifier(system, work, scenario, escape_budget: float | None = None):
    """A function (hypothesis, seed) -> its ``verification`` dict ({"escape", "hold",
    "cage_hold", "seconds"}), from ``topo_drake.verify`` with the hold-test plant built once
    for this run (one object at one seed)."""
    from topo_drake.verify.verifier import Verifier, VerifyOptions

    verifier = []  # built on first use: the run's seed is the verification seed

    def run(hyp, seed: int) -> dict:
        if not verifier:
            budget = {} if escape_budget is None else {"escape_budget": escape_budget}
            options = VerifyOptions(seed=seed, **budget)
            verifier.append(Verifier(work.collision_mesh, work.decomposition, scenario, options))
        return verifier[0].verify(hyp)

    return run
