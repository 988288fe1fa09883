"""Hand-object signed distances of a ``HandScene`` from SceneGraph: witness points, normals
and Jacobian rows in the scene's reduced coordinates.

``SceneGraph``'s pairwise query gives the pairs (hand-hand pairs are filtered out of it by
the scene); ``pick_pairs`` keeps the hand-object ones (by default the closest pair of each
hand link) and ``distance_result`` turns them into a ``SignedDistanceResult``. Both read the
scene's geometry index (built once by ``HandScene``: a code per hand collision geometry, its
body and pose in the body, and -1 for the object's pieces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Role, Sphere
from pydrake.multibody.tree import JacobianWrtVariable

from topo_drake.errors import GeometryError, ParameterError

_kV = JacobianWrtVariable.kV


def check_max_distance(max_distance) -> None:
    """ParameterError unless max_distance (m) is finite and non-negative."""
    if not (math.isfinite(max_distance) and max_distance >= 0):
        raise ParameterError(f"max_distance must be a finite non-negative number, got {max_distance}")


@dataclass
class SignedDistanceResult:
    """Hand-object (and optionally hand-hand) signed distances within max_distance.

    K pairs, each between one hand link and the object (or another hand link):
        links: (K,) hand link names; others: (K,) "object" or the other hand link;
        distances: (K,) signed distance (m, negative = penetration);
        p_hand_W: (K,3) witness point on the hand link; p_other_W: (K,3) on the other geometry;
        normals_W: (K,3) unit normal pointing from the other geometry towards the hand link;
        jacobian: (K, 6+nu) d(distance)/dp in the reduced tangent coordinates.
    min_distance is +inf when no pair lies within max_distance.
    """

    max_distance: float
    links: list[str]
    others: list[str]
    distances: np.ndarray
    p_hand_W: np.ndarray
    p_other_W: np.ndarray
    normals_W: np.ndarray
    jacobian: np.ndarray

    @property
    def min_distance(self) -> float:
        """Smallest signed distance (m), +inf if none within max_distance."""
        return float(self.distances.min()) if len(self.distances) else float("inf")

    def per_link(self) -> dict[str, int]:
        """{hand link: index of its closest pair}."""
        best: dict[str, int] = {}
        for i, name in enumerate(self.links):
            if name not in best or self.distances[i] < self.distances[best[name]]:
                best[name] = i
        return best

    def to_dict(self) -> dict:
        """JSON-ready dict: min distance and the closest pair of each link."""
        return {
            "max_distance": self.max_distance,
            "min_distance": self.min_distance,
            "links": {
                n: {
                    "distance": float(self.distances[i]),
                    "other": self.others[i],
                    "p_hand_W": self.p_hand_W[i].tolist(),
                    "p_other_W": self.p_other_W[i].tolist(),
                    "normal_W": self.normals_W[i].tolist(),
                }
                for n, i in self.per_link().items()
            },
        }


def pick_pairs(scene, pairs, include_self: bool, all_pairs: bool) -> list:
    """One pass over Drake's pairs: [(pair, hand geometry code, other code (-1 object),
    hand is A, distance)]. Default: the closest pair of each hand link, in the order the
    links first appear.

    Geometries are looked up by their integer id value. When SceneGraph's model holds no
    proximity geometry besides the hand's and the object's (checked once, at the first
    query), a pair whose A is a hand geometry needs no look-up of B: hand-hand pairs are
    filtered out of the pairwise query, so B is an object piece.
    """
    code, name = scene._geometry_code.get, scene._geom_name
    if scene._only_hand_and_object is None:
        n = scene.scene_graph.model_inspector().NumGeometriesWithRole(Role.kProximity)
        scene._only_hand_and_object = n == len(scene._geometry_code)
    fast = not include_self and scene._only_hand_and_object
    best: dict = {}
    keep = []
    for pr in pairs:
        a = code(pr.id_A.get_value())
        if fast and a is not None and a >= 0:
            h, o, h_is_a = a, -1, True
        else:
            b = code(pr.id_B.get_value())
            if a is None or b is None:
                continue  # a geometry that is neither the hand nor the object
            if a >= 0:
                if b >= 0 and not include_self:
                    continue
                h, o, h_is_a = a, b, True
            elif b >= 0:
                h, o, h_is_a = b, a, False
            else:
                continue
        d = pr.distance
        rec = (pr, h, o, h_is_a, d)
        if all_pairs:
            keep.append(rec)
            continue
        link = name[h]
        cur = best.get(link)
        if cur is None or d < cur[4]:
            best[link] = rec
    return keep if all_pairs else list(best.values())


def distance_result(scene, ctx, recs: list, max_distance: float) -> SignedDistanceResult:
    """Witness points, normals and Jacobian rows of the picked pairs.

    Per pair: the hand witness point in its body frame (X_BG c), in world (X_WB c_B), and
    one Drake Jacobian call at it; the rows n . J (plant velocities, (K,nv)) are reduced to
    the tangent in one go. (K is small -- at most one pair per link by default -- so a few
    cached-pose products per pair cost less than batching them.)
    """
    K = len(recs)
    dists = np.empty(K)
    hand_W, other_W, normals = np.empty((K, 3)), np.empty((K, 3)), np.empty((K, 3))
    rows = np.empty((K, scene.nv))
    plant, W = scene.plant, scene.world_frame
    calc, ev = plant.CalcJacobianTranslationalVelocity, plant.EvalBodyPoseInWorld
    bodies, frames, name = scene._bodies, scene._body_frames, scene._geom_name
    XBG, gb = scene._geom_X, scene._geom_b
    for k, (pr, h, o, h_is_a, d) in enumerate(recs):
        if h_is_a:
            p_h, p_o, n = pr.p_ACa, pr.p_BCb, pr.nhat_BA_W
        else:
            p_h, p_o, n = pr.p_BCb, pr.p_ACa, -pr.nhat_BA_W
        dists[k] = d
        normals[k] = n
        b = gb[h]
        R, t = XBG[h]
        p_B = R @ p_h + t
        M = ev(ctx, bodies[b]).GetAsMatrix34()
        hand_W[k] = M[:, :3] @ p_B + M[:, 3]
        rows[k] = n @ calc(ctx, _kV, frames[b], p_B, W, W)
        if o < 0:
            other_W[k] = p_o  # object pieces sit at the identity in world
        else:
            b = gb[o]
            R, t = XBG[o]
            p_B = R @ p_o + t
            M = ev(ctx, bodies[b]).GetAsMatrix34()
            other_W[k] = M[:, :3] @ p_B + M[:, 3]
            rows[k] -= n @ calc(ctx, _kV, frames[b], p_B, W, W)
    return SignedDistanceResult(
        max_distance,
        [name[r[1]] for r in recs],
        [name[r[2]] if r[2] >= 0 else "object" for r in recs],
        dists,
        hand_W,
        other_W,
        normals,
        scene._reduce(rows),
    )


def object_distance_to_points(scene, points, query_object) -> np.ndarray:
    """Signed distance (N,) from world points (N,3) to the scene's object collision geometry
    (min over its pieces; m)."""
    if not scene.object_geometry_ids:
        raise GeometryError("the scene has no object")
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    obj = scene._object_ids
    out = np.full(len(P), np.inf)
    for i, p in enumerate(P):
        for r in query_object.ComputeSignedDistanceToPoint(p):
            if r.id_G in obj and r.distance < out[i]:
                out[i] = r.distance
    return out


def hand_meshes(scene, plant_context) -> dict:
    """World-frame trimesh of every hand link's collision primitives {link: trimesh.Trimesh}
    at the configuration in ``plant_context``."""
    import trimesh  # only the planner's clearance checks need meshes of the hand

    inspector = scene.scene_graph.model_inspector()
    parts: dict[str, list] = {}
    for gid, name in scene.geometry_link.items():
        shape = inspector.GetShape(gid)
        if isinstance(shape, Box):
            m = trimesh.creation.box(extents=[shape.width(), shape.depth(), shape.height()])
        elif isinstance(shape, Cylinder):
            m = trimesh.creation.cylinder(radius=shape.radius(), height=shape.length(), sections=96)
        elif isinstance(shape, Capsule):
            m = trimesh.creation.capsule(height=shape.length(), radius=shape.radius())
        elif isinstance(shape, Sphere):
            m = trimesh.creation.icosphere(subdivisions=4, radius=shape.radius())
        else:
            raise GeometryError(f"hand geometry of type {type(shape).__name__} has no trimesh export")
        X_WB = scene.plant.EvalBodyPoseInWorld(plant_context, scene._link_bodies[name])
        X = X_WB @ scene._geometry_X_BG[gid]
        m.apply_transform(X.GetAsMatrix4())
        parts.setdefault(name, []).append(m)
    return {n: trimesh.util.concatenate(ms) for n, ms in parts.items()}
