"""The trajectory of one grasp hypothesis, re-created for its replay.

The hand's configurations, in order:

1. ``start``: the start pose of Procedure 1 (and the approach path's waypoints when the
   hypothesis has one, ``approach: rrt``);
2. ``control``: the controller's iterates in topology coordinates, recorded by re-running
   the controller for this one segment (the diagram and the controller are deterministic,
   so the re-run ends where the hypothesis ended; ``GraspTrajectory.deviation`` says by how
   much it differs);
3. ``autograsp``: the move along the approach axis to contact, then each finger closing in
   turn (the order of ``Hand.closing_u``);
4. ``final``: the final configuration.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from topo_drake.autograsp import auto_grasp
from topo_drake.control.task_map import SegmentTarget
from topo_drake.errors import ParameterError
from topo_drake.planning import initial_configuration
from topo_drake.planning.start import start_u
from topo_drake.poses import as_pose, interpolate_poses, pose_to_list, with_floating_pose
from topo_drake.retry import HANDOVER

log = logging.getLogger(__name__)

MAX_CONTROL_FRAMES = 120
APPROACH_FRAMES = 24  # frames along the approach path (rrt) or held at the start pose
AUTOGRASP_FRAMES = 10  # frames for the forward move and for each closing finger


@dataclass
class GraspTrajectory:
    """Hand configurations of one grasp, in order.

    q: (n, nq) plant positions; phases: (n,) "start" | "approach" | "control" | "autograsp" |
    "final"; deviation: max |q_final - q_hypothesis| over the pose and u (m / rad; nan when
    no hypothesis to compare with); loop: (s,3) loop vertices (m) or None; target_M (3,) m.
    """

    q: np.ndarray
    phases: list[str]
    deviation: float = float("nan")
    loop: np.ndarray | None = None
    target_M: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.q)

    def to_dict(self) -> dict:
        return {
            "q": self.q.tolist(),
            "phases": list(self.phases),
            "deviation": float(self.deviation),
            "loop": None if self.loop is None else self.loop.tolist(),
            "target_M": None if self.target_M is None else self.target_M.tolist(),
            "notes": self.notes,
        }


def _field(h, name, default=None):
    return h.get(name, default) if isinstance(h, dict) else getattr(h, name, default)


def record_control(system, target, q0, stop_rule=None, handover=None):
    """Run ``system.run(target, q0, stop_rule, handover)`` and return (ControlRun, list of (nq,)
    q): the q of every control iteration (the diagram's per-iteration log), up to the iterate
    the run returns (the last one within its penetration tolerance)."""
    run = system.run(target, q0, stop_rule, handover)
    iterates = [np.array(q, dtype=np.float64) for q in system.control_iterates()[: run.index + 1]]
    return run, iterates


def _subsample(frames: list, n: int) -> list:
    if len(frames) <= n:
        return list(frames)
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, n)).astype(int))
    return [frames[i] for i in idx]


def autograsp_frames(scene, q_before, q_after, closing, n: int = AUTOGRASP_FRAMES) -> list[np.ndarray]:
    """The auto-grasp as frames: the palm moving along its approach axis from q_before's pose
    to q_after's, then each closing coordinate k in ``closing`` turning to its final value."""
    X0, u0 = scene.pose_u_from(q_before)
    X1, u1 = scene.pose_u_from(q_after)
    frames = []
    x0, x1 = X0.translation(), X1.translation()
    for t in np.linspace(0.0, 1.0, n + 1)[1:]:
        frames.append(scene.q_from(RigidTransform(X1.rotation(), (1 - t) * x0 + t * x1), u0))
    u = np.array(u0, dtype=np.float64)
    for k in closing:
        if u1[k] == u[k]:
            continue
        start = u[k]
        for t in np.linspace(0.0, 1.0, n + 1)[1:]:
            u[k] = (1 - t) * start + t * u1[k]
            frames.append(scene.q_from(X1, u.copy()))
    frames.append(np.asarray(q_after, dtype=np.float64))
    return frames


def _approach_frames(scene, path_poses, u, n: int) -> list[np.ndarray]:
    poses = [np.asarray(p, dtype=np.float64) for p in path_poses]
    if len(poses) == 1:
        return [scene.q_from(poses[0], u)]
    seg = np.linalg.norm(np.diff([p[:3] for p in poses], axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / max(float(seg.sum()), 1e-12)
    frames = []
    for s in np.linspace(0.0, 1.0, n):
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(poses) - 2)
        t = 0.0 if cum[i + 1] == cum[i] else (s - cum[i]) / (cum[i + 1] - cum[i])
        x, quat = interpolate_poses(poses[i][:3], poses[i][3:], poses[i + 1][:3], poses[i + 1][3:], float(t))
        frames.append(scene.q_from(np.concatenate([x[0], quat[0]]), u))
    return frames


def _start_configuration(system, target, start_pose) -> np.ndarray:
    """The start q (nq,) exactly as Procedure 1 computes it (``planning.initial_configuration``),
    when it is the recorded start pose; else the recorded pose with the open hand (the
    target's pre-shape, ``start_u``). (The controller run is sensitive to the last bit of q0,
    so the replay rebuilds it the same way.)"""
    q0, _ = initial_configuration(system, target)
    if np.allclose(pose_to_list(system.scene.pose_u_from(q0)[0]), start_pose, atol=1e-9):
        return q0
    return system.scene.q_from(as_pose(start_pose), start_u(system.hand, target))


def _pose_q_candidates(scene, pose, u) -> list[np.ndarray]:
    """Plant positions (nq,) at pose [x, y, z, qw, qx, qy, qz] with the quaternion normalised
    as the planner does, with both signs (the recorded pose has qw >= 0, the planner's q may not)."""
    pose = np.asarray(pose, dtype=np.float64)
    i = scene.palm.floating_positions_start()
    return [with_floating_pose(scene.q_from(pose, u), i, pose[:3], sign * pose[3:]) for sign in (1.0, -1.0)]


def _deviation(scene, q, pose, u) -> float:
    """max |difference| (m / rad) between q's palm pose and u and the recorded ones (nan if none)."""
    if not pose or not u:
        return float("nan")
    X, uu = scene.pose_u_from(q)
    Xh = as_pose(pose)
    return float(
        max(
            np.abs(X.translation() - Xh.translation()).max(),
            abs((X.rotation().inverse() @ Xh.rotation()).ToAngleAxis().angle()),
            np.abs(np.asarray(uu) - np.asarray(u)).max(),
        )
    )


def grasp_trajectory(system, hypothesis, loop_vertices=None, stop_rule=None) -> GraspTrajectory:
    """Re-create the trajectory of one accepted hypothesis on ``system`` (a GraspDiagram).

    Args:
        hypothesis: ``GraspHypothesis`` or its dict (needs target, start_pose; for rrt the
            approach_path poses and, when recorded, approach_goal_q (nq,) where the controller
            started; pose and u to compare with).
        loop_vertices: (s,3) loop (m), drawn in the replay.
        stop_rule: the StopRule the hypothesis was generated with (default: the diagram's).
    """
    if not _field(hypothesis, "accepted", False):
        raise ParameterError(
            f"this start pose was rejected: there is no grasp to replay ({_field(hypothesis, 'reason', '')})"
        )
    tgt = _field(hypothesis, "target")
    if not tgt or not _field(hypothesis, "start_pose"):
        raise ParameterError("the hypothesis has no target segment or start pose to replay")
    pre = tgt.get("pre_shape")
    target = SegmentTarget(
        *(np.asarray(tgt[k], dtype=np.float64) for k in ("M", "T", "V1", "V2")),
        pre_shape=None if pre is None else np.asarray(pre, dtype=np.float64),
    )
    u_open = start_u(system.hand, target)
    scene, hand = system.scene, system.hand
    path = _field(hypothesis, "approach_path") or []
    if isinstance(path, dict):
        path = path.get("path_poses") or []
    frames, phases = [], []
    start = _start_configuration(system, target, _field(hypothesis, "start_pose"))
    if path:
        approach = _approach_frames(scene, path, u_open, APPROACH_FRAMES)
        goal_q = _field(hypothesis, "approach_goal_q")
        if goal_q is not None and len(goal_q):
            candidates = [np.asarray(goal_q, dtype=np.float64)]
        else:  # the planner's q at the last waypoint: quaternion normalised, either sign
            candidates = _pose_q_candidates(scene, path[-1], u_open)
            q0, _ = initial_configuration(system, target)
            if np.allclose(pose_to_list(scene.pose_u_from(q0)[0]), path[-1], atol=1e-9):
                candidates.insert(0, q0)  # a retry from the paper's start: q0 exactly
        frames += [start] + approach
        phases += ["start"] + ["approach"] * len(approach)
    else:
        candidates = [start]
        frames += [start] * 4
        phases += ["start"] * 4
    pose, u = _field(hypothesis, "pose"), _field(hypothesis, "u")
    best = None
    for q0 in candidates:
        # a run that handed over to a retry (``retry.HANDOVER``) stops where it did again
        handover = HANDOVER if _field(hypothesis, "stop") == "handed over" else None
        run, iterates = record_control(system, target, q0, stop_rule, handover)
        grasp = auto_grasp(system, run.q)
        deviation = _deviation(scene, grasp.q, pose, u)
        if best is None or deviation < best[-1]:
            best = (q0, run, iterates, grasp, deviation)
        if not deviation > 1e-9:
            break
    q0, run, iterates, grasp, deviation = best
    if path:
        frames.append(q0)
        phases.append("approach")
    control = _subsample(iterates, MAX_CONTROL_FRAMES)
    frames += control
    phases += ["control"] * len(control)
    ag = autograsp_frames(scene, run.q, grasp.q, hand.closing_u)
    frames += ag[:-1] + [grasp.q] * 4
    phases += ["autograsp"] * (len(ag) - 1) + ["final"] * 4
    notes = []
    if deviation > 1e-6:
        notes.append(f"the re-run ends {deviation:.2e} (m/rad) from the recorded hypothesis")
        log.warning("replay: %s", notes[-1])
    return GraspTrajectory(
        q=np.array(frames),
        phases=phases,
        deviation=deviation,
        loop=None if loop_vertices is None else np.asarray(loop_vertices, dtype=float),
        target_M=target.M.copy(),
        notes=notes,
    )
