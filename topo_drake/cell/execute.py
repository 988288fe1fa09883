"""Execution of a pick in physics: the station's discrete plant (SAP) tracks the plan.

``PickCommand`` is a LeafSystem with two output ports, the desired states of the plant's PD
controllers: ``iiwa_state`` (14,) = [q, q_dot] of the arm's timed trajectory segments
(approach, straight final approach, lift, then holding still), and ``hand_state`` (16,) =
[q, q_dot] of the 8 hand joints from the actuated coordinates u(t) (the pre-shape until the
palm reaches the grasp, then the close, then the squeeze, kept until the end). ``execute_pick``
simulates it with a Drake ``Simulator`` and judges the pick: the object must end at least
``success_height`` above its start and touch a hand link (the plant's contact results).

The close is effort-limited once the command is bound to the plant (``PickCommand.bind``, as
``execute_pick`` does). Over close_seconds the set-points ramp from the pre-shape towards
closed: the closing coordinates to their closed limits pressed past them by the plan's
squeeze (the joint limits clip a coordinate in radians), the others to the auto-grasp
configuration. No closing joint's PD effort towards closed, kp (q* - q) + kd (v* - v) from
its set-point (q*, v*) and its measured state (input port ``hand_measured``), exceeds a light
*close effort* (``CellPhysics.close_effort`` N m, ``close_force`` N): where the ramp asks
for more, its set-point moves back until the effort is that. A finger closes until it meets
something, then presses with at most that effort while the others close on: the first finger
to touch a free cup cannot shove it before the far side arrives, and a finger that the plan
left short of the real object still reaches it. During the squeeze the limit grows linearly
to the actuator's effort limit, then is lifted: the fingers end pressing with up to the
actuator's effort, as an unlimited squeeze set-point does. Unbound, the set-points ramp to the
auto-grasp configuration, then to the plan's squeeze set-point, without a limit.
"""

from __future__ import annotations

import bisect
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.tree import PrismaticJoint
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, LeafSystem

from topo_drake.cell.station import CellPhysics, build_station
from topo_drake.hands import get_hand


@dataclass
class PickPlan:
    """The arm's timed segments (Drake trajectories of the 7 joints, each starting at its own
    time 0) in order, and the hand's coordinates: u_open (nu,) during the approach, u_grasp
    (nu,) the auto-grasp configuration, u_squeeze (nu,) the set-point pressed past it
    (``Hand.squeezed`` unclipped; ``set_points`` turns it into joint set-points).
    close_after: index of the segment after which the hand closes (the straight approach)."""

    segments: list
    u_open: np.ndarray
    u_grasp: np.ndarray
    u_squeeze: np.ndarray
    close_after: int
    close_seconds: float
    squeeze_seconds: float
    hold: float

    def times(self) -> list[float]:
        """Start time (s) of every segment, with the closing inserted after ``close_after``,
        then the end time."""
        t, out = 0.0, []
        for k, seg in enumerate(self.segments):
            out.append(t)
            t += seg.end_time()
            if k == self.close_after:
                t += self.close_seconds + self.squeeze_seconds
        out.append(t + self.hold)
        return out


class SetPoints:
    """PD set-points (nj,) of the hand's joints for u (nu,): a coordinate in radians is clipped
    to its limits and the joints it drives to theirs (``Hand.joint_positions``); a coordinate
    that is a length (a gripper's opening, m) is not, nor the joints it drives, so that a
    squeeze past closed stays a set-point beyond the finger's stop: each finger then presses
    with its PD stiffness times the travel left, up to the actuator's effort limit (the
    gripper's grip force), whatever the width it closed on.

    The masks and limits are taken from the hand once (the command evaluates this at every
    physics step); ``order`` (nj,) picks and orders the joints (default: hand.joint_names).
    """

    def __init__(self, hand, order=None):
        order = np.arange(hand.coupling.shape[0]) if order is None else np.asarray(order, int)
        self.hand = hand
        self.length = np.array([unit == "m" for unit in hand.u_units])
        self.coupling = np.asarray(hand.coupling, float)[order]
        self.free = (self.coupling[:, self.length] != 0).any(axis=1)
        self.u_lower, self.u_upper = np.asarray(hand.u_lower, float), np.asarray(hand.u_upper, float)
        self.q_lower = np.asarray(hand.joint_lower, float)[order]
        self.q_upper = np.asarray(hand.joint_upper, float)[order]

    def __call__(self, u) -> np.ndarray:
        u = self.hand.check_u(u)
        q = self.coupling @ np.where(self.length, u, np.minimum(np.maximum(u, self.u_lower), self.u_upper))
        return np.where(self.free, q, np.minimum(np.maximum(q, self.q_lower), self.q_upper))


def set_points(hand, u) -> np.ndarray:
    """``SetPoints`` of the hand (nj,) for u (nu,), in hand.joint_names order."""
    return SetPoints(hand)(u)


