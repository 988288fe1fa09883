"""Verify grasp hypotheses: escape search and hold tests, one plant per worker process.

``Verifier`` is built once per process for one object (the kinematic hand scene for the
escape search, the SAP plant for the hold tests) and verifies one hypothesis at a time;
``verify_hypotheses`` spreads the hypotheses over worker processes.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from topo_drake.errors import ParameterError
from topo_drake.verify.checker import hand_shapes_at
from topo_drake.verify.escape import DEFAULT_BUDGET, check_escape_parameters, search_escape
from topo_drake.verify.hold import run_hold
from topo_drake.verify.settings import PhysicsSettings
from topo_drake.workers import run_in_workers


@dataclass(frozen=True)
class VerifyOptions:
    """escape_budget (s) per hypothesis; planner "rrtconnect" or "bitstar"; seed (escape
    search and shaking directions, combined with the hypothesis's loop and segment); escape
    and hold: which checks run; settings: the physics."""

    escape_budget: float = DEFAULT_BUDGET
    planner: str = "rrtconnect"
    seed: int = 0
    escape: bool = True
    hold: bool = True
    settings: PhysicsSettings = field(default_factory=PhysicsSettings)

    def __post_init__(self):
        check_escape_parameters(self.planner, self.escape_budget)
        if not (self.escape or self.hold):
            raise ParameterError("nothing to verify: both the escape search and the hold test are off")

    def to_dict(self) -> dict:
        return asdict(self)


def hypothesis_seed(seed: int, loop: int, segment: int) -> int:
    """Seed of one hypothesis's checks (deterministic, independent of the workers)."""
    return int((seed * 1_000_003 + loop * 10_007 + segment) % (2**31 - 1))


def _field(h, name, default=None):
    return h.get(name, default) if isinstance(h, dict) else getattr(h, name, default)


class Verifier:
    """Escape search and hold tests of one object's hypotheses.

    Args:
        object_mesh: trimesh.Trimesh or (vertices, faces) of the object (m, world frame of
            the grasps).
        decomposition: its ConvexDecomposition (the grasps' collision pieces).
        scenario: scenario name or path (the hand).
        options: VerifyOptions.
        scene: a hand-only ``HandScene`` of the same hand (its own contexts) for the hand's
            collision primitives; default: a new one.
        meshcat: record the hold test into this Meshcat (HTML replay).
    """

    def __init__(
        self,
        object_mesh,
        decomposition,
        scenario="barrett",
        options: VerifyOptions | None = None,
        scene=None,
        meshcat=None,
    ):
        from topo_drake.scene import HandScene
        from topo_drake.verify.plant import build_hold_plant

        self.options = options or VerifyOptions()
        self.pieces = decomposition.pieces
        self.scene = scene if scene is not None else HandScene(None, scenario)
        self.hold = (
            build_hold_plant(object_mesh, self.pieces, scenario, self.options.settings, meshcat=meshcat)
            if self.options.hold
            else None
        )
        if self.hold is not None:
            self.centroid = self.hold.mass.com
        else:
            from topo_drake.verify.settings import object_inertia

            self.centroid = object_inertia(object_mesh, self.pieces, self.options.settings).com

    def verify(self, hyp) -> dict:
        """The ``verification`` dict of one accepted hypothesis (a dict or GraspHypothesis):
        {"escape": {...}, "hold": {...}, "cage_hold": {...}, "seconds": t}; the escape's
        ``path`` is the object's way out ([] when none was found, ``EscapeResult``)."""
        t0 = time.perf_counter()
        o = self.options
        pose, u = _field(hyp, "pose"), np.asarray(_field(hyp, "u"), dtype=np.float64)
        seed = hypothesis_seed(o.seed, int(_field(hyp, "loop", 0)), int(_field(hyp, "segment", 0)))
        out = {}
        if o.escape:
            shapes = hand_shapes_at(self.scene, pose, u)
            out["escape"] = search_escape(
                shapes, self.pieces, self.centroid, o.escape_budget, seed, o.planner
            ).to_dict(with_path=True)
        if o.hold:
            for key, mu in (("hold", o.settings.friction), ("cage_hold", o.settings.cage_friction)):
                out[key] = run_hold(self.hold, pose, u, mu, seed=seed).to_dict()
        out["seconds"] = time.perf_counter() - t0
        return out


# ----------------------------------------------------------------------------- workers
_WORKER: dict = {}


def init_worker(object_mesh, decomposition, scenario, options, scene=None) -> None:
    """Build this process's Verifier once (also called from the grasp workers)."""
    _WORKER["verifier"] = Verifier(object_mesh, decomposition, scenario, options, scene=scene)


def release_worker() -> None:
    """Drop this process's Verifier."""
    _WORKER.clear()


def worker_verify(hyp) -> dict:
    """Verify one hypothesis with this process's Verifier."""
    return _WORKER["verifier"].verify(hyp)


def _run(item):
    i, hyp = item
    return i, worker_verify(hyp)


def verify_hypotheses(
    hypotheses,
    object_mesh,
    decomposition,
    scenario="barrett",
    options: VerifyOptions | None = None,
    workers: int = 1,
    progress: bool = False,
) -> list[dict]:
    """The ``verification`` dict of every hypothesis, in order, over ``workers`` processes
    (each builds its plant once)."""
    options = options or VerifyOptions()
    items = list(enumerate(hypotheses))
    out: list = [None] * len(items)
    n = max(1, min(int(workers), len(items)))
    init = (object_mesh, decomposition, scenario, options)
    try:
        for i, v in run_in_workers(
            _run, items, init_worker, init, n, ("verify", "grasp") if progress else None
        ):
            out[i] = v
    finally:
        _WORKER.clear()
    return out
