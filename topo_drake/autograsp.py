"""Auto-grasp (paper Sec. IV, ref. [25]): close the hand on the object after the controller.

1. Move the hand forward along its approach axis until contact (signed distance to the object
   within ``constants.CONTACT_DISTANCE``), at most ``Hand.grasp_travel``; no contact within reach: no move.
2. Close the fingers by the hand's ``closing_rule``:

   - ``"each"`` (the Barrett, the paper's): one closing coordinate after the other, each until
     one of its links touches the object or another (non-adjacent) hand link, or its limit
     (closing moves u[k] towards u_upper, or towards u_lower for a coordinate whose
     ``closing_signs`` entry is -1).
   - ``"parallel"`` (a parallel gripper, the WSG 50): the fingers close together until one of
     them is *blocked*: a contact (within CONTACT_DISTANCE) whose signed distance the closing
     motion decreases (from the distance Jacobian, so the finger's flank sliding on the
     table or the outer face of a finger leaving the bar do not stop it). The blocked finger
     then stays where it is in the world while the palm follows it along the closing
     direction and the other finger closes alone, until it is blocked too (the bar is
     pinched between both fingers, as the gripper's force-balanced fingers leave it on a
     free object) or the opening reaches its limit (nothing on the other side: the grasp
     keeps the first contact).

Contact comes from Drake signed distances through the hand scene. Each motion is a coarse
march followed by bisection, so the final configurations keep min_distance >= -CONTACT_DISTANCE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from topo_drake.constants import CONTACT_DISTANCE

APPROACH_STEP = 0.004  # m, coarse step of the forward move
BISECTIONS = 7
#: A contact blocks a motion when its signed distance shrinks faster than this along the
#: motion (m per unit of the motion's parameter: a finger pad facing the bar shrinks its
#: distance at 0.5 m per metre of a gripper's opening, a flank sliding past it at about 0).
BLOCKING_RATE = 0.05


@dataclass
class AutoGraspResult:
    """q (nq,) after the grasp, the approach travel (m) and per finger what stopped it.

    shift: (3,) how far the palm followed a blocked finger (world, m; zero for "each")."""

    q: np.ndarray
    travel: float
    fingers: dict
    shift: np.ndarray = None

    def to_dict(self) -> dict:
        out = {"travel": float(self.travel), "fingers": dict(self.fingers)}
        if self.shift is not None:
            out["shift"] = [float(x) for x in self.shift]
        return out


def _march(touches, lo: float, hi: float, step: float):
    """Largest free value in [lo, hi] before ``touches`` first holds (coarse steps + bisection).

    Returns (value, touched) where touched says whether contact was found before hi.
    ``hi`` may lie below ``lo`` (the march then runs downwards).
    """
    n = max(1, int(np.ceil(abs(hi - lo) / step)))
    free = lo
    for x in np.linspace(lo, hi, n + 1)[1:]:
        if touches(x):
            a, b = free, x
            for _ in range(BISECTIONS):
                mid = 0.5 * (a + b)
                a, b = (a, mid) if touches(mid) else (mid, b)
            return a, True
        free = x
    return hi, False


def finger_links(scene, k: int) -> set[str]:
    """Hand links moved by actuated coordinate k (the bodies outboard of the joints it drives)."""
    plant, hand = scene.plant, scene.hand
    joints = [
        plant.GetJointByName(n, scene.hand_instance).index()
        for n, c in zip(hand.joint_names, hand.coupling[:, k])
        if c != 0
    ]
    bodies = plant.GetBodiesKinematicallyAffectedBy(joints)
    return {plant.get_body(b).name() for b in bodies} & set(hand.links)


def finger_rates_P(scene, k: int, u) -> dict[str, np.ndarray]:
    """{finger link moved by coordinate k: (3,) velocity of its body origin in the palm frame P
    per unit of u[k]} at u (nu,) (m/m for a prismatic finger; a finite difference, exact for
    a finger that slides)."""
    plant, ctx = scene.plant, scene.plant_context
    palm = scene.palm
    h = 1e-4 if u[k] + 1e-4 <= scene.hand.u_upper[k] else -1e-4
    where = []
    for du in (0.0, h):
        uu = np.array(u, dtype=float)
        uu[k] += du
        scene.set_positions(scene.q_from(RigidTransform(), uu))
        X_WP = plant.EvalBodyPoseInWorld(ctx, palm)
        where.append(
            {
                name: (
                    X_WP.inverse()
                    @ plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(name, scene.hand_instance))
                ).translation()
                for name in sorted(finger_links(scene, k))
            }
        )
    return {name: (where[1][name] - where[0][name]) / h for name in where[0]}


class _Contacts:
    """Signed-distance queries of auto-grasp on a ``GraspDiagram``."""

    def __init__(self, system):
        self.system, self.scene = system, system.scene

    def query(self, q, include_self: bool, all_pairs: bool = False):
        """Pairs within CONTACT_DISTANCE at q (nq,): the closest per link, or every pair."""
        self.system.set_q(q)
        return self.scene.signed_distance(
            CONTACT_DISTANCE,
            query_object=self.system.query_object(),
            include_self=include_self,
            all_pairs=all_pairs,
        )

    def object_contact(self, q) -> bool:
        """Any hand link within CONTACT_DISTANCE of the object."""
        sd = self.query(q, include_self=False)
        return bool(np.any(sd.distances < CONTACT_DISTANCE))

    def touching(self, q, links) -> bool:
        """Any contact of ``links`` with the object or another hand link (the "each" rule)."""
        sd = self.query(q, include_self=True)
        return any(
            d < CONTACT_DISTANCE and (a in links or b in links)
            for d, a, b in zip(sd.distances, sd.links, sd.others)
        )

    def blocked(self, q, xi) -> set[str]:
        """Hand links with a contact that the motion xi (6+nu,) of the reduced tangent
        coordinates drives closer (``BLOCKING_RATE``)."""
        sd = self.query(q, include_self=True, all_pairs=True)
        if not len(sd.distances):
            return set()
        rate = sd.jacobian @ xi
        out = set()
        for d, r, a, b in zip(sd.distances, rate, sd.links, sd.others):
            if d < CONTACT_DISTANCE and r < -BLOCKING_RATE:
                out.add(a)
                if b != "object":
                    out.add(b)
        return out


def _close_each(contacts, hand, pose, u) -> dict:
    scene = contacts.scene
    fingers = {}
    for k in hand.closing_u:
        links = finger_links(scene, k)
        name = hand.actuated_names[k]

        def touches(x, k=k, links=links):
            uu = u.copy()
            uu[k] = x
            return contacts.touching(scene.q_from(pose, uu), links)

        if touches(u[k]):
            fingers[name] = "contact at start"
            continue
        x, touched = _march(touches, u[k], hand.closed_limit(k), hand.closing_step)
        u[k] = x
        fingers[name] = "contact" if touched else "joint limit"
    return fingers


def _close_parallel(contacts, hand, pose, u, k: int):
    """The "parallel" rule on closing coordinate k: u[k] is set in place; returns (pose, what
    stopped it)."""
    scene = contacts.scene
    sign = hand.closing_signs[hand.closing_u.index(k)]
    rates = finger_rates_P(scene, k, u)
    R = pose.rotation().matrix()
    xi = np.zeros(hand.n_tangent)
    xi[6 + k] = sign  # close, the palm still

    def at(x, shift_P):
        uu = u.copy()
        uu[k] = x
        return scene.q_from(RigidTransform(pose.rotation(), pose.translation() + R @ shift_P), uu)

    def stopped(x) -> set[str]:
        return contacts.blocked(at(x, np.zeros(3)), xi) & set(rates)

    if stopped(u[k]):
        x, touched = u[k], True
    else:
        x, touched = _march(lambda x: bool(stopped(x)), u[k], hand.closed_limit(k), hand.closing_step)
    if not touched:
        u[k] = x
        return pose, "joint limit"
    first = stopped(x) or stopped(x + sign * hand.closing_step / 2**BISECTIONS)
    if len(first) != 1:  # both fingers at once: pinched
        u[k] = x
        return pose, "contact"
    # the blocked finger f stays put: the palm moves by -sign * rate_f per unit of closing
    follow_P = -sign * rates[first.pop()]
    xi_f = xi.copy()
    xi_f[3:6] = R @ follow_P
    y, pinched = _march(
        lambda y: bool(contacts.blocked(at(y, follow_P * abs(y - x)), xi_f)),
        x,
        hand.closed_limit(k),
        hand.closing_step,
    )
    if not pinched:  # nothing on the other side within the opening: keep the first contact
        u[k] = x
        return pose, "contact (one finger)"
    u[k] = y
    return RigidTransform(pose.rotation(), pose.translation() + R @ (follow_P * abs(y - x))), "contact"


def auto_grasp(system, q) -> AutoGraspResult:
    """Approach until contact, then close the fingers by ``Hand.closing_rule``.

    Args:
        system: a ``GraspDiagram`` (its scene and signed-distance queries).
        q: (nq,) plant positions after the controller.
    """
    scene, hand = system.scene, system.scene.hand
    contacts = _Contacts(system)
    pose, u = scene.pose_u_from(q)
    axis = pose.rotation().matrix() @ hand.approach_axis_P

    def moved(s):
        return RigidTransform(pose.rotation(), pose.translation() + s * axis)

    travel = 0.0
    if not contacts.object_contact(scene.q_from(pose, u)):
        s, touched = _march(
            lambda s: contacts.object_contact(scene.q_from(moved(s), u)),
            0.0,
            hand.grasp_travel,
            APPROACH_STEP,
        )
        if touched:
            travel = s
            pose = moved(s)
    before = pose.translation().copy()
    if hand.closing_rule == "parallel":
        fingers = {}
        for k in hand.closing_u:
            pose, fingers[hand.actuated_names[k]] = _close_parallel(contacts, hand, pose, u, k)
    else:
        fingers = _close_each(contacts, hand, pose, u)
    return AutoGraspResult(
        q=scene.q_from(pose, u), travel=travel, fingers=fingers, shift=pose.translation() - before
    )