def closing_directions(hand) -> np.ndarray:
    """(nj,) +1 / -1 where closing the hand increases / decreases a joint's position (in
    hand.joint_names order), 0 for a joint that no closing coordinate drives (a spread)."""
    d = np.zeros(hand.coupling.shape[0])
    for k, sign in zip(hand.closing_u, hand.closing_signs):
        d += sign * hand.coupling[:, k]
    return np.sign(d)


class PickCommand(LeafSystem):
    """Desired arm and hand states of a ``PickPlan`` at the context's time; input port
    ``hand_measured`` (2 nj,): the hand instance's state [q, v] (plant order), read by the
    effort-limited close once ``bind`` is called."""

    def __init__(self, plan: PickPlan, hand, hand_permutation):
        super().__init__()
        self.plan, self.hand = plan, hand
        self.perm = np.asarray(hand_permutation, int)  # actuator order -> hand.joint_names index
        self.starts = plan.times()
        self.ends = [seg.end_time() for seg in plan.segments]
        t_close = self.starts[plan.close_after] + plan.segments[plan.close_after].end_time()
        self.t_close = t_close
        nj = len(self.perm)
        # the closing coordinates at their closed limits, pressed past them by the plan's squeeze
        closed = np.asarray(plan.u_grasp, float).copy()
        for k in hand.closing_u:
            closed[k] = hand.closed_limit(k)
        self.u_closed = closed + (np.asarray(plan.u_squeeze) - plan.u_grasp)
        self.direction = closing_directions(hand)[self.perm]  # (nj,) actuator order
        self.set_points = SetPoints(hand, self.perm)  # actuator order
        self.coupling = np.asarray(hand.coupling, float)[self.perm]
        self.measured_index = self.close_effort = None
        self.measured_port = self.DeclareVectorInputPort("hand_measured", 2 * nj)
        self.DeclareVectorOutputPort("iiwa_state", BasicVector(14), self._arm)
        self.DeclareVectorOutputPort("hand_state", BasicVector(2 * nj), self._hand)

    def bind(self, plant, hand_instance, close_effort: float, close_force: float) -> None:
        """Limit the close on ``plant``: for each hand actuator (plant order), the index of its
        joint in the instance's state [q, v] (2 nj,), its PD gains, its close effort
        (close_effort N m, or close_force N for a prismatic joint) and its effort limit."""
        acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(hand_instance)]
        q_global = plant.GetPositionsFromArray(hand_instance, np.arange(plant.num_positions(), dtype=float))
        v_global = plant.GetVelocitiesFromArray(hand_instance, np.arange(plant.num_velocities(), dtype=float))
        iq = [int(np.flatnonzero(q_global == a.joint().position_start())[0]) for a in acts]
        iv = [int(np.flatnonzero(v_global == a.joint().velocity_start())[0]) for a in acts]
        self.measured_index = (np.array(iq), len(q_global) + np.array(iv))
        self.kp = np.array([a.get_controller_gains().p for a in acts])
        self.kd = np.array([a.get_controller_gains().d for a in acts])
        self.close_effort = np.array(
            [close_force if isinstance(a.joint(), PrismaticJoint) else close_effort for a in acts]
        )
        self.full_effort = np.array([a.effort_limit() for a in acts])
        self.effort_gap = np.maximum(self.full_effort - self.close_effort, 0.0)
        self.no_limit = np.full(len(self.perm), np.inf)

    def effort_at(self, t: float) -> np.ndarray | None:
        """(nj,) largest PD effort (N m or N) of a closing joint towards closed at time t: the
        close effort until the squeeze, then a linear ramp to the effort limit, inf after the
        squeeze; None when unbound."""
        if self.close_effort is None:
            return None
        p = self.plan
        a = (t - self.t_close - p.close_seconds) / p.squeeze_seconds
        if a >= 1.0:
            return self.no_limit
        return self.close_effort + max(a, 0.0) * self.effort_gap

    def _arm(self, context, output):
        t = context.get_time()
        k = max(0, bisect.bisect_right(self.starts, t, 0, len(self.plan.segments)) - 1)
        seg, end = self.plan.segments[k], self.ends[k]
        tau = min(max(t - self.starts[k], 0.0), end)
        q = seg.value(tau).ravel()
        v = seg.EvalDerivative(tau, 1).ravel() if tau < end else np.zeros(7)
        output.SetFromVector(np.concatenate([q, v]))

    def u_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(u, u_dot) of the hand at time t, before the effort limit: bound, a ramp from the
        pre-shape to ``u_closed`` over close_seconds; unbound, a ramp to the auto-grasp
        configuration, then one to the squeeze set-point over squeeze_seconds."""
        p = self.plan
        target = p.u_squeeze
        t1 = self.t_close
        t2 = t1 + p.close_seconds
        t3 = t2 + p.squeeze_seconds
        if t <= t1:
            return p.u_open.copy(), np.zeros(self.hand.nu)
        if self.close_effort is not None:
            closed = self.u_closed
            if t <= t2:
                a = (t - t1) / p.close_seconds
                return p.u_open + a * (closed - p.u_open), (closed - p.u_open) / p.close_seconds
            return closed, np.zeros(self.hand.nu)
        if t <= t2:
            a = (t - t1) / p.close_seconds
            return p.u_open + a * (p.u_grasp - p.u_open), (p.u_grasp - p.u_open) / p.close_seconds
        if t <= t3:
            a = (t - t2) / p.squeeze_seconds
            return p.u_grasp + a * (target - p.u_grasp), (target - p.u_grasp) / p.squeeze_seconds
        return target, np.zeros(self.hand.nu)

    def _hand(self, context, output):
        t = context.get_time()
        u, du = self.u_at(t)
        q = self.set_points(u)
        v = self.coupling @ du
        limit = self.effort_at(t)
        if limit is not None:
            x = self.measured_port.Eval(context)
            iq, iv = self.measured_index
            q_now, v_now = x[iq], x[iv]
            effort = self.kp * (q - q_now) + self.kd * (v - v_now)  # the PD effort the set-point asks
            held = self.direction * effort > limit
            # there the set-point moves back until the PD effort towards closed is the limit
            q_held = q_now + (self.direction * np.where(held, limit, 0.0) - self.kd * (v - v_now)) / self.kp
            q = np.where(held, q_held, q)
        output.SetFromVector(np.concatenate([q, v]))


@dataclass
class Execution:
    """What happened in physics: success, the object's lift (m), whether it touches the hand
    at the end, the simulated and wall seconds, the object's height (k,) at sample times (k,)."""

    success: bool
    lift: float
    in_hand: bool
    reason: str
    sim_seconds: float
    seconds: float
    times: list = field(default_factory=list)
    heights: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "success": self.success,
            "lift": self.lift,
            "in_hand": self.in_hand,
            "reason": self.reason,
            "sim_seconds": self.sim_seconds,
            "seconds": self.seconds,
        }


