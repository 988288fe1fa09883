"""Hold test: does the hand keep the object under gravity and shaking (Drake, SAP contact)?

The hand is welded at the hypothesis pose (the plant's world frame is the hand frame P), its
finger joints PD-held at the final auto-grasp configuration plus a closing squeeze
(``settings.finger_targets``), the object free. The protocol (``default_protocol``):

1. settle 0.5 s with no gravity (the squeeze presses the fingers on);
2. gravity 9.81 m/s^2 along +x, -x, +y, -y, +z, -z of the hand frame, 1 s each;
3. 2 s of shaking: the world's gravity at the grasp pose (-z of the object's frame, expressed
   in the hand frame) plus an extra uniform acceleration 9.81 sin(2 pi 2 Hz t) along one of
   three seeded random unit directions, 2/3 s each -- what translating the hand does in its
   own frame.

The acceleration a acts on the object as the force m a at its centre of mass (the fingers are
PD-held, their own weight is left out), held for ``force_period`` between updates.

Verdicts: ``held`` -- the object's centroid never leaves the sphere about the palm centre of
radius (hand bounding radius + object radius) and the state stays finite; ``firm`` -- it also
ends within 2 cm of where it started in the hand frame; ``max_displacement`` -- the largest
centroid displacement (m) seen, sampled every ``force_period``; ``penetration`` -- the deepest
hand-object point-contact penetration (m) at the checks (every ``CHECK_PERIOD``), the
plausibility of the contact model: the object's 1 cm parts must not sink into a finger by a
good part of their thickness.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from topo_drake.verify.checker import bounding_radius
from topo_drake.verify.settings import GRAVITY, PhysicsSettings, finger_targets

FIRM_DISTANCE = 0.02  # m
SETTLE = 0.5  # s
GRAVITY_PHASE = 1.0  # s
SHAKE = 2.0  # s
SHAKE_FREQUENCY = 2.0  # Hz
SHAKE_DIRECTIONS = 3
CHECK_PERIOD = 0.1  # s of simulation between two checks of the logged centroid


@dataclass(frozen=True)
class Phase:
    """A protocol phase: duration (s), constant acceleration (3,) in the hand frame (m/s^2),
    and an optional shaking direction (3,) (unit) with amplitude (m/s^2) and frequency (Hz)."""

    name: str
    duration: float
    accel: tuple = (0.0, 0.0, 0.0)
    shake: tuple | None = None
    amplitude: float = GRAVITY
    frequency: float = SHAKE_FREQUENCY

    def acceleration(self, t: float) -> np.ndarray:
        """(3,) acceleration (m/s^2) at time t (s) since the phase began."""
        a = np.asarray(self.accel, dtype=np.float64)
        if self.shake is not None:
            a = a + self.amplitude * math.sin(2 * math.pi * self.frequency * t) * np.asarray(self.shake)
        return a


def gravity_phases(
    directions=("+x", "-x", "+y", "-y", "+z", "-z"), duration: float = GRAVITY_PHASE
) -> list[Phase]:
    """One phase of 9.81 m/s^2 along each named hand-frame axis."""
    out = []
    for d in directions:
        a = np.zeros(3)
        a["xyz".index(d[1])] = GRAVITY if d[0] == "+" else -GRAVITY
        out.append(Phase(f"gravity {d}", duration, tuple(a)))
    return out


def default_protocol(R_WP=None, seed: int = 0) -> list[Phase]:
    """The full protocol: settle, six gravity directions, shaking (see the module docstring).

    R_WP: (3,3) the hand's orientation in the object's world frame at the grasp (default:
    identity), which turns the world's gravity into the hand frame for the shaking phase.
    """
    R = np.eye(3) if R_WP is None else np.asarray(R_WP, dtype=np.float64)
    g_P = R.T @ np.array([0.0, 0.0, -GRAVITY])
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(SHAKE_DIRECTIONS, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    shake = [Phase(f"shake {k}", SHAKE / SHAKE_DIRECTIONS, tuple(g_P), tuple(d)) for k, d in enumerate(dirs)]
    return [Phase("settle", SETTLE)] + gravity_phases() + shake


@dataclass
class HoldResult:
    """held, firm, max_displacement (m), friction; also the phase where the object left
    (or ""), the final displacement (m), the deepest penetration (m) at the checks,
    simulated, wall and CPU seconds (this process's CPU time, which other jobs on a busy
    machine do not inflate as they do the wall time)."""

    held: bool
    firm: bool
    max_displacement: float
    friction: float
    left_in: str = ""
    final_displacement: float = float("nan")
    penetration: float = 0.0
    simulated: float = 0.0
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    trace: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "held": self.held,
            "firm": self.firm,
            "max_displacement": self.max_displacement,
            "friction": self.friction,
            "left_in": self.left_in,
            "final_displacement": self.final_displacement,
            "penetration": self.penetration,
            "simulated": self.simulated,
            "seconds": self.seconds,
            "cpu_seconds": self.cpu_seconds,
        }


def force_trajectory(phases: list[Phase], mass: float, force_period: float, time_step: float):
    """The zero-order hold of the force m a(t) (3,) (N, hand frame) on the object over the
    protocol: in each phase, ``round(duration / force_period)`` equal intervals, each holding
    the acceleration at its midpoint. The breaks are moved back by half a time step so that
    every plant step, at a multiple of the time step, falls inside one interval.

    Returns (PiecewisePolynomial, phase end times (s))."""
    from pydrake.trajectories import PiecewisePolynomial

    breaks, values, ends = [], [], []
    t0 = 0.0
    for ph in phases:
        n = max(1, round(ph.duration / force_period))
        dt = ph.duration / n
        for k in range(n):
            breaks.append(t0 + k * dt)
            values.append(mass * ph.acceleration((k + 0.5) * dt))
        t0 += ph.duration
        ends.append(t0)
    breaks.append(t0)
    values.append(values[-1])
    shifted = np.asarray(breaks) - 0.5 * time_step
    return PiecewisePolynomial.ZeroOrderHold(shifted, np.asarray(values).T), ends


def run_hold(
    hold,
    X_WP,
    u,
    friction: float,
    protocol: list[Phase] | None = None,
    seed: int = 0,
    trace: bool = False,
    hand_bounding_radius: float | None = None,
) -> HoldResult:
    """One hold test.

    The simulation advances in chunks of at most ``CHECK_PERIOD``; after each, the logged
    centroid samples (every ``force_period``) are checked, and the test stops at the first
    sample outside the palm sphere or not finite (the verdict, the maximum and final
    displacements and the simulated time are those of that sample); the contacts' deepest
    penetration is read at the end of each chunk.

    Args:
        hold: a ``HoldScene`` (built once, reused).
        X_WP: the palm pose at the grasp in the object's frame (RigidTransform or
            [x, y, z, qw, qx, qy, qz]).
        u: (nu,) final auto-grasp coordinates (rad).
        friction: Coulomb coefficient of every contact.
        protocol: list of Phase (default ``default_protocol(R_WP, seed)``).
        seed: seed of the shaking directions.
        trace: keep (t, centroid (3,)) samples in the result.
        hand_bounding_radius: the hand's radius about the palm centre (m) at u; default from
            the hand's collision geometry in the plant.
    """
    from pydrake.math import RigidTransform

    from topo_drake.poses import as_pose

    t_wall, t_cpu = time.perf_counter(), time.process_time()
    s: PhysicsSettings = hold.settings
    X_WP = as_pose(X_WP)
    if protocol is None:
        protocol = default_protocol(X_WP.rotation().matrix(), seed)
    plant, ctx, hand = hold.plant, hold.plant_context, hold.hand
    hold.set_friction(friction)
    q_joints = np.clip(hand.coupling @ hand.check_u(u), hand.joint_lower, hand.joint_upper)
    q = plant.GetPositions(ctx).copy()
    q[hold.joint_q] = q_joints
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, np.zeros(plant.num_velocities()))
    X_PB = X_WP.inverse() @ RigidTransform(hold.mass.com)
    plant.SetFreeBodyPose(ctx, hold.object_body, X_PB)
    hold.set_targets(finger_targets(hand, u, s))
    force, ends = force_trajectory(protocol, hold.mass.mass, s.force_period, s.time_step)
    hold.force_source.UpdateTrajectory(force)
    hold.context.SetTime(0.0)
    centre = np.asarray(hand.palm_centre_P, dtype=np.float64)
    R_hand = hand_bounding_radius if hand_bounding_radius is not None else hand_radius(hold, centre)
    limit = R_hand + hold.object_radius
    p0 = X_PB.translation().copy()
    log = hold.logger.FindMutableLog(hold.context)
    log.Clear()
    sim = hold.simulator
    sim.Initialize()
    if hold.visualizer is not None:
        hold.visualizer.StartRecording()
    end = ends[-1]
    checked, t, stop, depth = 0, 0.0, None, 0.0
    while stop is None and t < end - 1e-9:
        t = min(end, t + CHECK_PERIOD)
        sim.AdvanceTo(t)
        depth = max(depth, deepest_penetration(hold))
        times, p = log.sample_times(), log.data()
        new = np.nonzero(times[checked:] > 1e-9)[0] + checked
        bad = ~np.all(np.isfinite(p[:, new]), axis=0) | (
            np.linalg.norm(p[:, new] - centre[:, None], axis=0) > limit
        )
        if bad.any():
            stop = int(new[np.argmax(bad)])
        checked = len(times)
    if hold.visualizer is not None:
        hold.visualizer.StopRecording()
        hold.visualizer.PublishRecording()
    times, p = log.sample_times(), log.data()
    upto = (stop + 1) if stop is not None else len(times)
    keep = np.nonzero(times[:upto] > 1e-9)[0]
    disp = np.linalg.norm(p[:, keep] - p0[:, None], axis=0)
    finite = np.isfinite(disp)
    max_disp = float(disp[finite].max()) if finite.any() else 0.0
    if stop is None:
        p_end = plant.EvalBodyPoseInWorld(ctx, hold.object_body).translation()
        simulated = end
    else:
        p_end = p[:, stop]
        simulated = float(times[stop])
    final = float(np.linalg.norm(p_end - p0)) if np.all(np.isfinite(p_end)) else float("inf")
    left = ""
    if stop is not None:
        phase = int(np.searchsorted(np.asarray(ends), simulated - 1e-9))
        left = protocol[min(phase, len(protocol) - 1)].name
    samples = [(float(times[k]), p[:, k].tolist()) for k in keep] if trace else []
    return HoldResult(
        held=stop is None,
        firm=bool(stop is None and final <= FIRM_DISTANCE),
        max_displacement=max_disp,
        friction=float(friction),
        left_in=left,
        final_displacement=final,
        penetration=depth,
        simulated=simulated,
        seconds=time.perf_counter() - t_wall,
        cpu_seconds=time.process_time() - t_cpu,
        trace=samples,
    )


def deepest_penetration(hold) -> float:
    """Deepest penetration (m, >= 0) of the point contacts at the plant context's state (the
    hand's own pairs are filtered out, so every contact is a hand-object one; a non-finite
    state gives 0)."""
    q = hold.plant.GetPositions(hold.plant_context)
    if not np.all(np.isfinite(q)):
        return 0.0
    results = hold.plant.get_contact_results_output_port().Eval(hold.plant_context)
    return max(
        (
            results.point_pair_contact_info(k).point_pair().depth
            for k in range(results.num_point_pair_contacts())
        ),
        default=0.0,
    )


def hand_radius(hold, centre) -> float:
    """Largest distance (m) of the hand's collision geometry from ``centre`` (3,) in the hand
    frame at the plant context's configuration (each primitive bounded by its circumsphere)."""
    qo = hold.plant.get_geometry_query_input_port().Eval(hold.plant_context)
    inspector = qo.inspector()
    return bounding_radius(
        [(inspector.GetShape(g), qo.GetPoseInWorld(g)) for g in hold.hand_geometry], centre
    )
