"""Auto-grasp (paper Sec. IV, ref. [25]): close the hand on the object after the controller.

1. Move the hand forward along its approach axis until contact (signed distance to the object
   within ``constants.CONTACT_DISTANCE``), at most ``Hand.grasp_travel``; no contact within reach: no move.
2. Close the fingers one by one, each until one of its links touches the object or another
   (non-adjacent) hand link, or its joint limit (closing moves u[k] towards u_upper, or
   towards u_lower for a coordinate whose ``closing_signs`` entry is -1, a gripper's opening).

Contact comes from Drake signed distances through ``GraspDiagram.signed_distance``. Each
motion is a coarse march followed by bisection, so the final configurations keep
min_distance >= -CONTACT_DISTANCE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from topo_drake.constants import CONTACT_DISTANCE

APPROACH_STEP = 0.004  # m, coarse step of the forward move
BISECTIONS = 7


@dataclass
class AutoGraspResult:
    """q (nq,) after the grasp, the approach travel (m) and per finger what stopped it."""

    q: np.ndarray
    travel: float
    fingers: dict

    def to_dict(self) -> dict:
        return {"travel": float(self.travel), "fingers": dict(self.fingers)}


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


def auto_grasp(system, q) -> AutoGraspResult:
    """Approach until contact, then close each finger until contact or its limit.

    Args:
        system: a ``GraspDiagram`` (its scene and signed-distance queries).
        q: (nq,) plant positions after the controller.
    """
    scene, hand = system.scene, system.scene.hand
    pose, u = scene.pose_u_from(q)
    axis = pose.rotation().matrix() @ hand.approach_axis_P

    def moved(s):
        return RigidTransform(pose.rotation(), pose.translation() + s * axis)

    contact = CONTACT_DISTANCE

    def object_contact(q_try, links=None, include_self=False):
        sd = system.signed_distance(q_try, contact, include_self=include_self)
        if links is None:
            return (
                bool(np.any((sd.distances < contact) & (np.array(sd.others) == "object")))
                if len(sd.distances)
                else False
            )
        return any(d < contact for d, name in zip(sd.distances, sd.links) if name in links) or any(
            d < contact for d, name in zip(sd.distances, sd.others) if name in links
        )

    travel = 0.0
    if not object_contact(scene.q_from(pose, u)):
        s, touched = _march(
            lambda s: object_contact(scene.q_from(moved(s), u)), 0.0, hand.grasp_travel, APPROACH_STEP
        )
        if touched:
            travel = s
            pose = moved(s)
    fingers = {}
    for k in hand.closing_u:
        links = finger_links(scene, k)
        name = hand.actuated_names[k]

        def touches(x, k=k, links=links):
            uu = u.copy()
            uu[k] = x
            return object_contact(scene.q_from(pose, uu), links, include_self=True)

        if touches(u[k]):
            fingers[name] = "contact at start"
            continue
        x, touched = _march(touches, u[k], hand.closed_limit(k), hand.closing_step)
        u[k] = x
        fingers[name] = "contact" if touched else "joint limit"
    return AutoGraspResult(q=scene.q_from(pose, u), travel=travel, fingers=fingers)