def hand_permutation(plant, hand_instance, hand) -> list[int]:
    """For each hand actuator (in the plant's order), the index of its joint in hand.joint_names."""
    names = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices(hand_instance)]
    return [hand.joint_names.index(n) for n in names]


def _touching_hand(plant, context, object_body, hand_instance) -> bool:
    results = plant.get_contact_results_output_port().Eval(context)
    hand_bodies = set(int(b) for b in plant.GetBodyIndices(hand_instance))
    obj = int(object_body.index())
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if (a == obj and b in hand_bodies) or (b == obj and a in hand_bodies):
            return True
    return False


def execute_pick(
    scenario, object_mesh, pieces, X_WO, plan: PickPlan, physics, hand, perm, *, meshcat=None, progress=None
) -> Execution:
    """Simulate the pick; ``meshcat``: record it there (the caller publishes the recording).

    perm: ``hand_permutation`` of the plant (the same directives give the same actuator
    order). progress: optional callable(fraction in [0, 1]) called as simulated time advances.
    """
    hand = get_hand(hand)
    t0 = time.perf_counter()
    command = PickCommand(plan, hand, perm)
    station = build_station(scenario, object_mesh, pieces, X_WO, physics, meshcat=meshcat, command=command)
    plant = station.plant
    physics = physics or CellPhysics()
    if physics.close_effort is not None:
        command.bind(plant, station.instances["hand"], physics.close_effort, physics.close_force)
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, station.instances["hand"], hand.joint_positions(plan.u_open)[perm])
    z0 = float(plant.EvalBodyPoseInWorld(plant_context, station.object_body).translation()[2])
    end = command.starts[-1]
    recording = None
    if station.meshcat_visualizer is not None:
        recording = station.meshcat_visualizer.StartRecording(set_transforms_while_recording=False)
    simulator.Initialize()
    times, heights = [], []
    for t in np.arange(0.25, end + 0.25, 0.25):
        simulator.AdvanceTo(min(t, end))
        times.append(float(context.get_time()))
        heights.append(float(plant.EvalBodyPoseInWorld(plant_context, station.object_body).translation()[2]))
        if progress is not None:
            progress(min(t, end) / end)
    if recording is not None:
        station.meshcat_visualizer.StopRecording()
    lift = heights[-1] - z0
    in_hand = _touching_hand(plant, plant_context, station.object_body, station.instances["hand"])
    ok = lift >= scenario.execution.success_height and in_hand
    reason = (
        ""
        if ok
        else (
            "the object is not in the hand at the end"
            if not in_hand
            else f"lifted {lift:.3f} m < {scenario.execution.success_height} m"
        )
    )
    ex = Execution(
        ok, float(lift), bool(in_hand), reason, float(end), time.perf_counter() - t0, times, heights
    )
    ex.station = station
    return ex
